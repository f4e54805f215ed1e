#include "api/auth.h"

#include <algorithm>
#include <cctype>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>

#include "api/json_util.h"

namespace oltsm::api {

bool ConstantTimeEquals(const std::string& a, const std::string& b) {
  // Compare over the longer length so the time does not depend on where the
  // first difference is.
  const std::size_t n = std::max(a.size(), b.size());
  unsigned char diff = static_cast<unsigned char>(a.size() != b.size());
  for (std::size_t i = 0; i < n; ++i) {
    const unsigned char x = i < a.size() ? static_cast<unsigned char>(a[i]) : 0;
    const unsigned char y = i < b.size() ? static_cast<unsigned char>(b[i]) : 0;
    diff |= static_cast<unsigned char>(x ^ y);
  }
  return diff == 0;
}

std::uint64_t SipHash24(std::uint64_t k0, std::uint64_t k1, std::string_view data) {
  auto rotl = [](std::uint64_t x, int b) { return (x << b) | (x >> (64 - b)); };
  std::uint64_t v0 = 0x736f6d6570736575ull ^ k0, v1 = 0x646f72616e646f6dull ^ k1;
  std::uint64_t v2 = 0x6c7967656e657261ull ^ k0, v3 = 0x7465646279746573ull ^ k1;
  auto round = [&] {
    v0 += v1; v1 = rotl(v1, 13); v1 ^= v0; v0 = rotl(v0, 32);
    v2 += v3; v3 = rotl(v3, 16); v3 ^= v2;
    v0 += v3; v3 = rotl(v3, 21); v3 ^= v0;
    v2 += v1; v1 = rotl(v1, 17); v1 ^= v2; v2 = rotl(v2, 32);
  };
  auto word = [](const char* p, std::size_t n) {  // little-endian, n ≤ 8 bytes
    std::uint64_t m = 0;
    for (std::size_t i = 0; i < n; ++i) m |= static_cast<std::uint64_t>(static_cast<unsigned char>(p[i])) << (8 * i);
    return m;
  };
  const std::size_t full = data.size() / 8 * 8;
  for (std::size_t i = 0; i < full; i += 8) {
    const std::uint64_t m = word(data.data() + i, 8);
    v3 ^= m;
    round();
    round();
    v0 ^= m;
  }
  // The last block: the remaining bytes, the length's low byte on top.
  const std::uint64_t b = word(data.data() + full, data.size() - full) | (static_cast<std::uint64_t>(data.size()) << 56);
  v3 ^= b;
  round();
  round();
  v0 ^= b;
  v2 ^= 0xff;
  for (int i = 0; i < 4; ++i) round();
  return v0 ^ v1 ^ v2 ^ v3;
}

bool Principal::MayUseMap(const std::string& map) const {
  return std::any_of(maps.begin(), maps.end(), [&](const std::string& m) { return m == "*" || m == map; });
}

std::unique_ptr<Authenticator> Authenticator::AllowAll() { return std::make_unique<Authenticator>(); }

core::Result<std::unique_ptr<Authenticator>> Authenticator::FromFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) return core::InvalidArgument("cannot read tokens file " + path);
  std::stringstream ss;
  ss << in.rdbuf();
  return FromJson(ss.str());
}

core::Result<std::unique_ptr<Authenticator>> Authenticator::FromJson(const std::string& text) {
  auto parsed = ParseJsonBody(text, 8, true);
  if (!parsed.ok()) return parsed.status();
  auto auth = std::make_unique<Authenticator>();
  auth->enabled_ = true;
  std::random_device random;
  for (std::uint64_t& k : auth->key_) k = (static_cast<std::uint64_t>(random()) << 32) ^ random();
  ObjectReader root(*parsed, "");
  const nlohmann::json* tokens = root.Array("tokens", true, 100000);
  OLTSM_RETURN_IF_ERROR(root.Finish());
  for (std::size_t i = 0; i < tokens->size(); ++i) {
    ObjectReader r((*tokens)[i], "/tokens/" + std::to_string(i));
    Entry e;
    e.token = r.String("token", 512);
    const std::string role = r.String("role", 16);
    e.principal.robot_id = r.OptString("robot_id", 128).value_or("");
    e.principal.maps = r.Has("maps") ? r.StringArray("maps", true, 10000) : std::vector<std::string>{"*"};
    e.principal.rate_per_s = r.OptNumber("rate_per_s").value_or(0);
    e.principal.burst = r.OptNumber("burst").value_or(0);
    OLTSM_RETURN_IF_ERROR(r.Finish());
    const std::string at = "/tokens/" + std::to_string(i);
    if (e.token.size() < 16) return core::InvalidArgument("token must be at least 16 characters", at + "/token");
    if (role == "robot") {
      e.principal.role = Role::kRobot;
      if (e.principal.robot_id.empty()) return core::InvalidArgument("a robot token needs robot_id", at + "/robot_id");
      if (!r.Has("rate_per_s")) e.principal.rate_per_s = 40;
      if (!r.Has("burst")) e.principal.burst = 80;
    } else if (role == "operator") {
      e.principal.role = Role::kOperator;
    } else if (role == "admin") {
      e.principal.role = Role::kAdmin;
    } else {
      return core::InvalidArgument("role must be robot, operator or admin", at + "/role");
    }
    if (e.principal.rate_per_s < 0 || e.principal.burst < 0) {
      return core::InvalidArgument("rates must be >= 0", at);
    }
    e.principal.index = auth->entries_.size();
    auth->by_hash_[SipHash24(auth->key_[0], auth->key_[1], e.token)].push_back(e.principal.index);
    auth->entries_.push_back(std::move(e));
  }
  auth->buckets_.resize(auth->entries_.size());
  return auth;
}

core::Result<Principal> Authenticator::Authenticate(const std::string& authorization) const {
  if (!enabled_) return Principal{};
  constexpr std::string_view kBearer = "Bearer ";
  if (authorization.size() <= kBearer.size() ||
      !std::equal(kBearer.begin(), kBearer.end(), authorization.begin(),
                  [](char a, char b) { return std::tolower(a) == std::tolower(b); })) {
    return core::Status(core::StatusCode::kUnauthenticated, "a bearer token is required");
  }
  const std::string token = authorization.substr(kBearer.size());
  const Principal* found = nullptr;
  const auto candidates = by_hash_.find(SipHash24(key_[0], key_[1], token));
  if (candidates != by_hash_.end()) {
    for (const std::size_t k : candidates->second) {  // no early exit: each candidate compared
      if (ConstantTimeEquals(entries_[k].token, token) && !found) found = &entries_[k].principal;
    }
  }
  if (!found) return core::Status(core::StatusCode::kUnauthenticated, "unknown bearer token");
  return *found;
}

core::Status Authenticator::Admit(const Principal& principal, double now_s, double cost) {
  return Take(principal, now_s, cost, true);
}

core::Status Authenticator::WouldAdmit(const Principal& principal, double now_s, double cost) {
  return Take(principal, now_s, cost, false);
}

core::Status Authenticator::Take(const Principal& principal, double now_s, double cost, bool take) {
  if (!enabled_ || principal.rate_per_s <= 0) return core::Status::Ok();
  std::lock_guard lock(mutex_);
  Bucket& b = buckets_.at(principal.index);
  const double capacity = std::max(principal.burst, 1.0);
  // The refill is applied either way: it depends only on the time elapsed.
  if (b.last_s < 0) {
    b.tokens = capacity;
  } else {
    b.tokens = std::min(capacity, b.tokens + (now_s - b.last_s) * principal.rate_per_s);
  }
  b.last_s = now_s;
  if (b.tokens >= cost) {
    if (take) b.tokens -= cost;
    return core::Status::Ok();
  }
  const double wait_s = (cost - b.tokens) / principal.rate_per_s;
  return core::Status(core::StatusCode::kResourceExhausted, "rate limit exceeded for this token")
      .WithRetryAfterMs(std::max(1, static_cast<int>(wait_s * 1000.0 + 0.999)));
}

}  // namespace oltsm::api

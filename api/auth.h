#pragma once
// Access (DESIGN §6): bearer tokens from a config file, each with a role and
// grants; compared in constant time; never logged. Per-token rate limits.
//
// Tokens file (JSON):
//   {"tokens": [
//     {"token": "…", "role": "robot", "robot_id": "r1", "maps": ["hall"],
//      "rate_per_s": 40, "burst": 80},
//     {"token": "…", "role": "operator", "maps": ["*"]},
//     {"token": "…", "role": "admin"}]}
// "maps" defaults to ["*"] (every map). Tokens must be ≥ 16 characters.
//
// A token is found by its SipHash-2-4 under a key drawn at start (so its
// time does not grow with the file: up to 100,000 tokens), then compared in
// constant time with the entries of that hash. Which hashes exist is
// unknowable without the key, so the lookup's timing tells nothing of the
// tokens. Until the twenty-first session every entry was compared, O(tokens)
// per request.

#include <array>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "core/status.h"

namespace oltsm::api {

enum class Role { kRobot = 0, kOperator = 1, kAdmin = 2 };

struct Principal {
  Role role = Role::kAdmin;
  std::string robot_id;           // robots only
  std::vector<std::string> maps{"*"};  // "*" = all
  double rate_per_s = 0;          // 0 = unlimited
  double burst = 0;
  std::size_t index = 0;          // position in the tokens file (rate bucket)

  bool MayUseMap(const std::string& map) const;
};

class Authenticator {
 public:
  // No tokens file: every request is an admin (tests, `make run`).
  static std::unique_ptr<Authenticator> AllowAll();
  // Reads the tokens file; InvalidArgument naming the entry on a fault.
  static core::Result<std::unique_ptr<Authenticator>> FromFile(const std::string& path);
  static core::Result<std::unique_ptr<Authenticator>> FromJson(const std::string& text);

  // The principal of an `Authorization` header value; Unauthenticated when it
  // is missing, malformed or unknown. Every token is compared in constant time.
  core::Result<Principal> Authenticate(const std::string& authorization) const;

  // Token bucket of the principal: OK, or ResourceExhausted with retry-after
  // when over its rate. `now_s` is a monotonic clock reading. Thread-safe.
  core::Status Admit(const Principal& principal, double now_s, double cost = 1.0);
  // The same check without taking tokens: ResourceExhausted (with the same
  // retry-after) exactly when Admit(principal, now_s, cost) would refuse.
  // Lets a handler refuse before it parses a body it would refuse anyway.
  core::Status WouldAdmit(const Principal& principal, double now_s, double cost = 1.0);

  bool enabled() const { return enabled_; }

 private:
  core::Status Take(const Principal& principal, double now_s, double cost, bool take);

  struct Entry {
    std::string token;
    Principal principal;
  };
  struct Bucket {
    double tokens = 0;
    double last_s = -1;
  };
  bool enabled_ = false;
  std::vector<Entry> entries_;
  std::array<std::uint64_t, 2> key_{};  // SipHash key, drawn at FromJson
  std::unordered_map<std::uint64_t, std::vector<std::size_t>> by_hash_;  // SipHash(token) → entries, in file order
  std::mutex mutex_;             // guards buckets_
  std::vector<Bucket> buckets_;  // one per entry
};

// Constant-time equality of two byte strings (length leaks, content does not).
bool ConstantTimeEquals(const std::string& a, const std::string& b);

// SipHash-2-4 (Aumasson & Bernstein, "SipHash: a fast short-input PRF",
// 2012) of `data` under the 128-bit key (k0, k1): a keyed hash whose values
// an observer without the key cannot predict.
std::uint64_t SipHash24(std::uint64_t k0, std::uint64_t k1, std::string_view data);

}  // namespace oltsm::api

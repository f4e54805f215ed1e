#include "clients/load/server_metrics.h"

#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>

namespace oltsm::load {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using nlohmann::json;

core::Result<std::string> FetchMetrics(const std::string& host, const std::string& port) {
  try {
    asio::io_context io;
    asio::ip::tcp::resolver resolver(io);
    beast::tcp_stream stream(io);
    stream.expires_after(std::chrono::seconds(5));
    stream.connect(resolver.resolve(host, port));
    http::request<http::empty_body> req(http::verb::get, "/metrics", 11);
    req.set(http::field::host, host);
    http::write(stream, req);
    beast::flat_buffer buffer;
    http::response<http::string_body> res;
    http::read(stream, buffer, res);
    beast::error_code ec;
    stream.socket().shutdown(asio::ip::tcp::socket::shutdown_both, ec);
    if (res.result_int() != 200) return core::Unavailable("GET /metrics answered " + std::to_string(res.result_int()), 0);
    return std::move(res.body());
  } catch (const std::exception& e) {
    return core::Unavailable(std::string("GET /metrics: ") + e.what(), 0);
  }
}

namespace {

// Label value of `name` in a `{a="x",b="y"}` block; "" if absent.
std::string Label(const std::string& labels, const std::string& name) {
  const std::string key = name + "=\"";
  std::size_t at = 0;
  while ((at = labels.find(key, at)) != std::string::npos) {
    if (at == 0 || labels[at - 1] == '{' || labels[at - 1] == ',') {
      const std::size_t begin = at + key.size();
      const std::size_t end = labels.find('"', begin);
      return end == std::string::npos ? std::string() : labels.substr(begin, end - begin);
    }
    at += key.size();
  }
  return {};
}

// The bucket lines of histogram `name` whose labels hold every (label,
// value) of `match`, keyed by the value of label `by`.
LatencyBuckets ParseHistogram(const std::string& text, const std::string& name,
                              const std::vector<std::pair<std::string, std::string>>& match, const std::string& by) {
  const std::string series = name + "_bucket{";
  LatencyBuckets out;
  std::istringstream lines(text);
  std::string line;
  while (std::getline(lines, line)) {
    if (line.compare(0, series.size(), series) != 0) continue;
    // The label block ends at the last '}': route values hold braces ("{map}").
    const std::size_t close = line.rfind('}');
    if (close == std::string::npos) continue;
    const std::string labels = line.substr(series.size() - 1, close - series.size() + 2);
    if (!std::all_of(match.begin(), match.end(), [&](const auto& m) { return Label(labels, m.first) == m.second; })) {
      continue;
    }
    const std::string le = Label(labels, "le");
    double bound = le == "+Inf" ? INFINITY : std::strtod(le.c_str(), nullptr);
    const double count = std::strtod(line.c_str() + close + 1, nullptr);
    out[Label(labels, by)].emplace_back(bound, count);
  }
  for (auto& [_, buckets] : out) std::sort(buckets.begin(), buckets.end());
  return out;
}

}  // namespace

LatencyBuckets ParseLatencyBuckets(const std::string& text, const std::string& route, const std::string& map) {
  return ParseHistogram(text, "oltsm_http_request_duration_seconds", {{"route", route}, {"map", map}}, "code");
}

LatencyBuckets ParseStageBuckets(const std::string& text, const std::string& map) {
  return ParseHistogram(text, "oltsm_frame_stage_seconds", {{"map", map}}, "stage");
}

json LatencyDelta(const LatencyBuckets& before, const LatencyBuckets& after) {
  json out = json::object();
  for (const auto& [status, buckets] : after) {
    auto prev = before.find(status);
    auto earlier = [&](double bound) {
      if (prev == before.end()) return 0.0;
      for (const auto& [b, c] : prev->second) {
        if (b == bound) return c;
      }
      return 0.0;
    };
    const double total = buckets.empty() ? 0.0 : buckets.back().second - earlier(buckets.back().first);
    if (total <= 0) continue;
    json le = json::object();
    json p50 = nullptr, p99 = nullptr;
    for (const auto& [bound, count] : buckets) {
      if (!std::isfinite(bound)) continue;
      std::ostringstream key;
      key << bound * 1000.0;
      const double share = (count - earlier(bound)) / total;
      le[key.str()] = share;
      if (p50.is_null() && share >= 0.5) p50 = bound * 1000.0;
      if (p99.is_null() && share >= 0.99) p99 = bound * 1000.0;
    }
    out[status] = {{"count", total}, {"le_ms", le}, {"p50_le_ms", p50}, {"p99_le_ms", p99}};
  }
  return out;
}

}  // namespace oltsm::load

#include "clients/load/recorder.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <sstream>

namespace oltsm::load {

using nlohmann::json;

void Recorder::Record(int status, std::int64_t latency_us, bool retry_after,
                      std::chrono::steady_clock::time_point scheduled, Sent sent) {
  spans_.push_back({status, scheduled, latency_us, sent});
  if (retry_after) ++retry_after_[status];
  if (sent.latency_us >= 0) {
    from_send_us_[status].push_back(sent.latency_us);
    if (sent.behind) ++behind_[status];
    else alone_us_[status].push_back(sent.latency_us);
  }
  const std::size_t s = SecondOf(scheduled);
  if (s >= ok_by_second_.size()) {
    ok_by_second_.resize(s + 1);
    other_by_second_.resize(s + 1, 0);
  }
  if (status == 200) ok_by_second_[s].push_back(latency_us);
  else ++other_by_second_[s];
}

std::size_t Recorder::SecondOf(std::chrono::steady_clock::time_point scheduled) const {
  const auto second = std::chrono::duration_cast<std::chrono::seconds>(scheduled - start_).count();
  return static_cast<std::size_t>(std::clamp<std::int64_t>(second, 0, 86400));
}

void Recorder::WriteSpans(std::ostream& out, std::size_t phase) const {
  char line[128];
  for (const Span& s : spans_) {
    const double at_ms = std::chrono::duration<double, std::milli>(s.scheduled - start_).count();
    if (s.sent.latency_us >= 0) {
      std::snprintf(line, sizeof line, "%zu,%.3f,%d,%.3f,%.3f,%d\n", phase, at_ms, s.status, s.latency_us / 1000.0,
                    s.sent.latency_us / 1000.0, s.sent.behind ? 1 : 0);
    } else {
      std::snprintf(line, sizeof line, "%zu,%.3f,%d,%.3f,,0\n", phase, at_ms, s.status, s.latency_us / 1000.0);
    }
    out << line;
  }
}

void Recorder::ServerTiming(double queued_ms, double compute_ms) {
  queued_us_.push_back(static_cast<std::int64_t>(queued_ms * 1000.0));
  compute_us_.push_back(static_cast<std::int64_t>(compute_ms * 1000.0));
}

std::int64_t Recorder::answered() const {
  return std::count_if(spans_.begin(), spans_.end(), [](const Span& s) { return s.status != kNoAnswer; });
}

json Percentiles(std::vector<std::int64_t>& us) {
  json out = {{"count", us.size()}};
  if (us.empty()) return out;
  std::sort(us.begin(), us.end());
  // Nearest rank: the smallest value with at least q of the samples at or below it.
  auto rank = [&](double q) {
    std::size_t i = static_cast<std::size_t>(q * static_cast<double>(us.size()) + 0.999999);
    i = std::clamp<std::size_t>(i, 1, us.size());
    return static_cast<double>(us[i - 1]) / 1000.0;
  };
  out["p50_ms"] = rank(0.50);
  out["p99_ms"] = rank(0.99);
  out["max_ms"] = static_cast<double>(us.back()) / 1000.0;
  return out;
}

json Recorder::Summary(const std::vector<StallWindow>* stalls, const std::vector<StallWindow>* kernel) const {
  std::map<int, std::vector<std::int64_t>> latencies_us;  // by status
  std::map<int, std::vector<std::int64_t>> clear_us, clear_of_machine_us;
  std::map<int, std::int64_t> touched, touched_by_kernel;
  const std::vector<StallWindow> merged = stalls ? MergeStalls(*stalls) : std::vector<StallWindow>{};
  const std::vector<StallWindow> bursts = kernel ? MergeStalls(*kernel) : std::vector<StallWindow>{};
  for (const Span& s : spans_) {
    latencies_us[s.status].push_back(s.latency_us);
    if (!stalls) continue;
    const auto answered = s.scheduled + std::chrono::microseconds(std::max<std::int64_t>(s.latency_us, 0));
    const bool stalled = OverlapsStall(merged, s.scheduled, answered);
    if (stalled) ++touched[s.status];
    else clear_us[s.status].push_back(s.latency_us);
    if (!kernel) continue;
    const bool burst = OverlapsStall(bursts, s.scheduled, answered);
    if (burst) ++touched_by_kernel[s.status];
    if (!stalled && !burst) clear_of_machine_us[s.status].push_back(s.latency_us);
  }
  json by_status = json::object();
  json ok = {{"count", 0}};
  for (auto& [status, v] : latencies_us) {
    json p = Percentiles(v);
    auto it = retry_after_.find(status);
    p["retry_after"] = it == retry_after_.end() ? 0 : it->second;
    if (auto f = from_send_us_.find(status); f != from_send_us_.end()) {
      std::vector<std::int64_t> all = f->second;
      p["from_send"] = Percentiles(all);
      auto a = alone_us_.find(status);
      std::vector<std::int64_t> alone = a == alone_us_.end() ? std::vector<std::int64_t>{} : a->second;
      p["from_send_alone"] = Percentiles(alone);
      auto b = behind_.find(status);
      p["sent_behind"] = b == behind_.end() ? 0 : b->second;
    }
    if (stalls) {
      p["clear_of_stalls"] = Percentiles(clear_us[status]);
      p["touched_by_stalls"] = touched[status];
    }
    if (stalls && kernel) {
      p["clear_of_machine"] = Percentiles(clear_of_machine_us[status]);
      p["touched_by_kernel_work"] = touched_by_kernel[status];
    }
    if (status == 200) ok = p;
    by_status[status == kNoAnswer ? std::string("no_answer") : std::to_string(status)] = p;
  }
  std::vector<std::int64_t> lag = send_lag_us_;
  std::vector<std::vector<std::int64_t>> refused_by_second(ok_by_second_.size());
  for (const Span& s : spans_) {
    if (s.status != 429 && s.status != 503) continue;
    refused_by_second[SecondOf(s.scheduled)].push_back(s.latency_us);
  }
  json per_second = json::array();
  for (std::size_t s = 0; s < ok_by_second_.size(); ++s) {
    std::vector<std::int64_t> v = ok_by_second_[s];
    json p = Percentiles(v);
    json row = {{"s", s}, {"ok", p["count"]}, {"other", other_by_second_[s]}};
    for (const char* k : {"p50_ms", "p99_ms", "max_ms"}) {
      if (p.contains(k)) row[k] = p[k];
    }
    if (!refused_by_second[s].empty()) row["refused"] = Percentiles(refused_by_second[s]);
    per_second.push_back(std::move(row));
  }
  json out = {{"scheduled", scheduled_}, {"answered", answered()}, {"ok", ok}, {"by_status", by_status},
              {"send_lag_ms", Percentiles(lag)}, {"per_second", per_second}};
  if (!compute_us_.empty()) {
    std::vector<std::int64_t> q = queued_us_, c = compute_us_;
    out["server_timing"] = {{"queued", Percentiles(q)}, {"compute", Percentiles(c)}};
  }
  return out;
}

double ProcessCpuSeconds(const std::string& pid) {
  std::ifstream in("/proc/" + pid + "/stat");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  // The command name (field 2) may hold spaces; the fields after it start past the last ')'.
  const std::size_t close = text.rfind(')');
  if (close == std::string::npos) return -1;
  std::istringstream rest(text.substr(close + 1));
  std::string field;
  double utime = -1, stime = -1;
  for (int index = 3; rest >> field; ++index) {  // field 3 is the state
    if (index == 14) utime = std::stod(field);
    if (index == 15) {
      stime = std::stod(field);
      break;
    }
  }
  if (utime < 0 || stime < 0) return -1;
  return (utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK));
}

MachineCpu ReadMachineCpu() {
  std::ifstream in("/proc/stat");
  std::string name;
  in >> name;
  MachineCpu cpu;
  if (name != "cpu") return cpu;
  // user nice system idle iowait irq softirq steal (guest time is in user)
  double v[8] = {};
  for (double& x : v) {
    if (!(in >> x)) return cpu;
  }
  const double tick = static_cast<double>(sysconf(_SC_CLK_TCK));
  cpu.task_s = (v[0] + v[1] + v[2]) / tick;
  cpu.irq_s = (v[5] + v[6]) / tick;
  cpu.steal_s = v[7] / tick;
  return cpu;
}

ProcessMemory ReadProcessMemory(const std::string& pid) {
  std::ifstream in("/proc/" + pid + "/status");
  ProcessMemory m;
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream fields(line);
    std::string key;
    std::int64_t kib = -1;
    fields >> key >> kib;
    if (key == "VmRSS:") m.rss_kib = kib;
    if (key == "VmHWM:") m.peak_kib = kib;
  }
  return m;
}

}  // namespace oltsm::load

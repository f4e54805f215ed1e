#include "clients/load/kernel_witness.h"

#include <dirent.h>
#include <fcntl.h>
#include <pthread.h>
#include <sched.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <future>

namespace oltsm::load {

using Clock = std::chrono::steady_clock;

long long SchedstatCpuNs(const std::string& text) {
  char* end = nullptr;
  const long long ns = std::strtoll(text.c_str(), &end, 10);
  return end == text.c_str() || ns < 0 ? -1 : ns;
}

namespace {

// The CPU ns of an open /proc/PID/schedstat, read from its start; -1 if unreadable.
long long ReadCpuNs(int fd) {
  char buf[128];
  const ssize_t n = pread(fd, buf, sizeof buf - 1, 0);
  if (n <= 0) return -1;
  buf[n] = '\0';
  return SchedstatCpuNs(buf);
}

}  // namespace

KernelWorkWitness::KernelWorkWitness(std::vector<std::string> prefixes, std::chrono::microseconds period,
                                     std::chrono::microseconds min_cpu)
    : min_cpu_(min_cpu) {
  if (prefixes.empty() || period.count() <= 0) return;
  // Kernel threads are the children of kthreadd (PID 2); a process of that
  // name elsewhere is not one.
  DIR* proc = opendir("/proc");
  if (proc == nullptr) return;
  while (const dirent* e = readdir(proc)) {
    const std::string pid = e->d_name;
    if (pid.empty() || pid.find_first_not_of("0123456789") != std::string::npos) continue;
    std::ifstream stat("/proc/" + pid + "/stat");
    std::string text((std::istreambuf_iterator<char>(stat)), std::istreambuf_iterator<char>());
    const std::size_t lparen = text.find('('), rparen = text.rfind(')');
    if (lparen == std::string::npos || rparen == std::string::npos || rparen < lparen) continue;
    const std::string comm = text.substr(lparen + 1, rparen - lparen - 1);
    char state = 0;
    int ppid = -1;
    if (std::sscanf(text.c_str() + rparen + 1, " %c %d", &state, &ppid) != 2 || ppid != 2) continue;
    const bool match = std::any_of(prefixes.begin(), prefixes.end(),
                                   [&](const std::string& p) { return !p.empty() && comm.rfind(p, 0) == 0; });
    if (!match) continue;
    const int fd = ::open(("/proc/" + pid + "/schedstat").c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) continue;
    names_.push_back(comm);
    fds_.push_back(fd);
  }
  closedir(proc);
  if (fds_.empty()) return;
  std::promise<bool> started;
  std::future<bool> fifo = started.get_future();
  thread_ = std::thread([this, period, started = std::move(started)]() mutable {
    sched_param param{};
    param.sched_priority = sched_get_priority_min(SCHED_FIFO);
    started.set_value(pthread_setschedparam(pthread_self(), SCHED_FIFO, &param) == 0);
    Run(period);
  });
  real_time_ = fifo.get();
}

KernelWorkWitness::~KernelWorkWitness() {
  stop_.store(true);
  if (thread_.joinable()) thread_.join();
  for (int fd : fds_) ::close(fd);
}

std::optional<KernelBurst> BurstGatherer::Add(Clock::time_point previous, Clock::time_point now, long long used_ns) {
  std::optional<KernelBurst> ended;
  if (gathering_ && (used_ns > 0 ? previous - burst_.to > gap_ : now - burst_.to > gap_)) ended = Finish();
  if (used_ns <= 0) return ended;
  if (!gathering_) {
    gathering_ = true;
    burst_ = KernelBurst{previous, now, 0.0};
  }
  burst_.to = now;
  burst_.cpu_ms += static_cast<double>(used_ns) / 1e6;
  return ended;
}

std::optional<KernelBurst> BurstGatherer::Finish() {
  if (!gathering_) return std::nullopt;
  gathering_ = false;
  if (burst_.cpu_ms * 1000.0 < static_cast<double>(min_cpu_.count())) return std::nullopt;
  return burst_;
}

void KernelWorkWitness::Run(std::chrono::microseconds period) {
  std::vector<long long> last(fds_.size(), -1);
  for (std::size_t k = 0; k < fds_.size(); ++k) last[k] = ReadCpuNs(fds_[k]);
  BurstGatherer gatherer(3 * period, min_cpu_);
  const auto keep = [this](const std::optional<KernelBurst>& b) {
    if (!b) return;
    std::lock_guard lock(mutex_);
    bursts_.push_back(*b);
  };
  Clock::time_point previous = Clock::now();
  while (!stop_.load(std::memory_order_relaxed)) {
    std::this_thread::sleep_for(period);
    const Clock::time_point now = Clock::now();
    long long used_ns = 0;
    for (std::size_t k = 0; k < fds_.size(); ++k) {
      const long long ns = ReadCpuNs(fds_[k]);
      if (ns >= 0 && last[k] >= 0 && ns > last[k]) used_ns += ns - last[k];
      if (ns >= 0) last[k] = ns;
    }
    keep(gatherer.Add(previous, now, used_ns));
    previous = now;
  }
  keep(gatherer.Finish());
}

std::vector<KernelBurst> KernelWorkWitness::Between(Clock::time_point from, Clock::time_point to) const {
  // One sampling thread appends them, in time order.
  std::vector<KernelBurst> out;
  std::lock_guard lock(mutex_);
  for (const KernelBurst& b : bursts_) {
    if (b.to >= from && b.from <= to) out.push_back(b);
  }
  return out;
}

std::vector<StallWindow> AsWindows(const std::vector<KernelBurst>& bursts) {
  std::vector<StallWindow> out;
  out.reserve(bursts.size());
  for (const KernelBurst& b : bursts) out.push_back({b.from, b.to, -1});
  return out;
}

}  // namespace oltsm::load

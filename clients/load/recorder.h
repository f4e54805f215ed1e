#pragma once
// Latencies of one phase of a load run, by answer status, each measured from
// the request's SCHEDULED send time (not from when it was written), so a
// client or server that falls behind cannot hide its backlog (no coordinated
// omission). Single-threaded: the run's one I/O thread records.

#include <chrono>
#include <cstdint>
#include <map>
#include <ostream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "clients/load/stall_witness.h"

namespace oltsm::load {

// Status used for an answer that never came (connection lost or the phase's
// drain deadline passed) — not an HTTP status.
inline constexpr int kNoAnswer = 0;

// Where an answered request's latency started: how long after it was handed
// to the socket the answer came, and whether it left behind an earlier
// request of its connection still unanswered (then it also waited for that
// answer: answers go out in request order).
struct Sent {
  std::int64_t latency_us = -1;  // answer received − handed to the socket; -1: unknown
  bool behind = false;
};

class Recorder {
 public:
  // One answer: HTTP status (or the WebSocket answer's), latency from the
  // scheduled send, whether it carried Retry-After / retry_after_ms.
  // `scheduled` bins it into the per-second series (seconds since Start()).
  // `sent` splits the latency: the client's own lag (send_lag) comes before
  // the hand-over, the server, the network and the client's reading after.
  void Record(int status, std::int64_t latency_us, bool retry_after,
              std::chrono::steady_clock::time_point scheduled, Sent sent = {});
  // The phase's first scheduled send: second 0 of the series.
  void Start(std::chrono::steady_clock::time_point start) { start_ = start; }
  // How late the client handed a request to its socket after its scheduled time.
  void SendLag(std::int64_t lag_us) { send_lag_us_.push_back(lag_us); }
  void Scheduled() { ++scheduled_; }
  // The server's own timing of one answer (a localization's "timing":
  // queued_ms, compute_ms), when the answer carries one.
  void ServerTiming(double queued_ms, double compute_ms);
  std::int64_t scheduled() const { return scheduled_; }
  std::int64_t answered() const;

  // {"scheduled", "answered", "ok": {count, p50_ms, p99_ms, max_ms},
  //  "by_status": {"200": {...,"retry_after": n, "from_send": {...},
  //  "from_send_alone": {...}, "sent_behind": n}, ...}, "send_lag_ms": {...},
  //  "per_second": [{"s", "ok", "p50_ms", "p99_ms", "max_ms", "other",
  //  "refused": {count, p50_ms, p99_ms, max_ms}}, ...],
  //  "server_timing": {"queued": {...}, "compute": {...}} (when answers had it)}
  // — per second of scheduled send: the 200s' latencies, the count of
  // every other answer (refusals, no answer), and the refusals' (429, 503)
  // latencies, so a stall or the onset of shedding shows when it was.
  // With `stalls` (a real-time witness's windows, of any CPU; stall_witness.h)
  // each status also gets "clear_of_stalls": {...} — the requests whose
  // span from scheduled send to answer overlaps no window — and
  // "touched_by_stalls": n, the others.
  // With `kernel` too (the bursts of the machine's kernel threads as
  // windows: kernel_witness.h), "clear_of_machine": {...} — the requests
  // whose span overlaps neither a stall nor a burst — and
  // "touched_by_kernel_work": n, those a burst overlaps.
  nlohmann::json Summary(const std::vector<StallWindow>* stalls = nullptr,
                         const std::vector<StallWindow>* kernel = nullptr) const;

  // Every answer of the phase as CSV lines, in answer order:
  // `phase,scheduled_ms,status,latency_ms,from_send_ms,behind` — scheduled_ms
  // from Start(), from_send_ms empty when unknown (no answer), behind 0 or 1.
  void WriteSpans(std::ostream& out, std::size_t phase) const;

 private:
  struct Span {
    int status;
    std::chrono::steady_clock::time_point scheduled;
    std::int64_t latency_us;
    Sent sent;
  };
  // The per-second series' index of a scheduled send.
  std::size_t SecondOf(std::chrono::steady_clock::time_point scheduled) const;

  std::int64_t scheduled_ = 0;
  std::vector<Span> spans_;  // every answer
  std::map<int, std::int64_t> retry_after_;                // by status
  std::map<int, std::vector<std::int64_t>> from_send_us_;   // by status: Sent::latency_us
  std::map<int, std::vector<std::int64_t>> alone_us_;       // by status: those not sent behind
  std::map<int, std::int64_t> behind_;                      // by status: sent behind
  std::vector<std::int64_t> send_lag_us_;
  std::vector<std::int64_t> queued_us_, compute_us_;
  std::chrono::steady_clock::time_point start_{};
  std::vector<std::vector<std::int64_t>> ok_by_second_;  // 200s' latencies per second
  std::vector<std::int64_t> other_by_second_;
};

// {count, p50_ms, p99_ms, max_ms} of `us` (sorted in place); nearest rank.
nlohmann::json Percentiles(std::vector<std::int64_t>& us);

// CPU seconds (user + system) a process has used, from /proc/PID/stat
// (fields 14 and 15, clock ticks); "self" for this process. -1 if unreadable.
double ProcessCpuSeconds(const std::string& pid);
// CPU seconds of the whole machine, summed over its CPUs, from the "cpu"
// line of /proc/stat (clock ticks): in tasks (user, nice, system), in
// interrupts (irq, softirq: much of the loopback's TCP), and stolen by the
// hypervisor. -1 each if unreadable. A phase's task time less the server's
// and the client's is what the rest of the machine's tasks took: the
// kernel's own threads, other processes.
struct MachineCpu {
  double task_s = -1;
  double irq_s = -1;
  double steal_s = -1;
};
MachineCpu ReadMachineCpu();
// VmRSS and VmHWM (peak) of a process in KiB, from /proc/PID/status; -1 if unreadable.
struct ProcessMemory {
  std::int64_t rss_kib = -1;
  std::int64_t peak_kib = -1;
};
ProcessMemory ReadProcessMemory(const std::string& pid);

}  // namespace oltsm::load

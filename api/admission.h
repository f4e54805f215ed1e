#pragma once
// Admission by sojourn time (DESIGN §8: past capacity, admitted frames keep
// their latency and the excess is refused at once with 503 and Retry-After).
//
// The queue-length rule of MapRuntime (queued frames × strand cost) sees only
// the strand's backlog. Past capacity on two cores the backlog is as much in
// the CPU as in the queue: I/O, strand, writer and WAL sync all want a core,
// and every admitted frame makes the others wait. So the controller watches
// what admitted frames actually experience — the sojourn from admission to
// durable commit — in the manner of CoDel (Nichols & Jacobson, "Controlling
// Queue Delay", 2012), with two changes.
//
// What is not waiting is taken out. A request's sojourn s (admission to
// durable, for every frame it carries) holds two parts set by something
// other than the load: its wait on the WAL sync — held back while a sync
// ran, then its own sync (MapStore::DiskWait, w) — which is the disk's
// (0.4 ms of a 0.9 ms sojourn at 32 robots × 30 frames/s on this machine's
// disk, 10.5 of 11.5 ms with a 5 ms fsync), and the strand's own time on its
// frames, m, which is the request's size (8 frames in one POST take 8 times
// one). What is left,
//
//   d = s − w − m,
//
// is waiting: for the strand, for a busy writer, for a core. A client with
// one request in flight, of whatever size, leaves d near 0; CPU contention
// or a queue raise it, on any disk (docs/PERFORMANCE.md "Fifteenth session"
// has its interval medians at nominal load and past capacity, with a 0.3
// and a 5.6 ms sync).
//
// A high quantile of the interval, not its minimum, decides: CPU contention
// does not leave a standing queue (the fastest frame of an interval still
// commits at once) but it moves the whole distribution, its upper part most.
// Per interval I with at least n_min commits:
//
//   d_q = the q-quantile of d over the requests committed in I   (q = 0.75)
//   p    ← min(p_max, p + Δ)   if d_q > target        (standing delay: refuse more)
//   p    ← max(0, p − Δ / 2)   otherwise, or fewer than n_min commits (recovering)
//
// except that while p = 0 refusing starts only after k = 5 slow intervals
// in a row (CoDel likewise enters its dropping state only when the delay has
// stayed above target for an interval): a checkpoint or a stall of the
// machine makes a few intervals slow at nominal load — with k = 3 this VM's
// stalls made the nominal 32 × 30 refuse 56 frames in one 60 s run — a rate
// past capacity makes nearly all of them slow.
//
// How far past capacity is measured too (twenty-second session). Over a run
// of slow intervals, with o requests offered and c committed,
//
//   δ = 1 − c / o
//
// is the share the map did not serve. A stall, a checkpoint, CPU contention
// at nominal load leave δ near 0: what was offered is committed, late (a
// sojourn that jumps by J leaves δ = J / (k_δ · I) once: 0.1 for 20 ms). A
// rate past capacity leaves δ near 1 − capacity / rate (0.5 at twice
// capacity; the queue rule's refusals count as offered, not served). So
// refusing starts after k_δ = 2 slow intervals when δ ≥ 0.25, after k = 5
// otherwise, and it starts at p = max(Δ, δ) rather than Δ; while
// refusing, a slow interval sets p ← min(p_max, max(p + Δ, δ_I)) with δ_I the
// interval's own share. Past capacity the admitted frames no longer queue
// for the second Δ steps took to reach the right share: at 4 × 30 frames/s ×
// 64 robots the first second's p99 was 57–69 ms (docs/PERFORMANCE.md,
// "Twenty-second session").
//
// The map's own queue bound is a sign too (twenty-sixth session). When
// MapRuntime's queue rules refuse a frame (20 ms of mapping queued, or the
// queue full), the map holds a backlog that its strand does not drain, and
// each admitted frame waits behind it for the bound. A run of k_δ slow
// intervals each with such a refusal (Overflow) enters as δ ≥ 0.25 does, at
// p = max(Δ, draining(δ)). At the onset of 64 robots × 60 frames/s on the
// full script's grown map the strand kept up with 85–95 % of the offer, so
// δ stayed under 0.25, and for the 450 ms until k = 5 the admitted frames
// queued 17–27 ms at the median behind the queue rule's bound. A stall at
// nominal load leaves no such backlog: the 79 ms a core stopped in one run
// at 32 robots × 30 frames/s made two intervals slow, but queued less than
// 20 ms of mapping (docs/PERFORMANCE.md "Twenty-sixth session").
//
// A stall of the machine shows in the I/O threads' event-loop lag
// (api/loop_lag.h), load does not (twenty-seventh session). The k = 5 rule
// is there for stalls; but at the onset of 64 robots × 60 frames/s the map
// served all it was offered, δ ≈ 0, its queue under the bound, while the
// admitted frames' median rose to 10–20 ms for the 400–500 ms until k = 5.
// The loop lag stayed under a few ms there, as past capacity it always has;
// a stall of 10 ms or more shows in it. So a run of slow intervals in each
// of which the loop lagged less than stall_ms (10) may enter after k_c
// (--admission-enter-after-clean; off by default). The I/O threads' probes
// must have sampled the interval: without samples (no probe, or a stall
// longer than the interval) it counts as a stall.
// Six alternated pairs at 64 × 60 with k_c = 3: the admitted frames' p99
// 11.7–15.7 ms (median 12.7) against 13.1–23.3 (18.5), the refusals'
// 4.5–5.7 (4.95) against 4.8–7.5 (6.6), the same frames served. But it also
// enters within capacity: at 32 robots × 40 and × 60 frames/s three
// intervals in a row just over the target (d_q 0.47–0.54 ms), no stall,
// refused 19–28 frames, where k = 5 refuses none — and the full script's
// highest sustained rate (every frame 200) fell from 1,920 to 960 frames/s.
// Counting only intervals far over the target (d_q ≥ 2 or 5 × target) kept
// those rates free of refusals in most runs but lost the gain at 64 × 60
// (docs/PERFORMANCE.md "Twenty-seventh session"). Hence off by default: an
// operator who prefers the admitted frames' tail past capacity to a few
// refusals near it sets 3.
//
// With the map's redo log (the default since the twentieth session) the
// server's target is 0.35 ms: the writer only appends the frame's encoded
// rows, so a request waits less past admission at the same load — the
// intervals' 75th percentiles were 0.10 ms at the median at 32 robots × 30
// frames/s and 0.30–0.35 at 64 × 30, where 0.8 let the admitted frames' p99
// reach 23–29 ms (docs/PERFORMANCE.md "Twentieth session"). The figures below
// are the WAL mode's (--no-redo-log, where the default stays 0.8).
//
// The target is 0.8 ms on the 75th percentile (the server's
// --admission-target-ms, --admission-quantile). Until the eighteenth session
// it was 0.7 on the median: interval medians of d at the nominal 32 robots ×
// 30 frames/s were ≤ 0.45 ms at p90 on this machine's disk and ≤ 0.70 with a
// 5 ms fsync, past capacity (64 × 30) 0.68 at p10 and 1.36 at p50. Once past
// capacity the map shed its background work (MapRuntime), the overload's
// medians fell to 0.47 at p50 — most intervals "fast" while the admitted
// frames' p99 passed 20 ms. The 75th percentiles separate the two: nominal
// 0.42 at p90 (0.75 with a 5 ms fsync), 64 × 30 0.93 at p50
// (docs/PERFORMANCE.md "Eighteenth session").
//
// A fraction p of the frames offered is refused, spread evenly (an
// accumulator, not a coin: deterministic and fair across robots sending in
// turn). The floor n_min keeps a trickle of frames — a test, a robot
// replaying a short backlog — from ever being refused: overload is a rate.
// The offer is decided before the request's body is parsed (MapRuntime::
// Offer), so a refusal costs a fraction of an admitted frame.

#include <chrono>
#include <functional>
#include <mutex>
#include <vector>

namespace oltsm::api {

struct SojournAdmissionOptions {
  double target_ms = 0.8;     // the interval's quantile q of the delay d tolerated
  double interval_ms = 100.0; // I
  double step = 0.1;          // Δ
  double max_refuse = 0.95;   // p_max
  int min_commits = 20;       // n_min per interval (200 requests/s at I = 100 ms)
  int enter_after = 5;        // k: slow intervals in a row before the first refusal
  double quantile = 0.75;     // q: the quantile of d per interval compared with the target
  int enter_after_deficit = 2;  // k_δ: slow intervals in a row before the first refusal when δ ≥ enter_deficit
  double enter_deficit = 0.25;  // the unserved share δ that enters after k_δ
  bool enter_on_overflow = true;  // k_δ slow intervals in a row, each with an Overflow, enter too
  // The I/O threads' event-loop lag over [from, to): its longest, in ms, or
  // a negative value when no sample ran then (api/loop_lag.h). Empty: no
  // interval is known to be free of stalls, and k_c never applies.
  std::function<double(std::chrono::steady_clock::time_point, std::chrono::steady_clock::time_point)>
      loop_lag_max_ms{};
  double stall_ms = 10.0;     // a slow interval whose loop lag reached this was a stall
  int enter_after_clean = 0;  // k_c: slow intervals in a row free of stalls before the first refusal (0: off)
};

// Thread-safe.
class SojournAdmission {
 public:
  using Clock = std::chrono::steady_clock;
  explicit SojournAdmission(SojournAdmissionOptions options = {}) : options_(options) {}

  // A request's frames admitted at `admitted` were durable at `now`;
  // `service_ms` of that was not waiting: the WAL sync's share
  // (MapStore::DiskWait) and the strand's own time on them. Calls come in
  // commit order.
  // Returns slow_run() as of `now`.
  int Observe(Clock::time_point admitted, Clock::time_point now, double service_ms = 0.0);
  // The map's queue rules refused a frame at `now` (its backlog reached its
  // bound): the interval is marked; k_δ slow intervals in a row so marked
  // start the refusing.
  void Overflow(Clock::time_point now);
  // Whether a frame offered at `now` is admitted (a request: MapRuntime
  // offers each request once, whatever its number of frames).
  bool Admit(Clock::time_point now);
  // The current refusal fraction p.
  double refuse_fraction() const;
  // p as of `now`: the intervals ended since the last offer or commit are
  // closed first (an idle map's p decays though nothing is offered).
  double RefuseFractionAt(Clock::time_point now);
  // d_q of the last interval that had commits (whatever their number; 0
  // before the first): what an operator compares the target with.
  double last_delay_ms() const;
  // Slow intervals in a row (d_q > target with at least n_min commits) up
  // to the last one closed: the map sheds its background work after 2
  // (MapRuntime), before admission refuses any frame after k = 5.
  int slow_run() const;

 private:
  void Roll(Clock::time_point now);  // closes intervals that ended before `now`

  SojournAdmissionOptions options_;
  mutable std::mutex mutex_;
  Clock::time_point interval_start_{};
  bool started_ = false;
  std::vector<float> delays_ms_;  // d of the current interval's commits
  int slow_run_ = 0;  // slow intervals in a row
  int offered_ = 0;    // requests offered (Admit) in the current interval
  int served_ = 0;     // requests committed (Observe) in the current interval
  long run_offered_ = 0, run_served_ = 0;  // the same over the current run of slow intervals
  int last_slow_served_ = 0;  // served_ of the last slow interval while refusing (0: none)
  bool overflowed_ = false;   // an Overflow in the current interval
  int overflow_run_ = 0;      // slow intervals in a row, each with an Overflow
  int clean_run_ = 0;         // slow intervals in a row, each free of stalls
  double p_ = 0.0;
  double last_delay_ms_ = 0.0;
  double credit_ = 0.0;
};

}  // namespace oltsm::api

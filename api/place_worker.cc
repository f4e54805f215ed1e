#include "api/place_worker.h"

#include "storage/thread_role.h"

namespace oltsm::api {

namespace {

// At most this much of the budget's CPU at once (a few checks), and a
// check's cost before any was measured (3–4 ms on the grown load map).
constexpr double kLoopBurstMs = 20.0;
constexpr double kLoopInitialCostMs = 3.0;

}  // namespace

PlaceWorker::PlaceWorker(core::LocalizerPlaceMatcher::IndexSource source,
                         core::LocalizerPlaceMatcher::FramesSource frames, core::LocalizerOptions options,
                         std::size_t max_queued, double shed_loop_cpu)
    : matcher_(std::move(source), std::move(frames), options),
      loop_budget_(shed_loop_cpu, shed_loop_cpu > 0.0 ? kLoopBurstMs : 0.0, kLoopInitialCostMs),
      queue_("oltsm-places", max_queued, storage::ThreadRole::kBackground) {}

PlaceWorker::~PlaceWorker() { Stop(); }

bool PlaceWorker::Submit(std::uint64_t ticket, const core::Graph& graph, core::PlaceQuery query) {
  const bool loop_check = query.loop_check;
  double charged = 0.0;
  if (loop_check) {
    std::lock_guard lock(mutex_);
    if (shedding_ && loop_budget_.share() < 1.0) charged = loop_budget_.Charge(CpuBudget::Clock::now());
  }
  // The graph copy shares its chunks; a query dropped by Stop is not answered.
  const bool queued = queue_.Post([this, ticket, graph, query = std::move(query), loop_check, charged](bool run) {
    if (!run) return;
    const double start_ms = storage::ThisThreadCpuMs();
    core::Result<core::PlaceMatch> answer = matcher_.MatchUnframed(graph, query);
    const double cost_ms = storage::ThisThreadCpuMs() - start_ms;
    std::lock_guard lock(mutex_);
    if (loop_check) loop_budget_.Settle(charged, cost_ms);
    done_.emplace_back(ticket, std::move(answer));
    ++answered_;
  });
  if (!queued && charged > 0.0) {
    std::lock_guard lock(mutex_);
    loop_budget_.Refund(charged);
  }
  return queued;
}

bool PlaceWorker::AcceptsLoopCheck() {
  std::lock_guard lock(mutex_);
  return !shedding_ || loop_budget_.share() >= 1.0 || loop_budget_.Available(CpuBudget::Clock::now());
}

void PlaceWorker::SetShedding(bool on) {
  std::lock_guard lock(mutex_);
  if (on && !shedding_) loop_budget_.Reset(CpuBudget::Clock::now());
  shedding_ = on;
}

std::vector<std::pair<std::uint64_t, core::Result<core::PlaceMatch>>> PlaceWorker::Finished() {
  std::lock_guard lock(mutex_);
  std::vector<std::pair<std::uint64_t, core::Result<core::PlaceMatch>>> out;
  out.swap(done_);
  return out;
}

void PlaceWorker::Stop() { queue_.Stop(); }

std::size_t PlaceWorker::answered() const {
  std::lock_guard lock(mutex_);
  return answered_;
}

}  // namespace oltsm::api

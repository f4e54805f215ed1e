#include "api/place_worker.h"

namespace oltsm::api {

PlaceWorker::PlaceWorker(core::LocalizerPlaceMatcher::IndexSource source,
                         core::LocalizerPlaceMatcher::FramesSource frames, core::LocalizerOptions options,
                         std::size_t max_queued)
    : matcher_(std::move(source), std::move(frames), options), queue_("oltsm-places", max_queued, storage::ThreadRole::kBackground) {}

PlaceWorker::~PlaceWorker() { Stop(); }

bool PlaceWorker::Submit(std::uint64_t ticket, const core::Graph& graph, core::PlaceQuery query) {
  // The graph copy shares its chunks; a query dropped by Stop is not answered.
  return queue_.Post([this, ticket, graph, query = std::move(query)](bool run) {
    if (!run) return;
    core::Result<core::PlaceMatch> answer = matcher_.MatchUnframed(graph, query);
    std::lock_guard lock(mutex_);
    done_.emplace_back(ticket, std::move(answer));
    ++answered_;
  });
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

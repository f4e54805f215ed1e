#include "api/place_worker.h"

#include "storage/thread_role.h"

namespace oltsm::api {

PlaceWorker::PlaceWorker(core::LocalizerPlaceMatcher::IndexSource source, core::LocalizerOptions options,
                         std::size_t max_queued)
    : matcher_(std::move(source), options), max_queued_(max_queued) {
  thread_ = std::thread([this] { Run(); });
}

PlaceWorker::~PlaceWorker() { Stop(); }

bool PlaceWorker::Submit(std::uint64_t ticket, const core::Graph& graph, core::PlaceQuery query) {
  std::lock_guard lock(mutex_);
  if (stop_ || queue_.size() >= max_queued_) return false;
  queue_.push_back(Job{ticket, graph, std::move(query)});  // the graph copy shares its chunks
  cv_.notify_one();
  return true;
}

std::vector<std::pair<std::uint64_t, core::Result<core::PlaceMatch>>> PlaceWorker::Finished() {
  std::lock_guard lock(mutex_);
  std::vector<std::pair<std::uint64_t, core::Result<core::PlaceMatch>>> out;
  out.swap(done_);
  return out;
}

void PlaceWorker::Stop() {
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
    queue_.clear();
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

std::size_t PlaceWorker::answered() const {
  std::lock_guard lock(mutex_);
  return answered_;
}

void PlaceWorker::Run() {
  storage::SetThreadRole("oltsm-places", storage::ThreadRole::kBackground);
  for (;;) {
    Job job{0, core::Graph(), core::PlaceQuery()};
    {
      std::unique_lock lock(mutex_);
      cv_.wait(lock, [&] { return stop_ || !queue_.empty(); });
      if (stop_) return;
      job = std::move(queue_.front());
      queue_.pop_front();
    }
    core::Result<core::PlaceMatch> answer = matcher_.MatchUnframed(job.graph, job.query);
    std::lock_guard lock(mutex_);
    done_.emplace_back(job.ticket, std::move(answer));
    ++answered_;
  }
}

}  // namespace oltsm::api

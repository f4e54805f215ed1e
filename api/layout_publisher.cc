#include "api/layout_publisher.h"

#include <algorithm>

#include "storage/thread_role.h"

namespace oltsm::api {

LayoutPublisher::LayoutPublisher(Source source, std::chrono::milliseconds interval,
                                 std::chrono::milliseconds shed_interval)
    : source_(std::move(source)), interval_(interval), shed_interval_(std::max(interval, shed_interval)) {
  if (interval_.count() > 0) thread_ = std::thread([this] { Run(); });
}

LayoutPublisher::~LayoutPublisher() { Stop(); }

std::shared_ptr<const core::ComponentFrames> LayoutPublisher::Get(std::int64_t revision) {
  if (interval_.count() <= 0) return nullptr;
  std::lock_guard lock(mutex_);
  if ((!frames_ || frames_->revision < revision) && revision > wanted_) {
    wanted_ = revision;
    cv_.notify_one();
  }
  return frames_;
}

std::shared_ptr<const core::ComponentFrames> LayoutPublisher::Current() const {
  std::lock_guard lock(mutex_);
  return frames_;
}

void LayoutPublisher::Offer(std::shared_ptr<const core::ComponentFrames> frames) {
  if (!frames || interval_.count() <= 0) return;
  std::lock_guard lock(mutex_);
  if (frames->revision >= floor_ && (!frames_ || frames->revision > frames_->revision)) frames_ = std::move(frames);
}

void LayoutPublisher::Invalidate(std::int64_t revision) {
  std::lock_guard lock(mutex_);
  frames_.reset();
  floor_ = std::max(floor_, revision);
}

void LayoutPublisher::SetShedding(bool shedding) {
  {
    std::lock_guard lock(mutex_);
    if (shedding_ == shedding) return;
    shedding_ = shedding;
    if (last_end_ == std::chrono::steady_clock::time_point{}) return;  // no solve yet: due now
    next_due_ = last_end_ + std::max<std::chrono::steady_clock::duration>(shedding ? shed_interval_ : interval_,
                                                                         4 * last_took_);
  }
  cv_.notify_all();
}

void LayoutPublisher::Stop() {
  {
    std::lock_guard lock(mutex_);
    if (stop_ && !thread_.joinable()) return;
    stop_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

std::size_t LayoutPublisher::solves() const {
  std::lock_guard lock(mutex_);
  return solves_;
}

double LayoutPublisher::last_solve_seconds() const {
  std::lock_guard lock(mutex_);
  return last_solve_seconds_;
}

void LayoutPublisher::Run() {
  // Below mapping and answering: a solve is worth having soon, never at the
  // cost of a frame's latency.
  storage::SetThreadRole("oltsm-layout", storage::ThreadRole::kBackground);
  std::unique_lock lock(mutex_);
  for (;;) {
    cv_.wait(lock, [&] { return stop_ || wanted_ > std::max(tried_, frames_ ? frames_->revision : 0); });
    if (stop_) return;
    if (std::chrono::steady_clock::now() < next_due_) {
      // Woken early by SetShedding (a new due time) or Stop.
      const auto due = next_due_;
      cv_.wait_until(lock, due, [&] { return stop_ || next_due_ != due; });
      continue;
    }
    lock.unlock();
    const auto started = std::chrono::steady_clock::now();
    auto [graph, revision] = source_();
    std::shared_ptr<const core::ComponentFrames> solved;
    if (graph) {
      auto frames = core::SolveComponentFrames(*graph, revision);
      if (frames.ok()) solved = std::make_shared<const core::ComponentFrames>(std::move(*frames));
    }
    graph.reset();
    const auto took = std::chrono::steady_clock::now() - started;
    lock.lock();
    last_solve_seconds_ = std::chrono::duration<double>(took).count();
    last_end_ = std::chrono::steady_clock::now();
    last_took_ = took;
    next_due_ = last_end_ + std::max<std::chrono::steady_clock::duration>(shedding_ ? shed_interval_ : interval_,
                                                                         4 * took);
    if (!solved) {
      // No graph, or the solver failed: not tried again for this revision.
      tried_ = std::max(tried_, revision);
      continue;
    }
    if (solved->revision >= floor_ && (!frames_ || solved->revision > frames_->revision)) {
      frames_ = std::move(solved);
      ++solves_;
    }
  }
}

}  // namespace oltsm::api

#include "api/compute_queue.h"

#include <future>
#include <utility>

namespace oltsm::api {

ComputeQueue::ComputeQueue(std::string thread_name, std::size_t max_queued, storage::ThreadRole role)
    : name_(std::move(thread_name)), max_queued_(max_queued), role_(role) {
  std::promise<bool> applied;
  std::future<bool> started = applied.get_future();
  thread_ = std::thread([this, &applied] {
    applied.set_value(storage::SetThreadRole(name_.c_str(), role_));
    Run();
  });
  priority_applied_ = started.get();
}

ComputeQueue::~ComputeQueue() { Stop(); }

bool ComputeQueue::Post(Task task) {
  std::lock_guard lock(mutex_);
  if (stop_ || queue_.size() >= max_queued_) return false;
  queue_.push_back(std::move(task));
  cv_.notify_one();
  return true;
}

void ComputeQueue::Stop() {
  std::deque<Task> dropped;
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
    dropped.swap(queue_);
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
  for (Task& task : dropped) task(false);
}

void ComputeQueue::Run() {
  for (;;) {
    Task task;
    {
      std::unique_lock lock(mutex_);
      cv_.wait(lock, [&] { return stop_ || !queue_.empty(); });
      if (stop_) return;
      task = std::move(queue_.front());
      queue_.pop_front();
    }
    task(true);
  }
}

}  // namespace oltsm::api

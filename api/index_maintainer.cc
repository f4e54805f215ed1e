#include "api/index_maintainer.h"

#include <algorithm>
#include <thread>
#include <vector>

#include "storage/thread_role.h"

namespace oltsm::api {

namespace {

// The whole index built on every core (WalkIndex::Builder), for the start-up
// and a rebuild, where nothing else is mapped meanwhile: enumerating every
// node's walks is most of the time a restart takes before it serves (a
// 23.5k-node map: from exec to the first answer 5.1 s with one core building,
// 3.8–4.0 s with two: docs/PERFORMANCE.md "Seventeenth session"). The helpers
// run at the background priority, like the rounds.
core::Result<core::WalkIndex> BuildOnEveryCore(const core::Graph& graph, const core::WalkIndexOptions& options) {
  const std::size_t parts = std::clamp<std::size_t>(std::thread::hardware_concurrency(), 1, 8);
  core::WalkIndex::Builder builder(graph, options, parts);
  std::vector<std::thread> helpers;
  for (std::size_t k = 1; k < parts; ++k) {
    helpers.emplace_back([&builder, k] {
      storage::SetThreadRole("oltsm-ixbuild", storage::ThreadRole::kBackground);
      builder.Enumerate(k);
    });
  }
  builder.Enumerate(0);
  for (std::thread& t : helpers) t.join();
  return std::move(builder).Finish();
}

}  // namespace

core::Result<std::unique_ptr<IndexMaintainer>> IndexMaintainer::Start(const core::Graph& graph,
                                                                      std::chrono::milliseconds refresh,
                                                                      PublishIndex publish,
                                                                      std::chrono::milliseconds shed_refresh) {
  std::unique_ptr<IndexMaintainer> m(new IndexMaintainer(refresh, shed_refresh, std::move(publish)));
  core::Result<core::WalkIndex> built = BuildOnEveryCore(graph, m->matcher_.index_options());
  if (!built.ok()) return built.status();
  m->matcher_.Adopt(std::move(built).value());
  core::Result<const core::WalkIndex*> index = m->matcher_.Index(graph);
  if (!index.ok()) return index.status();
  m->initial_ = std::make_shared<const core::WalkIndex>(**index);
  m->thread_ = std::thread([raw = m.get()] { raw->Run(); });
  return m;
}

IndexMaintainer::~IndexMaintainer() { Stop(); }

void IndexMaintainer::Note(const core::GraphDelta& delta) {
  std::lock_guard lock(mutex_);
  core::AppendTouchedNodes(delta, &noted_);
}

std::optional<std::chrono::steady_clock::time_point> IndexMaintainer::Offer(const core::Graph& graph, bool shedding) {
  shedding_.store(shedding, std::memory_order_relaxed);
  std::lock_guard lock(mutex_);
  if (noted_.empty() || stop_) return std::nullopt;
  const auto now = std::chrono::steady_clock::now();
  if (busy_ || handed_) return now + std::max(refresh_, std::chrono::milliseconds(5));  // a round is running: offer again later
  const auto due = last_round_end_ + (shedding ? shed_refresh_ : refresh_);
  if (now < due) return due;
  handed_ = graph;  // copy-on-write: cheap until the strand writes again
  handed_ids_.swap(noted_);
  noted_.clear();
  cv_.notify_one();
  return std::nullopt;
}

core::Status IndexMaintainer::Rebuild(const core::Graph& graph) {
  std::shared_ptr<const core::WalkIndex> copy;
  {
    std::unique_lock lock(mutex_);
    cv_.wait(lock, [&] { return !busy_; });
    handed_.reset();
    handed_ids_.clear();
    noted_.clear();
    core::Result<core::WalkIndex> built = BuildOnEveryCore(graph, matcher_.index_options());
    if (!built.ok()) return built.status();
    matcher_.Adopt(std::move(built).value());
    core::Result<const core::WalkIndex*> index = matcher_.Index(graph);
    if (!index.ok()) return index.status();
    copy = std::make_shared<const core::WalkIndex>(**index);
    initial_ = copy;
  }
  publish_(std::move(copy));
  return core::Status::Ok();
}

void IndexMaintainer::Run() {
  storage::SetThreadRole("oltsm-index", storage::ThreadRole::kBackground);
  // Past capacity a round gives the cores away as it goes: after every
  // WalkIndex::kPaceNodes roots it sleeps twice as long as they took, so it
  // runs in slices of a few milliseconds, at most a third of the time. At
  // nice +10 alone it ran in one burst (a round after a 4 s shed interval:
  // 0.4 s of CPU in 0.6 s, with the cores full and the I/O threads waiting
  // up to 10 ms for one: docs/PERFORMANCE.md "Twenty-first session").
  // Only here: a Rebuild runs the same matcher on the strand, which never
  // sleeps.
  const std::thread::id round_thread = std::this_thread::get_id();
  matcher_.SetPace([this, round_thread] {
    if (std::this_thread::get_id() != round_thread) return;
    const auto now = std::chrono::steady_clock::now();
    if (shedding_.load(std::memory_order_relaxed) && !stopping_.load(std::memory_order_relaxed)) {
      paced_sleeps_.fetch_add(1, std::memory_order_relaxed);
      std::this_thread::sleep_for(std::min<std::chrono::steady_clock::duration>(2 * (now - slice_start_),
                                                                                std::chrono::milliseconds(20)));
    }
    slice_start_ = std::chrono::steady_clock::now();
  });
  for (;;) {
    core::Graph graph;
    std::vector<core::NodeId> ids;
    {
      std::unique_lock lock(mutex_);
      cv_.wait(lock, [&] { return stop_ || handed_.has_value(); });
      if (stop_) return;
      graph = std::move(*handed_);
      handed_.reset();
      ids.swap(handed_ids_);
      busy_ = true;
    }
    // One round: the regions around every node touched since the last round,
    // recomputed once against the graph as it is now.
    slice_start_ = std::chrono::steady_clock::now();
    matcher_.Note(ids);
    core::Result<const core::WalkIndex*> index = matcher_.Index(graph);
    std::shared_ptr<const core::WalkIndex> copy;
    std::size_t recomputed = 0;
    if (index.ok()) {
      copy = std::make_shared<const core::WalkIndex>(**index);
      recomputed = (*index)->last_update_recomputed();
    }
    {
      std::lock_guard lock(mutex_);
      ++rounds_;
      recomputed_ += recomputed;
    }
    if (copy) publish_(std::move(copy));
    {
      std::lock_guard lock(mutex_);
      busy_ = false;
      last_round_end_ = std::chrono::steady_clock::now();
    }
    cv_.notify_all();  // a Rebuild may be waiting
  }
}

void IndexMaintainer::Stop() {
  stopping_.store(true);
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

bool IndexMaintainer::current() const {
  std::lock_guard lock(mutex_);
  return noted_.empty() && !handed_.has_value() && !busy_;
}

std::size_t IndexMaintainer::rounds() const {
  std::lock_guard lock(mutex_);
  return rounds_;
}

std::size_t IndexMaintainer::recomputed_nodes() const {
  std::lock_guard lock(mutex_);
  return recomputed_;
}

}  // namespace oltsm::api

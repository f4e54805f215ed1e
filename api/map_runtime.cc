#include "api/map_runtime.h"

#include <atomic>
#include <chrono>
#include <future>
#include <sstream>
#include <nlohmann/json.hpp>

#include "api/result_json.h"
#include "storage/thread_role.h"
#include <algorithm>

namespace oltsm::api {

namespace {

// Slow admission intervals in a row (api/admission.h) after which a map
// sheds its background work, though admission refuses only after 5: a
// standing delay is met first with the work nobody waits for.
constexpr int kShedAfterSlowIntervals = 2;

}  // namespace

// One SubmitFrames call travelling through the strand and the commit.
struct MapRuntime::Pending {
  std::vector<core::Frame> frames;
  FramesDone done;
  std::chrono::steady_clock::time_point admitted;
  std::chrono::steady_clock::time_point mapping_started;  // the strand took it
  double mapping_ms = 0;  // the strand's time on these frames (ProcessOnStrand up to Submit)
};

namespace {

double MsBetween(std::chrono::steady_clock::time_point from, std::chrono::steady_clock::time_point to) {
  return std::max(0.0, std::chrono::duration<double, std::milli>(to - from).count());
}

}  // namespace

core::Result<std::unique_ptr<MapRuntime>> MapRuntime::Open(const storage::MapRecord& record,
                                                           MapRuntimeOptions options) {
  auto store = storage::MapStore::Open(record.file_path, options.store);
  if (!store.ok()) return store.status();
  auto loaded = (*store)->Load();
  if (!loaded.ok()) return loaded.status();
  auto mapper = core::Mapper::Create(record.settings);
  if (!mapper.ok()) return mapper.status();

  std::vector<core::RobotState> robots;
  for (const storage::RobotRecord& r : loaded->robots) robots.push_back({r.robot_id, r.boot_id, r.last_seq});
  std::unique_ptr<MapRuntime> rt(new MapRuntime(record, options, std::move(*store), std::move(*mapper)));
  // The index follows the graph on a thread of its own; readers and the
  // mapper's loop closure both read the copy it publishes, so the strand
  // never recomputes walks (DESIGN §4). Its first build (the walks of every
  // node, on every core) and the mapper's component layouts (one sparse
  // solve per component, on one core) both read only the loaded graph, so
  // they run side by side: on a 100k-node component the two took 7.4 s and
  // 9.0 s one after the other (docs/PERFORMANCE.md "Thirtieth session").
  auto building = std::async(std::launch::async, [&graph = loaded->graph, &options, raw = rt.get()] {
    return IndexMaintainer::Start(
        graph, std::chrono::milliseconds(std::max(options.index_refresh_ms, 0)),
        [raw](std::shared_ptr<const core::WalkIndex> index) { raw->PublishIndex(std::move(index)); },
        std::chrono::milliseconds(std::max(options.index_shed_refresh_ms, 0)));
  });
  const core::Status laid_out = rt->mapper_->LoadFrom(loaded->graph, robots);
  auto maintainer = building.get();
  if (!laid_out.ok()) return laid_out;
  if (!maintainer.ok()) return maintainer.status();
  rt->maintainer_ = std::move(*maintainer);
  if (options.loop_closure) {
    auto published = [raw = rt.get()] {
      std::lock_guard lock(raw->publish_mutex_);
      return raw->published_index_;
    };
    // Relocalization (tying a NEW or LOST session) asks on the strand: the
    // frame that asks acts on the answer — unless async_relocalization, and
    // then the worker answers it too. Loop-closure checks go to the worker
    // thread and are applied at a later frame of their session.
    // Both cut candidate regions from the published component frames (the
    // publisher is made below, before the strand that asks runs), and ask
    // for newer ones as a localization does: the publisher solves at most
    // once per layout_refresh_ms (one ~50 ms solve a second on a 10k-node
    // map), each saving the places thread a solve per candidate region.
    auto frames = [raw = rt.get()]() -> std::shared_ptr<const core::ComponentFrames> {
      return raw->layout_ ? raw->layout_->Get(raw->snapshot()->revision) : nullptr;
    };
    if (!options.async_relocalization) {
      rt->mapper_->SetPlaceMatcher(std::make_unique<core::LocalizerPlaceMatcher>(published, frames));
    }
    auto worker = std::make_unique<PlaceWorker>(published, frames);
    rt->place_worker_ = worker.get();
    rt->mapper_->SetAsyncPlaceMatcher(std::move(worker));
  }
  for (const storage::RobotRecord& r : loaded->robots) {
    rt->applied_[r.robot_id] = {r.boot_id, r.last_seq, r.last_seen};
    rt->committed_[r.robot_id] = {r.boot_id, r.last_seq, {}};
  }
  auto snap = std::make_shared<MapSnapshot>();
  snap->graph = rt->mapper_->graph();
  rt->AttachIndex(*snap);
  snap->revision = loaded->revision;
  rt->RebuildRobots();
  snap->robots = rt->robots_;
  rt->published_revision_ = loaded->revision;
  rt->Publish(std::move(snap));
  rt->layout_ = std::make_unique<LayoutPublisher>(
      [raw = rt.get()] {
        auto s = raw->snapshot();
        const std::int64_t revision = s->revision;
        return std::make_pair(std::shared_ptr<const core::Graph>(s, &s->graph), revision);
      },
      std::chrono::milliseconds(std::max(options.layout_refresh_ms, 0)),
      std::chrono::milliseconds(std::max(options.layout_shed_refresh_ms, 0)));
  rt->strand_ = std::thread([raw = rt.get()] { raw->RunStrand(); });
  return rt;
}

MapRuntime::MapRuntime(storage::MapRecord record, MapRuntimeOptions options,
                       std::unique_ptr<storage::MapStore> store, std::unique_ptr<core::Mapper> mapper)
    : record_(std::move(record)),
      options_(options),
      store_(std::move(store)),
      mapper_(std::move(mapper)),
      admission_(options.admission) {
  std::ostringstream target;  // the refusal's detail, once: refusals come by the thousand past capacity
  target << options_.admission.target_ms;
  admission_refusal_ = "map writer is over capacity: admitted frames wait more than " + target.str() +
                       " ms for their commit, beyond the disk's sync and their own mapping (median)";
}

MapRuntime::~MapRuntime() { Close(); }

std::shared_ptr<const MapSnapshot> MapRuntime::snapshot() const { return std::atomic_load(&snapshot_); }

void MapRuntime::Publish(std::shared_ptr<MapSnapshot> snapshot) {
  std::lock_guard lock(publish_mutex_);
  // The maintainer publishes indexes in generation order; commits complete
  // in revision order. A snapshot keeps the newest of both, even when its
  // commit callback races an index publication.
  const bool newer_index = snapshot->index_generation > published_index_generation_;
  if (newer_index) {
    published_index_ = snapshot->index;
    published_index_generation_ = snapshot->index_generation;
  }
  if (snapshot->revision < published_revision_) {
    if (!newer_index) return;
    auto current = std::make_shared<MapSnapshot>(*std::atomic_load(&snapshot_));
    current->index = published_index_;
    current->index_generation = published_index_generation_;
    std::atomic_store(&snapshot_, std::shared_ptr<const MapSnapshot>(std::move(current)));
    return;
  }
  snapshot->index = published_index_;
  snapshot->index_generation = published_index_generation_;
  published_revision_ = snapshot->revision;
  std::atomic_store(&snapshot_, std::shared_ptr<const MapSnapshot>(std::move(snapshot)));
}

void MapRuntime::PublishIndex(std::shared_ptr<const core::WalkIndex> index) {
  std::lock_guard lock(publish_mutex_);
  published_index_ = std::move(index);
  ++published_index_generation_;
  auto current = std::atomic_load(&snapshot_);
  if (!current) return;  // Open publishes the first snapshot with it
  auto next = std::make_shared<MapSnapshot>(*current);
  next->index = published_index_;
  next->index_generation = published_index_generation_;
  std::atomic_store(&snapshot_, std::shared_ptr<const MapSnapshot>(std::move(next)));
}

void MapRuntime::AttachIndex(MapSnapshot& snapshot) {
  // Publish() gives later snapshots the maintainer's newest index.
  if (!snapshot.index) {
    snapshot.index = maintainer_->initial();
    snapshot.index_generation = ++index_generation_;
  }
}

RobotView MapRuntime::ViewOf(const std::string& robot_id) const {
  auto applied = applied_.find(robot_id);
  const core::Stamp last_seen = applied == applied_.end() ? core::Stamp{} : applied->second.last_seen;
  if (std::optional<core::SessionInfo> s = mapper_->FindSession(robot_id)) {
    return RobotView{s->robot_id, s->boot_id, s->last_seq, s->state, last_seen, s->pose};
  }
  if (applied == applied_.end()) return RobotView{robot_id, {}, -1, core::SessionState::kLost, {}, {}};
  return RobotView{robot_id, applied->second.boot_id, applied->second.applied_seq, core::SessionState::kLost, last_seen, {}};
}

void MapRuntime::RebuildRobots() {
  RobotTable table;
  for (const core::SessionInfo& s : mapper_->Sessions()) table.Set(ViewOf(s.robot_id));
  for (const auto& [robot, _] : applied_) {
    if (!table.Find(robot)) table.Set(ViewOf(robot));
  }
  robots_ = std::move(table);
  robots_stale_ = false;
}

void MapRuntime::UpdateRobots(const std::map<std::string, storage::RobotRecord>& batch_robots) {
  // A session changes only at its own robot's frames (core::Mapper), or in a
  // task posted to the strand (a resume, an edit), which marks robots_ stale.
  if (robots_stale_) return RebuildRobots();
  for (const auto& [robot, _] : batch_robots) robots_.Set(ViewOf(robot));
}

core::Status MapRuntime::Post(std::function<void(core::Mapper&)> task) {
  std::lock_guard lock(queue_mutex_);
  if (closing_) return core::Unavailable("map is closing", 1000);
  queue_.push_back({[this, task = std::move(task)] {
                      task(*mapper_);
                      robots_stale_ = true;  // it may have changed any session
                    },
                    std::chrono::steady_clock::now()});
  queue_cv_.notify_one();
  return core::Status::Ok();
}

void MapRuntime::EditGraph(GraphEdit edit, std::function<void(core::Result<std::int64_t>)> done) {
  if (store_->read_only()) {
    return done(core::Unavailable("map is read-only after a failed commit; restart the server", 5000));
  }
  auto shared_done = std::make_shared<std::function<void(core::Result<std::int64_t>)>>(std::move(done));
  core::Status posted = Post([this, edit = std::move(edit), shared_done](core::Mapper& mapper) {
    core::Graph graph = mapper.graph();
    auto delta = edit(graph);
    if (!delta.ok()) return (*shared_done)(delta.status());
    std::vector<core::RobotState> robots;
    for (const auto& [robot, seq] : applied_) robots.push_back({robot, seq.boot_id, seq.applied_seq});
    // The index's rebuild beside the layouts' solve, as at Open: both read
    // only the edited graph.
    auto indexed = std::async(std::launch::async, [this, &graph] { return maintainer_->Rebuild(graph); });
    const core::Status laid_out = mapper.LoadFrom(graph, robots);
    const core::Status index_built = indexed.get();
    if (!laid_out.ok()) return (*shared_done)(laid_out);
    if (!index_built.ok()) return (*shared_done)(index_built);
    auto snap = std::make_shared<MapSnapshot>();
    snap->graph = mapper.graph();
    RebuildRobots();
    snap->robots = robots_;
    storage::WriteBatch batch;
    batch.delta = std::move(*delta);
    store_->Submit(std::move(batch), [this, snap, shared_done](core::Status st, std::int64_t revision) {
      if (!st.ok()) return (*shared_done)(st);
      snap->revision = revision;
      Publish(snap);
      layout_->Invalidate(revision);
      events_.PublishRaw("graph_edited", revision);
      (*shared_done)(revision);
    });
  });
  if (!posted.ok()) (*shared_done)(posted);
}

void MapRuntime::NoteOverload() {
  last_overload_.store(std::chrono::steady_clock::now().time_since_epoch().count(), std::memory_order_relaxed);
}

void MapRuntime::UpdateShedding() {
  const std::int64_t last = last_overload_.load(std::memory_order_relaxed);
  const auto now = std::chrono::steady_clock::now();
  const bool shed = options_.shed_hold_ms > 0 && last != std::numeric_limits<std::int64_t>::min() &&
                    now - std::chrono::steady_clock::time_point(std::chrono::steady_clock::duration(last)) <
                        std::chrono::milliseconds(options_.shed_hold_ms);
  if (shed == shedding()) return;
  shedding_.store(shed, std::memory_order_relaxed);
  if (shed) shed_entered_.fetch_add(1, std::memory_order_relaxed);
  mapper_->SetShedding(shed);
  layout_->SetShedding(shed);
  store_->SetBusy(shed);
}

core::Status MapRuntime::Offer() {
  if (options_.admission.target_ms <= 0 || admission_.Admit(std::chrono::steady_clock::now())) return core::Status();
  admission_refused_.fetch_add(1, std::memory_order_relaxed);
  NoteOverload();
  return core::Unavailable(admission_refusal_, static_cast<int>(options_.admission.interval_ms));
}

std::size_t MapRuntime::queued_frames() const {
  std::lock_guard lock(queue_mutex_);
  return queued_frames_;
}

void MapRuntime::SubmitFrames(std::vector<core::Frame> frames, FramesDone done) {
  if (store_->read_only()) {
    return done(core::Unavailable("map is read-only after a failed commit; restart the server", 5000));
  }
  auto pending = std::make_shared<Pending>();
  const std::size_t n = frames.size();
  // The queue's age decides only past the map's capacity (below): with
  // admission by sojourn on, while it refuses.
  const bool past_capacity = options_.max_queue_wait_ms > 0 &&
                             (options_.admission.target_ms <= 0 || admission_.refuse_fraction() > 0);
  pending->frames = std::move(frames);
  pending->done = std::move(done);
  {
    std::lock_guard lock(queue_mutex_);
    if (closing_) return pending->done(core::Unavailable("map is closing", 1000));
    if (queued_frames_ + n > options_.max_queued_frames) {
      NoteOverload();
      if (options_.admission.target_ms > 0) admission_.Overflow(std::chrono::steady_clock::now());
      return pending->done(core::Unavailable("map writer is over capacity", 100));
    }
    // queued work = (frames queued) · (strand time per frame)
    const double queued_us = static_cast<double>(queued_frames_) * frame_cost_us_;
    // A short burst (a client's window of frames, a few robots at once) is
    // always queued: only a sustained backlog past the floor is refused.
    constexpr std::size_t kAdmissionFloorFrames = 64;
    if (options_.max_queue_delay_ms > 0 && queued_frames_ >= kAdmissionFloorFrames &&
        queued_us > 1000.0 * options_.max_queue_delay_ms) {
      NoteOverload();
      if (options_.admission.target_ms > 0) admission_.Overflow(std::chrono::steady_clock::now());
      return pending->done(core::Unavailable(
          "map writer is over capacity: " + std::to_string(queued_frames_) + " frames (about " +
              std::to_string(static_cast<int>(queued_us / 1000.0)) + " ms of mapping) are queued ahead",
          static_cast<int>(std::clamp(queued_us / 1000.0, 10.0, 1000.0))));
    }
    // The oldest queued request's wait so far: a request admitted now
    // would wait at least as long, whatever holds the strand back.
    const auto now = std::chrono::steady_clock::now();
    constexpr std::size_t kQueueAgeFloorFrames = 16;
    if (past_capacity && queued_frames_ >= kQueueAgeFloorFrames && !queue_.empty()) {
      const double waited_ms = MsBetween(queue_.front().queued, now);
      if (waited_ms > options_.max_queue_wait_ms) {
        NoteOverload();
        return pending->done(core::Unavailable(
            "map writer is over capacity: the oldest of " + std::to_string(queued_frames_) +
                " queued frames has waited " + std::to_string(static_cast<int>(waited_ms)) + " ms for the map",
            static_cast<int>(std::clamp(waited_ms, 10.0, 1000.0))));
      }
    }
    pending->admitted = now;
    queued_frames_ += n;
    queue_.push_back({[this, pending] { ProcessOnStrand(pending); }, now});
  }
  queue_cv_.notify_one();
}

void MapRuntime::RunStrand() {
  storage::SetThreadRole("oltsm-strand", storage::ThreadRole::kRequest);
  for (;;) {
    std::function<void()> task;
    {
      std::unique_lock lock(queue_mutex_);
      const auto ready = [&] { return closing_ || !queue_.empty(); };
      if (index_due_) {
        // Idle with index changes noted: hand them over when due.
        if (!queue_cv_.wait_until(lock, *index_due_, ready)) {
          lock.unlock();
          UpdateShedding();
          index_due_ = maintainer_->Offer(mapper_->graph(), shedding());
          continue;
        }
      } else {
        queue_cv_.wait(lock, ready);
      }
      if (queue_.empty()) return;  // closing and drained
      task = std::move(queue_.front().run);
      queue_.pop_front();
    }
    task();
  }
}

void MapRuntime::ProcessOnStrand(std::shared_ptr<Pending> pending) {
  const auto started = std::chrono::steady_clock::now();
  pending->mapping_started = started;
  {
    std::lock_guard lock(queue_mutex_);
    queued_frames_ -= pending->frames.size();
  }
  UpdateShedding();
  auto outcomes = std::make_shared<std::vector<FrameOutcome>>();
  storage::WriteBatch batch;
  std::map<std::string, storage::RobotRecord> robot_rows;
  // Duplicates that must wait for their original's commit.
  std::vector<std::size_t> waiting_dups;
  core::Status failure;

  for (const core::Frame& frame : pending->frames) {
    FrameOutcome out;
    out.robot_id = frame.robot_id;
    out.boot_id = frame.boot_id;
    out.seq = frame.seq;
    RobotSeq& applied = applied_[frame.robot_id];
    if (applied.boot_id == frame.boot_id && frame.seq <= applied.applied_seq) {
      out.duplicate = true;
      if (auto s = mapper_->FindSession(frame.robot_id)) out.state = s->state;
      waiting_dups.push_back(outcomes->size());
      outcomes->push_back(std::move(out));
      continue;
    }
    auto result = mapper_->ProcessFrame(frame);
    if (!result.ok()) {
      failure = result.status();
      break;
    }
    applied = {frame.boot_id, frame.seq, frame.stamp};
    out.state = result->state;
    const core::GraphDelta& d = result->delta;
    if (!d.empty()) {
      // Deferred: the maintainer's next round recomputes the touched
      // regions once.
      maintainer_->Note(d);
    }
    batch.delta.upserted_nodes.insert(batch.delta.upserted_nodes.end(), d.upserted_nodes.begin(),
                                      d.upserted_nodes.end());
    batch.delta.upserted_edges.insert(batch.delta.upserted_edges.end(), d.upserted_edges.begin(),
                                      d.upserted_edges.end());
    batch.delta.removed_edges.insert(batch.delta.removed_edges.end(), d.removed_edges.begin(),
                                     d.removed_edges.end());
    batch.delta.aliases.insert(batch.delta.aliases.end(), d.aliases.begin(), d.aliases.end());
    storage::RobotRecord row;
    row.robot_id = frame.robot_id;
    row.boot_id = frame.boot_id;
    row.last_seq = frame.seq;
    row.session_state = static_cast<int>(result->state);
    row.last_seen = frame.stamp;
    if (result->pose) row.pose_json = RobotPoseToJson(*result->pose, record_.settings.name).dump();
    robot_rows[frame.robot_id] = std::move(row);
    out.result = std::move(*result);
    outcomes->push_back(std::move(out));
  }
  if (!failure.ok()) robots_stale_ = true;  // the failed frame's session may have changed
  if (!failure.ok() && outcomes->empty()) return pending->done(failure);

  UpdateRobots(robot_rows);
  for (auto& [_, row] : robot_rows) batch.robots.push_back(std::move(row));
  index_due_ = maintainer_->Offer(mapper_->graph(), shedding());
  if (!pending->frames.empty()) {
    // cost ← 0.9 · cost + 0.1 · (strand time of this batch / its frames)
    const double us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - started).count() /
                      static_cast<double>(pending->frames.size());
    std::lock_guard lock(queue_mutex_);
    frame_cost_us_ = 0.9 * frame_cost_us_ + 0.1 * us;
  }

  // The snapshot this batch makes visible once committed. Taken when no more
  // work is queued (a burst publishes once, at its end), and at least every
  // kMaxSnapshotAge under a sustained backlog so readers never fall far behind.
  std::shared_ptr<MapSnapshot> snap;
  bool idle;
  {
    std::lock_guard lock(queue_mutex_);
    idle = queue_.empty();
  }
  constexpr auto kMaxSnapshotAge = std::chrono::milliseconds(50);
  const auto taken_at = std::chrono::steady_clock::now();
  if ((idle || taken_at - snapshot_taken_at_ >= kMaxSnapshotAge) && !robot_rows.empty()) {
    snap = std::make_shared<MapSnapshot>();
    snap->graph = mapper_->graph();
    snap->robots = robots_;
    snapshot_taken_at_ = taken_at;
  }

  auto finish = [this, pending, outcomes, failure](std::int64_t revision) {
    for (FrameOutcome& o : *outcomes) o.revision = revision;
    if (!failure.ok()) {
      // Frames before the failure were applied and committed; the caller is
      // told the batch failed at this point (nothing after it was applied).
      pending->done(failure);
      return;
    }
    pending->done(std::move(*outcomes));
  };

  // Releases the duplicates once everything up to their seq is committed;
  // a release with ok = false means the store failed before that commit.
  auto answer_after_dups = [this, pending, outcomes, waiting_dups, finish](std::int64_t revision) {
    if (waiting_dups.empty()) return finish(revision);
    auto remaining = std::make_shared<std::atomic<int>>(static_cast<int>(waiting_dups.size()));
    auto failed = std::make_shared<std::atomic<bool>>(false);
    std::vector<std::function<void(bool)>> now;
    {
      std::lock_guard lock(committed_mutex_);
      for (std::size_t i : waiting_dups) {
        const FrameOutcome& o = (*outcomes)[i];
        auto release = [remaining, failed, finish, pending, revision](bool ok) {
          if (!ok) failed->store(true);
          if (remaining->fetch_sub(1) != 1) return;
          if (failed->load()) {
            pending->done(core::Unavailable("map is read-only after a failed commit; restart the server", 5000));
          } else {
            finish(revision);
          }
        };
        const RobotSeq& c = committed_[o.robot_id];
        if (c.boot_id == o.boot_id && o.seq <= c.applied_seq) now.push_back(release);
        else parked_.push_back({o.robot_id, o.boot_id, o.seq, release});
      }
    }
    for (auto& release : now) release(true);
  };

  if (robot_rows.empty()) {  // only duplicates: nothing to write
    return answer_after_dups(snapshot()->revision);
  }
  pending->mapping_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - started).count();
  store_->SubmitTimed(std::move(batch), [this, snap, pending, outcomes, answer_after_dups](
                                            core::Status st, std::int64_t revision, const storage::MapStore::DiskWait& disk) {
    std::vector<std::function<void(bool)>> released;
    {
      std::lock_guard lock(committed_mutex_);
      if (st.ok()) {
        // Up to when the frames were durable (the callbacks of a sync's later
        // commits wait for the earlier ones', more of them the slower the
        // disk), less the disk's share and their own mapping: what is left
        // is waiting — for the strand, for a busy writer, for a core.
        if (options_.admission.target_ms > 0) {
          const int slow_run =
              admission_.Observe(pending->admitted, disk.durable_at, disk.total_ms() + pending->mapping_ms);
          // Shed first, refuse later: two slow intervals in a row are enough
          // to give the background's CPU to the frames.
          if (slow_run >= kShedAfterSlowIntervals) NoteOverload();
        }
        for (const FrameOutcome& o : *outcomes) {
          if (!o.duplicate) committed_[o.robot_id] = {o.boot_id, o.seq, {}};
        }
      }
      for (auto it = parked_.begin(); it != parked_.end();) {
        const RobotSeq& c = committed_[it->robot_id];
        if (!st.ok() || (c.boot_id == it->boot_id && it->seq <= c.applied_seq)) {
          released.push_back(std::move(it->release));
          it = parked_.erase(it);
        } else {
          ++it;
        }
      }
    }
    if (!st.ok()) {
      // Never acknowledged: the store is read-only now; nothing is retried.
      for (auto& r : released) r(false);
      pending->done(st.code() == core::StatusCode::kUnavailable
                        ? st
                        : core::Unavailable("commit failed: " + st.message() + "; map is read-only", 5000));
      return;
    }
    if (snap) {
      snap->revision = revision;
      Publish(snap);
    }
    events_.PublishFrames(*outcomes, revision,
                          std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count());
    if (options_.on_stages) {
      FrameStages stages;
      stages.queue_ms = MsBetween(pending->admitted, pending->mapping_started);
      stages.map_ms = pending->mapping_ms;
      stages.sync_ms = disk.total_ms();
      stages.write_ms = std::max(
          0.0, MsBetween(pending->mapping_started, disk.durable_at) - pending->mapping_ms - stages.sync_ms);
      stages.ack_ms = MsBetween(disk.durable_at, std::chrono::steady_clock::now());
      options_.on_stages(record_.settings.name, stages);
    }
    for (auto& r : released) r(true);
    answer_after_dups(revision);
  });
}

void MapRuntime::Close() {
  {
    std::lock_guard lock(queue_mutex_);
    if (closing_ && !strand_.joinable()) return;
    closing_ = true;
  }
  queue_cv_.notify_all();
  if (strand_.joinable()) strand_.join();
  if (place_worker_) place_worker_->Stop();  // before publish_mutex_ goes: it reads the index
  if (maintainer_) maintainer_->Stop();
  if (layout_) layout_->Stop();
  if (store_) store_->Close();
}

}  // namespace oltsm::api

// MapRuntime's admission by the queue's age (max_queue_wait_ms), on a real
// map file (and, last, the queue's overflow starting admission by sojourn): the strand is held back by a task of its own, frames queue
// behind it, and a request offered once the oldest of them has waited past
// the limit is refused at once — the same request is queued with the rule
// off, and with admission by sojourn on while it refuses nothing.

#include "api/map_runtime.h"

// GCC 12 sees a string assignment inlined into Submit as an overlapping
// memcpy (a false positive of -Wrestrict at -O2).
#pragma GCC diagnostic ignored "-Wrestrict"

#include <chrono>
#include <future>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "test_service.h"

namespace oltsm::api {
namespace {

using testing::FreshDir;

core::Frame StillFrame(std::int64_t seq) {
  core::Frame f;
  f.robot_id = std::string("r").append(std::to_string(seq));  // one robot per frame: no ordering between them
  f.boot_id = "b";
  f.seq = 1;
  f.stamp = core::Stamp::FromSeconds(1.0);
  f.attitude.compass_heading_deg = 0.0;
  return f;
}

struct Answer {
  std::promise<core::Status> promise;
  std::future<core::Status> future = promise.get_future();
};

void Submit(MapRuntime& rt, std::int64_t seq, Answer& answer) {
  rt.SubmitFrames({StillFrame(seq)}, [&answer](core::Result<std::vector<FrameOutcome>> r) {
    answer.promise.set_value(r.ok() ? core::Status::Ok() : r.status());
  });
}

// A fresh map file of its own for each test.
storage::MapRecord HallRecord(const std::string& name) {
  storage::MapRecord record;
  record.settings.name = "hall";
  record.settings.landmark_classes = core::DefaultLandmarkClasses();
  record.file_path = FreshDir(std::string("map_runtime_").append(name)) + "/hall.oltsm";
  return record;
}

// Returns the status of the 17th request, offered once the 16 queued ahead
// have waited 30 ms behind the held strand; every earlier request is
// committed once the strand goes on.
// `busy_after`: whether the map's store syncs as busy once they are.
core::Status SeventeenthBehindAHeldStrand(int max_queue_wait_ms, const std::string& name,
                                          double admission_target_ms = 0, bool* busy_after = nullptr) {
  const storage::MapRecord record = HallRecord(name);
  MapRuntimeOptions o;
  o.loop_closure = false;
  o.admission.target_ms = admission_target_ms;  // 0: only the queue's rules decide
  o.max_queue_delay_ms = 0;
  o.max_queue_wait_ms = max_queue_wait_ms;
  auto rt = MapRuntime::Open(record, o);
  EXPECT_TRUE(rt.ok()) << rt.status().ToString();
  if (!rt.ok()) return rt.status();
  std::promise<void> release;
  std::shared_future<void> gate = release.get_future().share();
  EXPECT_TRUE((*rt)->Post([gate](core::Mapper&) { gate.wait(); }).ok());
  std::vector<Answer> ahead(16);
  for (std::size_t k = 0; k < ahead.size(); ++k) Submit(**rt, static_cast<std::int64_t>(k), ahead[k]);
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  Answer last;
  Submit(**rt, 16, last);
  // A refusal is answered at once, on the caller's thread.
  std::optional<core::Status> early;
  if (last.future.wait_for(std::chrono::seconds(0)) == std::future_status::ready) early = last.future.get();
  release.set_value();
  for (Answer& a : ahead) EXPECT_TRUE(a.future.get().ok());
  const core::Status status = early ? *early : last.future.get();
  if (busy_after) *busy_after = (*rt)->store().busy();
  (*rt)->Close();
  return status;
}

TEST(MapRuntimeTest, ARequestIsRefusedOnceTheOldestQueuedHasWaitedPastTheLimit) {
  const core::Status refused = SeventeenthBehindAHeldStrand(5, "on");
  EXPECT_EQ(refused.code(), core::StatusCode::kUnavailable) << refused.ToString();
  EXPECT_NE(refused.message().find("the oldest of 16 queued frames has waited"), std::string::npos)
      << refused.message();
  EXPECT_GE(refused.retry_after_ms(), 10);
  // Off, or with a limit the wait has not reached, the same request is queued and committed.
  EXPECT_TRUE(SeventeenthBehindAHeldStrand(0, "off").ok());
  EXPECT_TRUE(SeventeenthBehindAHeldStrand(10000, "far").ok());
}

// A refusal past capacity makes the map shed: from the next frame mapped,
// its store syncs as busy (storage::MapStoreOptions::busy_sync_interval_us).
// Without one, it does not.
TEST(MapRuntimeTest, ARefusalPastCapacityMakesTheStoreSyncAsBusy) {
  bool busy = false;
  EXPECT_FALSE(SeventeenthBehindAHeldStrand(5, "busy", 0, &busy).ok());
  EXPECT_TRUE(busy);
  EXPECT_TRUE(SeventeenthBehindAHeldStrand(0, "not_busy", 0, &busy).ok());
  EXPECT_FALSE(busy);
}

// With admission by sojourn on, the queue's age decides only while that
// refuses (past the map's capacity): before (here: before any commit) a
// held strand is a hiccup, and the request is queued.
TEST(MapRuntimeTest, WithAdmissionOnTheQueuesAgeWaitsUntilAdmissionRefuses) {
  EXPECT_TRUE(SeventeenthBehindAHeldStrand(5, "gated", 0.35).ok());
}

// Returns admission's refusal share once the map's queue has overflowed
// (max_queued_frames) in every 100 ms interval for 600 ms, each overflow
// behind a strand held 5 ms, so every interval is slow; or sooner, the
// first share over 0. Nothing is offered through Offer, so δ stays 0, and
// k = 100: only the overflow entry can start the refusing.
double ShareAfterOverflows(bool enter_on_overflow, const std::string& name) {
  const storage::MapRecord record = HallRecord(name);
  MapRuntimeOptions o;
  o.loop_closure = false;
  o.max_queued_frames = 4;
  o.max_queue_delay_ms = 0;
  o.max_queue_wait_ms = 0;
  o.admission.target_ms = 0.5;
  o.admission.min_commits = 1;
  o.admission.enter_after = 100;
  o.admission.enter_on_overflow = enter_on_overflow;
  auto rt = MapRuntime::Open(record, o);
  EXPECT_TRUE(rt.ok()) << rt.status().ToString();
  if (!rt.ok()) return -1;
  std::int64_t seq = 0;
  double share = 0;
  const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(600);
  while (share == 0 && std::chrono::steady_clock::now() < end) {
    std::promise<void> release;
    std::shared_future<void> gate = release.get_future().share();
    EXPECT_TRUE((*rt)->Post([gate](core::Mapper&) { gate.wait(); }).ok());
    std::vector<Answer> queued(5);
    for (Answer& a : queued) Submit(**rt, seq++, a);
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    release.set_value();
    for (std::size_t k = 0; k < 4; ++k) EXPECT_TRUE(queued[k].future.get().ok());
    EXPECT_EQ(queued[4].future.get().code(), core::StatusCode::kUnavailable);  // the queue is full
    share = (*rt)->admission_refuse_fraction();
  }
  (*rt)->Close();
  return share;
}

// Admission starts refusing after two slow intervals in a row in which the
// map's queue rules refused (SojournAdmission::Overflow), however small the
// unserved share; without that entry, not before k slow intervals.
TEST(MapRuntimeTest, AQueueThatOverflowsInSlowIntervalsStartsAdmission) {
  EXPECT_GT(ShareAfterOverflows(true, "overflow"), 0.0);
  EXPECT_EQ(ShareAfterOverflows(false, "no_overflow"), 0.0);
}

// Each snapshot shows every robot of the map with its own last committed
// seq, though a batch updates only the robots it holds (api/robot_table.h);
// a snapshot taken earlier keeps what it showed; and a task posted to the
// strand, which may change any session, is seen by the next batch's
// snapshot (here: the sessions reloaded without robots, so those with
// frames applied come back LOST); each robot's last stamp is shown, and
// kept across a restart.
TEST(MapRuntimeTest, SnapshotsShowEveryRobotAsOfItsOwnLastCommittedFrame) {
  const storage::MapRecord record = HallRecord("robots");
  MapRuntimeOptions o;
  o.loop_closure = false;
  auto rt = MapRuntime::Open(record, o);
  ASSERT_TRUE(rt.ok()) << rt.status().ToString();
  auto frame = [](const std::string& robot, std::int64_t seq) {
    core::Frame f;
    f.robot_id = robot;
    f.boot_id = "b";
    f.seq = seq;
    f.stamp = core::Stamp::FromSeconds(static_cast<double>(seq));
    f.attitude.compass_heading_deg = 0.0;
    return f;
  };
  auto submit = [&](std::vector<core::Frame> frames) {
    Answer a;
    (*rt)->SubmitFrames(std::move(frames), [&a](core::Result<std::vector<FrameOutcome>> r) {
      a.promise.set_value(r.ok() ? core::Status::Ok() : r.status());
    });
    return a.future.get();
  };
  ASSERT_TRUE(submit({frame("a", 1), frame("b", 1), frame("c", 1)}).ok());
  const std::shared_ptr<const MapSnapshot> first = (*rt)->snapshot();
  ASSERT_TRUE(submit({frame("a", 2)}).ok());
  ASSERT_TRUE(submit({frame("a", 3)}).ok());
  const std::shared_ptr<const MapSnapshot> later = (*rt)->snapshot();
  ASSERT_EQ(later->robots.size(), 3u);
  EXPECT_EQ(later->robots.Find("a")->last_seq, 3);
  EXPECT_EQ(later->robots.Find("b")->last_seq, 1);
  EXPECT_EQ(later->robots.Find("c")->last_seq, 1);
  EXPECT_EQ(later->robots.Find("a")->last_seen.sec, 3);  // the stamp of its frame 3
  EXPECT_EQ(later->robots.Find("b")->last_seen.sec, 1);
  EXPECT_EQ(first->robots.Find("a")->last_seq, 1);
  const core::SessionState b_before = later->robots.Find("b")->state;
  EXPECT_NE(b_before, core::SessionState::kLost);

  std::promise<core::Status> reloaded;
  ASSERT_TRUE((*rt)->Post([&reloaded](core::Mapper& m) { reloaded.set_value(m.LoadFrom(m.graph(), {})); }).ok());
  ASSERT_TRUE(reloaded.get_future().get().ok());
  ASSERT_TRUE(submit({frame("a", 4)}).ok());
  const std::shared_ptr<const MapSnapshot> after = (*rt)->snapshot();
  ASSERT_EQ(after->robots.size(), 3u);
  EXPECT_EQ(after->robots.Find("b")->state, core::SessionState::kLost);
  EXPECT_EQ(after->robots.Find("b")->last_seq, 1);
  EXPECT_EQ(after->robots.Find("a")->last_seq, 4);
  EXPECT_EQ(later->robots.Find("b")->state, b_before);
  (*rt)->Close();
  rt->reset();

  // Reopened, every robot is back (LOST) with its last committed seq and stamp.
  auto reopened = MapRuntime::Open(record, o);
  ASSERT_TRUE(reopened.ok()) << reopened.status().ToString();
  const std::shared_ptr<const MapSnapshot> back = (*reopened)->snapshot();
  ASSERT_EQ(back->robots.size(), 3u);
  EXPECT_EQ(back->robots.Find("a")->last_seq, 4);
  EXPECT_EQ(back->robots.Find("a")->last_seen.sec, 4);
  EXPECT_EQ(back->robots.Find("c")->last_seen.sec, 1);
  EXPECT_EQ(back->robots.Find("c")->state, core::SessionState::kLost);
  (*reopened)->Close();
}

}  // namespace
}  // namespace oltsm::api

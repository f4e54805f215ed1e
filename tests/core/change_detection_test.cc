#include "core/change_detection.h"

#include <gtest/gtest.h>

#include <random>

#include "core/mapper.h"
#include "tests/core/sim_world.h"

namespace oltsm::core {
namespace {

// A hallway: mixed objects every 2 m on both walls, and three doors.
struct Hallway {
  sim::World world;
  int removed = 0, occluded = 0, kept = 0;
  Hallway() {
    const std::vector<std::string> others = {"sign", "pillar", "plant", "chair", "billboard", "table"};
    // Random classes (a periodic pattern would alias every place).
    std::mt19937 rng(5);
    for (double x = 0; x <= 40; x += 2.0) {
      world.Add(others[rng() % others.size()], Eigen::Vector3d(x, 2.0, 1.0));
      world.Add(others[rng() % others.size()], Eigen::Vector3d(x + 1.0, -2.0, 1.0));
    }
    removed = world.Add("door", Eigen::Vector3d(10.5, 1.6, 1.0));
    occluded = world.Add("door", Eigen::Vector3d(20.5, 1.6, 1.0));
    kept = world.Add("door", Eigen::Vector3d(30.5, 1.6, 1.0));
  }
};

// Drives one session along the hallway. `hide` holds objects occluded while
// the robot is within [x0, x1].
void DriveSession(Mapper& mapper, const sim::World& world, const std::string& robot, int session,
                  sim::SensorModel sensor, std::map<int, sim::Scorer>* = nullptr, int hide = -1, double x0 = 0,
                  double x1 = 0) {
  sim::Renderer r(world, sensor, 100 + static_cast<std::uint32_t>(session));
  const auto poses = sim::Polyline({{-3, 0}, {38, 0}}, 1.0, 10.0, 100.0 * session);
  for (std::size_t k = 0; k < poses.size(); ++k) {
    std::set<int> occ;
    if (hide >= 0 && poses[k].p.x() >= x0 && poses[k].p.x() <= x1) occ.insert(hide);
    const sim::SimFrame f = r.Render(poses[k], robot, robot + "-boot-" + std::to_string(session),
                                     static_cast<std::int64_t>(k), session, occ);
    ASSERT_TRUE(mapper.ProcessFrame(f.frame).ok());
  }
}

std::unique_ptr<Mapper> NewMapper() {
  auto mapper = std::move(Mapper::Create(sim::TestSettings())).value();
  mapper->SetPlaceMatcher(std::make_unique<sim::LayoutPlaceMatcher>());
  return mapper;
}

NodeId NodeNear(const Mapper& mapper, const std::string& cls, double x) {
  // Doors are few: find the door node whose component position is nearest x
  // relative to the hallway's first node (object 0 at the origin).
  const ClassId door = mapper.settings().Classify(cls);
  NodeId best;
  double best_d = 1e9;
  const Eigen::Vector3d origin = *mapper.layouts().Position(NodeId{1});
  for (NodeId id : mapper.graph().NodeIds()) {
    if (mapper.graph().FindNode(id)->class_id != door) continue;
    const auto p = mapper.layouts().Position(id);
    if (!p) continue;
    const double d = std::abs((*p - origin).x() - x);
    if (d < best_d) best_d = d, best = id;
  }
  return best;
}

// Per-pass verdicts: a pass seen once is a hit; one expected long enough and never seen is a miss.
TEST(ChangeDetectionTest, PassVerdictsFollowExpectationsAndSightings) {
  PassTracker t;
  for (int k = 0; k < 20; ++k) t.Expect(NodeId{1}, 0.1 * k);
  for (int k = 0; k < 20; ++k) t.Expect(NodeId{2}, 0.1 * k);
  t.Seen(NodeId{2}, 1.0);
  for (int k = 0; k < 3; ++k) t.Expect(NodeId{3}, 0.1 * k);  // too short to judge
  const std::set<NodeId> open{NodeId{4}};
  auto verdicts = t.Close(&open);
  std::map<NodeId, PassVerdict> by;
  for (auto [n, v] : verdicts) by[n] = v;
  EXPECT_EQ(by.at(NodeId{1}), PassVerdict::kMiss);
  EXPECT_EQ(by.at(NodeId{2}), PassVerdict::kHit);
  EXPECT_FALSE(by.count(NodeId{3}));
  EXPECT_EQ(t.open(), 0u);
}

// Belief: 1 → 0.4 → 0.16 over two missed sessions retires; misses from one session never do.
TEST(ChangeDetectionTest, RetiresOnlyWithMissesFromTwoSessions) {
  Node n;
  EXPECT_EQ(ApplyPassVerdict(n, PassVerdict::kMiss, true, 0.2), BeliefChange::kNone);
  EXPECT_NEAR(n.existence_belief, 0.4, 1e-12);
  EXPECT_EQ(ApplyPassVerdict(n, PassVerdict::kMiss, false, 0.2), BeliefChange::kNone);  // same session
  EXPECT_NEAR(n.existence_belief, 0.16, 1e-12);
  EXPECT_EQ(n.state, NodeState::kActive);
  EXPECT_EQ(ApplyPassVerdict(n, PassVerdict::kMiss, true, 0.2), BeliefChange::kRetired);
  EXPECT_EQ(n.state, NodeState::kRetired);
  RestoreNode(n);
  EXPECT_EQ(n.state, NodeState::kActive);
  EXPECT_EQ(n.existence_belief, 1.0);
}

// "Well inside" the view: the optical axis yes, the field-of-view border and beyond range no.
TEST(ChangeDetectionTest, WellInsideViewExcludesBordersAndFarRange) {
  DetectorProfile p;
  EXPECT_TRUE(WellInsideView(Eigen::Vector3d(0, 0, 5), true, p));
  EXPECT_FALSE(WellInsideView(Eigen::Vector3d(5 * std::tan(52.0 * 3.14159265 / 180), 0, 5), true, p));
  EXPECT_FALSE(WellInsideView(Eigen::Vector3d(0, 0, 15), true, p));
  EXPECT_FALSE(WellInsideView(Eigen::Vector3d(0, 0, -3), true, p));
  EXPECT_TRUE(WellInsideView(Eigen::Vector3d(5, 1, 0), false, p));  // body frame: x forward
}

// A removed door is retired after two sessions, and restored when seen again.
TEST(ChangeDetectionTest, RemovedDoorRetiredAfterTwoSessionsAndRestoredWhenSeen) {
  Hallway h;
  h.world.objects[h.removed].absent_in = {1, 2};
  auto mapper = NewMapper();
  DriveSession(*mapper, h.world, "r", 0, sim::SensorModel{});
  const NodeId door = NodeNear(*mapper, "door", 10.5);
  ASSERT_TRUE(door.valid());
  DriveSession(*mapper, h.world, "r", 1, sim::SensorModel{});
  EXPECT_EQ(mapper->graph().FindNode(door)->state, NodeState::kActive);
  EXPECT_LT(mapper->graph().FindNode(door)->existence_belief, 1.0);
  DriveSession(*mapper, h.world, "r", 2, sim::SensorModel{});
  // The last pass closes when the next session starts; a new boot ends session 2.
  DriveSession(*mapper, h.world, "r", 3, sim::SensorModel{});
  const Node* n = mapper->graph().FindNode(door);
  // Session 3 saw it again: restored, believed, observed again.
  EXPECT_EQ(n->existence_belief, 1.0);
  EXPECT_EQ(mapper->graph().node_count(), h.world.objects.size());
  // Session 3 sees it again: restored.
  EXPECT_EQ(n->state, NodeState::kActive);
  EXPECT_GE(mapper->graph().FindNode(NodeNear(*mapper, "door", 30.5))->existence_belief, 0.99);
}

// The door is retired right after the second missed session (checked before any sighting).
TEST(ChangeDetectionTest, RemovedDoorIsRetiredAtTheEndOfTheSecondSession) {
  Hallway h;
  h.world.objects[h.removed].absent_in = {1, 2, 3};
  auto mapper = NewMapper();
  DriveSession(*mapper, h.world, "r", 0, sim::SensorModel{});
  const NodeId door = NodeNear(*mapper, "door", 10.5);
  ASSERT_TRUE(door.valid());
  DriveSession(*mapper, h.world, "r", 1, sim::SensorModel{});
  EXPECT_EQ(mapper->graph().FindNode(door)->state, NodeState::kActive);
  DriveSession(*mapper, h.world, "r", 2, sim::SensorModel{});
  EXPECT_EQ(mapper->graph().FindNode(door)->state, NodeState::kRetired);
  EXPECT_GE(mapper->graph().FindNode(door)->miss_sessions, 2);
  // The others stay.
  EXPECT_EQ(mapper->graph().FindNode(NodeNear(*mapper, "door", 20.5))->state, NodeState::kActive);
}

// A door occluded by a pedestrian for 3 s in two sessions is not retired.
TEST(ChangeDetectionTest, DoorOccludedForThreeSecondsIsNotRetired) {
  Hallway h;
  auto mapper = NewMapper();
  DriveSession(*mapper, h.world, "r", 0, sim::SensorModel{});
  const NodeId door = NodeNear(*mapper, "door", 20.5);
  ASSERT_TRUE(door.valid());
  // Occluded while the robot drives x ∈ [14, 17]: 3 s at 1 m/s, door 4–7 m ahead.
  for (int s = 1; s <= 3; ++s) DriveSession(*mapper, h.world, "r", s, sim::SensorModel{}, nullptr, h.occluded, 14, 17);
  const Node* n = mapper->graph().FindNode(door);
  EXPECT_EQ(n->state, NodeState::kActive);
  EXPECT_EQ(n->miss_passes, 0);
}

// A robot whose detector lacks the class adds no negative evidence.
TEST(ChangeDetectionTest, DetectorWithoutTheClassAddsNoNegativeEvidence) {
  Hallway h;
  auto mapper = NewMapper();
  DriveSession(*mapper, h.world, "r", 0, sim::SensorModel{});
  const NodeId door = NodeNear(*mapper, "door", 10.5);
  ASSERT_TRUE(door.valid());
  sim::SensorModel blind;
  for (const std::string& c : DefaultLandmarkClasses())
    if (c != "door") blind.classes.insert(c);
  DetectorProfile profile;
  for (const std::string& c : blind.classes) profile.classes.insert(mapper->settings().Classify(c));
  mapper->SetDetectorProfile("c", profile);
  for (int s = 1; s <= 3; ++s) DriveSession(*mapper, h.world, "c", s, blind);
  const Node* n = mapper->graph().FindNode(door);
  EXPECT_EQ(n->state, NodeState::kActive);
  EXPECT_EQ(n->miss_passes, 0);
  EXPECT_EQ(n->existence_belief, 1.0);
}

}  // namespace
}  // namespace oltsm::core

// RobotTable (api/robot_table.h): the robots a map's snapshot shows, shared
// between copies and copied on write, so a snapshot per batch costs the
// robots the batch touched.

#include "api/robot_table.h"

#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace oltsm::api {
namespace {

RobotView View(const std::string& robot, std::int64_t seq) {
  RobotView v;
  v.robot_id = robot;
  v.boot_id = "boot";
  v.last_seq = seq;
  v.state = core::SessionState::kTracking;
  return v;
}

std::vector<std::string> Ids(const RobotTable& t) {
  std::vector<std::string> ids;
  t.ForEach([&](const RobotView& v) { ids.push_back(v.robot_id); });
  return ids;
}

TEST(RobotTableTest, FindsEachRobotAndListsThemInIdOrder) {
  RobotTable t;
  t.Set(View("r2", 1));
  t.Set(View("r10", 2));
  t.Set(View("r1", 3));
  t.Set(View("r10", 4));  // replaces
  EXPECT_EQ(t.size(), 3u);
  EXPECT_EQ(Ids(t), (std::vector<std::string>{"r1", "r10", "r2"}));
  ASSERT_NE(t.Find("r10"), nullptr);
  EXPECT_EQ(t.Find("r10")->last_seq, 4);
  EXPECT_EQ(t.Find("r1")->last_seq, 3);
  EXPECT_EQ(t.Find("r3"), nullptr);
}

// What a published snapshot relies on: its copy does not change while the
// strand's table takes the next batches — a known robot's new view, in a
// chunk the copy shares, and a robot new to the map.
TEST(RobotTableTest, ACopyKeepsItsViewsWhileTheOriginalChanges) {
  RobotTable t;
  for (int k = 0; k < 20; ++k) t.Set(View(std::string("r").append(std::to_string(k)), k));
  const RobotTable copy = t;
  t.Set(View("r5", 100));
  t.Set(View("r19", 119));
  t.Set(View("new", 7));
  EXPECT_EQ(copy.size(), 20u);
  EXPECT_EQ(copy.Find("r5")->last_seq, 5);
  EXPECT_EQ(copy.Find("r19")->last_seq, 19);
  EXPECT_EQ(copy.Find("new"), nullptr);
  EXPECT_EQ(Ids(copy).size(), 20u);
  EXPECT_EQ(t.size(), 21u);
  EXPECT_EQ(t.Find("r5")->last_seq, 100);
  EXPECT_EQ(t.Find("r19")->last_seq, 119);
  EXPECT_EQ(t.Find("new")->last_seq, 7);
  EXPECT_EQ(t.Find("r6")->last_seq, 6);
  // A copy of the copy, written, leaves both alone.
  RobotTable second = copy;
  second.Set(View("r6", 60));
  EXPECT_EQ(copy.Find("r6")->last_seq, 6);
  EXPECT_EQ(t.Find("r6")->last_seq, 6);
  EXPECT_EQ(second.Find("r6")->last_seq, 60);
}

}  // namespace
}  // namespace oltsm::api

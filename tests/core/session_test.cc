#include "core/session.h"

#include <gtest/gtest.h>

namespace oltsm::core {
namespace {

// TRACKING → LOST after N frames with landmarks but no association.
TEST(SessionTest, LostAfterNFramesOfUnassociatedLandmarks) {
  MappingThresholds th;  // N = 10
  SessionClock clock;
  SessionState s = NextSessionState(SessionState::kNew, true, {true, true, false, 0.0}, th, clock);
  EXPECT_EQ(s, SessionState::kTracking);
  for (int k = 1; k < 10; ++k) {
    s = NextSessionState(s, true, {true, false, false, 0.1 * k}, th, clock);
    EXPECT_EQ(s, SessionState::kTracking) << k;
  }
  s = NextSessionState(s, true, {true, false, false, 1.0}, th, clock);
  EXPECT_EQ(s, SessionState::kLost);
}

// Frames without landmarks only widen the gate until T seconds without odometry pass.
TEST(SessionTest, LostAfterTSecondsWithoutLandmarksOrOdometry) {
  MappingThresholds th;  // T = 5 s
  SessionClock clock;
  SessionState s = NextSessionState(SessionState::kNew, true, {true, true, false, 0.0}, th, clock);
  s = NextSessionState(s, true, {false, false, false, 4.9}, th, clock);
  EXPECT_EQ(s, SessionState::kTracking);
  s = NextSessionState(s, true, {false, false, false, 5.1}, th, clock);
  EXPECT_EQ(s, SessionState::kLost);
  // With odometry it never goes LOST for lack of landmarks.
  SessionClock c2;
  SessionState t = NextSessionState(SessionState::kNew, true, {true, true, true, 0.0}, th, c2);
  for (int k = 1; k <= 100; ++k) t = NextSessionState(t, true, {false, false, true, 0.1 * k}, th, c2);
  EXPECT_EQ(t, SessionState::kTracking);
  EXPECT_STREQ(SessionStateName(SessionState::kLost), "lost");
}

}  // namespace
}  // namespace oltsm::core

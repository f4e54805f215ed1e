#include "core/session.h"

namespace oltsm::core {

const char* SessionStateName(SessionState state) {
  switch (state) {
    case SessionState::kNew:
      return "new";
    case SessionState::kTracking:
      return "tracking";
    case SessionState::kLost:
      return "lost";
  }
  return "unknown";
}

SessionState NextSessionState(SessionState current, bool tied, const FrameEvidence& e,
                              const MappingThresholds& th, SessionClock& clock) {
  if (e.associated || e.has_odometry) clock.last_fix_s = e.stamp_s;
  if (e.has_landmarks && !e.associated) {
    ++clock.frames_unassociated;
  } else if (e.associated) {
    clock.frames_unassociated = 0;
  }
  if (e.associated && tied) return SessionState::kTracking;
  if (current != SessionState::kTracking) return current;
  // TRACKING → LOST: N frames seeing landmarks but associating none, or T
  // seconds with neither landmarks nor odometry.
  if (clock.frames_unassociated >= th.lost_after_frames) return SessionState::kLost;
  if (e.stamp_s - clock.last_fix_s > th.lost_after_s) return SessionState::kLost;
  return SessionState::kTracking;
}

}  // namespace oltsm::core

#pragma once
// Tentatives (DESIGN §3.4): detections no node explains. One seen in ≥ m
// frames spanning ≥ 0.3 s with mean score ≥ threshold is ready to be
// promoted — after the mapper checks every active node of its class near it
// in the long-term graph (other robots' new nodes included).
//
// A tentative lives in the session frame W. Its position is the mean of its
// observations; it remembers, per co-observed node, the mean measured vector
// node − tentative (the "measured" relations the edge rule needs).

#include <Eigen/Core>
#include <map>
#include <string>
#include <vector>

#include "core/detection_model.h"
#include "core/ids.h"
#include "core/map_settings.h"

namespace oltsm::core {

struct CoObservation {
  Eigen::Vector3d sum_d = Eigen::Vector3d::Zero();  // Σ (p_node − p_tentative), M_t
  Eigen::Matrix3d cov = Eigen::Matrix3d::Identity();  // of one measurement (last)
  int count = 0;
  Eigen::Vector3d mean() const { return sum_d / count; }
};

struct Tentative {
  int id = 0;
  ClassId class_id;
  std::string colour;
  Eigen::Vector3d sum_p = Eigen::Vector3d::Zero();  // Σ positions in W
  int frames = 0;
  Stamp first_seen;
  Stamp last_seen;
  std::int64_t last_frame = -1;  // session frame counter of the last observation
  double score_sum = 0.0;
  double gate_m = 0.0;           // S^D of the latest observation
  Eigen::Matrix3d sensor_cov = Eigen::Matrix3d::Identity();  // latest observation
  std::map<NodeId, CoObservation> co_observed;
  std::map<int, CoObservation> co_tentatives;  // other tentatives seen with it: p_other − p_this
  std::vector<std::size_t> detections;  // detection index per frame seen (latest last)

  Eigen::Vector3d position() const { return sum_p / frames; }
  double mean_score() const { return score_sum / frames; }
};

// True once `t` has ≥ promote_frames frames spanning ≥ promote_span_s with a
// mean score ≥ min_score.
bool ReadyForPromotion(const Tentative& t, const MappingThresholds& thresholds);

// The tentatives of one session.
class TentativeSet {
 public:
  // Adds observation `o` at W position `w_p` in session frame `frame_no`:
  // to the nearest same-class tentative within the observation's gate that
  // was not already fed this frame, or to a new one. Returns its id.
  int Observe(const Observation& o, const Eigen::Vector3d& w_p, Stamp stamp, std::int64_t frame_no);
  // Adds observation `o` to tentative `id` (an association found by the
  // translation search while the session is not tied to the map).
  void ObserveInto(int id, const Observation& o, const Eigen::Vector3d& w_p, Stamp stamp, std::int64_t frame_no);
  // Records that tentatives a and b were seen in one frame, d = p_b − p_a.
  void CoObserveTentatives(int a, int b, const Eigen::Vector3d& d, const Eigen::Matrix3d& cov);
  // Tentative `id` became `node`: the others' co-observations of it become
  // co-observations of the node; `id` is removed.
  void Promoted(int id, NodeId node);
  // Records that the tentative `id` was seen in the same frame as `node`,
  // with measured vector p_node − p_tentative.
  void CoObserve(int id, NodeId node, const Eigen::Vector3d& d, const Eigen::Matrix3d& cov);
  // Drops tentatives not seen for more than `max_gap_s` before `now`.
  void Expire(Stamp now, double max_gap_s);
  void Remove(int id);
  void Clear() { items_.clear(); }
  Tentative* Find(int id);
  const std::vector<Tentative>& items() const { return items_; }
  // Ids of tentatives seen in frame `frame_no` and ready for promotion.
  std::vector<int> Ready(const MappingThresholds& thresholds, std::int64_t frame_no) const;

 private:
  std::vector<Tentative> items_;
  int next_id_ = 1;
};

}  // namespace oltsm::core

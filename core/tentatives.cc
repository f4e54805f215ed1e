#include "core/tentatives.h"

#include <algorithm>
#include <limits>

namespace oltsm::core {

bool ReadyForPromotion(const Tentative& t, const MappingThresholds& th) {
  if (t.frames < th.promote_frames) return false;
  // A small tolerance keeps 0.3 s exact at 10 Hz stamps from rounding away.
  if (t.last_seen.seconds() - t.first_seen.seconds() < th.promote_span_s - 1e-6) return false;
  return t.mean_score() >= th.min_score;
}

int TentativeSet::Observe(const Observation& o, const Eigen::Vector3d& w_p, Stamp stamp, std::int64_t frame_no) {
  Tentative* best = nullptr;
  double best_d = std::numeric_limits<double>::infinity();
  for (Tentative& t : items_) {
    if (t.class_id != o.class_id || t.last_frame == frame_no) continue;
    const double gate = std::max(o.gate_m, t.gate_m);
    const double d = (t.position() - w_p).norm();
    if (d <= gate && d < best_d) {
      best = &t;
      best_d = d;
    }
  }
  if (!best) {
    Tentative t;
    t.id = next_id_++;
    t.class_id = o.class_id;
    t.first_seen = stamp;
    items_.push_back(std::move(t));
    best = &items_.back();
  }
  ObserveInto(best->id, o, w_p, stamp, frame_no);
  return best->id;
}

void TentativeSet::ObserveInto(int id, const Observation& o, const Eigen::Vector3d& w_p, Stamp stamp,
                               std::int64_t frame_no) {
  Tentative* best = Find(id);
  if (!best) return;
  best->sum_p += w_p;
  ++best->frames;
  best->last_seen = stamp;
  best->last_frame = frame_no;
  best->score_sum += o.score;
  best->gate_m = o.gate_m;
  best->sensor_cov = o.sensor_cov;
  if (best->colour.empty()) best->colour = o.colour;
  best->detections.push_back(o.detection_index);
}

void TentativeSet::CoObserveTentatives(int a, int b, const Eigen::Vector3d& d, const Eigen::Matrix3d& cov) {
  Tentative* ta = Find(a);
  Tentative* tb = Find(b);
  if (!ta || !tb) return;
  CoObservation& ca = ta->co_tentatives[b];
  ca.sum_d += d;
  ca.cov = cov;
  ++ca.count;
  CoObservation& cb = tb->co_tentatives[a];
  cb.sum_d -= d;
  cb.cov = cov;
  ++cb.count;
}

void TentativeSet::Promoted(int id, NodeId node) {
  for (Tentative& t : items_) {
    auto it = t.co_tentatives.find(id);
    if (it == t.co_tentatives.end()) continue;
    CoObservation& c = t.co_observed[node];
    c.sum_d += it->second.sum_d;
    c.count += it->second.count;
    c.cov = it->second.cov;
    t.co_tentatives.erase(it);
  }
  Remove(id);
}

void TentativeSet::CoObserve(int id, NodeId node, const Eigen::Vector3d& d, const Eigen::Matrix3d& cov) {
  Tentative* t = Find(id);
  if (!t) return;
  CoObservation& c = t->co_observed[node];
  c.sum_d += d;
  c.cov = cov;
  ++c.count;
}

void TentativeSet::Expire(Stamp now, double max_gap_s) {
  items_.erase(std::remove_if(items_.begin(), items_.end(),
                              [&](const Tentative& t) { return now.seconds() - t.last_seen.seconds() > max_gap_s; }),
               items_.end());
}

void TentativeSet::Remove(int id) {
  items_.erase(std::remove_if(items_.begin(), items_.end(), [&](const Tentative& t) { return t.id == id; }),
               items_.end());
}

Tentative* TentativeSet::Find(int id) {
  for (Tentative& t : items_)
    if (t.id == id) return &t;
  return nullptr;
}

std::vector<int> TentativeSet::Ready(const MappingThresholds& thresholds, std::int64_t frame_no) const {
  std::vector<int> out;
  for (const Tentative& t : items_) {
    if (t.last_frame == frame_no && ReadyForPromotion(t, thresholds)) out.push_back(t.id);
  }
  return out;
}

}  // namespace oltsm::core

#pragma once
// The session's heading bias (DESIGN §3.2, heading as a prior): a compass
// reads true heading + a bias that follows the robot through the building —
// steel beams, elevator shafts and wiring bend the magnetic field by 10–20°
// over a few metres — plus white noise. Each frame that associates ≥ 3
// well-spread landmarks measures the frame's yaw error against the map
// (core/association.h); one frame alone cannot correct a bias larger than
// the association gate tolerates, and a frame with fewer inliers measures
// nothing. So the bias is tracked across frames as a first-order
// Gauss–Markov process in the distance travelled (the bias is fixed to the
// building, not to time), with a small term per second for turning on the
// spot:
//
//   s      = |Δp| + v_s · Δt                          pseudo-distance of the step
//   a      = exp(−s / L)                              correlation over the step
//   b⁻     = a · b                                    (eq. B1, prediction)
//   P⁻     = a² P + σ_b² (1 − a²)                     (eq. B2)
//   K_b    = P⁻ / (P⁻ + σ_w² + R)                     (eq. B3, update with z, var R)
//   b      = b⁻ + K_b (z − b⁻),  P = (1 − K_b) P⁻      (eq. B4)
//
// The frame's own error is bias + white noise w (σ_w, independent per
// frame), so the bias filter sees each measurement with σ_w² added, while
// the frame's correction weighs its own measurement more:
//
//   K_f    = (P⁻ + σ_w²) / (P⁻ + σ_w² + R)            (eq. B5)
//   δ_f    = b⁻ + K_f (z − b⁻)                        the frame's correction
//
// with σ_b the stationary spread of the bias and L its correlation length.
// Without measurements b decays to 0 (the compass is unbiased on average)
// and P returns to σ_b². The mapper rotates each frame's observations by the
// current b before associating them, so the association only has to find
// the white noise and the small change since the last frame.

namespace oltsm::core {

struct HeadingBiasOptions {
  double sigma_deg = 8.0;             // σ_b, stationary spread of the bias
  double correlation_m = 5.0;         // L, distance over which the bias decorrelates
  double turn_m_per_s = 0.1;          // v_s, pseudo-distance per second (turning on the spot)
  double max_deg = 30.0;              // |δ| is clamped to this
  double min_measurement_sigma_deg = 0.5;  // floor of √R
};

class HeadingBias {
 public:
  explicit HeadingBias(HeadingBiasOptions options = {});

  // The bias correction b to add to the reported heading (radians, ENU
  // counter-clockwise): heading_p_true ≈ Rz(value) · heading_p_reported.
  double value() const { return delta_; }
  double variance() const { return p_; }  // rad²

  // Eqs. B1–B2 over a step of `travel_m` metres and `dt_s` seconds (negative
  // values count as 0).
  void Predict(double travel_m, double dt_s);
  // Eqs. B3–B5 with a measurement z of the frame's total yaw error (radians)
  // of variance `variance_rad2`, white heading noise σ_w² = `white_rad2`.
  // Returns the frame's correction δ_f; b is clamped to ±max_deg.
  double Update(double z_rad, double variance_rad2, double white_rad2);
  // Back to the prior (δ = 0, P = σ_b²): a new session.
  void Reset();

 private:
  HeadingBiasOptions options_;
  double delta_ = 0.0;
  double p_ = 0.0;
};

}  // namespace oltsm::core

#pragma once
/// @file
/// Odometry: a simulated pose source (visual-inertial odometry or motion capture)
/// that reads the Plant's true pose with white noise and a slow drift, for
/// ExternalForceEstimator::update().

#include <cstdint>

#include "kinojgm/core/random.hpp"
#include "kinojgm/core/result.hpp"
#include "kinojgm/core/types.hpp"
#include "kinojgm/estimation/odometry_measurement.hpp"
#include "kinojgm/sim/plant.hpp"

namespace kinojgm {

/// Noise model of Odometry. The white noise is what each fix reports as its
/// covariance; the drift (a random walk of the position and of the yaw, the
/// directions visual-inertial odometry cannot observe) is not reported, as a real
/// odometry would not know it.
struct OdometryParams {
  double position_sigma{0.01};       ///< White noise std of the position, per axis [m].
  double attitude_sigma{0.005};      ///< White noise std of the attitude, per body axis [rad].
  double velocity_sigma{0.05};       ///< White noise std of the velocity, per axis [m/s].
  double position_drift_walk{0.001}; ///< Position drift random walk [m / sqrt(s)]; 0: none.
  double yaw_drift_walk{0.0002};     ///< Yaw drift random walk [rad / sqrt(s)]; 0: none.
  bool with_attitude{true};          ///< Whether fixes carry the attitude.
  bool with_velocity{false};         ///< Whether fixes carry the velocity.
  std::uint64_t seed{1};             ///< Same seed, same noise and drift.

  /// kInvalidArgument for non-finite or negative values, or a zero white-noise
  /// sigma for a measured block (its covariance would be singular).
  Check validate() const;
};

/// Reads the Plant: p = p_true + d_p + n_p, q = Exp_z(d_yaw) (x) q_true (x) Exp(n_theta),
/// v = v_true + n_v, with the drifts d_p, d_yaw random-walking by sqrt(dt) * walk *
/// N(0, 1) between fixes.
class Odometry {
 public:
  /// @throws std::invalid_argument with OdometryParams::validate()'s message.
  explicit Odometry(const OdometryParams& params = OdometryParams{});
  const OdometryParams& params() const { return params_; }
  /// A fix of the plant now (t = plant.time()); dt [s] since the previous fix drives
  /// the drift (dt <= 0 or non-finite: no drift step).
  OdometryMeasurement measure(const Plant& plant, double dt);
  const Vec3& positionDrift() const { return drift_p_; }  ///< Current d_p [m].
  double yawDrift() const { return drift_yaw_; }          ///< Current d_yaw [rad].

 private:
  OdometryParams params_;
  Rng rng_;
  Vec3 drift_p_{Vec3::Zero()};
  double drift_yaw_{0.0};
};

}  // namespace kinojgm

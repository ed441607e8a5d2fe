#pragma once
/// @file
/// OdometryMeasurement: a pose (and optionally velocity) fix from an external
/// odometry source (visual odometry, motion capture, sim/Odometry), the stand-in for
/// the visual part of VID-Fusion that ExternalForceEstimator fuses.

#include "kinojgm/core/result.hpp"
#include "kinojgm/core/types.hpp"

namespace kinojgm {

/// One odometry fix at time t. The position is always present; the attitude and the
/// velocity are optional (has_attitude, has_velocity), each with its own covariance.
/// The three blocks are independent of each other (block-diagonal noise).
struct OdometryMeasurement {
  double t{0.0};                          ///< Time the fix refers to [s] (same clock as the IMU).
  Vec3 p_W{Vec3::Zero()};                 ///< Position of the body origin, world frame [m].
  Mat3 cov_p{Mat3::Identity() * 1e-4};    ///< Covariance of p_W [m^2].
  bool has_attitude{false};               ///< Whether q_W_B is measured.
  Quat q_W_B{Quat::Identity()};           ///< Attitude, body to world (normalised on use).
  /// Covariance of the attitude error dtheta [rad^2], where q_meas = q_true (x)
  /// Exp(dtheta): a rotation vector in the body frame (the estimator's convention).
  Mat3 cov_theta{Mat3::Identity() * 1e-4};
  bool has_velocity{false};               ///< Whether v_W is measured.
  Vec3 v_W{Vec3::Zero()};                 ///< Velocity, world frame [m/s].
  Mat3 cov_v{Mat3::Identity() * 1e-4};    ///< Covariance of v_W [m^2/s^2].

  /// Ok, or kInvalidArgument for a non-finite time or value, a quaternion of (near)
  /// zero norm, or a used covariance that is not symmetric positive definite.
  Check validate() const;
};

}  // namespace kinojgm

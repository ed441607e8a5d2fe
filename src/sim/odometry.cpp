#include "kinojgm/sim/odometry.hpp"

#include <cmath>
#include <stdexcept>

namespace kinojgm {

Check OdometryParams::validate() const {
  for (double x : {position_sigma, attitude_sigma, velocity_sigma, position_drift_walk, yaw_drift_walk})
    if (!std::isfinite(x) || x < 0.0)
      return Error(Status::kInvalidArgument, "OdometryParams: sigmas and walks must be finite and >= 0");
  if (position_sigma == 0.0 || (with_attitude && attitude_sigma == 0.0) || (with_velocity && velocity_sigma == 0.0))
    return Error(Status::kInvalidArgument, "OdometryParams: a measured block needs a sigma > 0");
  return ok();
}

Odometry::Odometry(const OdometryParams& params) : params_(params), rng_(params.seed) {
  const Check c = params.validate();
  if (!c) throw std::invalid_argument(c.message());
}

OdometryMeasurement Odometry::measure(const Plant& plant, double dt) {
  if (std::isfinite(dt) && dt > 0.0) {
    const double s = std::sqrt(dt);
    drift_p_ += rng_.normalVec3(params_.position_drift_walk * s);
    drift_yaw_ += params_.yaw_drift_walk * s * rng_.normal();
  }
  OdometryMeasurement z;
  z.t = plant.time();
  z.p_W = plant.position() + drift_p_ + rng_.normalVec3(params_.position_sigma);
  z.cov_p = Mat3::Identity() * (params_.position_sigma * params_.position_sigma);
  // Always draw the attitude and velocity noise, so that switching a block on or off
  // does not change the other blocks' noise sequence.
  const Vec3 n_theta = rng_.normalVec3(params_.attitude_sigma);
  const Vec3 n_v = rng_.normalVec3(params_.velocity_sigma);
  if (params_.with_attitude) {
    z.has_attitude = true;
    const double th = n_theta.norm();
    const Quat noise = th > 0.0 ? Quat(Eigen::AngleAxisd(th, n_theta / th)) : Quat::Identity();
    const Quat yaw(Eigen::AngleAxisd(drift_yaw_, Vec3::UnitZ()));
    z.q_W_B = (yaw * plant.attitude().normalized() * noise).normalized();
    z.cov_theta = Mat3::Identity() * (params_.attitude_sigma * params_.attitude_sigma);
  }
  if (params_.with_velocity) {
    z.has_velocity = true;
    z.v_W = plant.velocity() + n_v;
    z.cov_v = Mat3::Identity() * (params_.velocity_sigma * params_.velocity_sigma);
  }
  return z;
}

}  // namespace kinojgm

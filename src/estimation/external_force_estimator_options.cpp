#include "kinojgm/estimation/external_force_estimator_options.hpp"

#include <cmath>
#include <string>

namespace kinojgm {

namespace {
Check bad(const std::string& m) { return Error(Status::kInvalidArgument, "ExternalForceEstimatorOptions: " + m); }
bool positive(double x) { return std::isfinite(x) && x > 0.0; }
bool nonNegative(double x) { return std::isfinite(x) && x >= 0.0; }
}  // namespace

Check ExternalForceEstimatorOptions::validate() const {
  if (!positive(accel_noise_density)) return bad("accel_noise_density must be finite and > 0");
  if (!positive(gyro_noise_density)) return bad("gyro_noise_density must be finite and > 0");
  if (!nonNegative(accel_bias_walk)) return bad("accel_bias_walk must be finite and >= 0");
  if (!nonNegative(gyro_bias_walk)) return bad("gyro_bias_walk must be finite and >= 0");
  if (!nonNegative(external_acc_walk)) return bad("external_acc_walk must be finite and >= 0");
  if (!nonNegative(velocity_noise_density)) return bad("velocity_noise_density must be finite and >= 0");
  if (!nonNegative(thrust_accel_sigma)) return bad("thrust_accel_sigma must be finite and >= 0");
  if (!nonNegative(motor_time_constant)) return bad("motor_time_constant must be finite and >= 0");
  if (!positive(initial_position_sigma) || !positive(initial_velocity_sigma) || !positive(initial_attitude_sigma) ||
      !positive(initial_accel_bias_sigma) || !positive(initial_gyro_bias_sigma) ||
      !positive(initial_external_acc_sigma))
    return bad("the initial sigmas must be finite and > 0 (the covariance must be positive definite)");
  if (std::isnan(innovation_gate) || innovation_gate <= 0.0) return bad("innovation_gate must be > 0 (inf: no gate)");
  if (max_consecutive_rejections < 1) return bad("max_consecutive_rejections must be >= 1");
  if (!positive(max_imu_dt)) return bad("max_imu_dt must be finite and > 0");
  if (!nonNegative(max_measurement_age)) return bad("max_measurement_age must be finite and >= 0");
  if (!nonNegative(max_measurement_lead)) return bad("max_measurement_lead must be finite and >= 0");
  return ok();
}

ExternalForceEstimatorOptions estimatorOptionsForImu(const ImuParams& imu, double imu_period) {
  ExternalForceEstimatorOptions o;
  const double s = std::sqrt(imu_period);
  o.accel_noise_density = imu.accel_noise_sigma * s;
  o.gyro_noise_density = imu.gyro_noise_sigma * s;
  o.accel_bias_walk = imu.accel_bias_walk;
  o.gyro_bias_walk = imu.gyro_bias_walk;
  return o;
}

}  // namespace kinojgm

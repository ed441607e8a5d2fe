#pragma once
/// @file
/// ExternalForceEstimatorOptions: noise densities, random walks, initial covariances,
/// gates and limits of ExternalForceEstimator.

#include "kinojgm/core/result.hpp"
#include "kinojgm/core/types.hpp"
#include "kinojgm/sim/imu.hpp"

namespace kinojgm {

/// Options of ExternalForceEstimator. Continuous-time densities are converted to the
/// discrete noise of each step with the step's dt (variance = density^2 * dt for
/// random walks and process noise, density^2 / dt for a white measurement noise).
///
/// The defaults are tuned for sim/'s Imu (ImuParams' defaults) sampled at 200 Hz,
/// sim/Plant's vehicle (30 ms motor lag) and sim/Wind's Table II disturbance; use
/// estimatorOptionsForImu() for another IMU rate or noise.
struct ExternalForceEstimatorOptions {
  /// Accelerometer white noise density [m/s^2 / sqrt(Hz)]. Default: ImuParams' 0.02
  /// m/s^2 per sample at 200 Hz (0.02 * sqrt(0.005)).
  double accel_noise_density{1.4142e-3};
  /// Gyroscope white noise density [rad/s / sqrt(Hz)]. Default: ImuParams' 0.002 rad/s
  /// per sample at 200 Hz.
  double gyro_noise_density{1.4142e-4};
  /// Accelerometer bias random walk [m/s^2 / sqrt(s)] (ImuParams' default).
  double accel_bias_walk{1e-4};
  /// Gyroscope bias random walk [rad/s / sqrt(s)] (ImuParams' default).
  double gyro_bias_walk{1e-5};
  /// Random walk of the external acceleration e_f [m/s^2 / sqrt(s)]: how fast the
  /// disturbance may change (the paper's w_k). Default: sim/Wind's Table II noise,
  /// per-axis std 0.25 m/s^2 redrawn every 50 ms, changes by sqrt(2) * 0.25 per 50 ms
  /// on average: a variance rate of 0.125 / 0.05 = 2.5 (m/s^2)^2/s, i.e. about 1.6.
  double external_acc_walk{1.6};
  /// Unmodelled acceleration in the velocity propagation (integration error, thrust
  /// model error) [m/s^2 / sqrt(Hz)]. Small, because e_f's random walk already
  /// carries every slow model error; the default makes the velocity NEES consistent
  /// on sim/ flights (tests/estimation_test.cpp).
  double velocity_noise_density{0.002};
  /// Std of the error of the thrust model (T - T_model) / m, per IMU sample [m/s^2]:
  /// added to the accelerometer's noise in the dynamics residual (motor lag mismatch,
  /// thrust-coefficient error). Default: half the sim/Imu accelerometer noise per
  /// sample (sim/Plant's lag is modelled exactly, so only a margin is needed).
  double thrust_accel_sigma{0.01};
  /// Time constant of the first-order motor lag the estimator applies to the
  /// commanded thrusts to predict the actual ones [s] (sim/Plant: 0.03); 0: the
  /// actual thrust is the command. The commands are first saturated to the
  /// QuadrotorParams' thrust bounds, as the vehicle does.
  double motor_time_constant{0.03};
  /// Initial standard deviations of the error state after initialize().
  double initial_position_sigma{0.05};       ///< [m]
  double initial_velocity_sigma{0.1};        ///< [m/s]
  double initial_attitude_sigma{0.05};       ///< [rad], per axis.
  double initial_accel_bias_sigma{0.1};      ///< [m/s^2]
  double initial_gyro_bias_sigma{0.01};      ///< [rad/s]
  double initial_external_acc_sigma{1.0};    ///< [m/s^2]

  /// Gate on every 3-dof block (position, attitude, velocity) of an odometry
  /// innovation: its normalised innovation squared above this rejects the whole
  /// measurement (nothing fused). Default: the chi-square quantile for 3 dof at
  /// 1 - 1e-6, so that a consistent filter rejects a good fix about once in 10^6
  /// blocks (the 99.9 % quantile, 16.27, would reject one every 10 s at 50 Hz with
  /// attitude). Infinity disables the gate.
  double innovation_gate{30.66};
  /// This many odometry measurements rejected by the gate in a row mark the filter
  /// as diverged (health() fails until reset()/initialize()). >= 1.
  int max_consecutive_rejections{10};
  /// Longest IMU interval propagate() integrates [s]; a longer gap is refused (the
  /// caller re-initialises).
  double max_imu_dt{0.1};
  /// Oldest odometry fix update() fuses, relative to the filter's time [s]; older is
  /// stale and refused. Fixes in between are shifted to the filter's time to first
  /// order (p - v dt, v - a dt, q (x) Exp(-w dt)).
  double max_measurement_age{0.2};
  /// A fix at most this far ahead of the filter's time is fused (shifted the same
  /// way); further ahead is refused: propagate first [s].
  double max_measurement_lead{0.01};

  /// Ok, or kInvalidArgument naming the first field that is negative, not finite
  /// (only innovation_gate may be infinite), zero where it must be positive (the
  /// noise densities, the initial sigmas, max_imu_dt), or a count below 1.
  Check validate() const;
};

/// Options with the IMU noise of `imu` at the sample period imu_period [s] (a
/// per-sample std sigma becomes the density sigma * sqrt(imu_period)) and the other
/// fields at their defaults. imu_period must be > 0 (not checked here; validate()
/// catches a zero density).
ExternalForceEstimatorOptions estimatorOptionsForImu(const ImuParams& imu, double imu_period);

}  // namespace kinojgm

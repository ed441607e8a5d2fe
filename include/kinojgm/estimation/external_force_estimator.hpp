#pragma once
/// @file
/// ExternalForceEstimator: an error-state extended Kalman filter over the vehicle's
/// pose, velocity, IMU biases and the external (aerodynamic) acceleration e_f, driven
/// by the nominal quadrotor dynamics and the commanded rotor thrusts: the paper's
/// VID-Fusion role (Ding et al. 2021, "VID-Fusion: Robust Visual-Inertial-Dynamics
/// Odometry for Accurate External Force Estimation").

#include <Eigen/Core>

#include "kinojgm/core/result.hpp"
#include "kinojgm/core/types.hpp"
#include "kinojgm/estimation/external_force_estimator_options.hpp"
#include "kinojgm/estimation/odometry_measurement.hpp"
#include "kinojgm/model/quadrotor_model.hpp"
#include "kinojgm/model/quadrotor_params.hpp"
#include "kinojgm/sim/imu.hpp"

namespace kinojgm {

/// Index layout of the estimator's 18-dimensional error state
/// dx = [dp, dv, dtheta, db_a, db_g, de_f].
struct EstimatorErrorIndex {
  static constexpr int kP = 0;       ///< Position error, world [m].
  static constexpr int kV = 3;       ///< Velocity error, world [m/s].
  static constexpr int kTheta = 6;   ///< Attitude error, body-frame rotation vector [rad]: q = q_hat (x) Exp(dtheta).
  static constexpr int kBa = 9;      ///< Accelerometer bias error, body [m/s^2].
  static constexpr int kBg = 12;     ///< Gyroscope bias error, body [rad/s].
  static constexpr int kEf = 15;     ///< External acceleration error, world [m/s^2].
  static constexpr int kSize = 18;
};

/// What the filter did last and how often (for logs, tests and divergence checks).
struct ExternalForceEstimatorDiagnostics {
  long propagations{0};          ///< Successful propagate() calls since initialize().
  long updates_fused{0};         ///< Odometry measurements fused.
  long updates_rejected{0};      ///< Odometry measurements refused by the innovation gate.
  int consecutive_rejections{0}; ///< Gate rejections since the last fused measurement.
  /// Innovation of the last odometry measurement that passed validation (fused or
  /// gated): [position, attitude, velocity] blocks, the absent ones zero [m, rad, m/s].
  Eigen::Matrix<double, 9, 1> innovation{Eigen::Matrix<double, 9, 1>::Zero()};
  int innovation_dof{0};         ///< Measured components of `innovation` (3, 6 or 9).
  double nis{0.0};               ///< Its normalised innovation squared (chi-square with innovation_dof dof).
  /// Dynamics residual of the last IMU sample, acc_B - (T / m e_z + R^T (e_f + a_known) + b_a)
  /// before the update [m/s^2], and its normalised square (3 dof).
  Vec3 accel_residual{Vec3::Zero()};
  double accel_nis{0.0};
};

/// Estimates the vehicle state and the external acceleration e_f from IMU samples,
/// the commanded rotor thrusts, and odometry fixes.
///
/// **Filter.** An error-state (multiplicative) EKF: the nominal state is
/// [p_W, v_W, q_W_B, b_a, b_g, e_f] with a unit quaternion, the filter's Gaussian is
/// over the 18-dimensional error state of EstimatorErrorIndex (attitude as a
/// body-frame rotation vector, the right perturbation of mpc/error_state.hpp), and
/// every correction is injected on the manifold (q <- q (x) Exp(dtheta)). Why an
/// ESKF and not a sliding-window optimiser as in VID-Fusion: the dynamics here are
/// mildly non-linear at 200 Hz and up, an 18-state filter costs a few microseconds per
/// sample with no allocation, and the MPC needs one estimate per period with its
/// covariance, not a smoothed history. An unscented filter was not tried: over one
/// 5 ms interval the linearisation error is far below the noise, and sigma points
/// would cost 37 propagations per sample.
///
/// **Models** (continuous time, g_W = [0, 0, -g]):
///
///     p' = v
///     v' = g_W + R(q) e_z T / m + e_f + a_known + n_v     (the nominal model of
///                                                           model/QuadrotorModel)
///     q' = 1/2 q (x) [0, w_meas - b_g - n_g]
///     b_a' = n_ba,  b_g' = n_bg,  e_f' = n_ef              (random walks)
///
/// so the gyro drives the attitude and the thrust drives the velocity. The
/// accelerometer is not an input but a measurement of the dynamics, at every IMU
/// sample:
///
///     acc_B = T / m e_z + R^T (e_f + a_known) + b_a + n_a
///
/// (the specific force of the model). This is VID-Fusion's principle: e_f is what the
/// thrust and gravity do not explain of what the IMU and the odometry see. The
/// odometry fixes the pose (and, through the dynamics, the mean of e_f), which
/// separates the accelerometer bias (body frame, constant) from e_f (world frame,
/// varying) and the gyro bias from the attitude. Give it attitude fixes: with the
/// position alone the yaw is observable only through the wind's direction, and the
/// filter is then over-confident in yaw (docs/BENCHMARKS.md). a_known is an
/// acceleration the caller already models (a GP residual's prediction, a drag model),
/// so e_f holds only what is left.
///
/// e_f is the *instantaneous* model error: with the default walk it follows the wind's
/// 20 Hz noise within one 5 ms sample. A caller predicting over a long horizon (the
/// MPC's 1 s) may prefer its low-pass mean; docs/BENCHMARKS.md measures both.
///
/// **Thrust.** The vehicle's rotors follow the command with a first-order lag (sim/
/// Plant: 30 ms), so the commanded thrust is not the actual one during every change
/// of command. The estimator runs the same lag on the (saturated) command, exactly
/// integrated over each IMU interval, T_i(t) = u_i + (T_i(t0) - u_i) exp(-(t - t0) /
/// tau), and uses the interval's mean thrust in the velocity propagation and the
/// end-of-interval thrust in the accelerometer model. What remains of the thrust
/// error enters as ExternalForceEstimatorOptions::thrust_accel_sigma.
///
/// **Discretisation.** Per IMU interval dt: the mean of the previous and the current
/// gyro sample, the attitude at mid-interval for the thrust direction, exact
/// constant-acceleration kinematics for p and v. The covariance is propagated with the
/// first-order transition F = I + A dt (block-sparse; about 1 400 multiply-adds), the
/// process noise Q = diag(density^2 dt). Every update (3 rows of H at a time) uses
/// the Joseph form (I - K H) P (I - K H)^T + K R K^T, expanded as
/// P - K (P H^T)^T - (P H^T) K^T + (K L)(K L)^T with S = L L^T (the same matrix for
/// any gain K), evaluated on the lower triangle and mirrored, so that P is exactly
/// symmetric after every call (about 2 000 multiply-adds). The odometry blocks
/// (position, attitude, velocity; independent) are fused one after the other, which
/// equals the joint update; their NIS values add up to the joint NIS. The reset
/// Jacobian of the attitude injection (I - [dtheta/2]x) is taken as the identity.
///
/// **Contracts.** Every call that takes data checks it first: non-finite values, a
/// zero quaternion, a non-increasing IMU time or an interval above max_imu_dt, a
/// covariance that is not symmetric positive definite, an odometry fix older than the
/// previous fused one (out of order), older than max_measurement_age (stale) or ahead
/// of the filter: kInvalidArgument with a message, and the filter is unchanged. An
/// innovation beyond the gate: kInfeasible, nothing fused. max_consecutive_rejections
/// in a row, or a non-finite result: the filter is diverged, health() reports
/// kNumericalError and every call returns it until initialize() (reset() forgets the
/// state altogether). No call allocates (all storage is fixed-size).
class ExternalForceEstimator {
 public:
  using State = Eigen::Matrix<double, StateIndex::kSize, 1>;  ///< [p, v, q (w, x, y, z), w_B], as the MPC's.
  using Covariance = Eigen::Matrix<double, EstimatorErrorIndex::kSize, EstimatorErrorIndex::kSize>;
  using Thrusts = Eigen::Vector4d;  ///< Rotor thrusts [N].

  /// @throws std::invalid_argument with the message of options.validate() or
  ///         params.validate().
  ExternalForceEstimator(const ExternalForceEstimatorOptions& options, const QuadrotorParams& params);

  /// Starts the filter at x0 = [p, v, q, w] (time t [s]) with zero biases, zero e_f,
  /// the initial covariances of the options and the rotors at hover thrust.
  /// kInvalidArgument (nothing changed) for a non-finite x0 or t or a quaternion of
  /// zero norm (the quaternion is normalised).
  Check initialize(const State& x0, double t);
  /// initialize() with the actual rotor thrusts at t known [N].
  Check initialize(const State& x0, double t, const Thrusts& thrusts_N);
  /// Forgets the state: every call but initialize() returns kInvalidArgument until
  /// the filter is initialised again.
  void reset();

  /// Propagates to imu.t with the thrust command thrust_cmd_N [N] held over the
  /// interval (previous time, imu.t], then fuses the sample's accelerometer reading as
  /// a measurement of the dynamics. known_acc_W [m/s^2, world] is an acceleration
  /// the caller already models over the interval (see the class comment).
  /// kInvalidArgument (nothing changed) for non-finite data, imu.t not after the
  /// filter's time or more than max_imu_dt after it, or an uninitialised filter;
  /// kNumericalError when diverged. About 3 500 multiply-adds, no allocation.
  Check propagate(const ImuSample& imu, const Thrusts& thrust_cmd_N, const Vec3& known_acc_W = Vec3::Zero());

  /// Fuses an odometry fix (position; attitude and velocity when present), shifted
  /// to the filter's time to first order. kInvalidArgument (nothing fused) for bad,
  /// stale, out-of-order or future fixes; kInfeasible (nothing fused) when a block's
  /// NIS exceeds the gate; kNumericalError when diverged.
  Check update(const OdometryMeasurement& z);

  /// Ok while the filter is initialised and healthy; kNumericalError with the reason
  /// once diverged; kInvalidArgument when not initialised.
  Check health() const;
  /// Whether initialize() has run since construction or reset().
  bool initialized() const { return initialized_; }
  double time() const { return t_; }  ///< Time of the estimate [s].

  /// The estimate as the MPC's 13-state [p, v, q, w], w = gyro - b_g of the last
  /// sample [rad/s] (x0's w before any).
  State state() const;
  const Vec3& position() const { return p_; }         ///< p_W [m].
  const Vec3& velocity() const { return v_; }         ///< v_W [m/s].
  const Quat& attitude() const { return q_; }         ///< q_W_B (unit).
  const Vec3& bodyRate() const { return w_; }         ///< w_B = gyro - b_g [rad/s].
  const Vec3& accelBias() const { return b_a_; }      ///< b_a, body [m/s^2].
  const Vec3& gyroBias() const { return b_g_; }       ///< b_g, body [rad/s].
  /// e_f: the external acceleration the nominal model (and known_acc_W) lacks,
  /// world frame [m/s^2]. The search takes it as is; the MPC takes the force
  /// externalForce() = mass * e_f [N].
  const Vec3& externalAcceleration() const { return e_f_; }
  Vec3 externalForce() const { return mass_ * e_f_; }  ///< mass * e_f, world [N].
  /// Covariance of e_f [(m/s^2)^2].
  Mat3 externalAccelerationCovariance() const {
    return P_.block<3, 3>(EstimatorErrorIndex::kEf, EstimatorErrorIndex::kEf);
  }
  /// Covariance of the error state, layout EstimatorErrorIndex.
  const Covariance& covariance() const { return P_; }
  /// The actual rotor thrusts the lag model predicts now [N].
  const Thrusts& thrustEstimate() const { return thrust_; }
  /// Counters and the last innovations (reset by initialize()).
  const ExternalForceEstimatorDiagnostics& diagnostics() const { return diag_; }
  /// The options the estimator was built with.
  const ExternalForceEstimatorOptions& options() const { return opts_; }

 private:
  /// One block of a 3-row measurement Jacobian: H(:, col:col+3) = H.
  struct Block {
    int col;
    Mat3 H;
    bool identity;  ///< H is the identity (skips the products).
  };
  /// Fuses r = H dx + n, n ~ N(0, Rm), H given by `blocks`; when `gate` is finite and
  /// the NIS exceeds it, fuses nothing and returns kInfeasible. *nis gets the NIS.
  Check fuse(const Vec3& r, const Mat3& Rm, const Block* blocks, int n_blocks, double gate, double* nis);
  void inject(const Eigen::Matrix<double, EstimatorErrorIndex::kSize, 1>& dx);
  /// X <- F X F^T for the transition F of the last interval (block-sparse).
  void applyTransition(Covariance* X) const;
  bool finiteState() const;

  ExternalForceEstimatorOptions opts_;
  double mass_;
  double gravity_;
  double min_thrust_;
  double max_thrust_;

  bool initialized_{false};
  bool diverged_{false};
  double t_{0.0};
  double last_fix_t_{0.0};
  bool have_fix_{false};
  bool have_gyro_{false};
  Vec3 p_{Vec3::Zero()};
  Vec3 v_{Vec3::Zero()};
  Quat q_{Quat::Identity()};
  Vec3 w_{Vec3::Zero()};
  Vec3 b_a_{Vec3::Zero()};
  Vec3 b_g_{Vec3::Zero()};
  Vec3 e_f_{Vec3::Zero()};
  Vec3 gyro_prev_{Vec3::Zero()};
  Vec3 acc_W_{Vec3::Zero()};  ///< Acceleration of the last interval (for the time shift).
  Thrusts thrust_{Thrusts::Zero()};
  Covariance P_{Covariance::Identity()};
  // Transition blocks of the last interval (see applyTransition).
  double dt_{0.0};
  Mat3 F_v_theta_{Mat3::Zero()};
  Mat3 F_theta_theta_{Mat3::Identity()};
  ExternalForceEstimatorDiagnostics diag_{};
};

}  // namespace kinojgm

#include "kinojgm/estimation/external_force_estimator.hpp"

#include <Eigen/Cholesky>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "kinojgm/mpc/error_state.hpp"

namespace kinojgm {

namespace {

using Idx = EstimatorErrorIndex;
using ErrorVec = Eigen::Matrix<double, Idx::kSize, 1>;
using Gain = Eigen::Matrix<double, Idx::kSize, 3>;

Quat expQuat(const Vec3& phi) {
  const mpc::QuatCoeffs c = mpc::so3Exp(phi);
  return Quat(c(0), c(1), c(2), c(3));
}

Vec3 logQuat(const Quat& q) { return mpc::so3Log(mpc::QuatCoeffs(q.w(), q.x(), q.y(), q.z())); }

const QuadrotorParams& validated(const ExternalForceEstimatorOptions& o, const QuadrotorParams& p) {
  if (Check c = o.validate(); !c) throw std::invalid_argument(c.message());
  if (Check c = p.validate(); !c) throw std::invalid_argument(c.message());
  return p;
}

Check invalid(const char* what) {
  return Error(Status::kInvalidArgument, std::string("ExternalForceEstimator: ") + what);
}

}  // namespace

ExternalForceEstimator::ExternalForceEstimator(const ExternalForceEstimatorOptions& options,
                                               const QuadrotorParams& params)
    : opts_(options),
      mass_(validated(options, params).mass),
      gravity_(params.gravity),
      min_thrust_(params.min_thrust),
      max_thrust_(params.max_thrust) {}

Check ExternalForceEstimator::initialize(const State& x0, double t) {
  return initialize(x0, t, Thrusts::Constant(mass_ * gravity_ / 4.0));
}

Check ExternalForceEstimator::initialize(const State& x0, double t, const Thrusts& thrusts_N) {
  if (!x0.allFinite() || !std::isfinite(t) || !thrusts_N.allFinite())
    return invalid("initialize: x0, t and the thrusts must be finite");
  const Eigen::Vector4d qc = x0.segment<4>(StateIndex::kQ);
  if (qc.norm() < 1e-6) return invalid("initialize: the quaternion has (near) zero norm");
  p_ = x0.segment<3>(StateIndex::kP);
  v_ = x0.segment<3>(StateIndex::kV);
  q_ = Quat(qc(0), qc(1), qc(2), qc(3)).normalized();
  w_ = x0.segment<3>(StateIndex::kW);
  b_a_.setZero();
  b_g_.setZero();
  e_f_.setZero();
  gyro_prev_.setZero();
  acc_W_.setZero();
  thrust_ = thrusts_N.cwiseMax(min_thrust_).cwiseMin(max_thrust_);
  P_.setZero();
  auto set = [this](int i, double sigma) { P_.block<3, 3>(i, i) = Mat3::Identity() * (sigma * sigma); };
  set(Idx::kP, opts_.initial_position_sigma);
  set(Idx::kV, opts_.initial_velocity_sigma);
  set(Idx::kTheta, opts_.initial_attitude_sigma);
  set(Idx::kBa, opts_.initial_accel_bias_sigma);
  set(Idx::kBg, opts_.initial_gyro_bias_sigma);
  set(Idx::kEf, opts_.initial_external_acc_sigma);
  t_ = t;
  have_fix_ = false;
  last_fix_t_ = t;
  have_gyro_ = false;
  diverged_ = false;
  initialized_ = true;
  diag_ = ExternalForceEstimatorDiagnostics{};
  return ok();
}

void ExternalForceEstimator::reset() {
  initialized_ = false;
  diverged_ = false;
  diag_ = ExternalForceEstimatorDiagnostics{};
}

Check ExternalForceEstimator::health() const {
  if (!initialized_) return invalid("not initialised");
  if (diverged_)
    return Error(Status::kNumericalError,
                 "ExternalForceEstimator: diverged (non-finite estimate or too many gated fixes); initialize() again");
  return ok();
}

ExternalForceEstimator::State ExternalForceEstimator::state() const {
  State x;
  x.segment<3>(StateIndex::kP) = p_;
  x.segment<3>(StateIndex::kV) = v_;
  x(StateIndex::kQ) = q_.w();
  x(StateIndex::kQ + 1) = q_.x();
  x(StateIndex::kQ + 2) = q_.y();
  x(StateIndex::kQ + 3) = q_.z();
  x.segment<3>(StateIndex::kW) = w_;
  return x;
}

bool ExternalForceEstimator::finiteState() const {
  return p_.allFinite() && v_.allFinite() && q_.coeffs().allFinite() && b_a_.allFinite() && b_g_.allFinite() &&
         e_f_.allFinite() && P_.allFinite() && (P_.diagonal().array() > 0.0).all();
}

void ExternalForceEstimator::applyTransition(Covariance* X) const {
  // X <- F X F^T for F of the last interval (first order in dt):
  //   dp+     = dp + dt dv + dt/2 F_v_theta dtheta + dt^2/2 de_f
  //   dv+     = dv + F_v_theta dtheta + dt de_f
  //   dtheta+ = F_theta_theta dtheta - dt db_g
  // First X F^T by column blocks, then F (X F^T) by row blocks; only the p, v and
  // theta blocks change. Each right-hand side reads only blocks written after it.
  // The result is symmetric up to rounding; the accelerometer update that follows
  // every propagation mirrors it exactly.
  const double dt = dt_;
  const Mat3 F_p_theta = 0.5 * dt * F_v_theta_;
  const double h2 = 0.5 * dt * dt;
  Covariance& x = *X;
  x.middleCols<3>(Idx::kP) += dt * x.middleCols<3>(Idx::kV) + x.middleCols<3>(Idx::kTheta) * F_p_theta.transpose() +
                              h2 * x.middleCols<3>(Idx::kEf);
  x.middleCols<3>(Idx::kV) += x.middleCols<3>(Idx::kTheta) * F_v_theta_.transpose() + dt * x.middleCols<3>(Idx::kEf);
  const Eigen::Matrix<double, Idx::kSize, 3> cth =
      x.middleCols<3>(Idx::kTheta) * F_theta_theta_.transpose() - dt * x.middleCols<3>(Idx::kBg);
  x.middleCols<3>(Idx::kTheta) = cth;
  x.middleRows<3>(Idx::kP) += dt * x.middleRows<3>(Idx::kV) + F_p_theta * x.middleRows<3>(Idx::kTheta) +
                              h2 * x.middleRows<3>(Idx::kEf);
  x.middleRows<3>(Idx::kV) += F_v_theta_ * x.middleRows<3>(Idx::kTheta) + dt * x.middleRows<3>(Idx::kEf);
  const Eigen::Matrix<double, 3, Idx::kSize> rth =
      F_theta_theta_ * x.middleRows<3>(Idx::kTheta) - dt * x.middleRows<3>(Idx::kBg);
  x.middleRows<3>(Idx::kTheta) = rth;
}

Check ExternalForceEstimator::fuse(const Vec3& r, const Mat3& Rm, const Block* blocks, int n_blocks, double gate,
                                   double* nis) {
  // P H^T and S = H P H^T + R from the non-zero 3-column blocks of H only.
  Gain PHt = Gain::Zero();
  for (int b = 0; b < n_blocks; ++b) {
    if (blocks[b].identity)
      PHt += P_.middleCols<3>(blocks[b].col);
    else
      PHt.noalias() += P_.middleCols<3>(blocks[b].col) * blocks[b].H.transpose();
  }
  Mat3 S = Rm;
  for (int b = 0; b < n_blocks; ++b) {
    if (blocks[b].identity)
      S += PHt.middleRows<3>(blocks[b].col);
    else
      S.noalias() += blocks[b].H * PHt.middleRows<3>(blocks[b].col);
  }
  S = (0.5 * (S + S.transpose())).eval();
  const Eigen::LLT<Mat3> llt(S);
  if (llt.info() != Eigen::Success) {
    *nis = std::numeric_limits<double>::quiet_NaN();
    return Error(Status::kNumericalError, "ExternalForceEstimator: innovation covariance not positive definite");
  }
  *nis = r.dot(llt.solve(r));
  if (!std::isfinite(*nis)) return Error(Status::kNumericalError, "ExternalForceEstimator: non-finite innovation");
  if (*nis > gate) return Error(Status::kInfeasible, "ExternalForceEstimator: innovation beyond the gate");
  const Gain K = llt.solve(PHt.transpose()).transpose();
  const ErrorVec dx = K * r;
  // Joseph form, expanded: (I - K H) P (I - K H)^T + K R K^T
  //   = P - K (P H^T)^T - (P H^T) K^T + K S K^T    for any gain K,
  // with K S K^T = (K L)(K L)^T, S = L L^T. Evaluated on the lower triangle and
  // mirrored: exactly symmetric, and about half the work of the factored product.
  const Gain KL = K * llt.matrixL();
  for (int j = 0; j < Idx::kSize; ++j) {
    const double k0 = K(j, 0), k1 = K(j, 1), k2 = K(j, 2);
    const double h0 = PHt(j, 0), h1 = PHt(j, 1), h2 = PHt(j, 2);
    const double l0 = KL(j, 0), l1 = KL(j, 1), l2 = KL(j, 2);
    for (int i = j; i < Idx::kSize; ++i)
      P_(i, j) += -(K(i, 0) * h0 + K(i, 1) * h1 + K(i, 2) * h2) - (PHt(i, 0) * k0 + PHt(i, 1) * k1 + PHt(i, 2) * k2) +
                  (KL(i, 0) * l0 + KL(i, 1) * l1 + KL(i, 2) * l2);
  }
  P_.triangularView<Eigen::StrictlyUpper>() = P_.transpose();
  inject(dx);
  return ok();
}

void ExternalForceEstimator::inject(const ErrorVec& dx) {
  p_ += dx.segment<3>(Idx::kP);
  v_ += dx.segment<3>(Idx::kV);
  q_ = (q_ * expQuat(dx.segment<3>(Idx::kTheta))).normalized();
  b_a_ += dx.segment<3>(Idx::kBa);
  b_g_ += dx.segment<3>(Idx::kBg);
  e_f_ += dx.segment<3>(Idx::kEf);
}

Check ExternalForceEstimator::propagate(const ImuSample& imu, const Thrusts& thrust_cmd_N, const Vec3& known_acc_W) {
  if (!initialized_) return invalid("propagate: not initialised");
  if (diverged_) return health();
  if (!std::isfinite(imu.t) || !imu.acc_B.allFinite() || !imu.gyro_B.allFinite() || !thrust_cmd_N.allFinite() ||
      !known_acc_W.allFinite())
    return invalid("propagate: the IMU sample, the thrusts and known_acc_W must be finite");
  const double dt = imu.t - t_;
  if (!(dt > 0.0)) return invalid("propagate: imu.t must be after the filter's time");
  if (dt > opts_.max_imu_dt) return invalid("propagate: IMU gap longer than max_imu_dt; initialize() again");

  // Motor lag, integrated exactly over the interval with the command held.
  const Thrusts u = thrust_cmd_N.cwiseMax(min_thrust_).cwiseMin(max_thrust_);
  Thrusts T1 = u, T_mean = u;
  if (opts_.motor_time_constant > 0.0) {
    const double tau = opts_.motor_time_constant;
    const double decay = std::exp(-dt / tau);
    T1 = u + (thrust_ - u) * decay;
    T_mean = u + (thrust_ - u) * (tau / dt * (1.0 - decay));
  }

  // Nominal state.
  const Vec3 gyro_mid = have_gyro_ ? Vec3(0.5 * (gyro_prev_ + imu.gyro_B)) : imu.gyro_B;
  const Vec3 phi = (gyro_mid - b_g_) * dt;
  const Quat dq = expQuat(phi);
  const Mat3 R_mid = (q_ * expQuat(0.5 * phi)).toRotationMatrix();
  const double c_mean = T_mean.sum() / mass_;
  Vec3 a = R_mid.col(2) * c_mean + e_f_ + known_acc_W;
  a.z() -= gravity_;
  p_ += v_ * dt + (0.5 * dt * dt) * a;
  v_ += a * dt;
  q_ = (q_ * dq).normalized();

  // Covariance: P <- F P F^T + Q. applyTransition gives P F^T; F P F^T = ((P F^T)^T F^T)^T.
  dt_ = dt;
  F_v_theta_ = -R_mid * mpc::skew(Vec3(0.0, 0.0, c_mean)) * dt;
  F_theta_theta_ = dq.toRotationMatrix().transpose();
  applyTransition(&P_);
  auto addNoise = [this, dt](int i, double density) { P_.diagonal().segment<3>(i).array() += density * density * dt; };
  addNoise(Idx::kV, opts_.velocity_noise_density);
  addNoise(Idx::kTheta, opts_.gyro_noise_density);
  addNoise(Idx::kBa, opts_.accel_bias_walk);
  addNoise(Idx::kBg, opts_.gyro_bias_walk);
  addNoise(Idx::kEf, opts_.external_acc_walk);

  thrust_ = T1;
  gyro_prev_ = imu.gyro_B;
  have_gyro_ = true;
  acc_W_ = a;
  t_ = imu.t;

  // The accelerometer as a measurement of the dynamics at imu.t.
  const Mat3 R1 = q_.toRotationMatrix();
  const Vec3 e_tot_B = R1.transpose() * (e_f_ + known_acc_W);
  const Vec3 predicted = Vec3(0.0, 0.0, T1.sum() / mass_) + e_tot_B + b_a_;
  const Vec3 r = imu.acc_B - predicted;
  const Block blocks[3] = {{Idx::kTheta, mpc::skew(e_tot_B), false},
                           {Idx::kBa, Mat3::Identity(), true},
                           {Idx::kEf, R1.transpose(), false}};
  const double var = opts_.accel_noise_density * opts_.accel_noise_density / dt +
                     opts_.thrust_accel_sigma * opts_.thrust_accel_sigma;
  double nis = 0.0;
  const Check fused = fuse(r, Mat3::Identity() * var, blocks, 3, std::numeric_limits<double>::infinity(), &nis);
  diag_.accel_residual = r;
  diag_.accel_nis = nis;
  w_ = imu.gyro_B - b_g_;
  if (!fused || !finiteState()) {
    diverged_ = true;
    return health();
  }
  ++diag_.propagations;
  return ok();
}

Check ExternalForceEstimator::update(const OdometryMeasurement& z) {
  if (!initialized_) return invalid("update: not initialised");
  if (diverged_) return health();
  if (Check c = z.validate(); !c)
    return Error(Status::kInvalidArgument, "ExternalForceEstimator::update: " + c.message());
  if (have_fix_ && z.t <= last_fix_t_) return invalid("update: fix out of order (not after the previous fused one)");
  const double lag = t_ - z.t;  // > 0: the fix is older than the estimate
  if (lag > opts_.max_measurement_age) return invalid("update: stale fix (older than max_measurement_age)");
  if (-lag > opts_.max_measurement_lead) return invalid("update: fix ahead of the filter; propagate first");

  // Fused block by block (the blocks are independent, so this is the joint update);
  // a block beyond the gate restores the state as it was.
  const Vec3 p0 = p_, v0 = v_, w0 = w_, ba0 = b_a_, bg0 = b_g_, ef0 = e_f_;
  const Quat q0 = q_;
  const Covariance P0 = P_;
  auto restore = [&]() {
    p_ = p0;
    v_ = v0;
    q_ = q0;
    w_ = w0;
    b_a_ = ba0;
    b_g_ = bg0;
    e_f_ = ef0;
    P_ = P0;
  };

  diag_.innovation.setZero();
  diag_.innovation_dof = 0;
  double nis_total = 0.0;
  Check c = ok();
  {
    const Vec3 r = z.p_W - (p_ - v_ * lag);
    const Block blocks[2] = {{Idx::kP, Mat3::Identity(), true}, {Idx::kV, -lag * Mat3::Identity(), false}};
    double nis = 0.0;
    c = fuse(r, z.cov_p, blocks, lag == 0.0 ? 1 : 2, opts_.innovation_gate, &nis);
    diag_.innovation.segment<3>(0) = r;
    diag_.innovation_dof += 3;
    nis_total += nis;
  }
  if (c && z.has_attitude) {
    const Quat back = expQuat(-w_ * lag);
    const Vec3 r = logQuat((q_ * back).conjugate() * z.q_W_B.normalized());
    const Block blocks[1] = {{Idx::kTheta, back.toRotationMatrix().transpose(), false}};
    double nis = 0.0;
    c = fuse(r, z.cov_theta, blocks, 1, opts_.innovation_gate, &nis);
    diag_.innovation.segment<3>(3) = r;
    diag_.innovation_dof += 3;
    nis_total += nis;
  }
  if (c && z.has_velocity) {
    const Vec3 r = z.v_W - (v_ - acc_W_ * lag);
    const Block blocks[1] = {{Idx::kV, Mat3::Identity(), true}};
    double nis = 0.0;
    c = fuse(r, z.cov_v, blocks, 1, opts_.innovation_gate, &nis);
    diag_.innovation.segment<3>(6) = r;
    diag_.innovation_dof += 3;
    nis_total += nis;
  }
  diag_.nis = nis_total;
  if (c && !finiteState()) c = Error(Status::kNumericalError, "ExternalForceEstimator: non-finite estimate");
  if (!c) {
    restore();
    if (c.status() == Status::kInfeasible) {
      ++diag_.updates_rejected;
      if (++diag_.consecutive_rejections >= opts_.max_consecutive_rejections) diverged_ = true;
    } else {
      diverged_ = true;
    }
    return c;
  }
  w_ = gyro_prev_ - b_g_;
  if (!have_gyro_) w_ = w0;
  diag_.consecutive_rejections = 0;
  ++diag_.updates_fused;
  last_fix_t_ = z.t;
  have_fix_ = true;
  return ok();
}

}  // namespace kinojgm

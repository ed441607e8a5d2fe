#pragma once
/// @file
/// The nominal quadrotor dynamics of the paper, their RK4 discretisation and the
/// exact Jacobians of that discretisation.

#include <Eigen/Core>
#include <stdexcept>

#include "kinojgm/core/types.hpp"
#include "kinojgm/model/quadrotor_params.hpp"

namespace kinojgm {

/// Index layout of the 13-dimensional state x = [p, v, q, w].
struct StateIndex {
  static constexpr int kP = 0;   ///< Position p_W [m], 3 entries.
  static constexpr int kV = 3;   ///< Velocity v_W [m/s], 3 entries.
  static constexpr int kQ = 6;   ///< Attitude q_W_B as (w, x, y, z), Hamilton, 4 entries.
  static constexpr int kW = 10;  ///< Body rates w_B [rad/s], 3 entries.
  static constexpr int kSize = 13;
};

/// Nominal quadrotor model (the paper's Sec. III, after Torrente et al. 2021):
///
///     p' = v
///     v' = g_W + (q (.) c + e_f) / m,      c = [0, 0, sum_i T_i]
///     q' = 1/2 Lambda(w) q  =  1/2 q (x) [0, w]
///     w' = J^-1 (tau - w x J w),           [sum T; tau] = M u   (M: allocationMatrix)
///
/// State x = [p_W, v_W, q_W_B (w, x, y, z), w_B] (13), input u = the four rotor
/// thrusts [N], e_f = an external force in the world frame [N] (wind, model error).
/// q (.) c is the rotation of the body-frame thrust into the world frame, computed
/// from the unit-quaternion formula for the third column of R(q).
///
/// Templated on Scalar so that derivative() and rk4Step() also run on automatic
/// differentiation scalars (e.g. Eigen::AutoDiffScalar), which the tests use as an
/// independent check of the analytic Jacobians. Every member is allocation-free.
template <class Scalar = double>
class QuadrotorModel {
 public:
  static constexpr int kNx = StateIndex::kSize;  ///< State dimension.
  static constexpr int kNu = 4;                  ///< Input dimension (rotor thrusts).
  static constexpr int kNe = 3;                  ///< External force dimension.

  using State = Eigen::Matrix<Scalar, kNx, 1>;
  using Input = Eigen::Matrix<Scalar, kNu, 1>;
  using Force = Eigen::Matrix<Scalar, kNe, 1>;
  using JacX = Eigen::Matrix<Scalar, kNx, kNx>;  ///< d x_next / d x
  using JacU = Eigen::Matrix<Scalar, kNx, kNu>;  ///< d x_next / d u
  using JacE = Eigen::Matrix<Scalar, kNx, kNe>;  ///< d x_next / d e_f

  /// @throws std::invalid_argument with QuadrotorParams::validate()'s message.
  explicit QuadrotorModel(const QuadrotorParams& params = QuadrotorParams{});

  const QuadrotorParams& params() const { return params_; }

  /// Continuous-time dynamics x' = f(x, u, e_f).
  State derivative(const State& x, const Input& u, const Force& e_f) const;

  /// Continuous-time Jacobians A = df/dx, B = df/du, E = df/de_f at (x, u).
  void derivativeJacobians(const State& x, const Input& u, JacX* A, JacU* B, JacE* E) const;

  /// One classical Runge-Kutta-4 step of length dt [s] with u and e_f held, followed
  /// by renormalisation of the quaternion: x_{k+1} = f_RK(x_k, u_k, e_f, dt).
  State rk4Step(const State& x, const Input& u, const Force& e_f, Scalar dt) const;

  /// rk4Step() plus its exact Jacobians (forward sensitivities propagated through the
  /// four stages and the renormalisation). Jacobians the caller passes as nullptr are
  /// not returned; without J_x_e the force columns are not propagated either (17 of
  /// the 20 sensitivity columns, the others computed exactly as with it). About
  /// 4 x 1000 multiply-adds.
  State rk4Step(const State& x, const Input& u, const Force& e_f, Scalar dt, JacX* J_x_x,
                JacU* J_x_u, JacE* J_x_e) const;

  /// Hover state at position p_W: zero velocity, identity attitude, zero rates.
  static State hoverState(const Vec3& p_W = Vec3::Zero());
  /// The input that balances gravity (each rotor at hoverThrust()).
  Input hoverInput() const;

  /// Thrust direction z_B = R(q) e_z in the world frame, from the unit-quaternion
  /// formula (also used for non-unit intermediate RK4 stages).
  static Eigen::Matrix<Scalar, 3, 1> thrustAxis(const Eigen::Matrix<Scalar, 4, 1>& q);

 private:
  /// Sensitivities with NC columns: 0..12 d/dx, 13..16 d/du, and when NC = 20 also
  /// 17..19 d/de_f.
  template <int NC>
  using SensN = Eigen::Matrix<Scalar, kNx, NC>;
  using Sens = SensN<kNx + kNu + kNe>;
  /// d f / d z * S at (x, u): the directional derivative of f along every column of
  /// S = d x / d z, plus the explicit dependence on u in columns U0..U0+3 (and on e_f
  /// in the next 3 when NC = U0 + 7). Each column is computed independently of the
  /// others.
  template <int NC, int U0>
  void propagate(const State& x, const Input& u, const SensN<NC>& S, SensN<NC>* dk) const;
  /// propagate() for the first RK4 stage of rk4Sensitivities, whose S has no position
  /// rows and the unit matrix on the (v, q, w) rows and columns: dk is the Jacobian's
  /// blocks themselves, with no products (each entry is what the products give).
  template <int NC, int U0>
  void jacobianColumns(const State& x, const Input& u, SensN<NC>* dk) const;
  /// The blocks of d f / d x at (x, u) that propagate() and jacobianColumns() use.
  struct LocalBlocks {
    Eigen::Matrix<Scalar, 3, 4> dv_dq;       ///< d v' / d q.
    Eigen::Matrix<Scalar, 4, 4> half_omega;  ///< d q' / d q.
    Eigen::Matrix<Scalar, 4, 3> half_xi;     ///< d q' / d w.
    Eigen::Matrix<Scalar, 3, 3> dwdot_dw;    ///< d w' / d w.
  };
  LocalBlocks localBlocks(const State& x, const Input& u) const;
  /// Adds the explicit dependence on u (columns U0..U0+3) and on e_f (the next 3,
  /// when NC = U0 + 7).
  template <int NC, int U0>
  void addExplicit(const State& x, SensN<NC>* dk) const;
  /// The RK4 step and its NC-column sensitivity Sn (renormalisation included). f does
  /// not depend on the position, so the d/dp0 columns stay [I; 0] through every stage:
  /// they are set, and only the other NC - 3 columns are propagated.
  template <int NC>
  State rk4Sensitivities(const State& x, const Input& u, const Force& e_f, Scalar dt, SensN<NC>* Sn) const;

  QuadrotorParams params_;
  Scalar mass_;
  Scalar inv_mass_;
  Scalar gravity_;
  Eigen::Matrix<Scalar, 3, 1> inertia_;
  Eigen::Matrix<Scalar, 3, 1> inv_inertia_;
  Eigen::Matrix<Scalar, 3, 4> torque_map_;  ///< Rows 1..3 of the allocation matrix.
};

// ---------------------------------------------------------------------------
// Implementation

template <class Scalar>
QuadrotorModel<Scalar>::QuadrotorModel(const QuadrotorParams& params) : params_(params) {
  const Check check = params.validate();
  if (!check) throw std::invalid_argument(check.message());
  mass_ = Scalar(params.mass);
  inv_mass_ = Scalar(1.0 / params.mass);
  gravity_ = Scalar(params.gravity);
  for (int i = 0; i < 3; ++i) {
    inertia_(i) = Scalar(params.inertia_diag(i));
    inv_inertia_(i) = Scalar(1.0 / params.inertia_diag(i));
  }
  const Eigen::Matrix4d alloc = params.allocationMatrix();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) torque_map_(r, c) = Scalar(alloc(r + 1, c));
}

template <class Scalar>
Eigen::Matrix<Scalar, 3, 1> QuadrotorModel<Scalar>::thrustAxis(const Eigen::Matrix<Scalar, 4, 1>& q) {
  const Scalar& qw = q(0);
  const Scalar& qx = q(1);
  const Scalar& qy = q(2);
  const Scalar& qz = q(3);
  Eigen::Matrix<Scalar, 3, 1> z;
  z(0) = Scalar(2) * (qx * qz + qw * qy);
  z(1) = Scalar(2) * (qy * qz - qw * qx);
  z(2) = Scalar(1) - Scalar(2) * (qx * qx + qy * qy);
  return z;
}

template <class Scalar>
typename QuadrotorModel<Scalar>::State QuadrotorModel<Scalar>::derivative(const State& x, const Input& u,
                                                                         const Force& e_f) const {
  using V3 = Eigen::Matrix<Scalar, 3, 1>;
  const Eigen::Matrix<Scalar, 4, 1> q = x.template segment<4>(StateIndex::kQ);
  const V3 w = x.template segment<3>(StateIndex::kW);
  const Scalar thrust = u.sum();
  State dx;
  dx.template segment<3>(StateIndex::kP) = x.template segment<3>(StateIndex::kV);
  V3 acc = (thrust * thrustAxis(q) + e_f) * inv_mass_;
  acc(2) -= gravity_;
  dx.template segment<3>(StateIndex::kV) = acc;
  const Scalar half(0.5);
  dx(StateIndex::kQ + 0) = half * (-q(1) * w(0) - q(2) * w(1) - q(3) * w(2));
  dx(StateIndex::kQ + 1) = half * (q(0) * w(0) + q(2) * w(2) - q(3) * w(1));
  dx(StateIndex::kQ + 2) = half * (q(0) * w(1) - q(1) * w(2) + q(3) * w(0));
  dx(StateIndex::kQ + 3) = half * (q(0) * w(2) + q(1) * w(1) - q(2) * w(0));
  const V3 tau = torque_map_ * u;
  const V3 Jw = inertia_.cwiseProduct(w);
  dx.template segment<3>(StateIndex::kW) = inv_inertia_.cwiseProduct(tau - w.cross(Jw));
  return dx;
}

template <class Scalar>
void QuadrotorModel<Scalar>::derivativeJacobians(const State& x, const Input& u, JacX* A, JacU* B,
                                                 JacE* E) const {
  Sens S = Sens::Zero();
  S.template leftCols<kNx>().setIdentity();
  Sens dk;
  propagate<kNx + kNu + kNe, kNx>(x, u, S, &dk);
  // With S = [I 0 0] the input and force columns of S are zero, so dk holds exactly
  // [A B E].
  if (A) *A = dk.template leftCols<kNx>();
  if (B) *B = dk.template middleCols<kNu>(kNx);
  if (E) *E = dk.template rightCols<kNe>();
}

template <class Scalar>
typename QuadrotorModel<Scalar>::LocalBlocks QuadrotorModel<Scalar>::localBlocks(const State& x,
                                                                               const Input& u) const {
  constexpr int Q = StateIndex::kQ, W = StateIndex::kW;
  const Scalar qw = x(Q), qx = x(Q + 1), qy = x(Q + 2), qz = x(Q + 3);
  const Scalar wx = x(W), wy = x(W + 1), wz = x(W + 2);
  const Scalar thrust = u.sum();
  const Scalar two(2), half(0.5);

  // d(thrustAxis)/dq, 3 x 4, columns (qw, qx, qy, qz).
  Eigen::Matrix<Scalar, 3, 4> dz_dq;
  dz_dq << two * qy, two * qz, two * qw, two * qx,  //
      -two * qx, -two * qw, two * qz, two * qy,     //
      Scalar(0), -Scalar(4) * qx, -Scalar(4) * qy, Scalar(0);
  // q' = 1/2 Omega(w) q = 1/2 Xi(q) w.
  Eigen::Matrix<Scalar, 4, 4> omega;
  omega << Scalar(0), -wx, -wy, -wz,  //
      wx, Scalar(0), wz, -wy,         //
      wy, -wz, Scalar(0), wx,         //
      wz, wy, -wx, Scalar(0);
  Eigen::Matrix<Scalar, 4, 3> xi;
  xi << -qx, -qy, -qz,  //
      qw, -qz, qy,      //
      qz, qw, -qx,      //
      -qy, qx, qw;
  // d(w x J w)/dw = [w]x J - [J w]x.
  const Eigen::Matrix<Scalar, 3, 1> w = x.template segment<3>(W);
  const Eigen::Matrix<Scalar, 3, 1> Jw = inertia_.cwiseProduct(w);
  auto skew = [](const Eigen::Matrix<Scalar, 3, 1>& a) {
    Eigen::Matrix<Scalar, 3, 3> m;
    m << Scalar(0), -a(2), a(1), a(2), Scalar(0), -a(0), -a(1), a(0), Scalar(0);
    return m;
  };
  const Eigen::Matrix<Scalar, 3, 3> dgyro_dw = skew(w) * inertia_.asDiagonal() - skew(Jw);
  LocalBlocks b;
  b.dwdot_dw = -(inv_inertia_.asDiagonal() * dgyro_dw);
  b.dv_dq = (thrust * inv_mass_) * dz_dq;
  b.half_omega = half * omega;
  b.half_xi = half * xi;
  return b;
}

template <class Scalar>
template <int NC, int U0>
void QuadrotorModel<Scalar>::addExplicit(const State& x, SensN<NC>* dk) const {
  static_assert(NC == U0 + kNu || NC == U0 + kNu + kNe, "the input (and force) columns end S");
  constexpr int V = StateIndex::kV, W = StateIndex::kW;
  // Thrust along z_B and the torques; e_f enters v' with 1 / m.
  const Eigen::Matrix<Scalar, 3, 1> zb = thrustAxis(x.template segment<4>(StateIndex::kQ));
  for (int c = 0; c < kNu; ++c) {
    dk->template block<3, 1>(V, U0 + c) += zb * inv_mass_;
    dk->template block<3, 1>(W, U0 + c) += inv_inertia_.cwiseProduct(torque_map_.col(c));
  }
  if constexpr (NC == U0 + kNu + kNe) {
    for (int c = 0; c < kNe; ++c) (*dk)(V + c, U0 + kNu + c) += inv_mass_;
  }
}

template <class Scalar>
template <int NC, int U0>
void QuadrotorModel<Scalar>::propagate(const State& x, const Input& u, const SensN<NC>& S,
                                       SensN<NC>* dk) const {
  constexpr int P = StateIndex::kP, V = StateIndex::kV, Q = StateIndex::kQ, W = StateIndex::kW;
  const LocalBlocks b = localBlocks(x, u);
  dk->template middleRows<3>(P) = S.template middleRows<3>(V);
  // Coefficient-based (lazy) products: these blocks are too small for Eigen's GEMM path,
  // which it would otherwise pick for the 20-column sensitivities.
  dk->template middleRows<3>(V).noalias() = b.dv_dq.lazyProduct(S.template middleRows<4>(Q));
  dk->template middleRows<4>(Q).noalias() = b.half_omega.lazyProduct(S.template middleRows<4>(Q));
  dk->template middleRows<4>(Q).noalias() += b.half_xi.lazyProduct(S.template middleRows<3>(W));
  dk->template middleRows<3>(W).noalias() = b.dwdot_dw.lazyProduct(S.template middleRows<3>(W));
  addExplicit<NC, U0>(x, dk);
}

template <class Scalar>
template <int NC, int U0>
void QuadrotorModel<Scalar>::jacobianColumns(const State& x, const Input& u, SensN<NC>* dk) const {
  static_assert(U0 == kNx - 3, "jacobianColumns: S has no position columns");
  constexpr int P = StateIndex::kP, V = StateIndex::kV, Q = StateIndex::kQ, W = StateIndex::kW;
  // Columns of S (and dk): 0..2 d/dv0, 3..6 d/dq0, 7..9 d/dw0, then u (and e_f).
  constexpr int CV = 0, CQ = 3, CW = 7;
  const LocalBlocks b = localBlocks(x, u);
  dk->setZero();
  dk->template block<3, 3>(P, CV).setIdentity();
  dk->template block<3, 4>(V, CQ) = b.dv_dq;
  dk->template block<4, 4>(Q, CQ) = b.half_omega;
  dk->template block<4, 3>(Q, CW) = b.half_xi;
  dk->template block<3, 3>(W, CW) = b.dwdot_dw;
  addExplicit<NC, U0>(x, dk);
}

template <class Scalar>
typename QuadrotorModel<Scalar>::State QuadrotorModel<Scalar>::rk4Step(const State& x, const Input& u,
                                                                      const Force& e_f, Scalar dt) const {
  const Scalar h2 = dt * Scalar(0.5);
  const State k1 = derivative(x, u, e_f);
  const State k2 = derivative(x + h2 * k1, u, e_f);
  const State k3 = derivative(x + h2 * k2, u, e_f);
  const State k4 = derivative(x + dt * k3, u, e_f);
  State xn = x + (dt / Scalar(6)) * (k1 + Scalar(2) * k2 + Scalar(2) * k3 + k4);
  using std::sqrt;
  const Scalar n = sqrt(xn.template segment<4>(StateIndex::kQ).squaredNorm());
  xn.template segment<4>(StateIndex::kQ) /= n;
  return xn;
}

template <class Scalar>
typename QuadrotorModel<Scalar>::State QuadrotorModel<Scalar>::rk4Step(const State& x, const Input& u,
                                                                      const Force& e_f, Scalar dt,
                                                                      JacX* J_x_x, JacU* J_x_u,
                                                                      JacE* J_x_e) const {
  if (J_x_e) {
    Sens Sn;
    const State xn = rk4Sensitivities(x, u, e_f, dt, &Sn);
    if (J_x_x) *J_x_x = Sn.template leftCols<kNx>();
    if (J_x_u) *J_x_u = Sn.template middleCols<kNu>(kNx);
    *J_x_e = Sn.template rightCols<kNe>();
    return xn;
  }
  SensN<kNx + kNu> Sn;
  const State xn = rk4Sensitivities(x, u, e_f, dt, &Sn);
  if (J_x_x) *J_x_x = Sn.template leftCols<kNx>();
  if (J_x_u) *J_x_u = Sn.template middleCols<kNu>(kNx);
  return xn;
}

template <class Scalar>
template <int NC>
typename QuadrotorModel<Scalar>::State QuadrotorModel<Scalar>::rk4Sensitivities(const State& x, const Input& u,
                                                                               const Force& e_f, Scalar dt,
                                                                               SensN<NC>* Sn_out) const {
  // The propagated columns: d/d(v0, q0, w0) (10), d/du (4) and d/de_f when asked.
  constexpr int kNp = 3;
  constexpr int NR = NC - kNp;
  constexpr int U0 = kNx - kNp;
  using S = SensN<NR>;
  const Scalar h2 = dt * Scalar(0.5);
  S S1 = S::Zero();
  S1.template block<kNx - kNp, kNx - kNp>(kNp, 0).setIdentity();

  S dk1, dk2, dk3, dk4;
  const State k1 = derivative(x, u, e_f);
  jacobianColumns<NR, U0>(x, u, &dk1);  // propagate() with S1, without the products

  const State x2 = x + h2 * k1;
  const S S2 = S1 + h2 * dk1;
  const State k2 = derivative(x2, u, e_f);
  propagate<NR, U0>(x2, u, S2, &dk2);

  const State x3 = x + h2 * k2;
  const S S3 = S1 + h2 * dk2;
  const State k3 = derivative(x3, u, e_f);
  propagate<NR, U0>(x3, u, S3, &dk3);

  const State x4 = x + dt * k3;
  const S S4 = S1 + dt * dk3;
  const State k4 = derivative(x4, u, e_f);
  propagate<NR, U0>(x4, u, S4, &dk4);

  const Scalar h6 = dt / Scalar(6);
  State xn = x + h6 * (k1 + Scalar(2) * k2 + Scalar(2) * k3 + k4);
  SensN<NC>& Sn = *Sn_out;
  Sn.template leftCols<kNp>().setZero();
  Sn.template topLeftCorner<kNp, kNp>().setIdentity();
  auto rest = Sn.template rightCols<NR>();
  rest = S1 + h6 * (dk1 + Scalar(2) * dk2 + Scalar(2) * dk3 + dk4);

  // Renormalisation q+ = q / |q| has Jacobian (I - q+ q+^T) / |q| (the d/dp0 columns
  // of the quaternion rows are zero).
  using std::sqrt;
  const Eigen::Matrix<Scalar, 4, 1> qraw = xn.template segment<4>(StateIndex::kQ);
  const Scalar n = sqrt(qraw.squaredNorm());
  const Eigen::Matrix<Scalar, 4, 1> qn = qraw / n;
  const Eigen::Matrix<Scalar, 4, 4> N =
      (Eigen::Matrix<Scalar, 4, 4>::Identity() - qn * qn.transpose()) / n;
  xn.template segment<4>(StateIndex::kQ) = qn;
  rest.template middleRows<4>(StateIndex::kQ) = (N * rest.template middleRows<4>(StateIndex::kQ)).eval();
  return xn;
}

template <class Scalar>
typename QuadrotorModel<Scalar>::State QuadrotorModel<Scalar>::hoverState(const Vec3& p_W) {
  State x = State::Zero();
  for (int i = 0; i < 3; ++i) x(StateIndex::kP + i) = Scalar(p_W(i));
  x(StateIndex::kQ) = Scalar(1);
  return x;
}

template <class Scalar>
typename QuadrotorModel<Scalar>::Input QuadrotorModel<Scalar>::hoverInput() const {
  return Input::Constant(Scalar(params_.hoverThrust()));
}

}  // namespace kinojgm

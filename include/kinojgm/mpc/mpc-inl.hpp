#pragma once
/// @file
/// Implementation of Mpc (included by mpc.hpp).

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <utility>

#include "kinojgm/core/timing.hpp"
#include "kinojgm/mpc/mpc.hpp"

namespace kinojgm {

template <class Residual>
const MpcOptions& Mpc<Residual>::validated(const MpcOptions& o) {
  const Check c = o.validate();
  if (!c) throw std::invalid_argument(c.message());
  return o;
}

template <class Residual>
Mpc<Residual>::Mpc(const MpcOptions& options, const QuadrotorParams& params, Residual residual)
    : options_(validated(options)),
      model_(params),
      residual_(std::move(residual)),
      N_(options.horizon),
      u_hover_(model_.hoverInput()),
      qp_(options.horizon, options.max_polytope_faces + 9),
      qp_sol_(qp_),
      qp_ws_(qp_),
      ipm_(options.qp),
      X_(N_ + 1, Model::hoverState()),
      X_trial_(N_ + 1, Model::hoverState()),
      U_(N_, u_hover_),
      U_trial_(N_, u_hover_),
      ref_(N_ + 1, Model::hoverState()),
      poly_A_(N_ + 1, FaceMatrix::Zero(options.max_polytope_faces, 3)),
      poly_b_(N_ + 1, Eigen::VectorXd::Zero(options.max_polytope_faces)),
      poly_n_(N_ + 1, 0),
      lam_speed_(N_ + 1, 0.0) {
  sol_.x.assign(N_ + 1, State::Zero());
  sol_.u.assign(N_, Input::Zero());
  sol_.message.reserve(128);
}

template <class Residual>
Check Mpc<Residual>::setOptions(const MpcOptions& options) {
  if (Check c = options.validate(); !c) return c;
  if (options.horizon != options_.horizon || options.dt != options_.dt ||
      options.max_polytope_faces != options_.max_polytope_faces)
    return Error(Status::kInvalidArgument, "Mpc::setOptions: horizon, dt and max_polytope_faces are fixed");
  if (Check c = ipm_.setOptions(options.qp); !c) return c;
  options_ = options;
  prepared_ = false;  // The weights may have changed.
  return ok();
}

template <class Residual>
Check Mpc<Residual>::setReference(const std::vector<MpcReferencePoint>& reference) {
  if (static_cast<int>(reference.size()) != N_ + 1)
    return Error(Status::kInvalidArgument, "Mpc::setReference: the reference needs horizon + 1 points");
  for (const MpcReferencePoint& r : reference) {
    if (!r.p.allFinite() || !r.v.allFinite() || !r.w.allFinite() || !r.q.coeffs().allFinite() ||
        r.q.squaredNorm() < 1e-12)
      return Error(Status::kInvalidArgument, "Mpc::setReference: non-finite point or zero quaternion");
  }
  for (int k = 0; k <= N_; ++k) {
    const MpcReferencePoint& r = reference[k];
    State& x = ref_[k];
    x.template segment<3>(StateIndex::kP) = r.p;
    x.template segment<3>(StateIndex::kV) = r.v;
    const Quat q = r.q.normalized();
    x.template segment<4>(StateIndex::kQ) << q.w(), q.x(), q.y(), q.z();
    x.template segment<3>(StateIndex::kW) = r.w;
  }
  has_reference_ = true;
  prepared_ = false;
  return ok();
}

template <class Residual>
Check Mpc<Residual>::setPolytope(int k, const Eigen::Ref<const FaceMatrix>& A,
                                 const Eigen::Ref<const Eigen::VectorXd>& b) {
  if (k < 1 || k > N_) return Error(Status::kInvalidArgument, "Mpc::setPolytope: stage must be in 1..N");
  if (A.rows() != b.size() || A.rows() > options_.max_polytope_faces)
    return Error(Status::kInvalidArgument, "Mpc::setPolytope: A and b sizes differ or exceed max_polytope_faces");
  if (!A.allFinite() || !b.allFinite()) return Error(Status::kInvalidArgument, "Mpc::setPolytope: non-finite entries");
  const int n = static_cast<int>(A.rows());
  poly_A_[k].topRows(n) = A;
  poly_b_[k].head(n) = b;
  poly_n_[k] = n;
  prepared_ = false;
  return ok();
}

template <class Residual>
void Mpc<Residual>::clearPolytopes() {
  std::fill(poly_n_.begin(), poly_n_.end(), 0);
  prepared_ = false;
}

template <class Residual>
void Mpc<Residual>::reset() {
  initialised_ = false;
  reinit_pending_ = false;
  prepared_ = false;
  qp_warm_ = false;
  nu_ = 0.0;
}

template <class Residual>
void Mpc<Residual>::initialiseFromReference() {
  for (int k = 0; k <= N_; ++k) X_[k] = ref_[k];
  std::fill(U_.begin(), U_.end(), u_hover_);
  std::fill(lam_speed_.begin(), lam_speed_.end(), 0.0);
  initialised_ = true;
  prepared_ = false;
  qp_warm_ = false;
  nu_ = 0.0;
}

template <class Residual>
typename Mpc<Residual>::State Mpc<Residual>::predict(const State& x, const Input& u) const {
  State xn = model_.rk4Step(x, u, e_f_, options_.dt);
  if constexpr (kHasResidual) xn.template segment<3>(StateIndex::kV) += options_.dt * residual_.mean(x);
  return xn;
}

template <class Residual>
double Mpc<Residual>::stateCost(int k, const State& x) const {
  const MpcWeights& W = k < N_ ? options_.stage_weights : options_.terminal_weights;
  const State& r = ref_[k];
  const Vec3 ep = x.template segment<3>(StateIndex::kP) - r.template segment<3>(StateIndex::kP);
  const Vec3 ev = x.template segment<3>(StateIndex::kV) - r.template segment<3>(StateIndex::kV);
  const Vec3 eq = mpc::attitudeError(x.template segment<4>(StateIndex::kQ), r.template segment<4>(StateIndex::kQ));
  const Vec3 ew = x.template segment<3>(StateIndex::kW) - r.template segment<3>(StateIndex::kW);
  return 0.5 * (W.position.dot(ep.cwiseAbs2()) + W.velocity.dot(ev.cwiseAbs2()) + W.attitude.dot(eq.cwiseAbs2()) +
                W.body_rate.dot(ew.cwiseAbs2()));
}

template <class Residual>
void Mpc<Residual>::stageCost(int k, const State& x, typename Qp::Stage* st) const {
  // Gauss-Newton: Q = J'WJ, q = J'W r with r the error and J = d r / d dx, which is the
  // identity except for the attitude block.
  const MpcWeights& W = k < N_ ? options_.stage_weights : options_.terminal_weights;
  const State& r = ref_[k];
  Mat3 Je;
  const Vec3 eq =
      mpc::attitudeError(x.template segment<4>(StateIndex::kQ), r.template segment<4>(StateIndex::kQ), &Je);
  using EI = mpc::ErrorStateIndex;
  st->Q.setZero();
  st->Q.diagonal().template segment<3>(EI::kP) = W.position;
  st->Q.diagonal().template segment<3>(EI::kV) = W.velocity;
  st->Q.template block<3, 3>(EI::kTheta, EI::kTheta) = Je.transpose() * W.attitude.asDiagonal() * Je;
  st->Q.diagonal().template segment<3>(EI::kW) = W.body_rate;
  st->q.template segment<3>(EI::kP) =
      W.position.cwiseProduct(x.template segment<3>(StateIndex::kP) - r.template segment<3>(StateIndex::kP));
  st->q.template segment<3>(EI::kV) =
      W.velocity.cwiseProduct(x.template segment<3>(StateIndex::kV) - r.template segment<3>(StateIndex::kV));
  st->q.template segment<3>(EI::kTheta) = Je.transpose() * W.attitude.cwiseProduct(eq);
  st->q.template segment<3>(EI::kW) =
      W.body_rate.cwiseProduct(x.template segment<3>(StateIndex::kW) - r.template segment<3>(StateIndex::kW));
}

template <class Residual>
void Mpc<Residual>::softRows(int k, const State& x, typename Qp::Stage* st) const {
  // Linearised soft rows g_i(x) + G_i dx - s_i <= 0, written C dx - s <= d with
  // d = -g_i(x).
  int ng = 0;
  const Vec3 p = x.template segment<3>(StateIndex::kP);
  for (int i = 0; i < poly_n_[k]; ++i, ++ng) {
    st->C.row(ng).setZero();
    st->C.row(ng).template head<3>() = poly_A_[k].row(i);
    st->d(ng) = poly_b_[k](i) - poly_A_[k].row(i).dot(p);
  }
  if (options_.max_speed > 0.0 && std::isfinite(options_.max_speed)) {
    const Vec3 v = x.template segment<3>(StateIndex::kV);
    const double n = v.norm();
    st->C.row(ng).setZero();
    // |v| is not differentiable at 0, where the bound is far from active anyway.
    if (n > 1e-9) {
      const Vec3 vh = v / n;
      st->C.row(ng).template segment<3>(mpc::ErrorStateIndex::kV) = vh;
      // The row's curvature lam (I - vh vh') / |v| (PSD) joins the Gauss-Newton
      // Hessian, with the multiplier of the last QP: without it the SQP converges
      // slowly whenever the bound is active.
      if (lam_speed_[k] > 0.0)
        st->Q.template block<3, 3>(mpc::ErrorStateIndex::kV, mpc::ErrorStateIndex::kV) +=
            (lam_speed_[k] / n) * (Mat3::Identity() - vh * vh.transpose());
    }
    st->d(ng) = options_.max_speed - n;
    ++ng;
  }
  for (int i = 0; i < ng; ++i) {
    st->zl(i) = options_.soft_l1_penalty;
    st->Zl(i) = options_.soft_l2_penalty;
  }
  if (options_.max_tilt > 0.0) {
    // Four rows +-b_a - t (1 + b_z) <= s, a in {x, y}, t = tan(max_tilt / 2), with
    // b = R e_z the body z axis in the world (see MpcOptions::max_tilt). Under a right
    // perturbation db/dtheta = -R [e_z]x = [-R(:,1), R(:,0), 0]: every row has a
    // non-zero gradient upright, where a norm of b_xy (or R_33) has none, so the
    // linearisation at a level plan already bounds the step's tilt.
    const double qw = x(StateIndex::kQ), qx = x(StateIndex::kQ + 1), qy = x(StateIndex::kQ + 2),
                 qz = x(StateIndex::kQ + 3);
    const Vec3 b = mpc::bodyZAxis(x.template segment<4>(StateIndex::kQ));
    Mat3 Jb;  // rows: db_x, db_y, db_z over dtheta
    Jb << -2.0 * (qx * qy - qw * qz), 1.0 - 2.0 * (qy * qy + qz * qz), 0.0,  //
        -(1.0 - 2.0 * (qx * qx + qz * qz)), 2.0 * (qx * qy + qw * qz), 0.0,   //
        -2.0 * (qy * qz + qw * qx), 2.0 * (qx * qz - qw * qy), 0.0;
    const double t = std::tan(0.5 * options_.max_tilt);
    for (int a = 0; a < 2; ++a) {
      for (const double sgn : {1.0, -1.0}) {
        st->C.row(ng).setZero();
        st->C.row(ng).template segment<3>(mpc::ErrorStateIndex::kTheta) = sgn * Jb.row(a) - t * Jb.row(2);
        st->d(ng) = t * (1.0 + b.z()) - sgn * b(a);
        st->zl(ng) = options_.attitude_l1_penalty;
        st->Zl(ng) = options_.soft_l2_penalty;
        ++ng;
      }
    }
  }
  if (options_.max_tilt_rate > 0.0) {
    // Four rows +-w_a <= max_tilt_rate, a in {x, y} (body frame).
    for (int a = 0; a < 2; ++a) {
      for (const double sgn : {1.0, -1.0}) {
        st->C.row(ng).setZero();
        st->C(ng, mpc::ErrorStateIndex::kW + a) = sgn;
        st->d(ng) = options_.max_tilt_rate - sgn * x(StateIndex::kW + a);
        st->zl(ng) = options_.attitude_l1_penalty;
        st->Zl(ng) = options_.soft_l2_penalty;
        ++ng;
      }
    }
  }
  st->ng = ng;
}

template <class Residual>
double Mpc<Residual>::softPenalty(int k, const State& x, double* sum, double* max) const {
  double pen = 0.0;
  auto add = [&](double g, double l1 = -1.0) {
    if (g <= 0.0) return;
    pen += (l1 >= 0.0 ? l1 : options_.soft_l1_penalty) * g + 0.5 * options_.soft_l2_penalty * g * g;
    if (sum) *sum += g;
    if (max) *max = std::max(*max, g);
  };
  const Vec3 p = x.template segment<3>(StateIndex::kP);
  for (int i = 0; i < poly_n_[k]; ++i) add(poly_A_[k].row(i).dot(p) - poly_b_[k](i));
  if (options_.max_speed > 0.0 && std::isfinite(options_.max_speed))
    add(x.template segment<3>(StateIndex::kV).norm() - options_.max_speed);
  if (options_.max_tilt > 0.0) {
    const Vec3 b = mpc::bodyZAxis(x.template segment<4>(StateIndex::kQ));
    const double edge = std::tan(0.5 * options_.max_tilt) * (1.0 + b.z());
    for (const double g : {b.x() - edge, -b.x() - edge, b.y() - edge, -b.y() - edge})
      add(g, options_.attitude_l1_penalty);
  }
  if (options_.max_tilt_rate > 0.0)
    for (int a = 0; a < 2; ++a)
      add(std::abs(x(StateIndex::kW + a)) - options_.max_tilt_rate, options_.attitude_l1_penalty);
  return pen;
}

template <class Residual>
Result<double> Mpc<Residual>::cost(const std::vector<State>& X, const std::vector<Input>& U) const {
  if (!has_reference_) return Error(Status::kInvalidArgument, "Mpc::cost: no reference set");
  if (static_cast<int>(X.size()) != N_ + 1 || static_cast<int>(U.size()) != N_)
    return Error(Status::kInvalidArgument, "Mpc::cost: expected " + std::to_string(N_ + 1) + " states and " +
                                               std::to_string(N_) + " inputs, got " + std::to_string(X.size()) +
                                               " and " + std::to_string(U.size()));
  for (int k = 0; k <= N_; ++k)
    if (!X[k].allFinite() || (k < N_ && !U[k].allFinite()))
      return Error(Status::kInvalidArgument, "Mpc::cost: stage " + std::to_string(k) + " is not finite");
  return objective(X, U);
}

template <class Residual>
double Mpc<Residual>::objective(const std::vector<State>& X, const std::vector<Input>& U) const {
  double c = 0.0;
  for (int k = 0; k <= N_; ++k) {
    c += stateCost(k, X[k]);
    if (k < N_) c += 0.5 * options_.input_weight * (U[k] - u_hover_).squaredNorm();
    if (k > 0) c += softPenalty(k, X[k], nullptr, nullptr);
  }
  return c;
}

template <class Residual>
bool Mpc<Residual>::linearise(const Vec3& e_f) {
  using EI = mpc::ErrorStateIndex;
  e_f_ = e_f;
  const double dt = options_.dt;
  const QuadrotorParams& par = model_.params();
  bool finite = true;
  for (int k = 0; k < N_; ++k) {
    const State& x = X_[k];
    const Input& u = U_[k];
    typename Model::JacX Jx;
    typename Model::JacU Ju;
    State F = model_.rk4Step(x, u, e_f, dt, &Jx, &Ju, nullptr);
    if constexpr (kHasResidual) {
      Eigen::Matrix<double, 3, 13> J_mu;
      const Vec3 mu = residual_.mean(x, &J_mu);
      F.template segment<3>(StateIndex::kV) += dt * mu;
      Jx.template middleRows<3>(StateIndex::kV) += dt * J_mu;
    }
    typename Qp::Stage& st = qp_.stage(k);
    // Gap b = F (-) x_{k+1}, and the chain rule through x_k (+) dx_k and F (-) x_{k+1}:
    //   A = D Jx M,  B = D Ju,  M = d(x (+) dx)/d dx,  D = d(F' (-) x_{k+1})/dF'.
    st.b = mpc::boxMinus(F, X_[k + 1]);
    const Eigen::Matrix<double, 3, 4> Dq =
        2.0 * mpc::so3RightJacobianInverse(st.b.template segment<3>(EI::kTheta)) *
        mpc::quatXi(F.template segment<4>(StateIndex::kQ)).transpose();
    const Eigen::Matrix<double, 4, 3> Mq = 0.5 * mpc::quatXi(x.template segment<4>(StateIndex::kQ));
    Eigen::Matrix<double, 13, 12> JM;
    JM.template leftCols<6>() = Jx.template leftCols<6>();
    JM.template middleCols<3>(EI::kTheta).noalias() = Jx.template middleCols<4>(StateIndex::kQ) * Mq;
    JM.template rightCols<3>() = Jx.template rightCols<3>();
    st.A.template topRows<6>() = JM.template topRows<6>();
    st.A.template middleRows<3>(EI::kTheta).noalias() = Dq * JM.template middleRows<4>(StateIndex::kQ);
    st.A.template bottomRows<3>() = JM.template bottomRows<3>();
    st.B.template topRows<6>() = Ju.template topRows<6>();
    st.B.template middleRows<3>(EI::kTheta).noalias() = Dq * Ju.template middleRows<4>(StateIndex::kQ);
    st.B.template bottomRows<3>() = Ju.template bottomRows<3>();
    stageCost(k, x, &st);
    st.R = Eigen::Matrix4d::Identity() * options_.input_weight;
    st.r = options_.input_weight * (u - u_hover_);
    st.S.setZero();
    st.lbu = Input::Constant(par.min_thrust) - u;
    st.ubu = Input::Constant(par.max_thrust) - u;
    if (k > 0) softRows(k, x, &st);
    finite = finite && st.A.allFinite() && st.B.allFinite() && st.b.allFinite() && st.q.allFinite();
  }
  typename Qp::Stage& stN = qp_.stage(N_);
  stageCost(N_, X_[N_], &stN);
  softRows(N_, X_[N_], &stN);
  finite = finite && stN.q.allFinite() && stN.Q.allFinite();
  prepared_ = finite;
  return finite;
}

template <class Residual>
bool Mpc<Residual>::applyStep(double alpha, std::vector<State>* X, std::vector<Input>* U) const {
  bool finite = true;
  for (int k = 0; k <= N_; ++k) {
    (*X)[k] = mpc::boxPlus(X_[k], alpha * qp_sol_.x[k]);
    finite = finite && (*X)[k].allFinite();
    if (k < N_) {
      (*U)[k] = U_[k] + alpha * qp_sol_.u[k];
      finite = finite && (*U)[k].allFinite();
    }
  }
  return finite;
}

template <class Residual>
double Mpc<Residual>::merit(const std::vector<State>& X, const std::vector<Input>& U, double nu) const {
  double gaps = 0.0;
  for (int k = 0; k < N_; ++k) gaps += mpc::boxMinus(predict(X[k], U[k]), X[k + 1]).template lpNorm<1>();
  return objective(X, U) + nu * gaps;
}

template <class Residual>
double Mpc<Residual>::qpObjective() const {
  double f = 0.0;
  for (int k = 0; k <= N_; ++k) {
    const typename Qp::Stage& st = qp_.stage(k);
    const auto& dx = qp_sol_.x[k];
    f += 0.5 * dx.dot(st.Q * dx) + st.q.dot(dx);
    if (k < N_) {
      const auto& du = qp_sol_.u[k];
      f += 0.5 * du.dot(st.R * du) + st.r.dot(du) + du.dot(st.S * dx);
    }
    for (int i = 0; i < st.ng; ++i) {
      const double s = qp_sol_.s[k](i);
      f += st.zl(i) * s + 0.5 * st.Zl(i) * s * s;
    }
  }
  return f;
}

template <class Residual>
double Mpc<Residual>::nlpResiduals(MpcSolution* s) const {
  // KKT residuals of the NLP at the current linearisation point (dx = 0) with the
  // multipliers of the last QP, from the QP data (which hold the NLP's exact first
  // derivatives at that point). Soft slacks are at their optimal value max(0, g).
  double rs = 0.0, re = 0.0, ri = 0.0, rc = 0.0, scale = 1.0;
  for (int k = 0; k <= N_; ++k) {
    const typename Qp::Stage& st = qp_.stage(k);
    if (k > 0) scale = std::max(scale, st.q.template lpNorm<Eigen::Infinity>());
    if (st.ng > 0) scale = std::max(scale, st.zl.head(st.ng).template lpNorm<Eigen::Infinity>());
    if (k < N_) {
      scale = std::max(scale, st.r.template lpNorm<Eigen::Infinity>());
      const Input ru = st.r + st.B.transpose() * qp_sol_.pi[k] - qp_sol_.lam_lbu[k] + qp_sol_.lam_ubu[k];
      rs = std::max(rs, ru.template lpNorm<Eigen::Infinity>());
      re = std::max(re, st.b.template lpNorm<Eigen::Infinity>());
      ri = std::max({ri, st.lbu.maxCoeff(), -st.ubu.minCoeff(), 0.0});
      rc = std::max({rc, qp_sol_.lam_lbu[k].cwiseProduct(-st.lbu).template lpNorm<Eigen::Infinity>(),
                     qp_sol_.lam_ubu[k].cwiseProduct(st.ubu).template lpNorm<Eigen::Infinity>()});
    }
    if (k == 0) continue;
    mpc::ErrorState rx = st.q - qp_sol_.pi[k - 1];
    if (k < N_) rx.noalias() += st.A.transpose() * qp_sol_.pi[k];
    for (int i = 0; i < st.ng; ++i) {
      const double lg = qp_sol_.lam_g[k](i), ls = qp_sol_.lam_s[k](i);
      rx += lg * st.C.row(i).transpose();
      const double slack = std::max(0.0, -st.d(i));
      rs = std::max(rs, std::abs(st.zl(i) + st.Zl(i) * slack - lg - ls));
      rc = std::max({rc, lg * (st.d(i) + slack), ls * slack});
    }
    rs = std::max(rs, rx.template lpNorm<Eigen::Infinity>());
  }
  s->res_stat = rs;
  s->res_eq = re;
  s->res_ineq = ri;
  s->res_comp = rc;
  return scale;
}

template <class Residual>
void Mpc<Residual>::storeMultipliers() {
  if (!(options_.max_speed > 0.0 && std::isfinite(options_.max_speed))) return;
  for (int k = 1; k <= N_; ++k) lam_speed_[k] = qp_sol_.lam_g[k](poly_n_[k]);
}

template <class Residual>
void Mpc<Residual>::writeSolution(Status status, const char* message, bool fallback) {
  sol_.status = status;
  sol_.message.assign(message);
  sol_.fallback = fallback;
  for (int k = 0; k <= N_; ++k) sol_.x[k] = X_[k];
  for (int k = 0; k < N_; ++k) sol_.u[k] = U_[k];
  sol_.u0 = U_[0];
  sol_.slack_sum = 0.0;
  sol_.slack_max = 0.0;
  if (has_reference_) {
    for (int k = 1; k <= N_; ++k) softPenalty(k, X_[k], &sol_.slack_sum, &sol_.slack_max);
    sol_.cost = objective(X_, U_);
  }
}

template <class Residual>
void Mpc<Residual>::shift() {
  const State last = predict(X_[N_], U_[N_ - 1]);
  for (int k = 0; k < N_; ++k) X_[k] = X_[k + 1];
  X_[N_] = last;
  for (int k = 0; k + 1 < N_; ++k) U_[k] = U_[k + 1];
  for (int k = 0; k < N_; ++k) lam_speed_[k] = lam_speed_[k + 1];
  if (options_.qp_warm_start && qp_warm_) {
    for (int k = 0; k + 1 < N_; ++k) {
      qp_sol_.pi[k] = qp_sol_.pi[k + 1];
      qp_sol_.lam_lbu[k] = qp_sol_.lam_lbu[k + 1];
      qp_sol_.lam_ubu[k] = qp_sol_.lam_ubu[k + 1];
    }
    for (int k = 1; k < N_; ++k) {
      qp_sol_.s[k] = qp_sol_.s[k + 1];
      qp_sol_.lam_g[k] = qp_sol_.lam_g[k + 1];
      qp_sol_.lam_s[k] = qp_sol_.lam_s[k + 1];
    }
  }
  if (!X_[N_].allFinite()) initialised_ = false;
  prepared_ = false;
}

template <class Residual>
bool Mpc<Residual>::checkState(const State& x0, State* normalised) const {
  if (!x0.allFinite()) return false;
  const double n = x0.template segment<4>(StateIndex::kQ).norm();
  if (std::abs(n - 1.0) > 1e-3) return false;
  *normalised = x0;
  normalised->template segment<4>(StateIndex::kQ) /= n;
  return true;
}

template <class Residual>
const MpcSolution& Mpc<Residual>::fail(Status status, const char* message) {
  // The fallback plan is the iterate, which is the previous plan shifted by one
  // interval (or the reference, if there was none).
  if (!initialised_ && has_reference_) initialiseFromReference();
  writeSolution(status, message, true);
  qp_warm_ = false;
  if (initialised_) shift();
  if (reinit_pending_) {
    initialised_ = false;  // the next call starts from the reference
    reinit_pending_ = false;
  }
  return sol_;
}

template <class Residual>
Check Mpc<Residual>::preparation(const Vec3& e_f) {
  Stopwatch watch;
  if (!e_f.allFinite()) return Error(Status::kInvalidArgument, "Mpc::preparation: e_f is not finite");
  if (!has_reference_) return Error(Status::kInvalidArgument, "Mpc::preparation: no reference set");
  if (!initialised_) initialiseFromReference();
  const bool finite = linearise(e_f);
  sol_.preparation_time_s = watch.seconds();
  if (!finite) {
    reinit_pending_ = true;
    return Error(Status::kNumericalError, "Mpc::preparation: non-finite linearisation");
  }
  return ok();
}

template <class Residual>
const MpcSolution& Mpc<Residual>::feedback(const State& x0_in) {
  Stopwatch watch;
  sol_.sqp_iterations = 0;
  sol_.qp_iterations = 0;
  State x0;
  if (!checkState(x0_in, &x0))
    return fail(Status::kInvalidArgument, "Mpc::feedback: state not finite or quaternion not unit");
  if (!prepared_) return fail(Status::kInvalidArgument, "Mpc::feedback: call preparation() first");
  qp_.x0 = mpc::boxMinus(x0, X_[0]);
  RiccatiIpmOptions qo = options_.qp;
  qo.warm_start = options_.qp_warm_start && qp_warm_;
  if (qo.warm_start)
    for (int k = 0; k < N_; ++k) qp_sol_.u[k].setZero();  // The plan already holds the last step.
  if (options_.time_budget_s > 0.0)
    qo.time_budget_s = std::max(1e-9, options_.time_budget_s - sol_.preparation_time_s);
  ipm_.setOptions(qo);
  const OcpQpResult qr = ipm_.solve(qp_, &qp_sol_, &qp_ws_);
  sol_.sqp_iterations = 1;
  sol_.qp_iterations = qr.iterations;
  sol_.res_stat = qr.res_stat;
  sol_.res_eq = qr.res_eq;
  sol_.res_ineq = qr.res_ineq;
  sol_.res_comp = qr.res_comp;
  const bool usable = qr.status == Status::kOk || qr.status == Status::kMaxIterations || qr.status == Status::kTimeout;
  if (!usable || !applyStep(1.0, &X_trial_, &U_trial_)) {
    sol_.feedback_time_s = watch.seconds();
    const MpcSolution& s = fail(usable ? Status::kNumericalError : qr.status, usable ? "Mpc: non-finite QP step" : qr.message);
    sol_.time_s = sol_.preparation_time_s + sol_.feedback_time_s;
    return s;
  }
  std::swap(X_, X_trial_);
  std::swap(U_, U_trial_);
  storeMultipliers();
  writeSolution(qr.status, qr.status == Status::kOk ? "" : qr.message, false);
  qp_warm_ = true;
  shift();
  sol_.feedback_time_s = watch.seconds();
  sol_.time_s = sol_.preparation_time_s + sol_.feedback_time_s;
  return sol_;
}

template <class Residual>
const MpcSolution& Mpc<Residual>::step(const State& x0_in, const Vec3& e_f) {
  State x0;
  sol_.preparation_time_s = 0.0;
  sol_.feedback_time_s = 0.0;
  if (!checkState(x0_in, &x0))
    return fail(Status::kInvalidArgument, "Mpc::step: state not finite or quaternion not unit");
  if (!has_reference_) return fail(Status::kInvalidArgument, "Mpc::step: no reference set");
  if (!e_f.allFinite()) return fail(Status::kInvalidArgument, "Mpc::step: e_f is not finite");
  if (!initialised_) initialiseFromReference();
  const State x0_prev = X_[0];
  X_[0] = x0;
  if (Check c = preparation(e_f); !c) {
    X_[0] = x0_prev;  // the fallback is the previous plan
    return fail(c.status(), "Mpc::step: non-finite linearisation");
  }
  return feedback(x0);
}

template <class Residual>
const MpcSolution& Mpc<Residual>::solve(const State& x0_in, const Vec3& e_f) {
  Stopwatch watch;
  const Deadline deadline(options_.time_budget_s);
  State x0;
  sol_.preparation_time_s = sol_.feedback_time_s = 0.0;
  sol_.sqp_iterations = sol_.qp_iterations = 0;
  if (!checkState(x0_in, &x0)) return fail(Status::kInvalidArgument, "Mpc::solve: state not finite or quaternion not unit");
  if (!has_reference_) return fail(Status::kInvalidArgument, "Mpc::solve: no reference set");
  if (!e_f.allFinite()) return fail(Status::kInvalidArgument, "Mpc::solve: e_f is not finite");
  if (!initialised_) initialiseFromReference();
  const State x0_prev = X_[0];
  X_[0] = x0;
  qp_warm_ = false;
  // The QPs must be solved more accurately than the SQP tolerances.
  RiccatiIpmOptions qo = options_.qp;
  qo.warm_start = false;
  qo.tol_stat = std::min(qo.tol_stat, 0.1 * options_.sqp_tol_stat);
  qo.tol_eq = std::min(qo.tol_eq, 0.1 * options_.sqp_tol_eq);
  qo.tol_ineq = std::min(qo.tol_ineq, 0.1 * options_.sqp_tol_ineq);
  qo.tol_comp = std::min(qo.tol_comp, 0.1 * options_.sqp_tol_comp);
  qo.max_iterations = std::max(qo.max_iterations, 100);
  ipm_.setOptions(qo);

  Status status = Status::kMaxIterations;
  const char* message = "Mpc::solve: SQP iteration limit reached";
  bool have_multipliers = false;
  for (int it = 0;; ++it) {
    Stopwatch prep;
    if (!linearise(e_f)) {
      status = Status::kNumericalError;
      message = "Mpc::solve: non-finite linearisation";
      break;
    }
    sol_.preparation_time_s += prep.seconds();
    if (have_multipliers) {
      const double scale = nlpResiduals(&sol_);
      if (sol_.res_stat <= options_.sqp_tol_stat * scale && sol_.res_eq <= options_.sqp_tol_eq &&
          sol_.res_ineq <= options_.sqp_tol_ineq && sol_.res_comp <= options_.sqp_tol_comp * scale) {
        status = Status::kOk;
        message = "";
        break;
      }
    }
    if (it >= options_.sqp_max_iterations) break;
    if (deadline.expired()) {
      status = Status::kTimeout;
      message = "Mpc::solve: time budget exhausted";
      break;
    }
    Stopwatch fb;
    qp_.x0.setZero();
    if (have_multipliers && !qo.warm_start) {
      // From the second SQP iteration on, the QP's multipliers of the previous
      // iteration start the interior-point method (its primal start is the zero step):
      // near convergence the active set barely changes, and this saves about a third
      // of the interior-point iterations.
      qo.warm_start = true;
      ipm_.setOptions(qo);
    }
    if (qo.warm_start) {
      for (int k = 0; k <= N_; ++k) qp_sol_.x[k].setZero();
      for (int k = 0; k < N_; ++k) qp_sol_.u[k].setZero();
    }
    if (options_.time_budget_s > 0.0) {
      qo.time_budget_s = std::max(1e-9, options_.time_budget_s - deadline.elapsed());
      ipm_.setOptions(qo);
    }
    const OcpQpResult qr = ipm_.solve(qp_, &qp_sol_, &qp_ws_);
    sol_.qp_iterations += qr.iterations;
    sol_.sqp_iterations = it + 1;
    if (qr.status != Status::kOk && qr.status != Status::kMaxIterations) {
      status = qr.status == Status::kTimeout ? Status::kTimeout : Status::kNumericalError;
      message = qr.message;
      sol_.feedback_time_s += fb.seconds();
      break;
    }
    have_multipliers = true;
    storeMultipliers();
    // L1 merit line search; nu must exceed the dynamics multipliers.
    double pi_max = 0.0;
    for (int k = 0; k < N_; ++k) pi_max = std::max(pi_max, qp_sol_.pi[k].template lpNorm<Eigen::Infinity>());
    nu_ = std::max(nu_, 1.5 * pi_max + 1e-6);
    const double phi0 = merit(X_, U_, nu_);
    double gaps = 0.0;
    for (int k = 0; k < N_; ++k) gaps += qp_.stage(k).b.template lpNorm<1>();
    double soft0 = 0.0;
    for (int k = 1; k <= N_; ++k) soft0 += softPenalty(k, X_[k], nullptr, nullptr);
    // Predicted decrease of the merit's model: penalties and gaps now, minus the QP's
    // objective (whose linearised gaps are zero).
    const double pred = std::max(0.0, soft0 + nu_ * gaps - qpObjective());
    double alpha = 1.0;
    bool accepted = false;
    for (; alpha >= options_.line_search_min_step; alpha *= 0.5) {
      if (!applyStep(alpha, &X_trial_, &U_trial_)) continue;
      // Armijo, relaxed by the rounding noise of the merit (near the solution the
      // predicted decrease falls below it).
      if (merit(X_trial_, U_trial_, nu_) <=
          phi0 - options_.line_search_armijo * alpha * pred + 1e-12 * std::abs(phi0)) {
        accepted = true;
        break;
      }
    }
    sol_.feedback_time_s += fb.seconds();
    if (!accepted) {
      status = Status::kNotConverged;
      message = "Mpc::solve: line search failed";
      break;
    }
    std::swap(X_, X_trial_);
    std::swap(U_, U_trial_);
  }
  if (status == Status::kNumericalError) {
    if (sol_.sqp_iterations == 0) X_[0] = x0_prev;  // nothing was solved: the previous plan
    reinit_pending_ = true;
    const MpcSolution& s = fail(status, message);
    sol_.time_s = watch.seconds();
    return s;
  }
  writeSolution(status, message, false);
  shift();
  sol_.time_s = watch.seconds();
  return sol_;
}

extern template class Mpc<NoResidual>;

}  // namespace kinojgm

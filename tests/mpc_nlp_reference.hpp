#pragma once
// Test and benchmark support: the MPC's nonlinear program written out independently of
// the Mpc class, in the plain 13-dimensional state (quaternion coefficients as
// variables), for finite-difference KKT checks and for Ipopt.
//
// Variables z = [u_0, x_1, u_1, x_2, ..., u_{N-1}, x_N, s_1, ..., s_N]; x_0 is fixed.
//   min  sum_k 1/2 |r(x_k)|^2_W + 1/2 w_u |u_k - u_h|^2 + sum (rho1 s + 1/2 rho2 s^2)
//   s.t. x_{k+1} - F(x_k, u_k) = 0, T_min <= u <= T_max, g_i(x_k) - s_i <= 0, s >= 0,
// with F the RK4 step of QuadrotorModel plus dt * mu(x) on the velocity.

#include <Eigen/Dense>
#include <cmath>
#include <functional>
#include <stdexcept>
#include <vector>

#include "kinojgm/model/quadrotor_model.hpp"
#include "kinojgm/mpc/mpc_options.hpp"
#include "kinojgm/mpc/mpc_reference.hpp"
#include "mpc_ipopt.hpp"

namespace kinojgm::testing {

using State13 = Eigen::Matrix<double, 13, 1>;

/// One MPC problem instance.
struct MpcNlpProblem {
  MpcOptions options;
  QuadrotorParams params;
  State13 x0{State13::Zero()};
  Vec3 e_f{Vec3::Zero()};
  std::vector<MpcReferencePoint> reference;          // N + 1
  std::vector<Eigen::Matrix<double, -1, 3>> poly_A;  // N + 1 (index 0 unused), may be empty
  std::vector<Eigen::VectorXd> poly_b;
  /// Optional residual: mean(x) and its 3 x 13 Jacobian.
  std::function<Vec3(const State13&, Eigen::Matrix<double, 3, 13>*)> residual;

  int N() const { return options.horizon; }
  int numSoft(int k) const {
    if (k < 1) return 0;
    const int np = k < static_cast<int>(poly_A.size()) ? static_cast<int>(poly_A[k].rows()) : 0;
    return np + (options.max_speed > 0.0 ? 1 : 0) + (options.max_tilt > 0.0 ? 4 : 0) +
           (options.max_tilt_rate > 0.0 ? 4 : 0);
  }
  /// L1 penalty of soft row i of stage k (the tilt and rate rows, last, have their own).
  double l1Penalty(int k, int i) const {
    const int attitude_rows = (options.max_tilt > 0.0 ? 4 : 0) + (options.max_tilt_rate > 0.0 ? 4 : 0);
    return i >= numSoft(k) - attitude_rows ? options.attitude_l1_penalty : options.soft_l1_penalty;
  }
};

/// The attitude error 2 sgn(w_e) vec(q_ref^-1 q), computed with Eigen's quaternions, and
/// its Jacobian with respect to the four coefficients (w, x, y, z) of q.
inline Vec3 attitudeErrorCoeffs(const Eigen::Vector4d& q, const Quat& q_ref, Eigen::Matrix<double, 3, 4>* J) {
  const Quat qq(q(0), q(1), q(2), q(3));
  const Quat qe = q_ref.conjugate() * qq;
  const double sgn = qe.w() < 0.0 ? -1.0 : 1.0;
  if (J) {
    // qe is linear in q: qe = L(conj(q_ref)) q; take its vector rows.
    const Quat c = q_ref.conjugate();
    Eigen::Matrix4d L;
    L << c.w(), -c.x(), -c.y(), -c.z(),  //
        c.x(), c.w(), -c.z(), c.y(),     //
        c.y(), c.z(), c.w(), -c.x(),     //
        c.z(), -c.y(), c.x(), c.w();
    *J = 2.0 * sgn * L.bottomRows<3>();
  }
  return 2.0 * sgn * qe.vec();
}

/// Index helpers for z.
struct NlpLayout {
  int N, n_ux, n;
  std::vector<int> s_off, ng;
  explicit NlpLayout(const MpcNlpProblem& p) : N(p.N()), n_ux(p.N() * 17), s_off(p.N() + 1, 0), ng(p.N() + 1, 0) {
    int off = n_ux;
    for (int k = 1; k <= N; ++k) {
      s_off[k] = off;
      ng[k] = p.numSoft(k);
      off += ng[k];
    }
    n = off;
  }
  int ui(int k) const { return 17 * k; }
  int xi(int k) const { return 17 * (k - 1) + 4; }
};

/// Evaluates the pieces of the NLP.
class MpcNlp {
 public:
  explicit MpcNlp(const MpcNlpProblem& p) : p_(p), model_(p.params), layout_(p) {}
  const NlpLayout& layout() const { return layout_; }
  const MpcNlpProblem& problem() const { return p_; }

  State13 x(const double* z, int k) const {
    return k == 0 ? p_.x0 : State13(Eigen::Map<const State13>(z + layout_.xi(k)));
  }
  Eigen::Vector4d u(const double* z, int k) const { return Eigen::Map<const Eigen::Vector4d>(z + layout_.ui(k)); }

  /// F(x, u) and optionally its Jacobians.
  State13 shoot(const State13& x, const Eigen::Vector4d& u, Eigen::Matrix<double, 13, 13>* Jx,
                Eigen::Matrix<double, 13, 4>* Ju) const {
    Eigen::Matrix<double, 13, 13> jx;
    Eigen::Matrix<double, 13, 4> ju;
    State13 F = model_.rk4Step(x, u, p_.e_f, p_.options.dt, &jx, &ju, nullptr);
    if (p_.residual) {
      Eigen::Matrix<double, 3, 13> Jm;
      F.segment<3>(3) += p_.options.dt * p_.residual(x, &Jm);
      jx.middleRows<3>(3) += p_.options.dt * Jm;
    }
    if (Jx) *Jx = jx;
    if (Ju) *Ju = ju;
    return F;
  }

  /// Tracking residual r (12) of stage k with weights sqrt(W), and its Jacobian wrt x (13).
  void residual(int k, const State13& x, Eigen::Matrix<double, 12, 1>* r, Eigen::Matrix<double, 12, 13>* J) const {
    const MpcWeights& W = k < p_.N() ? p_.options.stage_weights : p_.options.terminal_weights;
    const MpcReferencePoint& ref = p_.reference[k];
    Eigen::Matrix<double, 12, 1> sw;
    sw << W.position.cwiseSqrt(), W.velocity.cwiseSqrt(), W.attitude.cwiseSqrt(), W.body_rate.cwiseSqrt();
    Eigen::Matrix<double, 3, 4> Jq;
    Eigen::Matrix<double, 12, 1> e;
    e << x.segment<3>(0) - ref.p, x.segment<3>(3) - ref.v,
        attitudeErrorCoeffs(x.segment<4>(6), ref.q.normalized(), &Jq), x.segment<3>(10) - ref.w;
    *r = sw.cwiseProduct(e);
    if (J) {
      J->setZero();
      J->block<6, 6>(0, 0).setIdentity();
      J->block<3, 4>(6, 6) = Jq;
      J->block<3, 3>(9, 10).setIdentity();
      *J = sw.asDiagonal() * (*J);
    }
  }

  /// Soft-row values g_i(x_k) (the rows are g - s <= 0).
  Eigen::VectorXd softValues(int k, const State13& x) const {
    Eigen::VectorXd g(layout_.ng[k]);
    int i = 0;
    if (k < static_cast<int>(p_.poly_A.size()))
      for (; i < p_.poly_A[k].rows(); ++i) g(i) = p_.poly_A[k].row(i).dot(x.segment<3>(0)) - p_.poly_b[k](i);
    if (p_.options.max_speed > 0.0) g(i++) = x.segment<3>(3).norm() - p_.options.max_speed;
    if (p_.options.max_tilt > 0.0) {
      // The tilt row from Eigen's rotation matrix (independent of the Mpc's closed form).
      const Quat q(x(6), x(7), x(8), x(9));
      const Vec3 b = q.normalized().toRotationMatrix().col(2);
      const double edge = std::tan(0.5 * p_.options.max_tilt) * (1.0 + b.z());
      for (const double v : {b.x(), -b.x(), b.y(), -b.y()}) g(i++) = v - edge;
    }
    if (p_.options.max_tilt_rate > 0.0)
      for (int a = 0; a < 2; ++a)
        for (const double sgn : {1.0, -1.0}) g(i++) = sgn * x(10 + a) - p_.options.max_tilt_rate;
    return g;
  }

  double objective(const double* z) const {
    double f = 0.0;
    const double wu = p_.options.input_weight;
    const Eigen::Vector4d uh = Eigen::Vector4d::Constant(p_.params.hoverThrust());
    for (int k = 0; k <= p_.N(); ++k) {
      Eigen::Matrix<double, 12, 1> r;
      residual(k, x(z, k), &r, nullptr);
      f += 0.5 * r.squaredNorm();
      if (k < p_.N()) f += 0.5 * wu * (u(z, k) - uh).squaredNorm();
      for (int i = 0; i < layout_.ng[k]; ++i) {
        const double s = z[layout_.s_off[k] + i];
        f += p_.l1Penalty(k, i) * s + 0.5 * p_.options.soft_l2_penalty * s * s;
      }
    }
    return f;
  }

 private:
  MpcNlpProblem p_;
  QuadrotorModel<double> model_;
  NlpLayout layout_;
};

#ifdef KINOJGM_HAVE_IPOPT
/// The NLP for Ipopt: exact first derivatives; the Hessian is the Gauss-Newton
/// Hessian of the cost (the same curvature information the SQP uses) plus the exact
/// curvature of the speed rows; the dynamics' second derivatives are left out.
/// `z0` is the starting point (the SQP's: the reference and hover thrust). Polytope and
/// speed rows only: a problem with tilt or rate rows (MpcOptions::max_tilt, max_tilt_rate) is refused.
inline SparseNlp buildIpoptNlp(const MpcNlp& nlp, const std::vector<double>& z0) {
  const MpcNlpProblem& p = nlp.problem();
  if (p.options.max_tilt > 0.0 || p.options.max_tilt_rate > 0.0)
    throw std::invalid_argument("buildIpoptNlp: the tilt and rate rows are not modelled");
  const NlpLayout& L = nlp.layout();
  const int N = p.N();
  SparseNlp s;
  s.n = L.n;
  s.x0 = z0;
  s.x_l.assign(L.n, -1e20);
  s.x_u.assign(L.n, 1e20);
  for (int k = 0; k < N; ++k)
    for (int j = 0; j < 4; ++j) {
      s.x_l[L.ui(k) + j] = p.params.min_thrust;
      s.x_u[L.ui(k) + j] = p.params.max_thrust;
    }
  for (int k = 1; k <= N; ++k)
    for (int i = 0; i < L.ng[k]; ++i) s.x_l[L.s_off[k] + i] = 0.0;
  // Constraints: 13 N dynamics rows, then the soft rows.
  int m = 13 * N;
  std::vector<int> soft_row(N + 1, 0);
  for (int k = 1; k <= N; ++k) {
    soft_row[k] = m;
    m += L.ng[k];
  }
  s.m = m;
  s.g_l.assign(m, 0.0);
  s.g_u.assign(m, 0.0);
  for (int r = 13 * N; r < m; ++r) s.g_l[r] = -1e20;
  // Jacobian pattern, in the order jac() writes.
  for (int k = 0; k < N; ++k) {
    for (int i = 0; i < 13; ++i) {
      s.jac_row.push_back(13 * k + i);
      s.jac_col.push_back(L.xi(k + 1) + i);
    }
    for (int i = 0; i < 13; ++i)
      for (int j = 0; j < 4; ++j) {
        s.jac_row.push_back(13 * k + i);
        s.jac_col.push_back(L.ui(k) + j);
      }
    if (k > 0)
      for (int i = 0; i < 13; ++i)
        for (int j = 0; j < 13; ++j) {
          s.jac_row.push_back(13 * k + i);
          s.jac_col.push_back(L.xi(k) + j);
        }
  }
  const int np_total = static_cast<int>(p.poly_A.size());
  for (int k = 1; k <= N; ++k) {
    const int np = k < np_total ? static_cast<int>(p.poly_A[k].rows()) : 0;
    for (int i = 0; i < L.ng[k]; ++i) {
      const int off = i < np ? 0 : 3;  // polytope rows on p, the speed row on v
      for (int j = 0; j < 3; ++j) {
        s.jac_row.push_back(soft_row[k] + i);
        s.jac_col.push_back(L.xi(k) + off + j);
      }
      s.jac_row.push_back(soft_row[k] + i);
      s.jac_col.push_back(L.s_off[k] + i);
    }
  }
  // Hessian pattern (lower triangle): per x_k a 13 x 13 block, per u_k its diagonal,
  // per slack its diagonal.
  for (int k = 1; k <= N; ++k)
    for (int i = 0; i < 13; ++i)
      for (int j = 0; j <= i; ++j) {
        s.hess_row.push_back(L.xi(k) + i);
        s.hess_col.push_back(L.xi(k) + j);
      }
  for (int k = 0; k < N; ++k)
    for (int j = 0; j < 4; ++j) {
      s.hess_row.push_back(L.ui(k) + j);
      s.hess_col.push_back(L.ui(k) + j);
    }
  for (int k = 1; k <= N; ++k)
    for (int i = 0; i < L.ng[k]; ++i) {
      s.hess_row.push_back(L.s_off[k] + i);
      s.hess_col.push_back(L.s_off[k] + i);
    }

  s.f = [&nlp](const double* z) { return nlp.objective(z); };
  s.grad_f = [&nlp, N, L](const double* z, double* g) {
    const MpcNlpProblem& pp = nlp.problem();
    for (int i = 0; i < L.n; ++i) g[i] = 0.0;
    const Eigen::Vector4d uh = Eigen::Vector4d::Constant(pp.params.hoverThrust());
    for (int k = 0; k <= N; ++k) {
      if (k < N) Eigen::Map<Eigen::Vector4d>(g + L.ui(k)) = pp.options.input_weight * (nlp.u(z, k) - uh);
      if (k == 0) continue;
      Eigen::Matrix<double, 12, 1> r;
      Eigen::Matrix<double, 12, 13> J;
      nlp.residual(k, nlp.x(z, k), &r, &J);
      Eigen::Map<State13>(g + L.xi(k)) = J.transpose() * r;
      for (int i = 0; i < L.ng[k]; ++i)
        g[L.s_off[k] + i] = pp.options.soft_l1_penalty + pp.options.soft_l2_penalty * z[L.s_off[k] + i];
    }
  };
  s.g = [&nlp, N, L, soft_row](const double* z, double* g) {
    for (int k = 0; k < N; ++k)
      Eigen::Map<State13>(g + 13 * k) = nlp.x(z, k + 1) - nlp.shoot(nlp.x(z, k), nlp.u(z, k), nullptr, nullptr);
    for (int k = 1; k <= N; ++k) {
      const Eigen::VectorXd gv = nlp.softValues(k, nlp.x(z, k));
      for (int i = 0; i < L.ng[k]; ++i) g[soft_row[k] + i] = gv(i) - z[L.s_off[k] + i];
    }
  };
  s.jac = [&nlp, N, L](const double* z, double* v) {
    const MpcNlpProblem& pp = nlp.problem();
    int e = 0;
    for (int k = 0; k < N; ++k) {
      Eigen::Matrix<double, 13, 13> Jx;
      Eigen::Matrix<double, 13, 4> Ju;
      nlp.shoot(nlp.x(z, k), nlp.u(z, k), &Jx, &Ju);
      for (int i = 0; i < 13; ++i) v[e++] = 1.0;
      for (int i = 0; i < 13; ++i)
        for (int j = 0; j < 4; ++j) v[e++] = -Ju(i, j);
      if (k > 0)
        for (int i = 0; i < 13; ++i)
          for (int j = 0; j < 13; ++j) v[e++] = -Jx(i, j);
    }
    const int npt = static_cast<int>(pp.poly_A.size());
    for (int k = 1; k <= N; ++k) {
      const int np = k < npt ? static_cast<int>(pp.poly_A[k].rows()) : 0;
      const State13 xk = nlp.x(z, k);
      for (int i = 0; i < L.ng[k]; ++i) {
        Vec3 grad;
        if (i < np) {
          grad = pp.poly_A[k].row(i).transpose();
        } else {
          const double n = xk.segment<3>(3).norm();
          grad = n > 1e-12 ? Vec3(xk.segment<3>(3) / n) : Vec3::Zero();
        }
        for (int j = 0; j < 3; ++j) v[e++] = grad(j);
        v[e++] = -1.0;
      }
    }
  };
  s.hess = [&nlp, N, L, soft_row](const double* z, double of, const double* lambda, double* v) {
    const MpcNlpProblem& pp = nlp.problem();
    int e = 0;
    const int npt = static_cast<int>(pp.poly_A.size());
    for (int k = 1; k <= N; ++k) {
      Eigen::Matrix<double, 12, 1> r;
      Eigen::Matrix<double, 12, 13> J;
      const State13 xk = nlp.x(z, k);
      nlp.residual(k, xk, &r, &J);
      Eigen::Matrix<double, 13, 13> H = of * J.transpose() * J;
      const int np = k < npt ? static_cast<int>(pp.poly_A[k].rows()) : 0;
      if (pp.options.max_speed > 0.0) {
        const double lam = lambda[soft_row[k] + np];
        const Vec3 vk = xk.segment<3>(3);
        const double n = vk.norm();
        if (n > 1e-12) H.block<3, 3>(3, 3) += lam * (Mat3::Identity() - vk * vk.transpose() / (n * n)) / n;
      }
      for (int i = 0; i < 13; ++i)
        for (int j = 0; j <= i; ++j) v[e++] = H(i, j);
    }
    for (int k = 0; k < N; ++k)
      for (int j = 0; j < 4; ++j) v[e++] = of * pp.options.input_weight;
    for (int k = 1; k <= N; ++k)
      for (int i = 0; i < L.ng[k]; ++i) v[e++] = of * pp.options.soft_l2_penalty;
  };
  return s;
}
#endif

/// The SQP's starting point in z: states from the reference, hover thrust, slacks at
/// max(0, g).
inline std::vector<double> referenceStart(const MpcNlp& nlp) {
  const MpcNlpProblem& p = nlp.problem();
  const NlpLayout& L = nlp.layout();
  std::vector<double> z(L.n, 0.0);
  for (int k = 0; k < p.N(); ++k)
    for (int j = 0; j < 4; ++j) z[L.ui(k) + j] = p.params.hoverThrust();
  for (int k = 1; k <= p.N(); ++k) {
    const MpcReferencePoint& r = p.reference[k];
    State13 x;
    const Quat q = r.q.normalized();
    x << r.p, r.v, q.w(), q.x(), q.y(), q.z(), r.w;
    Eigen::Map<State13>(z.data() + L.xi(k)) = x;
    const Eigen::VectorXd g = nlp.softValues(k, x);
    for (int i = 0; i < L.ng[k]; ++i) z[L.s_off[k] + i] = std::max(0.0, g(i));
  }
  return z;
}

}  // namespace kinojgm::testing

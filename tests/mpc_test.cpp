// Tests of the multiple-shooting MPC: error-state algebra, exactness of the
// linearisation, KKT conditions of full SQP solutions (finite differences and Ipopt),
// closed loop on sim/Plant, status handling and recovery.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <utility>
#include <vector>

#include "kinojgm/core/random.hpp"
#include "kinojgm/gp/residual_model.hpp"
#include "kinojgm/mpc.hpp"
#include "kinojgm/sim.hpp"
#include "mpc_alloc_counter.hpp"
#include "mpc_ipopt.hpp"
#include "mpc_nlp_reference.hpp"

namespace kinojgm {

namespace testing {
/// A known residual with an exact Jacobian: world-frame linear drag mu(x) = -D v.
struct LinearDragResidual {
  Vec3 d{0.3, 0.3, 0.1};  // [1/s]
  Vec3 mean(const Eigen::Matrix<double, 13, 1>& x, Eigen::Matrix<double, 3, 13>* J = nullptr) const {
    if (J) {
      J->setZero();
      J->block<3, 3>(0, 3) = -Mat3(d.asDiagonal());
    }
    return -d.cwiseProduct(x.segment<3>(3));
  }
};
}  // namespace testing
using testing::LinearDragResidual;

// Every member compiles, with and without a residual (STYLE.md rule 6), and with the
// GP module's ResidualModel (the GP-MPC).
template class Mpc<LinearDragResidual>;
template class Mpc<ResidualModel>;

namespace {

using State = Mpc<>::State;
using Input = Mpc<>::Input;
using mpc::ErrorState;
using mpc::FullState;
using testing::MpcNlp;
using testing::MpcNlpProblem;

// ---------------------------------------------------------------------------
// Helpers

/// Gerono lemniscate p(t) = (A sin wt, A/2 sin 2wt, h) with its derivatives; peak
/// speed A w sqrt(2) at the centre.
struct Lemniscate {
  double A{3.0}, w{0.7}, h{2.0};
  Vec3 c{Vec3::Zero()};
  void at(double t, Vec3* p, Vec3* v, Vec3* a, Vec3* j) const {
    const double s1 = std::sin(w * t), c1 = std::cos(w * t), s2 = std::sin(2 * w * t), c2 = std::cos(2 * w * t);
    *p = c + Vec3(A * s1, 0.5 * A * s2, h);
    *v = Vec3(A * w * c1, A * w * c2, 0.0);
    *a = Vec3(-A * w * w * s1, -2.0 * A * w * w * s2, 0.0);
    *j = Vec3(-A * w * w * w * c1, -4.0 * A * w * w * w * c2, 0.0);
  }
  Vec3 position(double t) const {
    Vec3 p, v, a, j;
    at(t, &p, &v, &a, &j);
    return p;
  }
  std::vector<MpcReferencePoint> window(double t0, int N, double dt, const Vec3& a_ext = Vec3::Zero()) const {
    std::vector<MpcReferencePoint> r(N + 1);
    for (int k = 0; k <= N; ++k) {
      Vec3 p, v, a, j;
      at(t0 + k * dt, &p, &v, &a, &j);
      r[k] = flatReferencePoint(p, v, a, j, 0.0, 0.0, a_ext);
    }
    return r;
  }
};

std::vector<MpcReferencePoint> hoverReference(int N, const Vec3& p) {
  std::vector<MpcReferencePoint> r(N + 1);
  for (auto& pt : r) pt.p = p;
  return r;
}

/// A prism of `sides` vertical faces of inradius `radius` about (cx, cy), between z_lo
/// and z_hi: sides + 2 faces.
void prism(int sides, double radius, double cx, double cy, double z_lo, double z_hi, Eigen::Matrix<double, -1, 3>* A,
           Eigen::VectorXd* b) {
  A->resize(sides + 2, 3);
  b->resize(sides + 2);
  for (int i = 0; i < sides; ++i) {
    const double th = 2.0 * kPi * i / sides;
    A->row(i) << std::cos(th), std::sin(th), 0.0;
    (*b)(i) = radius + std::cos(th) * cx + std::sin(th) * cy;
  }
  A->row(sides) << 0, 0, 1;
  (*b)(sides) = z_hi;
  A->row(sides + 1) << 0, 0, -1;
  (*b)(sides + 1) = -z_lo;
}

State perturbedState(const Vec3& p, const Vec3& v, const Vec3& rpy, const Vec3& w) {
  State x;
  const Quat q = Eigen::AngleAxisd(rpy.z(), Vec3::UnitZ()) * Eigen::AngleAxisd(rpy.y(), Vec3::UnitY()) *
                 Eigen::AngleAxisd(rpy.x(), Vec3::UnitX());
  x << p, v, q.w(), q.x(), q.y(), q.z(), w;
  return x;
}

// ---------------------------------------------------------------------------
// Error-state algebra

TEST(ErrorState, BoxMinusInvertsBoxPlusAndMatchesEigenQuaternions) {
  Rng rng(4);
  for (int t = 0; t < 50; ++t) {
    FullState x;
    x << rng.normalVec3(1.0), rng.normalVec3(1.0), Eigen::Vector4d(rng.normal(), rng.normal(), rng.normal(), rng.normal()).normalized(),
        rng.normalVec3(1.0);
    ErrorState d;
    for (int i = 0; i < 12; ++i) d(i) = rng.uniform(-1.0, 1.0);
    const FullState y = mpc::boxPlus(x, d);
    EXPECT_LT((mpc::boxMinus(y, x) - d).norm(), 1e-12);
    // The attitude part against Eigen: q_y = q_x * AngleAxis(|d|, d/|d|).
    const Vec3 th = d.segment<3>(6);
    const Quat qx(x(6), x(7), x(8), x(9));
    const Quat qy = qx * Quat(Eigen::AngleAxisd(th.norm(), th.normalized()));
    EXPECT_LT(std::abs(std::abs(qy.coeffs().dot(Eigen::Vector4d(y(7), y(8), y(9), y(6)))) - 1.0), 1e-12);
  }
}

TEST(ErrorState, RightJacobianInverseAndAttitudeErrorJacobianMatchFiniteDifferences) {
  Rng rng(8);
  for (int t = 0; t < 20; ++t) {
    const Vec3 phi = rng.normalVec3(0.8);
    const Mat3 Jri = mpc::so3RightJacobianInverse(phi);
    const Eigen::Vector4d q = mpc::so3Exp(phi);
    const Eigen::Vector4d qr = Eigen::Vector4d(rng.normal(), rng.normal(), rng.normal(), rng.normal()).normalized();
    Mat3 Je;
    mpc::attitudeError(q, qr, &Je);
    const double h = 1e-6;
    for (int i = 0; i < 3; ++i) {
      const Vec3 e = h * Vec3::Unit(i);
      const Vec3 fd = (mpc::so3Log(mpc::quatMul(q, mpc::so3Exp(e))) - mpc::so3Log(mpc::quatMul(q, mpc::so3Exp(-e)))) /
                      (2 * h);
      EXPECT_LT((fd - Jri.col(i)).norm(), 1e-7);
      const Vec3 fe = (mpc::attitudeError(mpc::quatMul(q, mpc::so3Exp(e)), qr) -
                       mpc::attitudeError(mpc::quatMul(q, mpc::so3Exp(-e)), qr)) /
                      (2 * h);
      EXPECT_LT((fe - Je.col(i)).norm(), 1e-7);
    }
  }
  // Small angles: the error vector is the rotation vector to second order.
  const Vec3 small(0.01, -0.02, 0.015);
  EXPECT_LT((mpc::attitudeError(mpc::so3Exp(small), mpc::so3Exp(Vec3::Zero())) - small).norm(), 1e-6);
}

TEST(FlatReference, HoverIsLevelAndTheThrustAxisFollowsTheAcceleration) {
  const MpcReferencePoint h = flatReferencePoint(Vec3(1, 2, 3), Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), 0.0, 0.0);
  EXPECT_LT(h.q.angularDistance(Quat::Identity()), 1e-12);
  const Vec3 a(2.0, -1.0, 0.5);
  const MpcReferencePoint r = flatReferencePoint(Vec3::Zero(), Vec3::Zero(), a, Vec3::Zero(), 0.3, 0.0);
  const Vec3 zb = r.q.toRotationMatrix().col(2);
  EXPECT_LT((zb - (a + Vec3(0, 0, kGravity)).normalized()).norm(), 1e-12);
  // Body rates from jerk: compare with the finite difference of the attitude.
  const Vec3 j(1.0, 0.5, -0.3);
  const double dt = 1e-6;
  const MpcReferencePoint r0 = flatReferencePoint(Vec3::Zero(), Vec3::Zero(), a, j, 0.3, 0.2);
  const MpcReferencePoint r1 = flatReferencePoint(Vec3::Zero(), Vec3::Zero(), a + dt * j, j, 0.3 + dt * 0.2, 0.2);
  const Eigen::AngleAxisd d(r0.q.conjugate() * r1.q);
  const Vec3 w_fd = d.angle() * d.axis() / dt;
  EXPECT_LT((w_fd.head<2>() - r0.w.head<2>()).norm(), 1e-5);
}

// ---------------------------------------------------------------------------
// Linearisation

template <class Residual>
void expectExactLinearisation(const Residual& residual, bool with_residual) {
  MpcOptions opt;
  opt.horizon = 6;
  opt.max_speed = 2.5;
  Mpc<Residual> mpc(opt, QuadrotorParams{}, residual);
  const Lemniscate lem;
  ASSERT_TRUE(mpc.setReference(lem.window(0.4, opt.horizon, opt.dt)));
  Eigen::Matrix<double, -1, 3> A;
  Eigen::VectorXd b;
  prism(10, 2.5, 0, 0, 1.0, 3.0, &A, &b);
  for (int k = 1; k <= opt.horizon; ++k) ASSERT_TRUE(mpc.setPolytope(k, A, b));
  const State x0 = perturbedState(Vec3(0.5, 0.2, 1.8), Vec3(1.0, 0.5, 0.1), Vec3(0.1, -0.05, 0.2), Vec3(0.2, 0.1, -0.1));
  const Vec3 e_f(0.3, -0.2, 0.1);
  // Two steps, so that the iterate is a real (shifted, gapped) plan, then prepare.
  mpc.step(x0, e_f);
  ASSERT_TRUE(mpc.preparation(e_f));
  const OcpQp<12, 4>& qp = mpc.qp();
  const std::vector<State>& X = mpc.solution().x;  // before the shift: not the iterate
  (void)X;
  // Reconstruct the iterate: the QP's linearisation points are x_k with b_k = F (-) x_{k+1}.
  // We check A, B, b by finite differences of the shooting function through the charts.
  MpcNlpProblem p;
  p.options = opt;
  p.e_f = e_f;
  if (with_residual)
    p.residual = [&residual](const testing::State13& x, Eigen::Matrix<double, 3, 13>* J) { return residual.mean(x, J); };
  testing::MpcNlp nlp([&] {
    p.reference = lem.window(0.4, opt.horizon, opt.dt);
    return p;
  }());
  // The iterate after the shift is the previous plan shifted: x_k = plan x_{k+1}.
  std::vector<FullState> xs(opt.horizon + 1);
  std::vector<Eigen::Vector4d> us(opt.horizon);
  for (int k = 0; k < opt.horizon; ++k) xs[k] = mpc.solution().x[k + 1];
  for (int k = 0; k + 1 < opt.horizon; ++k) us[k] = mpc.solution().u[k + 1];
  us[opt.horizon - 1] = mpc.solution().u[opt.horizon - 1];
  xs[opt.horizon] = nlp.shoot(xs[opt.horizon - 1], us[opt.horizon - 1], nullptr, nullptr);
  const double h = 1e-6;
  for (int k = 0; k < opt.horizon; ++k) {
    const auto& st = qp.stage(k);
    auto gap = [&](const ErrorState& dx, const Eigen::Vector4d& du) {
      return mpc::boxMinus(nlp.shoot(mpc::boxPlus(xs[k], dx), us[k] + du, nullptr, nullptr), xs[k + 1]);
    };
    EXPECT_LT((gap(ErrorState::Zero(), Eigen::Vector4d::Zero()) - st.b).norm(), 1e-12) << "stage " << k;
    for (int i = 0; i < 12; ++i) {
      const ErrorState e = h * ErrorState::Unit(i);
      const ErrorState fd = (gap(e, Eigen::Vector4d::Zero()) - gap(-e, Eigen::Vector4d::Zero())) / (2 * h);
      EXPECT_LT((fd - st.A.col(i)).lpNorm<Eigen::Infinity>(), 2e-7) << "stage " << k << " column " << i;
    }
    for (int j = 0; j < 4; ++j) {
      const Eigen::Vector4d e = h * Eigen::Vector4d::Unit(j);
      const ErrorState fd = (gap(ErrorState::Zero(), e) - gap(ErrorState::Zero(), -e)) / (2 * h);
      EXPECT_LT((fd - st.B.col(j)).lpNorm<Eigen::Infinity>(), 2e-7) << "stage " << k << " input " << j;
    }
    // The cost gradient q_k is the gradient of the tracking cost through the chart.
    if (k > 0) {
      auto stageCost = [&](const ErrorState& dx) {
        Eigen::Matrix<double, 12, 1> r;
        nlp.residual(k, mpc::boxPlus(xs[k], dx), &r, nullptr);
        return 0.5 * r.squaredNorm();
      };
      for (int i = 0; i < 12; ++i) {
        const ErrorState e = h * ErrorState::Unit(i);
        const double fd = (stageCost(e) - stageCost(-e)) / (2 * h);
        EXPECT_NEAR(fd, st.q(i), 1e-5 * std::max(1.0, std::abs(fd))) << "stage " << k << " entry " << i;
      }
      // Soft rows: the polytope faces on p, then the speed row on v.
      ASSERT_EQ(st.ng, 13);
      const Vec3 v = xs[k].segment<3>(3);
      EXPECT_NEAR(st.d(12), opt.max_speed - v.norm(), 1e-12);
      EXPECT_LT((st.C.row(12).segment<3>(3).transpose() - v.normalized()).norm(), 1e-12);
    }
  }
}

TEST(Mpc, LinearisationIsExactNominal) { expectExactLinearisation(NoResidual{}, false); }

TEST(Mpc, LinearisationIsExactWithAResidualAndItsJacobian) { expectExactLinearisation(LinearDragResidual{}, true); }

// ---------------------------------------------------------------------------
// Full SQP: KKT conditions

/// A problem with active input bounds, polytope faces and the speed bound: a start
/// 1.2 m off a 3 m/s lemniscate, inside a 10-sided prism narrower than the path.
struct ActiveProblem {
  MpcOptions opt;
  Lemniscate lem;
  std::vector<MpcReferencePoint> ref;
  Eigen::Matrix<double, -1, 3> A;
  Eigen::VectorXd b;
  State x0;
  Vec3 e_f{0.4, -0.3, 0.0};
  ActiveProblem() {
    opt.horizon = 20;
    opt.max_speed = 2.6;
    ref = lem.window(0.0, opt.horizon, opt.dt);
    prism(10, 2.2, 0.0, 0.0, 1.0, 3.0, &A, &b);
    x0 = perturbedState(Vec3(-0.5, -1.0, 1.6), Vec3(0.0, 0.5, 0.0), Vec3(0.1, 0.1, 0.3), Vec3::Zero());
  }
  template <class M>
  void configure(M* mpc) const {
    ASSERT_TRUE(mpc->setReference(ref));
    for (int k = 1; k <= opt.horizon; ++k) ASSERT_TRUE(mpc->setPolytope(k, A, b));
  }
  MpcNlpProblem nlpProblem() const {
    MpcNlpProblem p;
    p.options = opt;
    p.x0 = x0;
    p.e_f = e_f;
    p.reference = ref;
    p.poly_A.assign(opt.horizon + 1, A);
    p.poly_b.assign(opt.horizon + 1, b);
    return p;
  }
};

/// Solves P by full SQP and checks the solution against the NLP's KKT conditions,
/// evaluated independently (tests/mpc_nlp_reference.hpp) by finite differences.
/// Returns the number of active tilt and tilt-rate rows.
int expectKktByFiniteDifferences(ActiveProblem P) {
  // Tight tolerances (relative to the dual scale, here the L1 penalty 1e3): the checks
  // below are absolute.
  P.opt.sqp_tol_stat = 1e-9;
  P.opt.sqp_tol_comp = 1e-9;
  P.opt.sqp_max_iterations = 400;
  Mpc<> mpc(P.opt);
  P.configure(&mpc);
  const MpcSolution& sol = mpc.solve(P.x0, P.e_f);
  EXPECT_EQ(sol.status, Status::kOk) << sol.message;
  if (sol.status != Status::kOk) return 0;
  EXPECT_GT(sol.sqp_iterations, 2);
  const int N = P.opt.horizon;
  const MpcNlp nlp(P.nlpProblem());
  const auto& y = mpc.qpSolution();
  const QuadrotorParams par;
  // Primal feasibility: gaps, input bounds.
  for (int k = 0; k < N; ++k) {
    EXPECT_LT(mpc::boxMinus(nlp.shoot(sol.x[k], sol.u[k], nullptr, nullptr), sol.x[k + 1]).lpNorm<Eigen::Infinity>(),
              1e-8);
    EXPECT_GE(sol.u[k].minCoeff(), par.min_thrust - 1e-9);
    EXPECT_LE(sol.u[k].maxCoeff(), par.max_thrust + 1e-9);
  }
  EXPECT_LT((sol.x[0] - P.x0).norm(), 1e-12);
  // Dual feasibility, complementarity, and the constraint classes are really active.
  int active_u = 0, active_g = 0;
  double violated = 0.0;
  for (int k = 0; k < N; ++k) {
    EXPECT_GE(y.lam_lbu[k].minCoeff(), 0.0);
    EXPECT_GE(y.lam_ubu[k].minCoeff(), 0.0);
    for (int j = 0; j < 4; ++j) {
      EXPECT_LT(y.lam_lbu[k](j) * (sol.u[k](j) - par.min_thrust), 2e-6);
      EXPECT_LT(y.lam_ubu[k](j) * (par.max_thrust - sol.u[k](j)), 2e-6);
      active_u += y.lam_lbu[k](j) > 1e-3 || y.lam_ubu[k](j) > 1e-3;
    }
  }
  const double Zl = P.opt.soft_l2_penalty, zl0 = P.opt.soft_l1_penalty;
  int active_tilt = 0;
  for (int k = 1; k <= N; ++k) {
    const Eigen::VectorXd g = nlp.softValues(k, sol.x[k]);
    for (int i = 0; i < g.size(); ++i) {
      const double zl = nlp.problem().l1Penalty(k, i);
      const double s = std::max(0.0, g(i)), lg = y.lam_g[k](i), ls = y.lam_s[k](i);
      if (nlp.problem().l1Penalty(k, i) == P.opt.attitude_l1_penalty && P.opt.attitude_l1_penalty != zl0) active_tilt += lg > 1e-3;
      EXPECT_GE(lg, 0.0);
      EXPECT_GE(ls, 0.0);
      EXPECT_LT(lg * (s - g(i)), 2e-6);
      EXPECT_LT(ls * s, 2e-6);
      EXPECT_NEAR(zl + Zl * s - lg - ls, 0.0, 1e-5);  // stationarity in the slack
      active_g += lg > 1e-3;
      violated = std::max(violated, g(i));
    }
  }
  EXPECT_GT(active_u, 0);
  EXPECT_GT(active_g, 0);
  EXPECT_NEAR(sol.slack_max, std::max(0.0, violated), 1e-9);
  // Stationarity of the Lagrangian in the error-state charts, by central differences
  //   f + sum pi_k' (F(x_k, u_k) (-) x_{k+1}) + sum lam_g g(x) - lam_lb' u + lam_ub' u.
  auto localLagrangianX = [&](int k, const FullState& xk) {
    Eigen::Matrix<double, 12, 1> r;
    nlp.residual(k, xk, &r, nullptr);
    double L = 0.5 * r.squaredNorm();
    L += y.pi[k - 1].dot(mpc::boxMinus(nlp.shoot(sol.x[k - 1], sol.u[k - 1], nullptr, nullptr), xk));
    if (k < N) L += y.pi[k].dot(mpc::boxMinus(nlp.shoot(xk, sol.u[k], nullptr, nullptr), sol.x[k + 1]));
    const Eigen::VectorXd g = nlp.softValues(k, xk);
    for (int i = 0; i < g.size(); ++i) L += y.lam_g[k](i) * g(i);
    return L;
  };
  auto localLagrangianU = [&](int k, const Eigen::Vector4d& uk) {
    double L = 0.5 * P.opt.input_weight * (uk - Eigen::Vector4d::Constant(par.hoverThrust())).squaredNorm();
    L += y.pi[k].dot(mpc::boxMinus(nlp.shoot(sol.x[k], uk, nullptr, nullptr), sol.x[k + 1]));
    L += -y.lam_lbu[k].dot(uk) + y.lam_ubu[k].dot(uk);
    return L;
  };
  const double h = 1e-6;
  double worst = 0.0, scale = 0.0;
  for (int k = 1; k <= N; ++k) {
    for (int i = 0; i < 12; ++i) {
      const ErrorState e = h * ErrorState::Unit(i);
      const double d =
          (localLagrangianX(k, mpc::boxPlus(sol.x[k], e)) - localLagrangianX(k, mpc::boxPlus(sol.x[k], -e))) / (2 * h);
      worst = std::max(worst, std::abs(d));
    }
    scale = std::max(scale, y.pi[k - 1].lpNorm<Eigen::Infinity>());
  }
  for (int k = 0; k < N; ++k)
    for (int j = 0; j < 4; ++j) {
      const Eigen::Vector4d e = h * Eigen::Vector4d::Unit(j);
      const double d = (localLagrangianU(k, sol.u[k] + e) - localLagrangianU(k, sol.u[k] - e)) / (2 * h);
      worst = std::max(worst, std::abs(d));
    }
  EXPECT_LT(worst, 1e-4) << "multiplier scale " << scale;
  EXPECT_GT(scale, 1.0);  // the test is not vacuous
  // The reported cost is the NLP objective (computed independently here).
  std::vector<double> z(nlp.layout().n, 0.0);
  for (int k = 0; k < N; ++k) Eigen::Map<Eigen::Vector4d>(z.data() + nlp.layout().ui(k)) = sol.u[k];
  for (int k = 1; k <= N; ++k) {
    Eigen::Map<testing::State13>(z.data() + nlp.layout().xi(k)) = sol.x[k];
    const Eigen::VectorXd g = nlp.softValues(k, sol.x[k]);
    for (int i = 0; i < g.size(); ++i) z[nlp.layout().s_off[k] + i] = std::max(0.0, g(i));
  }
  EXPECT_NEAR(sol.cost, nlp.objective(z.data()), 1e-9 * sol.cost);
  return active_tilt;
}

TEST(Mpc, FullSqpSolutionSatisfiesTheNlpKktConditionsByFiniteDifferences) {
  EXPECT_EQ(expectKktByFiniteDifferences(ActiveProblem{}), 0);
}

TEST(Mpc, FullSqpSolutionWithActiveTiltAndRateBoundsSatisfiesTheKktConditionsByFiniteDifferences) {
  // The lemniscate's 2.9 m/s^2 and the tilted start ask for about 17 deg; 14 deg binds.
  // (The Gauss-Newton SQP converges linearly: at 10 deg it needs more than 3000
  // iterations; the real-time iteration does not iterate.)
  ActiveProblem P;
  P.opt.max_tilt = 14.0 * kPi / 180.0;
  P.opt.max_tilt_rate = 1.0;  // the tilted start's rates and the lemniscate's turn need more
  EXPECT_GT(expectKktByFiniteDifferences(P), 0);
}

TEST(Mpc, FullSqpReachesIpoptsCostOnTheSameNlp) {
#ifndef KINOJGM_HAVE_IPOPT
  GTEST_SKIP() << "Ipopt (coinor-libipopt-dev) not found at configure time: NLP reference skipped";
#else
  const ActiveProblem P;
  Mpc<> mpc(P.opt);
  P.configure(&mpc);
  const MpcSolution& sol = mpc.solve(P.x0, P.e_f);
  ASSERT_EQ(sol.status, Status::kOk) << sol.message;
  const MpcNlp nlp(P.nlpProblem());
  const testing::SparseNlp ip = testing::buildIpoptNlp(nlp, testing::referenceStart(nlp));
  const testing::IpoptOutcome ref = testing::solveWithIpopt(ip, 1e-9);
  ASSERT_TRUE(ref.ok()) << "Ipopt status " << ref.status;
  EXPECT_NEAR(sol.cost, ref.f, 1e-5 * std::abs(ref.f)) << "Ipopt iterations " << ref.iterations;
  // Same optimum, not just the same value.
  double dx = 0.0;
  for (int k = 1; k <= P.opt.horizon; ++k)
    dx = std::max(dx, (Eigen::Map<const testing::State13>(ref.x.data() + nlp.layout().xi(k)).segment<3>(0) -
                       sol.x[k].segment<3>(0))
                          .lpNorm<Eigen::Infinity>());
  EXPECT_LT(dx, 1e-4);
#endif
}

// ---------------------------------------------------------------------------
// Closed loop on sim/Plant at 20 Hz

/// Tracking statistics of a flight: |p - p_ref| sampled every control period after
/// `skip` seconds.
struct Flight {
  double rmse{0.0}, max_error{0.0};
  double max_outside{-INFINITY};  ///< Largest polytope violation, sampled at 200 Hz.
  int not_ok{0}, fallbacks{0}, steps{0};
  double mean_qp_iterations{0.0};
};

template <class M>
Flight fly(M* mpc, Plant* plant, const Lemniscate& lem, double duration, const Vec3& wind, double skip,
           const Eigen::Matrix<double, -1, 3>* A = nullptr, const Eigen::VectorXd* b = nullptr) {
  const double dt = mpc->options().dt;
  const int N = mpc->horizon();
  const double m = plant->params().quad.mass;
  Flight f;
  double se = 0.0;
  int n = 0;
  const int steps = static_cast<int>(std::round(duration / dt));
  for (int s = 0; s < steps; ++s) {
    const double t = s * dt;
    EXPECT_TRUE(mpc->setReference(lem.window(t, N, dt, wind)));
    const MpcSolution& sol = mpc->step(plant->state(), m * wind);
    f.not_ok += sol.status != Status::kOk;
    f.fallbacks += sol.fallback;
    f.mean_qp_iterations += sol.qp_iterations;
    for (int sub = 0; sub < 10; ++sub) {
      EXPECT_TRUE(plant->step(sol.u0, wind, dt / 10));
      if (A) f.max_outside = std::max(f.max_outside, (*A * plant->position() - *b).maxCoeff());
    }
    const double e = (plant->position() - lem.position(t + dt)).norm();
    if (t + dt >= skip) {
      se += e * e;
      ++n;
      f.max_error = std::max(f.max_error, e);
    }
  }
  f.steps = steps;
  f.mean_qp_iterations /= steps;
  f.rmse = std::sqrt(se / std::max(1, n));
  return f;
}

TEST(MpcClosedLoop, HoverHoldsPositionUnderAConstantWindGivenAsExternalForce) {
  const MpcOptions opt;
  Mpc<> mpc(opt);
  Plant plant;  // rotor drag, quadratic drag and motor lag the model lacks
  const Vec3 target(1.0, -2.0, 2.0);
  const Vec3 wind(0.0, 2.0, 0.0);  // the paper's Table II nominal force, as an acceleration
  ASSERT_TRUE(plant.reset(QuadrotorModel<>::hoverState(target)));
  Lemniscate still;  // A = 0: a point
  still.A = 0.0;
  still.c = target - Vec3(0, 0, still.h);
  const Flight f = fly(&mpc, &plant, still, 10.0, wind, 2.0);
  EXPECT_EQ(f.not_ok, 0);
  EXPECT_LT(f.max_error, 0.01);  // after 2 s: within 1 cm
  EXPECT_LT((plant.position() - target).norm(), 0.005);
  // The vehicle leans into the wind: its thrust axis cancels the wind force.
  const Vec3 zb = plant.attitude().toRotationMatrix().col(2);
  EXPECT_LT((zb - (Vec3(0, 0, kGravity) - wind).normalized()).norm(), 0.01);
  // And without the external force the same wind pushes it away: e_f matters.
  Mpc<> blind(opt);
  Plant plant2;
  ASSERT_TRUE(plant2.reset(QuadrotorModel<>::hoverState(target)));
  double worst = 0.0;
  for (int s = 0; s < 60; ++s) {
    ASSERT_TRUE(blind.setReference(still.window(s * opt.dt, opt.horizon, opt.dt)));
    const MpcSolution& sol = blind.step(plant2.state(), Vec3::Zero());
    ASSERT_TRUE(plant2.step(sol.u0, wind, opt.dt));
    worst = std::max(worst, (plant2.position() - target).norm());
  }
  EXPECT_GT(worst, 0.1);
}

TEST(MpcClosedLoop, LemniscateAtThreeMetresPerSecondIsTrackedWithinTheStatedRmse) {
  const MpcOptions opt;
  Mpc<> mpc(opt);
  Plant plant;
  const Lemniscate lem;  // A = 3 m, w = 0.7 rad/s: 2.97 m/s peak
  ASSERT_TRUE(plant.reset(QuadrotorModel<>::hoverState(lem.position(0.0))));
  const Flight f = fly(&mpc, &plant, lem, 2.0 * 2.0 * kPi / lem.w, Vec3::Zero(), 2.0);
  EXPECT_EQ(f.not_ok, 0);
  // Stated bound (docs and mpc.hpp): RMSE below 0.10 m at 3 m/s on the drag-afflicted
  // plant with the nominal model; measured 0.06 m.
  EXPECT_LT(f.rmse, 0.10) << "max " << f.max_error;
  EXPECT_LT(f.max_error, 0.2);
  std::printf("[ info ] nominal NMPC, lemniscate 3 m/s: RMSE %.4f m, max %.4f m, QP iterations %.1f\n", f.rmse,
              f.max_error, f.mean_qp_iterations);
}

TEST(MpcClosedLoop, DualWarmStartedRealTimeIterationTracksAsWellAsTheColdStartedOne) {
  MpcOptions opt;
  opt.qp_warm_start = true;  // QP multipliers shifted from the previous step
  Mpc<> warm(opt);
  Mpc<> cold{MpcOptions{}};
  const Lemniscate lem;
  Plant p1, p2;
  ASSERT_TRUE(p1.reset(QuadrotorModel<>::hoverState(lem.position(0.0))));
  ASSERT_TRUE(p2.reset(QuadrotorModel<>::hoverState(lem.position(0.0))));
  const double T = 2.0 * kPi / lem.w;
  const Flight fw = fly(&warm, &p1, lem, T, Vec3::Zero(), 2.0);
  const Flight fc = fly(&cold, &p2, lem, T, Vec3::Zero(), 2.0);
  EXPECT_EQ(fw.not_ok, 0);
  EXPECT_NEAR(fw.rmse, fc.rmse, 0.1 * fc.rmse);
}

TEST(MpcClosedLoop, ActivePolytopesKeepTheTruePlantInsideWithinTheStatedMargin) {
  // A 12-face corridor (10-sided prism of inradius 2.4 m) that a 2.5 m/s lemniscate
  // leaves by 0.6 m: the vehicle must ride along the faces instead.
  const MpcOptions opt;
  Lemniscate lem;
  lem.w = 0.6;
  Eigen::Matrix<double, -1, 3> A;
  Eigen::VectorXd b;
  prism(10, 2.4, 0.0, 0.0, 1.0, 3.0, &A, &b);
  auto flyCorridor = [&](const PlantParams& pp) {
    Mpc<> mpc(opt);
    for (int k = 1; k <= opt.horizon; ++k) EXPECT_TRUE(mpc.setPolytope(k, A, b));
    Plant plant(pp);
    EXPECT_TRUE(plant.reset(QuadrotorModel<>::hoverState(lem.position(0.0))));
    return fly(&mpc, &plant, lem, 2.0 * kPi / lem.w + 2.0, Vec3::Zero(), 0.0, &A, &b);
  };
  // Stated margins (checked at 200 Hz): 0.10 m on the default plant, whose 30 ms
  // motor lag the nominal model lacks (near a face the commanded braking arrives
  // late and no admissible thrust recovers in time, so the soft constraint yields);
  // 5 mm on a plant whose only mismatch is drag.
  const Flight f = flyCorridor(PlantParams{});
  EXPECT_EQ(f.fallbacks, 0);
  EXPECT_LT(f.max_outside, 0.10);
  EXPECT_GT(f.max_outside, -0.05);  // it does ride along the faces
  PlantParams no_lag;
  no_lag.motor_time_constant = 0.0;
  const Flight g = flyCorridor(no_lag);
  EXPECT_EQ(g.fallbacks, 0);
  EXPECT_LT(g.max_outside, 0.005);
  EXPECT_GT(g.max_outside, -0.05);
  std::printf("[ info ] polytope corridor: largest excursion outside %.4f m (no motor lag: %.4f m)\n",
              f.max_outside, g.max_outside);
}

/// Largest tilt [rad] of the true plant (sampled at 200 Hz) while the MPC flies a 3 m
/// sideways step from hover, and the final distance to the step's target.
std::pair<double, double> flySidewaysStep(const MpcOptions& opt, const PlantParams& pp) {
  Mpc<> mpc(opt);
  Plant plant(pp);
  const Vec3 start(0.0, 0.0, 2.0), target(3.0, 0.0, 2.0);
  EXPECT_TRUE(plant.reset(QuadrotorModel<>::hoverState(start)));
  EXPECT_TRUE(mpc.setReference(hoverReference(opt.horizon, target)));
  double max_tilt = 0.0;
  for (int s = 0; s < 100; ++s) {
    const MpcSolution& sol = mpc.step(plant.state(), Vec3::Zero());
    EXPECT_FALSE(sol.fallback) << sol.message;
    for (int sub = 0; sub < 10; ++sub) {
      EXPECT_TRUE(plant.step(sol.u0, Vec3::Zero(), opt.dt / 10));
      const Eigen::Vector4d q = plant.state().segment<4>(StateIndex::kQ);
      const double r33 = Quat(q(0), q(1), q(2), q(3)).normalized().toRotationMatrix()(2, 2);
      max_tilt = std::max(max_tilt, std::acos(std::clamp(r33, -1.0, 1.0)));
    }
  }
  return {max_tilt, (plant.state().segment<3>(StateIndex::kP) - target).norm()};
}

TEST(MpcClosedLoop, TiltAndTiltRateBoundsKeepAnAggressiveStepFromFlippingTheVehicle) {
  // A 3 m step in the reference from hover: with the default weights the unbounded
  // MPC turns the vehicle past 90 deg on the way. The bounds of the Pipeline's
  // default (34 deg about each world axis, 3 rad/s roll and pitch rate) keep it near
  // the bound: on a plant without motor lag (the model's) within 2 deg, on the
  // default plant, whose 30 ms motor lag the model lacks, within 15 deg.
  const double deg = kPi / 180.0;
  PlantParams no_lag;
  no_lag.motor_time_constant = 0.0;
  MpcOptions bounded;
  bounded.max_tilt = 0.6;
  bounded.max_tilt_rate = 3.0;
  const auto [free_tilt, free_miss] = flySidewaysStep(MpcOptions{}, PlantParams{});
  const auto [lag_tilt, lag_miss] = flySidewaysStep(bounded, PlantParams{});
  const auto [model_tilt, model_miss] = flySidewaysStep(bounded, no_lag);
  std::printf("[ info ] 3 m step: largest tilt %.1f deg unbounded, %.1f deg bounded (%.1f deg without motor lag)\n",
              free_tilt / deg, lag_tilt / deg, model_tilt / deg);
  EXPECT_GT(free_tilt, 90.0 * deg);
  EXPECT_LT(model_tilt, 0.6 + 2.0 * deg);
  EXPECT_LT(lag_tilt, 0.6 + 15.0 * deg);
  for (const double miss : {free_miss, lag_miss, model_miss}) EXPECT_LT(miss, 0.05);  // all get there
}

TEST(MpcOptions, InvalidTiltAndRateBoundsAreRefused) {
  for (double t : {-0.1, 0.5 * kPi, 4.0, std::nan(""), double{INFINITY}}) {
    MpcOptions o;
    o.max_tilt = t;
    EXPECT_EQ(o.validate().status(), Status::kInvalidArgument) << t;
  }
  for (double r : {-1.0, std::nan(""), double{INFINITY}}) {
    MpcOptions o;
    o.max_tilt_rate = r;
    EXPECT_EQ(o.validate().status(), Status::kInvalidArgument) << r;
  }
  MpcOptions o;
  o.attitude_l1_penalty = -1.0;
  EXPECT_EQ(o.validate().status(), Status::kInvalidArgument);
}

TEST(MpcClosedLoop, AKnownResidualModelCutsTheTrackingErrorOfTheDragPlant) {
  // The GP path with an analytic residual: on a plant whose only unmodelled effect is
  // linear drag, the drag-aware MPC tracks far better than the nominal one.
  PlantParams pp;
  pp.quadratic_drag.setZero();
  pp.motor_time_constant = 0.0;
  pp.linear_drag = Vec3(0.3, 0.3, 0.3);
  const Lemniscate lem;
  const MpcOptions opt;
  Mpc<> nominal(opt);
  LinearDragResidual drag;
  drag.d = pp.linear_drag;
  Mpc<LinearDragResidual> aware(opt, QuadrotorParams{}, drag);
  Plant p1(pp), p2(pp);
  ASSERT_TRUE(p1.reset(QuadrotorModel<>::hoverState(lem.position(0.0))));
  ASSERT_TRUE(p2.reset(QuadrotorModel<>::hoverState(lem.position(0.0))));
  const double T = 2.0 * kPi / lem.w;
  const Flight fn = fly(&nominal, &p1, lem, T, Vec3::Zero(), 2.0);
  const Flight fa = fly(&aware, &p2, lem, T, Vec3::Zero(), 2.0);
  EXPECT_EQ(fn.not_ok + fa.not_ok, 0);
  EXPECT_LT(fa.rmse, 0.5 * fn.rmse) << "nominal " << fn.rmse << " aware " << fa.rmse;
  std::printf("[ info ] linear-drag plant: nominal RMSE %.4f m, with the drag residual %.4f m\n", fn.rmse, fa.rmse);
}

// ---------------------------------------------------------------------------
// GP-MPC: the nominal NMPC against the MPC with gp/ResidualModel learnt on the plant

/// Logs the plant's transitions (x_k, u_k, e_f, x_{k+1}) while the nominal NMPC flies
/// a set of lemniscates of several sizes, speeds, headings and vertical motions, as
/// the paper collects its training data (velocities up to about 3 m/s on every
/// horizontal axis), then fits a ResidualModel (default options: body frame, velocity
/// inputs, rational-quadratic kernels, 20 inducing points per axis).
class GpMpcTest : public ::testing::Test {
 protected:
  struct Path {
    double A, w, heading, z_amp, z_w;
  };
  static void SetUpTestSuite() {
    const MpcOptions opt;
    const Path paths[] = {{2.0, 1.0, 0.0, 0.6, 1.3}, {2.6, 0.8, 0.7, 0.6, 1.7}, {3.2, 0.7, 1.4, 0.5, 2.1},
                          {3.6, 0.62, 2.1, 0.4, 1.1}};
    std::vector<Transition> data;
    for (const Path& pa : paths) {
      Mpc<> nmpc(opt);
      Plant plant;
      auto ref = [&](double t0) {
        std::vector<MpcReferencePoint> r(opt.horizon + 1);
        const Mat3 R = Eigen::AngleAxisd(pa.heading, Vec3::UnitZ()).toRotationMatrix();
        for (int k = 0; k <= opt.horizon; ++k) {
          const double t = t0 + k * opt.dt, w = pa.w, A = pa.A;
          const Vec3 p(A * std::sin(w * t), 0.5 * A * std::sin(2 * w * t), 2.0 + pa.z_amp * std::sin(pa.z_w * t));
          const Vec3 v(A * w * std::cos(w * t), A * w * std::cos(2 * w * t), pa.z_amp * pa.z_w * std::cos(pa.z_w * t));
          const Vec3 a(-A * w * w * std::sin(w * t), -2 * A * w * w * std::sin(2 * w * t),
                       -pa.z_amp * pa.z_w * pa.z_w * std::sin(pa.z_w * t));
          r[k] = flatReferencePoint(R * p, R * v, R * a, Vec3::Zero(), 0.0, 0.0);
        }
        return r;
      };
      const MpcReferencePoint r0 = ref(0.0)[0];
      State x0;
      x0 << r0.p, r0.v, r0.q.w(), r0.q.x(), r0.q.y(), r0.q.z(), r0.w;
      ASSERT_TRUE(plant.reset(x0));
      const int steps = static_cast<int>(2.0 * kPi / pa.w / opt.dt);
      for (int s = 0; s < steps; ++s) {
        ASSERT_TRUE(nmpc.setReference(ref(s * opt.dt)));
        const MpcSolution& sol = nmpc.step(plant.state(), Vec3::Zero());
        Transition tr;
        tr.x = plant.state();
        tr.u = sol.u0;
        tr.e_f.setZero();
        tr.dt = opt.dt;
        ASSERT_TRUE(plant.step(sol.u0, Vec3::Zero(), opt.dt));
        tr.x_next = plant.state();
        data.push_back(tr);
        max_speed_ = max_speed_.cwiseMax(plant.velocity().cwiseAbs());
      }
    }
    num_transitions_ = static_cast<int>(data.size());
    model_ = new ResidualModel();
    const ResidualFitReport rep = model_->fit(data);
    ASSERT_TRUE(rep.ok()) << rep.message;
  }
  static void TearDownTestSuite() {
    delete model_;
    model_ = nullptr;
  }
  static ResidualModel* model_;
  static Vec3 max_speed_;
  static int num_transitions_;
};
ResidualModel* GpMpcTest::model_ = nullptr;
Vec3 GpMpcTest::max_speed_ = Vec3::Zero();
int GpMpcTest::num_transitions_ = 0;

TEST_F(GpMpcTest, TrainingDataCoversThePapersVelocityRange) {
  ASSERT_NE(model_, nullptr);
  EXPECT_TRUE(model_->fitted());
  EXPECT_GT(num_transitions_, 500);
  EXPECT_GT(max_speed_.x(), 2.7);
  EXPECT_GT(max_speed_.y(), 2.7);
  EXPECT_LT(max_speed_.head<2>().maxCoeff(), 3.6);
  EXPECT_GT(max_speed_.z(), 0.5);
}

TEST_F(GpMpcTest, LinearisationIsExactWithTheResidualModel) {
  ASSERT_NE(model_, nullptr);
  expectExactLinearisation(*model_, true);
}

TEST_F(GpMpcTest, ResidualModelCutsTheLemniscateRmseOfTheNominalNmpcByTheStatedFactor) {
  ASSERT_NE(model_, nullptr);
  const MpcOptions opt;
  const Lemniscate lem;  // the 3 m/s lemniscate, not one of the training paths
  Mpc<> nmpc(opt);
  Mpc<ResidualModel> gpmpc(opt, QuadrotorParams{}, *model_);
  EXPECT_TRUE(gpmpc.residual().fitted());
  auto start = [&](Plant* plant) {
    const MpcReferencePoint r0 = lem.window(0.0, 0, opt.dt)[0];
    State x0;
    x0 << r0.p, r0.v, r0.q.w(), r0.q.x(), r0.q.y(), r0.q.z(), r0.w;
    EXPECT_TRUE(plant->reset(x0));
  };
  Plant p1, p2;  // the default, drag-afflicted plant (rotor and body drag, motor lag)
  start(&p1);
  start(&p2);
  const double T = 2.0 * 2.0 * kPi / lem.w;
  const Flight fn = fly(&nmpc, &p1, lem, T, Vec3::Zero(), 2.0);
  const Flight fg = fly(&gpmpc, &p2, lem, T, Vec3::Zero(), 2.0);
  EXPECT_EQ(fn.not_ok, 0);
  EXPECT_EQ(fg.not_ok, 0);
  // Stated factor (docs and report): GP-MPC at least 3x below the nominal NMPC's RMSE
  // on this lemniscate; measured 8.6x.
  EXPECT_LT(fg.rmse, fn.rmse / 3.0) << "nominal " << fn.rmse << " GP " << fg.rmse;
  EXPECT_LT(fg.max_error, fn.max_error);
  std::printf("[ info ] lemniscate 3 m/s on sim/Plant: NMPC RMSE %.4f m (max %.4f), GP-MPC RMSE %.4f m (max %.4f): "
              "%.1fx lower (GP trained on %d transitions, |v| up to %.2f %.2f %.2f m/s)\n",
              fn.rmse, fn.max_error, fg.rmse, fg.max_error, fn.rmse / fg.rmse, num_transitions_, max_speed_.x(),
              max_speed_.y(), max_speed_.z());
}

TEST_F(GpMpcTest, GpMpcRealTimeIterationDoesNotAllocate) {
  ASSERT_NE(model_, nullptr);
  const MpcOptions opt;
  Mpc<ResidualModel> mpc(opt, QuadrotorParams{}, *model_);
  const Lemniscate lem;
  Plant plant;
  ASSERT_TRUE(plant.reset(QuadrotorModel<>::hoverState(lem.position(0.0))));
  std::vector<std::vector<MpcReferencePoint>> refs;
  for (int s = 0; s < 10; ++s) refs.push_back(lem.window(s * opt.dt, opt.horizon, opt.dt));
  for (int s = 0; s < 10; ++s) {
    const testing::AllocationCounter counter;
    ASSERT_TRUE(mpc.setReference(refs[s]));
    const MpcSolution& sol = mpc.step(plant.state(), Vec3::Zero());
    if (s >= 1) {
      EXPECT_EQ(counter.count(), 0) << "step " << s;
    }
    ASSERT_EQ(sol.status, Status::kOk);
    ASSERT_TRUE(plant.step(sol.u0, Vec3::Zero(), opt.dt));
  }
}

// ---------------------------------------------------------------------------
// Status handling and recovery

TEST(Mpc, BadInputsGiveInvalidArgumentAndTheShiftedPlanAsFallback) {
  MpcOptions opt;
  Mpc<> mpc(opt);
  const State x0 = QuadrotorModel<>::hoverState(Vec3(0, 0, 2));
  // No reference yet.
  EXPECT_EQ(mpc.step(x0, Vec3::Zero()).status, Status::kInvalidArgument);
  EXPECT_EQ(mpc.preparation(Vec3::Zero()).status(), Status::kInvalidArgument);
  // A reference of the wrong length, or with a NaN.
  EXPECT_EQ(mpc.setReference(hoverReference(opt.horizon - 1, Vec3(0, 0, 2))).status(), Status::kInvalidArgument);
  auto ref = hoverReference(opt.horizon, Vec3(0, 0, 2));
  ref[3].p.x() = NAN;
  EXPECT_EQ(mpc.setReference(ref).status(), Status::kInvalidArgument);
  const Lemniscate lem;
  ASSERT_TRUE(mpc.setReference(lem.window(0.0, opt.horizon, opt.dt)));
  const MpcSolution good = mpc.step(QuadrotorModel<>::hoverState(lem.position(0.0)), Vec3::Zero());
  ASSERT_EQ(good.status, Status::kOk);
  // A NaN state, a non-unit quaternion, a NaN force: kInvalidArgument, and the plan
  // returned is the last one shifted by one interval.
  State bad = x0;
  bad(4) = NAN;
  const MpcSolution& s1 = mpc.step(bad, Vec3::Zero());
  EXPECT_EQ(s1.status, Status::kInvalidArgument);
  EXPECT_TRUE(s1.fallback);
  EXPECT_FALSE(s1.message.empty());
  EXPECT_LT((s1.u0 - good.u[1]).norm(), 1e-12);
  EXPECT_LT((s1.x[0] - good.x[1]).norm(), 1e-12);
  bad = x0;
  bad(6) = 2.0;
  EXPECT_EQ(mpc.step(bad, Vec3::Zero()).status, Status::kInvalidArgument);
  EXPECT_EQ(mpc.step(x0, Vec3(NAN, 0, 0)).status, Status::kInvalidArgument);
  EXPECT_EQ(mpc.solve(bad, Vec3::Zero()).status, Status::kInvalidArgument);
  // Polytopes: wrong stage, too many faces, mismatched sizes.
  const Eigen::Matrix<double, -1, 3> A = Eigen::Matrix<double, -1, 3>::Ones(4, 3);
  const Eigen::VectorXd b = Eigen::VectorXd::Ones(4);
  EXPECT_EQ(mpc.setPolytope(0, A, b).status(), Status::kInvalidArgument);
  EXPECT_EQ(mpc.setPolytope(opt.horizon + 1, A, b).status(), Status::kInvalidArgument);
  EXPECT_EQ(mpc.setPolytope(1, A, Eigen::VectorXd::Ones(3)).status(), Status::kInvalidArgument);
  EXPECT_EQ(mpc.setPolytope(1, Eigen::Matrix<double, -1, 3>::Ones(opt.max_polytope_faces + 1, 3),
                            Eigen::VectorXd::Ones(opt.max_polytope_faces + 1))
                .status(),
            Status::kInvalidArgument);
  // Options: invalid ones throw at construction and are refused at run time; the
  // buffer-sizing fields cannot change.
  MpcOptions o = opt;
  o.horizon = 0;
  EXPECT_THROW((Mpc<>{o}), std::invalid_argument);
  EXPECT_EQ(mpc.setOptions(o).status(), Status::kInvalidArgument);
  o = opt;
  o.horizon = 30;
  EXPECT_EQ(mpc.setOptions(o).status(), Status::kInvalidArgument);
  o = opt;
  o.input_weight = 0.0;
  EXPECT_EQ(o.validate().status(), Status::kInvalidArgument);
}

TEST(Mpc, AForcedQpFailureIsFollowedByAFullRecovery) {
  const MpcOptions opt;
  const Lemniscate lem;
  Mpc<> mpc(opt);
  Plant plant;
  ASSERT_TRUE(plant.reset(QuadrotorModel<>::hoverState(lem.position(0.0))));
  int s = 0;
  auto stepLoop = [&](Mpc<>* m, const State& x) -> const MpcSolution& {
    EXPECT_TRUE(m->setReference(lem.window(s * opt.dt, opt.horizon, opt.dt)));
    return m->step(x, Vec3::Zero());
  };
  for (; s < 20; ++s) ASSERT_TRUE(plant.step(stepLoop(&mpc, plant.state()).u0, Vec3::Zero(), opt.dt));
  // 1. The QP is cut off after one interior-point iteration: kMaxIterations, and the
  //    (interior, dynamically consistent) iterate is still applied.
  MpcOptions cut = opt;
  cut.qp.max_iterations = 1;
  ASSERT_TRUE(mpc.setOptions(cut));
  const MpcSolution& c = stepLoop(&mpc, plant.state());
  EXPECT_EQ(c.status, Status::kMaxIterations);
  EXPECT_FALSE(c.fallback);
  EXPECT_TRUE((c.u0.array() >= 0.0).all() && (c.u0.array() <= 6.0).all());
  ASSERT_TRUE(plant.step(c.u0, Vec3::Zero(), opt.dt));
  ++s;
  ASSERT_TRUE(mpc.setOptions(opt));
  // 2. A state whose linearisation overflows (body rates of 1e200 rad/s): the QP cannot
  //    be formed, kNumericalError, and the previous plan (shifted) is returned.
  State wild = plant.state();
  wild.segment<3>(10) << 1e200, 0.0, 1e200;
  const MpcSolution& f = stepLoop(&mpc, wild);
  EXPECT_EQ(f.status, Status::kNumericalError);
  EXPECT_TRUE(f.fallback);
  EXPECT_TRUE(f.u0.allFinite());
  ASSERT_TRUE(plant.step(f.u0, Vec3::Zero(), opt.dt));
  ++s;
  // 3. The next normal call recovers: kOk, and exactly what a fresh controller does.
  Mpc<> fresh(opt);
  const MpcSolution& r = stepLoop(&mpc, plant.state());
  const MpcSolution& rf = stepLoop(&fresh, plant.state());
  EXPECT_EQ(r.status, Status::kOk);
  EXPECT_FALSE(r.fallback);
  EXPECT_LT((r.u0 - rf.u0).norm(), 1e-12);
  // And the flight goes on normally.
  for (int i = 0; i < 40; ++i, ++s) {
    const MpcSolution& q = stepLoop(&mpc, plant.state());
    EXPECT_EQ(q.status, Status::kOk);
    ASSERT_TRUE(plant.step(q.u0, Vec3::Zero(), opt.dt));
  }
  EXPECT_LT((plant.position() - lem.position(s * opt.dt)).norm(), 0.15);
}

TEST(Mpc, PreparationThenFeedbackIsARealTimeIterationWithBothPhasesTimed) {
  const MpcOptions opt;
  const Lemniscate lem;
  Mpc<> mpc(opt);
  ASSERT_TRUE(mpc.setReference(lem.window(0.0, opt.horizon, opt.dt)));
  Plant plant;
  ASSERT_TRUE(plant.reset(QuadrotorModel<>::hoverState(lem.position(0.0))));
  // The feedback phase needs a prepared QP.
  EXPECT_EQ(mpc.feedback(plant.state()).status, Status::kInvalidArgument);
  EXPECT_EQ(mpc.preparation(Vec3(NAN, 0, 0)).status(), Status::kInvalidArgument);
  double se = 0.0;
  int n = 0;
  const int steps = static_cast<int>(2.0 * kPi / lem.w / opt.dt);
  for (int s = 0; s < steps; ++s) {
    ASSERT_TRUE(mpc.setReference(lem.window(s * opt.dt, opt.horizon, opt.dt)));
    ASSERT_TRUE(mpc.preparation(Vec3::Zero()));  // before the state is known
    const MpcSolution& sol = mpc.feedback(plant.state());
    ASSERT_EQ(sol.status, Status::kOk) << sol.message;
    EXPECT_GT(sol.preparation_time_s, 0.0);
    EXPECT_GT(sol.feedback_time_s, 0.0);
    EXPECT_NEAR(sol.time_s, sol.preparation_time_s + sol.feedback_time_s, 1e-12);
    EXPECT_EQ(sol.sqp_iterations, 1);
    EXPECT_GT(sol.qp_iterations, 0);
    EXPECT_LT((sol.x[0] - plant.state()).norm(), 1e-9);  // the plan starts at the measured state
    ASSERT_TRUE(plant.step(sol.u0, Vec3::Zero(), opt.dt));
    if (s * opt.dt >= 2.0) {
      se += (plant.position() - lem.position((s + 1) * opt.dt)).squaredNorm();
      ++n;
    }
  }
  // Linearising at the predicted rather than the measured first state costs little.
  EXPECT_LT(std::sqrt(se / n), 0.10);
}

TEST(Mpc, ATimeBudgetThatRunsOutGivesTimeoutAndAnApplicablePlan) {
  MpcOptions opt;
  opt.time_budget_s = 1e-7;
  Mpc<> mpc(opt);
  const Lemniscate lem;
  ASSERT_TRUE(mpc.setReference(lem.window(0.0, opt.horizon, opt.dt)));
  const State x0 = QuadrotorModel<>::hoverState(lem.position(0.0) + Vec3(0.3, 0.0, 0.0));
  const MpcSolution& s = mpc.solve(x0, Vec3::Zero());
  EXPECT_EQ(s.status, Status::kTimeout);
  EXPECT_FALSE(s.message.empty());
  EXPECT_TRUE(s.u0.allFinite());
  EXPECT_TRUE((s.u0.array() >= 0.0).all() && (s.u0.array() <= 6.0).all());
  const MpcSolution& r = mpc.step(x0, Vec3::Zero());
  EXPECT_EQ(r.status, Status::kTimeout);
  EXPECT_FALSE(r.fallback);  // an interrupted QP still gives bound-feasible inputs
  EXPECT_TRUE((r.u0.array() >= 0.0).all() && (r.u0.array() <= 6.0).all());
  // Lifting the budget, the next call is a normal one.
  opt.time_budget_s = 0.0;
  ASSERT_TRUE(mpc.setOptions(opt));
  EXPECT_EQ(mpc.step(x0, Vec3::Zero()).status, Status::kOk);
}

TEST(Mpc, RealTimeIterationAndFullSqpWithPolytopesDoNotAllocate) {
  MpcOptions opt;
  opt.max_speed = 3.0;
  Mpc<LinearDragResidual> mpc(opt);
  Eigen::Matrix<double, -1, 3> A;
  Eigen::VectorXd b;
  prism(10, 2.4, 0.0, 0.0, 1.0, 3.0, &A, &b);
  const Lemniscate lem;
  Plant plant;
  ASSERT_TRUE(plant.reset(QuadrotorModel<>::hoverState(lem.position(0.0))));
  std::vector<std::vector<MpcReferencePoint>> refs;
  for (int s = 0; s < 30; ++s) refs.push_back(lem.window(s * opt.dt, opt.horizon, opt.dt));
  for (int s = 0; s < 30; ++s) {
    const testing::AllocationCounter counter;
    for (int k = 1; k <= opt.horizon; ++k) ASSERT_TRUE(mpc.setPolytope(k, A, b));
    ASSERT_TRUE(mpc.setReference(refs[s]));
    const MpcSolution& sol = mpc.step(plant.state(), Vec3::Zero());
    if (s >= 1) {
      EXPECT_EQ(counter.count(), 0) << "step " << s;
    }
    ASSERT_EQ(sol.status, Status::kOk);
    ASSERT_TRUE(plant.step(sol.u0, Vec3::Zero(), opt.dt));
  }
  // The full SQP (line search, merit, KKT residuals) does not allocate either.
  ASSERT_TRUE(mpc.solve(plant.state(), Vec3::Zero()));
  const testing::AllocationCounter counter;
  const MpcSolution& full = mpc.solve(plant.state(), Vec3::Zero());
  EXPECT_EQ(counter.count(), 0);
  EXPECT_EQ(full.status, Status::kOk);
}


// ---------------------------------------------------------------------------
// Issue 10: cost() of plans of the wrong size, and the horizon limit.

TEST(Mpc, CostOfAPlanOfTheWrongSizeIsInvalidNotAnOutOfBoundsRead) {
  MpcOptions opt;
  Mpc<> mpc(opt);
  const Lemniscate lem;
  std::vector<State> X(opt.horizon + 1, QuadrotorModel<>::hoverState(lem.position(0.0)));
  std::vector<Mpc<>::Input> U(opt.horizon, Mpc<>::Input::Constant(1.0));
  EXPECT_EQ(mpc.cost(X, U).status(), Status::kInvalidArgument);  // No reference yet.
  ASSERT_TRUE(mpc.setReference(lem.window(0.0, opt.horizon, opt.dt)));
  const Result<double> c = mpc.cost(X, U);
  ASSERT_TRUE(c) << c.message();
  EXPECT_TRUE(std::isfinite(*c));
  EXPECT_GT(*c, 0.0);
  // Short, long, empty: a status naming the sizes (ASan found a heap read past X).
  const std::vector<State> shortX(X.begin(), X.begin() + 3);
  const Result<double> r = mpc.cost(shortX, U);
  EXPECT_EQ(r.status(), Status::kInvalidArgument);
  EXPECT_NE(r.message().find("expected 21 states and 20 inputs, got 3 and 20"), std::string::npos) << r.message();
  EXPECT_EQ(mpc.cost(X, std::vector<Mpc<>::Input>(U.begin(), U.end() - 1)).status(), Status::kInvalidArgument);
  EXPECT_EQ(mpc.cost({}, {}).status(), Status::kInvalidArgument);
  std::vector<State> longX = X;
  longX.push_back(X.back());
  EXPECT_EQ(mpc.cost(longX, U).status(), Status::kInvalidArgument);
  std::vector<State> nanX = X;
  nanX[5](0) = NAN;
  EXPECT_EQ(mpc.cost(nanX, U).status(), Status::kInvalidArgument);
  // The solver's own plan costs what it reports.
  const MpcSolution& sol = mpc.solve(QuadrotorModel<>::hoverState(lem.position(0.0)), Vec3::Zero());
  ASSERT_EQ(sol.status, Status::kOk) << sol.message;
  EXPECT_EQ(mpc.cost(sol.x, sol.u).value(), sol.cost);
}

TEST(Mpc, AHorizonAboveTheLimitIsRefusedBeforeAllocating) {
  MpcOptions o;
  o.horizon = MpcOptions::kMaxHorizon;
  EXPECT_TRUE(o.validate());
  o.horizon = 1000000;  // Was accepted, then bad_alloc while sizing the buffers.
  const Check c = o.validate();
  EXPECT_EQ(c.status(), Status::kInvalidArgument);
  EXPECT_NE(c.message().find("horizon must be in [1, 1000]"), std::string::npos) << c.message();
  EXPECT_THROW((Mpc<>{o}), std::invalid_argument);
}

}  // namespace
}  // namespace kinojgm

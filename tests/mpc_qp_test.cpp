// Tests of the OCP-structured QP solver (RiccatiIpm) against dense references.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <vector>

#include "kinojgm/core/random.hpp"
#include "kinojgm/mpc/riccati_ipm.hpp"
#include "mpc_alloc_counter.hpp"
#include "mpc_dense_qp.hpp"
#include "mpc_ipopt.hpp"

namespace kinojgm {

// Every member compiles for dimensions other than the library's (STYLE.md rule 6).
template class RiccatiIpm<5, 2>;
template class RiccatiIpmWorkspace<5, 2>;

namespace {

using testing::DenseQp;
using testing::randomQp;
using testing::solveDenseKkt;
using testing::stackSolution;
using testing::toDense;

TEST(RiccatiIpm, EqualityOnlyQpMatchesTheDenseKktSolution) {
  Rng rng(7);
  for (int trial = 0; trial < 5; ++trial) {
    OcpQp<5, 2> qp = randomQp<5, 2>(8, 0, rng, INFINITY);
    for (int k = 0; k < qp.horizon(); ++k) {
      qp.stage(k).lbu.setConstant(-INFINITY);
      qp.stage(k).ubu.setConstant(INFINITY);
    }
    ASSERT_TRUE(qp.validate());
    OcpQpSolution<5, 2> sol(qp);
    RiccatiIpmWorkspace<5, 2> ws(qp);
    const RiccatiIpm<5, 2> solver(RiccatiIpmOptions::precise());
    const OcpQpResult res = solver.solve(qp, &sol, &ws);
    ASSERT_EQ(res.status, Status::kOk) << res.message;
    EXPECT_LE(res.iterations, 2);  // One Newton step solves an equality-constrained QP.

    const DenseQp d = toDense(qp);
    Eigen::VectorXd z_ref, nu_ref, lam_ref, z, lam;
    solveDenseKkt(d, {}, &z_ref, &nu_ref, &lam_ref);
    stackSolution(qp, sol, d, &z, &lam);
    EXPECT_LT((z - z_ref).lpNorm<Eigen::Infinity>(), 1e-9);
    for (int k = 0; k < qp.horizon(); ++k)  // Dense multipliers have the opposite sign.
      EXPECT_LT((sol.pi[k] + nu_ref.segment<5>(5 * k)).lpNorm<Eigen::Infinity>(), 1e-8) << "stage " << k;
  }
}

// The solver's point satisfies an optimality certificate computed densely: holding its
// active set as equalities, the dense KKT system gives the same point, non-negative
// multipliers equal to the solver's, and every inactive row satisfied. For a convex QP
// these conditions prove optimality.
template <int NX, int NU>
void expectCertifiedOptimum(const OcpQp<NX, NU>& qp, const OcpQpSolution<NX, NU>& sol) {
  const DenseQp d = toDense(qp);
  Eigen::VectorXd z, lam;
  stackSolution(qp, sol, d, &z, &lam);
  const Eigen::VectorXd slack = d.bin - d.Ain * z;
  std::vector<int> active;
  for (int i = 0; i < d.Ain.rows(); ++i)
    if (slack(i) < 1e-6) active.push_back(i);
  Eigen::VectorXd z_ref, nu_ref, lam_ref;
  solveDenseKkt(d, active, &z_ref, &nu_ref, &lam_ref);
  EXPECT_LT((z - z_ref).lpNorm<Eigen::Infinity>(), 1e-6);
  for (size_t a = 0; a < active.size(); ++a) {
    EXPECT_GT(lam_ref(a), -1e-7) << "active row " << active[a];
    EXPECT_NEAR(lam_ref(a), lam(active[a]), 1e-5 * std::max(1.0, std::abs(lam_ref(a))));
  }
  const Eigen::VectorXd slack_ref = d.bin - d.Ain * z_ref;
  EXPECT_GT(slack_ref.minCoeff(), -1e-8);
}

TEST(RiccatiIpm, RandomBoxAndSoftConstrainedQpsPassTheDenseActiveSetCertificate) {
  Rng rng(11);
  const RiccatiIpm<5, 2> solver(RiccatiIpmOptions::precise());
  int total_active = 0;
  for (int trial = 0; trial < 20; ++trial) {
    const OcpQp<5, 2> qp = randomQp<5, 2>(6, 3, rng, 0.5);
    ASSERT_TRUE(qp.validate());
    OcpQpSolution<5, 2> sol(qp);
    RiccatiIpmWorkspace<5, 2> ws(qp);
    const OcpQpResult res = solver.solve(qp, &sol, &ws);
    ASSERT_EQ(res.status, Status::kOk) << res.message << " trial " << trial;
    expectCertifiedOptimum(qp, sol);
    const DenseQp d = toDense(qp);
    Eigen::VectorXd z, lam;
    stackSolution(qp, sol, d, &z, &lam);
    total_active += static_cast<int>(((d.bin - d.Ain * z).array() < 1e-6).count());
  }
  // The random problems are not trivial: many bounds and soft rows bind.
  EXPECT_GT(total_active, 100);
}

TEST(RiccatiIpm, MpcSizedQpWithTwentyStagesPassesTheCertificate) {
  Rng rng(3);
  const OcpQp<12, 4> qp = randomQp<12, 4>(20, 13, rng, 0.8);
  OcpQpSolution<12, 4> sol(qp);
  RiccatiIpmWorkspace<12, 4> ws(qp);
  const RiccatiIpm<12, 4> solver(RiccatiIpmOptions::precise());
  const OcpQpResult res = solver.solve(qp, &sol, &ws);
  ASSERT_EQ(res.status, Status::kOk) << res.message;
  EXPECT_LE(res.iterations, 30);
  expectCertifiedOptimum(qp, sol);
  EXPECT_GT(res.slack_sum, 0.0);  // Some soft rows are violated at the optimum.
}

TEST(RiccatiIpm, SolveDoesNotAllocate) {
  Rng rng(3);
  const OcpQp<12, 4> qp = randomQp<12, 4>(20, 13, rng, 0.8);
  OcpQpSolution<12, 4> sol(qp);
  RiccatiIpmWorkspace<12, 4> ws(qp);
  const RiccatiIpm<12, 4> solver;
  ASSERT_TRUE(solver.solve(qp, &sol, &ws));
  const testing::AllocationCounter counter;
  const OcpQpResult res = solver.solve(qp, &sol, &ws);
  EXPECT_EQ(counter.count(), 0);
  EXPECT_EQ(res.status, Status::kOk);
}

TEST(RiccatiIpm, CrossedInputBoundsGiveInfeasibleAndMissizedBuffersInvalidArgument) {
  Rng rng(2);
  OcpQp<5, 2> qp = randomQp<5, 2>(4, 2, rng);
  OcpQpSolution<5, 2> sol(qp);
  RiccatiIpmWorkspace<5, 2> ws(qp);
  const RiccatiIpm<5, 2> solver;
  qp.stage(2).lbu(1) = 1.0;
  qp.stage(2).ubu(1) = 0.5;
  EXPECT_EQ(qp.validate().status(), Status::kInfeasible);
  EXPECT_EQ(solver.solve(qp, &sol, &ws).status, Status::kInfeasible);
  const OcpQp<5, 2> longer = randomQp<5, 2>(5, 2, rng);
  EXPECT_EQ(solver.solve(longer, &sol, &ws).status, Status::kInvalidArgument);
  EXPECT_EQ(solver.solve(longer, nullptr, &ws).status, Status::kInvalidArgument);
  qp = randomQp<5, 2>(4, 2, rng);
  qp.x0(0) = NAN;
  EXPECT_EQ(solver.solve(qp, &sol, &ws).status, Status::kInvalidArgument);
  RiccatiIpmOptions bad;
  bad.step_fraction = 1.0;
  EXPECT_EQ(bad.validate().status(), Status::kInvalidArgument);
  EXPECT_THROW((RiccatiIpm<5, 2>{bad}), std::invalid_argument);
}

TEST(RiccatiIpm, IterationLimitLeavesAnIterateInsideTheBoundsWithItsResidualsReported) {
  Rng rng(9);
  const OcpQp<5, 2> qp = randomQp<5, 2>(6, 3, rng, 0.5);
  OcpQpSolution<5, 2> sol(qp);
  RiccatiIpmWorkspace<5, 2> ws(qp);
  RiccatiIpmOptions opt;
  opt.max_iterations = 2;
  const OcpQpResult res = RiccatiIpm<5, 2>(opt).solve(qp, &sol, &ws);
  EXPECT_EQ(res.status, Status::kMaxIterations);
  EXPECT_EQ(res.iterations, 2);
  EXPECT_GT(res.res_comp, opt.tol_comp);
  double dyn = 0.0;
  for (int k = 0; k < qp.horizon(); ++k) {
    const auto& st = qp.stage(k);
    dyn = std::max(dyn, (sol.x[k + 1] - st.A * sol.x[k] - st.B * sol.u[k] - st.b).lpNorm<Eigen::Infinity>());
    EXPECT_TRUE((sol.u[k].array() > st.lbu.array()).all() && (sol.u[k].array() < st.ubu.array()).all());
  }
  EXPECT_NEAR(dyn, res.res_eq, 1e-12);
}

TEST(RiccatiIpm, WarmStartFromTheOptimumOfANearbyQpSavesIterations) {
  Rng rng(21);
  OcpQp<12, 4> qp = randomQp<12, 4>(20, 13, rng, 0.8);
  OcpQpSolution<12, 4> sol(qp);
  RiccatiIpmWorkspace<12, 4> ws(qp);
  const RiccatiIpm<12, 4> cold;
  ASSERT_TRUE(cold.solve(qp, &sol, &ws));
  // Perturb the QP a little, as the next control step would.
  for (int k = 0; k < qp.horizon(); ++k) qp.stage(k).b *= 1.02;
  qp.x0 *= 0.98;
  OcpQpSolution<12, 4> cold_sol(qp);
  const OcpQpResult rc = cold.solve(qp, &cold_sol, &ws);
  RiccatiIpmOptions wopt;
  wopt.warm_start = true;
  const OcpQpResult rw = RiccatiIpm<12, 4>(wopt).solve(qp, &sol, &ws);
  ASSERT_EQ(rc.status, Status::kOk);
  ASSERT_EQ(rw.status, Status::kOk);
  EXPECT_LT(rw.iterations, rc.iterations);
  for (int k = 0; k < qp.horizon(); ++k) EXPECT_LT((sol.u[k] - cold_sol.u[k]).norm(), 1e-5);
}

// The adaptive fraction to the boundary (the default) reaches the same certified optimum
// as the fixed factor, and in fewer iterations over a set of QPs with binding rows.
TEST(RiccatiIpm, AdaptiveStepFractionReachesTheCertifiedOptimumInFewerIterationsThanTheFixedOne) {
  for (const bool precise : {false, true}) {
    RiccatiIpmOptions adaptive = precise ? RiccatiIpmOptions::precise() : RiccatiIpmOptions{};
    ASSERT_TRUE(adaptive.adaptive_step_fraction);
    RiccatiIpmOptions fixed = adaptive;
    fixed.adaptive_step_fraction = false;
    Rng rng(precise ? 41 : 40);
    int its_adaptive = 0, its_fixed = 0;
    for (int trial = 0; trial < 24; ++trial) {
      const bool mpc_sized = trial % 2 == 1;
      auto run = [&](auto qp) {
        using Qp = decltype(qp);
        using Sol = OcpQpSolution<Qp::kNx, Qp::kNu>;
        Sol sa(qp), sf(qp);
        RiccatiIpmWorkspace<Qp::kNx, Qp::kNu> ws(qp);
        const auto solve = [&](const RiccatiIpmOptions& o, Sol* s) {
          return RiccatiIpm<Qp::kNx, Qp::kNu>(o).solve(qp, s, &ws);
        };
        const OcpQpResult ra = solve(adaptive, &sa);
        const OcpQpResult rf = solve(fixed, &sf);
        ASSERT_EQ(ra.status, Status::kOk) << ra.message << " trial " << trial;
        ASSERT_EQ(rf.status, Status::kOk) << rf.message << " trial " << trial;
        if (precise && Qp::kNx < 12) expectCertifiedOptimum(qp, sa);
        for (int k = 0; k < qp.horizon(); ++k)
          EXPECT_LT((sa.u[k] - sf.u[k]).template lpNorm<Eigen::Infinity>(), precise ? 1e-7 : 1e-4) << "trial " << trial;
        its_adaptive += ra.iterations;
        its_fixed += rf.iterations;
      };
      if (mpc_sized)
        run(randomQp<12, 4>(20, 13, rng, 0.8));
      else
        run(randomQp<5, 2>(6, 3, rng, 0.5));
    }
    EXPECT_LT(its_adaptive, its_fixed) << (precise ? "precise" : "default") << " tolerances";
    std::printf("%s tolerances: %d iterations adaptive, %d fixed over 24 QPs\n", precise ? "precise" : "default",
                its_adaptive, its_fixed);
  }
}

#ifdef KINOJGM_HAVE_IPOPT
/// The dense QP as an Ipopt NLP (all rows as general constraints, exact Hessian).
testing::SparseNlp toIpopt(const DenseQp& d) {
  testing::SparseNlp nlp;
  nlp.n = static_cast<int>(d.H.rows());
  const int me = static_cast<int>(d.Aeq.rows()), mi = static_cast<int>(d.Ain.rows());
  nlp.m = me + mi;
  nlp.x_l.assign(nlp.n, -1e20);
  nlp.x_u.assign(nlp.n, 1e20);
  nlp.x0.assign(nlp.n, 0.0);
  for (int i = 0; i < me; ++i) {
    nlp.g_l.push_back(d.beq(i));
    nlp.g_u.push_back(d.beq(i));
  }
  for (int i = 0; i < mi; ++i) {
    nlp.g_l.push_back(-1e20);
    nlp.g_u.push_back(d.bin(i));
  }
  Eigen::MatrixXd J(nlp.m, nlp.n);
  J << d.Aeq, d.Ain;
  for (int r = 0; r < nlp.m; ++r)
    for (int c = 0; c < nlp.n; ++c)
      if (J(r, c) != 0.0) {
        nlp.jac_row.push_back(r);
        nlp.jac_col.push_back(c);
      }
  for (int r = 0; r < nlp.n; ++r)
    for (int c = 0; c <= r; ++c)
      if (d.H(r, c) != 0.0) {
        nlp.hess_row.push_back(r);
        nlp.hess_col.push_back(c);
      }
  nlp.f = [&d](const double* x) { return d.cost(Eigen::Map<const Eigen::VectorXd>(x, d.H.rows())); };
  nlp.grad_f = [&d](const double* x, double* g) {
    const Eigen::Map<const Eigen::VectorXd> z(x, d.H.rows());
    Eigen::Map<Eigen::VectorXd>(g, d.H.rows()) = d.H * z + d.g;
  };
  nlp.g = [&d, me, mi](const double* x, double* g) {
    const Eigen::Map<const Eigen::VectorXd> z(x, d.H.rows());
    Eigen::Map<Eigen::VectorXd>(g, me) = d.Aeq * z;
    Eigen::Map<Eigen::VectorXd>(g + me, mi) = d.Ain * z;
  };
  nlp.jac = [J, rows = nlp.jac_row, cols = nlp.jac_col](const double*, double* v) {
    for (size_t i = 0; i < rows.size(); ++i) v[i] = J(rows[i], cols[i]);
  };
  nlp.hess = [&d, rows = nlp.hess_row, cols = nlp.hess_col](const double*, double of, const double*, double* v) {
    for (size_t i = 0; i < rows.size(); ++i) v[i] = of * d.H(rows[i], cols[i]);
  };
  return nlp;
}
#endif

TEST(RiccatiIpm, RandomQpsHaveIpoptsOptimumAndActiveSet) {
#ifndef KINOJGM_HAVE_IPOPT
  GTEST_SKIP() << "Ipopt (coinor-libipopt-dev) not found at configure time: dense reference skipped";
#else
  Rng rng(5);
  const RiccatiIpm<5, 2> solver(RiccatiIpmOptions::precise());
  int active_rows = 0;
  for (int trial = 0; trial < 8; ++trial) {
    const OcpQp<5, 2> qp = randomQp<5, 2>(6, 3, rng, 0.5);
    OcpQpSolution<5, 2> sol(qp);
    RiccatiIpmWorkspace<5, 2> ws(qp);
    const OcpQpResult res = solver.solve(qp, &sol, &ws);
    ASSERT_EQ(res.status, Status::kOk) << res.message;
    const DenseQp d = toDense(qp);
    const testing::SparseNlp nlp = toIpopt(d);
    const testing::IpoptOutcome ref = testing::solveWithIpopt(nlp, 1e-11);
    ASSERT_TRUE(ref.ok()) << "Ipopt status " << ref.status;
    Eigen::VectorXd z, lam;
    stackSolution(qp, sol, d, &z, &lam);
    const Eigen::Map<const Eigen::VectorXd> z_ref(ref.x.data(), d.H.rows());
    EXPECT_LT((z - z_ref).lpNorm<Eigen::Infinity>(), 1e-6) << "trial " << trial;
    EXPECT_NEAR(d.cost(z), ref.f, 1e-8 * std::max(1.0, std::abs(ref.f)));
    const Eigen::VectorXd slack = d.bin - d.Ain * z, slack_ref = d.bin - d.Ain * z_ref;
    for (int i = 0; i < d.Ain.rows(); ++i) {
      EXPECT_EQ(slack(i) < 1e-5, slack_ref(i) < 1e-5) << "row " << i << " trial " << trial;
      active_rows += slack(i) < 1e-5;
    }
  }
  EXPECT_GT(active_rows, 40);
#endif
}


// ------------------------------------------------------------------ fused factorisation kernel

/// Log-uniform in [lo, hi].
double logUniform(Rng& rng, double lo, double hi) { return lo * std::pow(hi / lo, rng.uniform()); }

/// A random QP at a random interior point (multipliers and slacks spread over four
/// decades, so the barrier terms D = lam / t range over 1e-4..1e4), ready to factorise.
/// (With D up to 1e6 the two kernels differ by up to 2e-12: rounding grows with the
/// conditioning, and neither is the more accurate one.)
template <int NX, int NU>
struct FactorCase {
  OcpQp<NX, NU> qp;
  OcpQpSolution<NX, NU> sol;
  RiccatiIpmWorkspace<NX, NU> ws;
  FactorCase(int N, int ng, Rng& rng) : qp(randomQp<NX, NU>(N, ng, rng, 0.8)), sol(qp), ws(qp) {
    const RiccatiIpmOptions opt;
    detail::RiccatiIpmRun<NX, NU> run(qp, sol, ws.stages, opt);
    run.initialise();
    for (int k = 0; k <= N; ++k) {
      auto& w = ws.stages[k];
      if (k < N) {
        for (int j = 0; j < NU; ++j) {
          sol.lam_lbu[k](j) = logUniform(rng, 1e-2, 1e2);
          sol.lam_ubu[k](j) = logUniform(rng, 1e-2, 1e2);
          w.t_lb(j) = logUniform(rng, 1e-2, 1e2);
          w.t_ub(j) = logUniform(rng, 1e-2, 1e2);
        }
      }
      for (int i = 0; i < qp.stage(k).ng; ++i) {
        sol.lam_g[k](i) = logUniform(rng, 1e-2, 1e2);
        sol.lam_s[k](i) = logUniform(rng, 1e-2, 1e2);
        w.t_g(i) = logUniform(rng, 1e-2, 1e2);
        w.t_s(i) = logUniform(rng, 1e-2, 1e2);
      }
    }
  }
};

template <class M>
double relDiff(const M& a, const M& b) {
  return (a - b).template lpNorm<Eigen::Infinity>() / std::max(1.0, b.template lpNorm<Eigen::Infinity>());
}

template <int NX, int NU>
void expectFusedEqualsReference(int N, int ng, std::uint64_t seed) {
  Rng rng(seed);
  for (int trial = 0; trial < 20; ++trial) {
    FactorCase<NX, NU> c(N, ng, rng);
    RiccatiIpmWorkspace<NX, NU> ws_ref = c.ws;
    const RiccatiIpmOptions opt;
    detail::RiccatiIpmRun<NX, NU> fused(c.qp, c.sol, c.ws.stages, opt);
    detail::RiccatiIpmRun<NX, NU> ref(c.qp, c.sol, ws_ref.stages, opt);
    ASSERT_TRUE(ref.factoriseReference(1e-10));
    ASSERT_TRUE(fused.factoriseFused(1e-10));
    for (int k = 0; k <= N; ++k) {
      const auto& a = c.ws.stages[k];
      const auto& b = ws_ref.stages[k];
      if (k < N) {
        EXPECT_LE(relDiff(a.LuuInv, b.LuuInv), 1e-12) << "trial " << trial << " stage " << k;
      }
      if (k == 0) continue;
      if (k < N) {
        EXPECT_LE(relDiff(a.Lxu, b.Lxu), 1e-12) << "trial " << trial << " stage " << k;
      }
      EXPECT_LE(relDiff(a.L, b.L), 1e-12) << "trial " << trial << " stage " << k;
      EXPECT_TRUE((a.L.template triangularView<Eigen::StrictlyUpper>().toDenseMatrix().array() == 0.0).all());
    }
  }
}

TEST(RiccatiFusedKernel, FactorsEqualThePreviousImplementationTo1e12OnRandomSpdStages) {
  expectFusedEqualsReference<12, 4>(20, 13, 1901);  // the MPC's sizes, with soft rows
  expectFusedEqualsReference<5, 2>(8, 3, 1902);
  expectFusedEqualsReference<3, 3>(4, 0, 1903);
}

TEST(RiccatiFusedKernel, CostToGoFactorsSatisfyTheDenseRiccatiRecursion) {
  // Independent reference: P_N = Q_N + W_N, P_k = Q + W + A'PA - (S' + A'PB)(R + D +
  // B'PB)^-1 (S + B'PA) with dense products and a dense LU solve, against L L'.
  Rng rng(1904);
  for (int trial = 0; trial < 10; ++trial) {
    FactorCase<12, 4> c(10, 0, rng);
    const RiccatiIpmOptions opt;
    detail::RiccatiIpmRun<12, 4> run(c.qp, c.sol, c.ws.stages, opt);
    const double reg = 1e-10;
    ASSERT_TRUE(run.factoriseFused(reg));
    const int N = c.qp.horizon();
    Eigen::MatrixXd P = c.qp.stage(N).Q;
    EXPECT_LE(relDiff(Eigen::MatrixXd(c.ws.stages[N].L * c.ws.stages[N].L.transpose()), P), 1e-12);
    for (int k = N - 1; k >= 1; --k) {
      const auto& st = c.qp.stage(k);
      const auto& w = c.ws.stages[k];
      Eigen::VectorXd D(4);
      for (int j = 0; j < 4; ++j)
        D(j) = c.sol.lam_lbu[k](j) / w.t_lb(j) + c.sol.lam_ubu[k](j) / w.t_ub(j) + reg;
      const Eigen::MatrixXd B = st.B, A = st.A;
      const Eigen::MatrixXd H = Eigen::MatrixXd(st.R) + Eigen::MatrixXd(D.asDiagonal()) + B.transpose() * P * B;
      const Eigen::MatrixXd G = Eigen::MatrixXd(st.S) + B.transpose() * P * A;
      const Eigen::MatrixXd Pk =
          Eigen::MatrixXd(st.Q) + A.transpose() * P * A - G.transpose() * H.partialPivLu().solve(G);
      EXPECT_LE(relDiff(Eigen::MatrixXd(w.L * w.L.transpose()), Pk), 1e-10) << "trial " << trial << " stage " << k;
      // Luu^-1 is the inverse factor of H.
      const Eigen::MatrixXd Li = w.LuuInv;
      EXPECT_LE(relDiff(Eigen::MatrixXd(Li * H * Li.transpose()), Eigen::MatrixXd(Eigen::MatrixXd::Identity(4, 4))),
                1e-10);
      P = Pk;
    }
  }
}

TEST(RiccatiFusedKernel, OneFinitenessCheckStillRejectsNanInfAndIndefiniteInputBlocks) {
  Eigen::Matrix<double, 6, 6> spd = Eigen::Matrix<double, 6, 6>::Identity() * 2.0;
  spd(0, 3) = spd(3, 0) = 0.5;
  Eigen::Matrix<double, 6, 6> G = spd;
  EXPECT_TRUE(detail::lowerCholeskyInPlace<6>(&G, 2, 1e-13));
  for (const double bad : {std::nan(""), double{INFINITY}, -double{INFINITY}}) {
    for (int pos = 0; pos < 6; ++pos) {
      G = spd;
      G(5, pos) = bad;  // lower triangle, last row: reached only at the last pivots
      EXPECT_FALSE(detail::lowerCholeskyInPlace<6>(&G, 2, 1e-13)) << bad << " at " << pos;
    }
  }
  G = spd;
  G(1, 1) = -1.0;  // a strict (input) pivot that is not positive
  EXPECT_FALSE(detail::lowerCholeskyInPlace<6>(&G, 2, 1e-13));
  G = spd;
  G(4, 4) = 0.0;  // a state pivot at zero: a zero row, as semiCholesky
  EXPECT_TRUE(detail::lowerCholeskyInPlace<6>(&G, 2, 1e-13));
  EXPECT_EQ(G(4, 4), 0.0);
  EXPECT_EQ(G(5, 4), 0.0);
}

TEST(RiccatiFusedKernel, SolvesWithTheFusedAndTheReferenceKernelAgree) {
  Rng rng(1905);
  RiccatiIpmOptions fused_opt = RiccatiIpmOptions::precise();
  fused_opt.fused_factorisation = true;
  RiccatiIpmOptions ref_opt = fused_opt;
  ref_opt.fused_factorisation = false;
  const RiccatiIpm<12, 4> fused(fused_opt), ref(ref_opt);
  for (int trial = 0; trial < 5; ++trial) {
    const OcpQp<12, 4> qp = randomQp<12, 4>(20, 13, rng, 0.8);
    OcpQpSolution<12, 4> a(qp), b(qp);
    RiccatiIpmWorkspace<12, 4> wa(qp), wb(qp);
    const OcpQpResult ra = fused.solve(qp, &a, &wa);
    const OcpQpResult rb = ref.solve(qp, &b, &wb);
    ASSERT_EQ(ra.status, Status::kOk) << ra.message;
    ASSERT_EQ(rb.status, Status::kOk) << rb.message;
    // At 1e-10 tolerances rounding may move the last iteration.
    EXPECT_LE(std::abs(ra.iterations - rb.iterations), 1);
    for (int k = 0; k < 20; ++k) EXPECT_LT((a.u[k] - b.u[k]).lpNorm<Eigen::Infinity>(), 1e-8) << "stage " << k;
  }
}


// ------------------------------------------------------------------ AVX2+FMA stage kernel

/// Largest relative difference of the factors (Luu^-1, Lxu, L) of two workspaces.
template <int NX, int NU>
double maxFactorDiff(const RiccatiIpmWorkspace<NX, NU>& a, const RiccatiIpmWorkspace<NX, NU>& b, int N) {
  double m = 0.0;
  for (int k = 0; k <= N; ++k) {
    const auto& x = a.stages[k];
    const auto& y = b.stages[k];
    if (k < N) m = std::max(m, relDiff(x.LuuInv, y.LuuInv));
    if (k == 0) continue;
    if (k < N) m = std::max(m, relDiff(x.Lxu, y.Lxu));
    m = std::max(m, relDiff(x.L, y.L));
  }
  return m;
}

/// The tolerance the AVX2 kernel's factors are held to against the portable ones
/// (FMA and a different summation order change the rounding; measured: below 2e-13
/// with barrier terms 1e-4..1e4, see the test's output).
constexpr double kAvx2FactorTol = 1e-10;

TEST(RiccatiAvx2Kernel, FactorsEqualThePortableFactorsTo1e10OnRandomSpdStagesWithSoftRows) {
  if (!detail::cpuHasAvx2Fma()) GTEST_SKIP() << "no AVX2+FMA on this CPU (or build): only the portable kernel exists";
  Rng rng(1911);
  double worst = 0.0;
  for (int trial = 0; trial < 30; ++trial) {
    // Soft rows on most trials (their Hessian enters Qs), none on some.
    const int ng = trial % 3 == 2 ? 0 : 13;
    FactorCase<12, 4> c(20, ng, rng);
    if (trial % 5 == 4) {
      // A state no cost, dynamics or coupling sees: its Schur complement pivot is zero,
      // so both kernels must clamp it to a zero column.
      for (int k = 0; k <= 20; ++k) {
        auto& st = c.qp.stage(k);
        st.Q.row(11).setZero();
        st.Q.col(11).setZero();
        st.A.col(11).setZero();
        st.S.col(11).setZero();
        if (st.C.rows() > 0) st.C.col(11).setZero();  // no soft rows: C has no rows (col() of it is UB)
      }
    }
    RiccatiIpmWorkspace<12, 4> ws_ref = c.ws;
    const RiccatiIpmOptions opt;
    detail::RiccatiIpmRun<12, 4> avx2(c.qp, c.sol, c.ws.stages, opt);
    detail::RiccatiIpmRun<12, 4> ref(c.qp, c.sol, ws_ref.stages, opt);
    ASSERT_TRUE(ref.factoriseReference(1e-10)) << "trial " << trial;
    ASSERT_TRUE(avx2.factoriseAvx2(1e-10)) << "trial " << trial;
    const double d = maxFactorDiff(c.ws, ws_ref, 20);
    EXPECT_LE(d, kAvx2FactorTol) << "trial " << trial;
    worst = std::max(worst, d);
    for (int k = 1; k <= 20; ++k) {
      const auto& L = c.ws.stages[k].L;
      EXPECT_TRUE((L.triangularView<Eigen::StrictlyUpper>().toDenseMatrix().array() == 0.0).all()) << "stage " << k;
      if (trial % 5 == 4 && k < 20) {
        EXPECT_EQ(L.col(11).norm(), 0.0) << "trial " << trial << " stage " << k;
      }
    }
  }
  std::printf("[ measured ] AVX2 vs portable factors: max relative difference %.3g\n", worst);
  RecordProperty("max_rel_factor_diff", std::to_string(worst));
}

TEST(RiccatiAvx2Kernel, RejectsNonFiniteDataAndAnIndefiniteInputBlockAsThePortableKernelDoes) {
  if (!detail::cpuHasAvx2Fma()) GTEST_SKIP() << "no AVX2+FMA on this CPU (or build)";
  Rng rng(1912);
  const RiccatiIpmOptions opt;
  for (int what = 0; what < 4; ++what) {
    FactorCase<12, 4> c(6, 4, rng);
    auto& st = c.qp.stage(what == 3 ? 0 : 2);
    switch (what) {
      case 0: st.A(5, 7) = std::nan(""); break;
      case 1: st.Q(3, 3) = INFINITY; break;
      case 2: st.B(0, 1) = -INFINITY; break;
      default: st.R(2, 2) = -1e9; break;  // at stage 0: only the input block is factored
    }
    RiccatiIpmWorkspace<12, 4> ws_ref = c.ws;
    detail::RiccatiIpmRun<12, 4> avx2(c.qp, c.sol, c.ws.stages, opt);
    detail::RiccatiIpmRun<12, 4> ref(c.qp, c.sol, ws_ref.stages, opt);
    EXPECT_FALSE(ref.factoriseReference(1e-10)) << "case " << what;
    EXPECT_FALSE(avx2.factoriseAvx2(1e-10)) << "case " << what;
  }
}

TEST(RiccatiAvx2Kernel, SweepStagesEqualTheirFormulasEvaluatedByEigenOnRandomData) {
  if (!detail::cpuHasAvx2Fma()) GTEST_SKIP() << "no AVX2+FMA on this CPU (or build)";
  using M12 = Eigen::Matrix<double, 12, 12>;
  using M124 = Eigen::Matrix<double, 12, 4>;
  using M4 = Eigen::Matrix4d;
  using V12 = Eigen::Matrix<double, 12, 1>;
  Rng rng(77);
  auto fill = [&rng](auto* m) {
    for (int j = 0; j < m->cols(); ++j)
      for (int i = 0; i < m->rows(); ++i) (*m)(i, j) = 2.0 * rng.uniform() - 1.0;
  };
  double worst = 0.0;
  for (int trial = 0; trial < 200; ++trial) {
    M12 L1, A;
    M124 B, Lxu;
    M4 LuuInv;
    V12 p1, rdyn, gq, dx;
    Eigen::Vector4d gr, y_in;
    for (auto* m : {&L1, &A}) fill(m);
    for (auto* m : {&B, &Lxu}) fill(m);
    fill(&LuuInv);
    for (auto* v : {&p1, &rdyn, &gq, &dx}) fill(v);
    fill(&gr);
    fill(&y_in);
    L1 = M12(L1.triangularView<Eigen::Lower>());
    LuuInv = M4(LuuInv.triangularView<Eigen::Lower>());
    const V12 h = p1 + L1 * (L1.transpose() * rdyn);
    const Eigen::Vector4d y_ref = LuuInv * (gr + B.transpose() * h);
    const V12 p_ref = gq + A.transpose() * h - Lxu * y_ref;
    Eigen::Vector4d y;
    V12 p = V12::Constant(7.0);
    detail::riccatiBackward12x4Avx2(L1.data(), p1.data(), rdyn.data(), gr.data(), gq.data(), A.data(), B.data(),
                                    LuuInv.data(), Lxu.data(), true, y.data(), p.data());
    double d = std::max(relDiff(y, y_ref), relDiff(p, p_ref));
    // Stage 0 (need_p false) writes y alone.
    V12 untouched = V12::Constant(7.0);
    detail::riccatiBackward12x4Avx2(L1.data(), p1.data(), rdyn.data(), gr.data(), gq.data(), A.data(), B.data(),
                                    LuuInv.data(), Lxu.data(), false, y.data(), untouched.data());
    EXPECT_TRUE((untouched.array() == 7.0).all()) << "trial " << trial;
    d = std::max(d, relDiff(y, y_ref));

    const Eigen::Vector4d du_ref = -LuuInv.transpose() * (y_in + Lxu.transpose() * dx);
    const V12 dx1_ref = rdyn + A * dx + B * du_ref;
    const V12 dpi_ref = p1 + L1 * (L1.transpose() * dx1_ref);
    Eigen::Vector4d du;
    V12 dx1, dpi = V12::Constant(7.0);
    detail::riccatiForward12x4Avx2(y_in.data(), Lxu.data(), LuuInv.data(), dx.data(), rdyn.data(), A.data(),
                                   B.data(), L1.data(), p1.data(), false, du.data(), dx1.data(), dpi.data());
    EXPECT_TRUE((dpi.array() == 7.0).all()) << "trial " << trial;
    detail::riccatiForward12x4Avx2(y_in.data(), Lxu.data(), LuuInv.data(), dx.data(), rdyn.data(), A.data(),
                                   B.data(), L1.data(), p1.data(), true, du.data(), dx1.data(), dpi.data());
    d = std::max({d, relDiff(du, du_ref), relDiff(dx1, dx1_ref), relDiff(dpi, dpi_ref)});
    EXPECT_LE(d, 1e-13) << "trial " << trial;
    worst = std::max(worst, d);
  }
  std::printf("[ measured ] AVX2 sweep stages vs Eigen: max relative difference %.3g\n", worst);
}

TEST(RiccatiAvx2Kernel, OneNewtonStepAndWholeSolvesAgreeWithThePortableKernelOnQpsWithActiveSoftRows) {
  if (!detail::cpuHasAvx2Fma()) GTEST_SKIP() << "no AVX2+FMA on this CPU (or build)";
  Rng rng(1913);
  RiccatiIpmOptions avx2_opt = RiccatiIpmOptions::precise();
  avx2_opt.kernel = QpKernel::kAvx2;
  RiccatiIpmOptions ref_opt = avx2_opt;
  ref_opt.kernel = QpKernel::kPortable;
  const RiccatiIpm<12, 4> avx2(avx2_opt), ref(ref_opt);
  ASSERT_EQ(avx2.kernel(), QpKernel::kAvx2);
  ASSERT_EQ(ref.kernel(), QpKernel::kPortable);
  constexpr int kFixedIterations = 12;
  double worst_step = 0.0, worst_fixed = 0.0, worst_same = 0.0, worst_moved = 0.0;
  for (int trial = 0; trial < 8; ++trial) {
    // One Newton step (factorisation and both sweeps) at a random interior point.
    {
      FactorCase<12, 4> c(20, 13, rng);
      RiccatiIpmWorkspace<12, 4> ws_ref = c.ws;
      detail::RiccatiIpmRun<12, 4> a(c.qp, c.sol, c.ws.stages, avx2_opt);
      detail::RiccatiIpmRun<12, 4> b(c.qp, c.sol, ws_ref.stages, ref_opt);
      OcpQpResult ra, rb;
      ASSERT_TRUE(a.residuals(&ra));
      ASSERT_TRUE(b.residuals(&rb));
      ASSERT_TRUE(a.factorise(1e-10));
      ASSERT_TRUE(b.factorise(1e-10));
      a.newtonStep(0.1, false);
      b.newtonStep(0.1, false);
      for (int k = 0; k <= 20; ++k) {
        const auto& x = c.ws.stages[k];
        const auto& y = ws_ref.stages[k];
        double d = relDiff(x.dx, y.dx);
        if (k < 20) d = std::max({d, relDiff(x.du, y.du), relDiff(x.dpi, y.dpi)});
        if (c.qp.stage(k).ng > 0) d = std::max(d, relDiff(x.ds, y.ds));
        EXPECT_LE(d, 1e-10) << "trial " << trial << " stage " << k;
        worst_step = std::max(worst_step, d);
      }
    }
    // The same number of interior-point iterations, stopped before convergence (the
    // solves below take 19-20): the iterates agree to the tight tolerance.
    const OcpQp<12, 4> qp = randomQp<12, 4>(20, 13, rng, 0.8);
    {
      RiccatiIpmOptions fa = avx2_opt, fb = ref_opt;
      fa.max_iterations = fb.max_iterations = kFixedIterations;
      OcpQpSolution<12, 4> a(qp), b(qp);
      RiccatiIpmWorkspace<12, 4> wa(qp), wb(qp);
      const OcpQpResult ra = RiccatiIpm<12, 4>(fa).solve(qp, &a, &wa);
      const OcpQpResult rb = RiccatiIpm<12, 4>(fb).solve(qp, &b, &wb);
      ASSERT_EQ(ra.status, Status::kMaxIterations) << ra.message;
      ASSERT_EQ(rb.status, Status::kMaxIterations) << rb.message;
      for (int k = 0; k <= 20; ++k) {
        double d = std::max({relDiff(a.x[k], b.x[k]), relDiff(a.s[k], b.s[k]), relDiff(a.lam_g[k], b.lam_g[k])});
        if (k < 20) d = std::max({d, relDiff(a.u[k], b.u[k]), relDiff(a.pi[k], b.pi[k])});
        EXPECT_LE(d, 1e-10) << "trial " << trial << " stage " << k;
        worst_fixed = std::max(worst_fixed, d);
      }
    }
    // Whole solves to 1e-10 tolerances, soft rows active at the optimum. Where rounding
    // moves the stopping test by one iteration, the two answers differ by what the
    // tolerances allow (measured up to 4e-8 in x), not by the kernel's rounding.
    OcpQpSolution<12, 4> a(qp), b(qp);
    RiccatiIpmWorkspace<12, 4> wa(qp), wb(qp);
    const OcpQpResult ra = avx2.solve(qp, &a, &wa);
    const OcpQpResult rb = ref.solve(qp, &b, &wb);
    ASSERT_EQ(ra.status, Status::kOk) << ra.message;
    ASSERT_EQ(rb.status, Status::kOk) << rb.message;
    EXPECT_GT(rb.slack_sum, 0.0);
    EXPECT_LE(std::abs(ra.iterations - rb.iterations), 1);
    const double tol = ra.iterations == rb.iterations ? 1e-10 : 1e-7;
    for (int k = 0; k <= 20; ++k) {
      double d = std::max(relDiff(a.x[k], b.x[k]), relDiff(a.s[k], b.s[k]));
      if (k < 20) d = std::max(d, relDiff(a.u[k], b.u[k]));
      EXPECT_LE(d, tol) << "trial " << trial << " stage " << k;
      (ra.iterations == rb.iterations ? worst_same : worst_moved) = std::max(
          ra.iterations == rb.iterations ? worst_same : worst_moved, d);
    }
  }
  std::printf("[ measured ] AVX2 vs portable, max relative difference: one Newton step %.3g, "
              "%d iterations %.3g, converged solves stopping at the same iteration %.3g, one apart %.3g\n",
              worst_step, kFixedIterations, worst_fixed, worst_same, worst_moved);
}

TEST(RiccatiAvx2Kernel, ValidateRefusesAvx2WithoutAvx2AndFmaAndAutoFallsBackToPortable) {
  // The rule, on either kind of CPU (the seam takes the CPU's capability).
  EXPECT_FALSE(detail::checkQpKernel(QpKernel::kAvx2, false));
  EXPECT_EQ(detail::checkQpKernel(QpKernel::kAvx2, false).status(), Status::kInvalidArgument);
  EXPECT_TRUE(detail::checkQpKernel(QpKernel::kAvx2, true));
  EXPECT_TRUE(detail::checkQpKernel(QpKernel::kAuto, false));
  EXPECT_TRUE(detail::checkQpKernel(QpKernel::kPortable, false));
  EXPECT_FALSE(detail::checkQpKernel(static_cast<QpKernel>(7), true));
  EXPECT_EQ(detail::resolveQpKernel(QpKernel::kAuto, false), QpKernel::kPortable);
  EXPECT_EQ(detail::resolveQpKernel(QpKernel::kAuto, true), QpKernel::kAvx2);
  EXPECT_EQ(detail::resolveQpKernel(QpKernel::kAvx2, true), QpKernel::kAvx2);
  EXPECT_EQ(detail::resolveQpKernel(QpKernel::kPortable, true), QpKernel::kPortable);
  // This CPU: kAvx2 is valid exactly when it has AVX2 and FMA; an invalid choice is a
  // Status from validate() and an exception from the constructor, never a crash.
  const bool cpu = detail::cpuHasAvx2Fma();
  RiccatiIpmOptions o;
  EXPECT_EQ(o.kernel, QpKernel::kPortable);  // the default keeps the baseline results
  using Ipm = RiccatiIpm<12, 4>;
  using SmallIpm = RiccatiIpm<5, 2>;
  EXPECT_EQ(Ipm(o).kernel(), QpKernel::kPortable);
  o.kernel = QpKernel::kAvx2;
  EXPECT_EQ(static_cast<bool>(o.validate()), cpu);
  if (!cpu) {
    EXPECT_THROW(Ipm{o}, std::invalid_argument);
  }
  o.kernel = QpKernel::kAuto;
  EXPECT_TRUE(o.validate());
  EXPECT_EQ(Ipm(o).kernel(), cpu ? QpKernel::kAvx2 : QpKernel::kPortable);
  // Other dimensions have no AVX2 kernel.
  EXPECT_EQ(SmallIpm(o).kernel(), QpKernel::kPortable);
  RiccatiIpm<12, 4> solver;
  o.kernel = static_cast<QpKernel>(7);
  EXPECT_FALSE(solver.setOptions(o));
  EXPECT_EQ(solver.options().kernel, QpKernel::kPortable);
}

TEST(RiccatiAvx2Kernel, SolveWithTheAvx2KernelDoesNotAllocate) {
  if (!detail::cpuHasAvx2Fma()) GTEST_SKIP() << "no AVX2+FMA on this CPU (or build)";
  Rng rng(3);
  const OcpQp<12, 4> qp = randomQp<12, 4>(20, 13, rng, 0.8);
  OcpQpSolution<12, 4> sol(qp);
  RiccatiIpmWorkspace<12, 4> ws(qp);
  RiccatiIpmOptions opt;
  opt.kernel = QpKernel::kAvx2;
  const RiccatiIpm<12, 4> solver(opt);
  ASSERT_TRUE(solver.solve(qp, &sol, &ws));
  const testing::AllocationCounter counter;
  const OcpQpResult res = solver.solve(qp, &sol, &ws);
  EXPECT_EQ(counter.count(), 0);
  EXPECT_EQ(res.status, Status::kOk);
}

}  // namespace
}  // namespace kinojgm

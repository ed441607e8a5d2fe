// RiccatiIpm against HPIPM (G. Frison, M. Diehl, IFAC 2020) on the same QPs, in one
// process, solves alternating: issue 19's ">= 3x HPIPM SPEED" figure.
//
// Built only when CMake is given -DKINOJGM_HPIPM_DIR=<prefix>, an install prefix of
// BLASFEO and HPIPM built outside the project (include/, lib/libhpipm.a,
// lib/libblasfeo.a; docs/BENCHMARKS.md names the commits and the build commands).
// Neither is a Debian package, so CI never builds this program.
//
// The QPs:
// - "bench": the BM_RiccatiIpmQp instances (the first SQP iteration's QP of mpc_bench's
//   lemniscate scenario, N = 10, 20, 40), 12 soft polytope rows per stage 1..N;
// - "closed loop": every 8th QP of one lap of the BM_MpcRtiStep_Gp closed loop (GP-MPC,
//   N = 20), as they are and with every polytope face moved inwards by 0.02, 0.05 and
//   0.1 m (the prism has an inradius of 0.06 m: 0.05 m leaves some rows active at the
//   solution, 0.1 m empties it, so every row is violated).
//
// The mapping (both solve the same QP): x_0 is eliminated on HPIPM's side (nx[0] = 0,
// b_0 <- A_0 x0 + b_0, r_0 <- r_0 + S_0 x0), as RiccatiIpm does; the input bounds are
// HPIPM box bounds on u; a soft row C x - s <= d, s >= 0 with cost zl s + Zl s^2 / 2
// is a general constraint C x <= d + s_u with HPIPM's upper slack and the same
// penalties (its lower side masked off; HPIPM keeps a lower slack per soft row anyway,
// kinojgm one slack). HPIPM needs var_init_scheme = 1 (its soft-constraint cold start):
// with 0, SPEED does not converge in 30 iterations on these QPs (printed).
//
// Tolerances: kinojgm's defaults (MpcOptions::defaultQpOptions: 1e-6 stationarity,
// 1e-8 equality, inequality and complementarity, at most 30 iterations). Its dual
// tolerances are relative to the QP's dual scale max(1, |q|_inf, |r|_inf, max zl)
// (1000 here: the soft rows' zl), HPIPM's are absolute; --same-numbers gives HPIPM the
// same numbers (so it is asked for 1000x tighter dual residuals), the default gives it
// the same effective tolerances (its stat and comp tolerances times that scale).
//
// Times: thread CPU time of each solve, median over the repetitions; a ratio per QP,
// then the median over QPs. Usage: hpipm_compare [--reps N] [--same-numbers] [--fixed-step-fraction]
// (--fixed-step-fraction: kinojgm with RiccatiIpmOptions::adaptive_step_fraction = false).
#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <vector>

#define KINOJGM_MPC_BENCH_NO_MAIN
#include "mpc_bench.cpp"

extern "C" {
#include <hpipm_d_ocp_qp.h>
#include <hpipm_d_ocp_qp_dim.h>
#include <hpipm_d_ocp_qp_ipm.h>
#include <hpipm_d_ocp_qp_sol.h>
}

namespace {

double threadCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

using Qp = OcpQp<12, 4>;

/// max(1, |q|_inf, |r|_inf, max zl): the scale of RiccatiIpm's relative dual tolerances.
double dualScale(const Qp& qp) {
  double s = 1.0;
  const int N = qp.horizon();
  for (int k = 0; k <= N; ++k) {
    const auto& st = qp.stage(k);
    s = std::max(s, st.q.cwiseAbs().maxCoeff());
    if (k < N) s = std::max(s, st.r.cwiseAbs().maxCoeff());
    if (st.ng > 0) s = std::max(s, st.zl.head(st.ng).maxCoeff());
  }
  return s;
}

/// One HPIPM solver (dimensions, QP, solution, arguments, workspace) holding `qp`.
class Hpipm {
 public:
  /// precise: HPIPM's four tolerances 1e-10 (absolute) and 100 iterations, for the
  /// agreement check against RiccatiIpmOptions::precise().
  Hpipm(const Qp& qp, hpipm_mode mode, int var_init_scheme, bool same_numbers, bool precise = false)
      : N_(qp.horizon()) {
    dim_mem_.resize(d_ocp_qp_dim_memsize(N_));
    d_ocp_qp_dim_create(N_, &dim_, dim_mem_.data());
    for (int k = 0; k <= N_; ++k) {
      d_ocp_qp_dim_set_nx(k, k == 0 ? 0 : 12, &dim_);
      d_ocp_qp_dim_set_nu(k, k < N_ ? 4 : 0, &dim_);
      d_ocp_qp_dim_set_nbx(k, 0, &dim_);
      d_ocp_qp_dim_set_nbu(k, k < N_ ? 4 : 0, &dim_);
      d_ocp_qp_dim_set_ng(k, qp.stage(k).ng, &dim_);
      d_ocp_qp_dim_set_ns(k, qp.stage(k).ng, &dim_);
    }
    qp_mem_.resize(d_ocp_qp_memsize(&dim_));
    d_ocp_qp_create(&dim_, &qp_, qp_mem_.data());
    for (int k = 0; k <= N_; ++k) setStage(qp, k);
    sol_mem_.resize(d_ocp_qp_sol_memsize(&dim_));
    d_ocp_qp_sol_create(&dim_, &sol_, sol_mem_.data());
    arg_mem_.resize(d_ocp_qp_ipm_arg_memsize(&dim_));
    d_ocp_qp_ipm_arg_create(&dim_, &arg_, arg_mem_.data());
    d_ocp_qp_ipm_arg_set_default(mode, &arg_);
    const RiccatiIpmOptions ours = MpcOptions::defaultQpOptions();
    const double scale = same_numbers ? 1.0 : dualScale(qp);
    int iter_max = ours.max_iterations;
    double tol_stat = ours.tol_stat * scale, tol_eq = ours.tol_eq, tol_ineq = ours.tol_ineq;
    double tol_comp = ours.tol_comp * scale;
    if (precise) {
      iter_max = 100;
      tol_stat = tol_eq = tol_ineq = tol_comp = 1e-10;
    }
    d_ocp_qp_ipm_arg_set_iter_max(&iter_max, &arg_);
    d_ocp_qp_ipm_arg_set_tol_stat(&tol_stat, &arg_);
    d_ocp_qp_ipm_arg_set_tol_eq(&tol_eq, &arg_);
    d_ocp_qp_ipm_arg_set_tol_ineq(&tol_ineq, &arg_);
    d_ocp_qp_ipm_arg_set_tol_comp(&tol_comp, &arg_);
    d_ocp_qp_ipm_arg_set_var_init_scheme(&var_init_scheme, &arg_);
    ws_mem_.resize(d_ocp_qp_ipm_ws_memsize(&dim_, &arg_));
    d_ocp_qp_ipm_ws_create(&dim_, &arg_, &ws_, ws_mem_.data());
  }
  Hpipm(const Hpipm&) = delete;
  Hpipm& operator=(const Hpipm&) = delete;

  /// HPIPM's status (0: converged).
  int solve() {
    d_ocp_qp_ipm_solve(&qp_, &sol_, &arg_, &ws_);
    int status = -1;
    d_ocp_qp_ipm_get_status(&ws_, &status);
    return status;
  }
  int iterations() {
    int it = 0;
    d_ocp_qp_ipm_get_iter(&ws_, &it);
    return it;
  }
  Eigen::Vector4d u(int k) {
    Eigen::Vector4d v;
    d_ocp_qp_sol_get_u(k, &sol_, v.data());
    return v;
  }
  Eigen::Matrix<double, 12, 1> x(int k) {
    Eigen::Matrix<double, 12, 1> v;
    d_ocp_qp_sol_get_x(k, &sol_, v.data());
    return v;
  }

 private:
  void setStage(const Qp& qp, int k) {
    const auto& s = qp.stage(k);
    if (k < N_) {
      Eigen::Matrix<double, 12, 12> A = s.A;
      Eigen::Matrix<double, 12, 4> B = s.B;
      Eigen::Matrix<double, 12, 1> b = s.b;
      Eigen::Matrix<double, 4, 4> R = s.R;
      Eigen::Matrix<double, 4, 1> r = s.r;
      Eigen::Matrix<double, 4, 12> S = s.S;
      if (k == 0) {  // x_0 eliminated
        b = s.A * qp.x0 + s.b;
        r = s.r + s.S * qp.x0;
      } else {
        d_ocp_qp_set_A(k, A.data(), &qp_);
        d_ocp_qp_set_S(k, S.data(), &qp_);
      }
      d_ocp_qp_set_B(k, B.data(), &qp_);
      d_ocp_qp_set_b(k, b.data(), &qp_);
      d_ocp_qp_set_R(k, R.data(), &qp_);
      d_ocp_qp_set_r(k, r.data(), &qp_);
      Eigen::Vector4d lb = s.lbu, ub = s.ubu;
      int idx[4] = {0, 1, 2, 3};
      d_ocp_qp_set_idxbu(k, idx, &qp_);
      d_ocp_qp_set_lbu(k, lb.data(), &qp_);
      d_ocp_qp_set_ubu(k, ub.data(), &qp_);
    }
    if (k > 0) {
      Eigen::Matrix<double, 12, 12> Q = s.Q;
      Eigen::Matrix<double, 12, 1> q = s.q;
      d_ocp_qp_set_Q(k, Q.data(), &qp_);
      d_ocp_qp_set_q(k, q.data(), &qp_);
    }
    const int ng = s.ng;
    if (ng == 0) return;
    Eigen::MatrixXd C = s.C.topRows(ng);  // column-major, as HPIPM reads it
    Eigen::MatrixXd D = Eigen::MatrixXd::Zero(ng, k < N_ ? 4 : 0);
    Eigen::VectorXd ug = s.d.head(ng), lg = Eigen::VectorXd::Constant(ng, -1e9), off = Eigen::VectorXd::Zero(ng);
    Eigen::VectorXd Z = s.Zl.head(ng), z = s.zl.head(ng), zero = Eigen::VectorXd::Zero(ng);
    d_ocp_qp_set_C(k, C.data(), &qp_);
    if (k < N_) d_ocp_qp_set_D(k, D.data(), &qp_);
    d_ocp_qp_set_lg(k, lg.data(), &qp_);
    d_ocp_qp_set_lg_mask(k, off.data(), &qp_);
    d_ocp_qp_set_ug(k, ug.data(), &qp_);
    d_ocp_qp_set_Zl(k, Z.data(), &qp_);
    d_ocp_qp_set_Zu(k, Z.data(), &qp_);
    d_ocp_qp_set_zl(k, z.data(), &qp_);
    d_ocp_qp_set_zu(k, z.data(), &qp_);
    d_ocp_qp_set_lls(k, zero.data(), &qp_);
    d_ocp_qp_set_lus(k, zero.data(), &qp_);
    const int nb = k < N_ ? 4 : 0;
    std::vector<int> rev(static_cast<std::size_t>(nb + ng), -1);  // constraint -> slack
    for (int i = 0; i < ng; ++i) rev[static_cast<std::size_t>(nb + i)] = i;
    d_ocp_qp_set_idxs_rev(k, rev.data(), &qp_);
  }

  int N_;
  std::vector<char> dim_mem_, qp_mem_, sol_mem_, arg_mem_, ws_mem_;
  d_ocp_qp_dim dim_{};
  d_ocp_qp qp_{};
  d_ocp_qp_sol sol_{};
  d_ocp_qp_ipm_arg arg_{};
  d_ocp_qp_ipm_ws ws_{};
};

/// Every 8th QP of one lap of BM_MpcRtiStep_Gp's closed loop (GP-MPC, horizon N), with
/// every polytope face moved inwards by `inward` [m].
std::vector<Qp> closedLoopQps(int N, double inward) {
  const ResidualModel& gp = fittedResidualModel();
  Mpc<ResidualModel> mpc(benchOptions(N), QuadrotorParams{}, gp);
  const double dt = mpc.options().dt;
  const Scenario sc;
  const int lap = static_cast<int>(std::round(2.0 * kPi / sc.w / dt));
  const std::vector<StepData> data = precompute(sc, N, dt, lap);
  Plant plant;
  const double m = plant.params().quad.mass;
  plant.reset(sc.stateAt(0.0));
  std::vector<Qp> out;
  for (int s = 0; s < lap; ++s) {
    feed(&mpc, data[static_cast<std::size_t>(s)]);
    const MpcSolution& sol = mpc.step(plant.state(), m * sc.wind);
    if (s % 8 == 4) {
      Qp q = mpc.qp();
      for (int k = 1; k <= N; ++k) {
        auto& st = q.stage(k);
        for (int i = 0; i < st.ng; ++i) st.d(i) -= inward * st.C.row(i).norm();
      }
      out.push_back(q);
    }
    plant.step(sol.u0, sc.wind, dt);
  }
  return out;
}

/// Solves every QP of `qps` `reps` times with each solver, alternating, and prints one line.
void compare(const char* name, const std::vector<Qp>& qps, int reps, bool same_numbers, bool fixed_tau) {
  std::vector<double> t_port, t_avx, t_speed, t_robust, r_port, r_avx, r_robust;
  double its_ours = 0.0, its_speed = 0.0, du = 0.0, dx = 0.0, active = 0.0, du_precise = 0.0;
  int failures = 0, init0_failures = 0;
  const bool avx2 = detail::resolveQpKernel(QpKernel::kAuto, __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) ==
                    QpKernel::kAvx2;
  for (const Qp& qp : qps) {
    OcpQpSolution<12, 4> sol_p(qp), sol_a(qp);
    RiccatiIpmWorkspace<12, 4> ws_p(qp), ws_a(qp);
    RiccatiIpmOptions opt = MpcOptions::defaultQpOptions();
    opt.adaptive_step_fraction = !fixed_tau;
    const RiccatiIpm<12, 4> portable(opt);
    opt.kernel = avx2 ? QpKernel::kAvx2 : QpKernel::kPortable;
    const RiccatiIpm<12, 4> fast(opt);
    Hpipm speed(qp, SPEED, 1, same_numbers), robust(qp, ROBUST, 1, same_numbers);
    {
      Hpipm speed0(qp, SPEED, 0, same_numbers);
      if (speed0.solve() != 0) ++init0_failures;
    }
    {
      // Agreement of the two solvers at tight tolerances (the mapping's check).
      OcpQpSolution<12, 4> sol_t(qp);
      RiccatiIpmWorkspace<12, 4> ws_t(qp);
      const RiccatiIpm<12, 4> tight(RiccatiIpmOptions::precise());
      Hpipm hp_tight(qp, SPEED, 1, same_numbers, true);
      if (tight.solve(qp, &sol_t, &ws_t).status != Status::kOk || hp_tight.solve() != 0) ++failures;
      for (int k = 0; k < qp.horizon(); ++k)
        du_precise = std::max(du_precise, (hp_tight.u(k) - sol_t.u[static_cast<std::size_t>(k)]).cwiseAbs().maxCoeff());
    }
    std::vector<double> a, b, c, d;
    int its = 0;
    for (int rep = 0; rep < reps; ++rep) {
      double t0 = threadCpuSeconds();
      const OcpQpResult rp = portable.solve(qp, &sol_p, &ws_p);
      a.push_back(threadCpuSeconds() - t0);
      t0 = threadCpuSeconds();
      const OcpQpResult ra = fast.solve(qp, &sol_a, &ws_a);
      b.push_back(threadCpuSeconds() - t0);
      t0 = threadCpuSeconds();
      const int st_speed = speed.solve();
      c.push_back(threadCpuSeconds() - t0);
      t0 = threadCpuSeconds();
      const int st_robust = robust.solve();
      d.push_back(threadCpuSeconds() - t0);
      if (rep == 0) {
        failures += (rp.status != Status::kOk) + (ra.status != Status::kOk) + (st_speed != 0) + (st_robust != 0);
        its = ra.iterations;
      }
    }
    t_port.push_back(median(a));
    t_avx.push_back(median(b));
    t_speed.push_back(median(c));
    t_robust.push_back(median(d));
    r_port.push_back(t_speed.back() / t_port.back());
    r_avx.push_back(t_speed.back() / t_avx.back());
    r_robust.push_back(t_robust.back() / t_avx.back());
    its_ours += its;
    its_speed += speed.iterations();
    const int N = qp.horizon();
    for (int k = 0; k < N; ++k) du = std::max(du, (speed.u(k) - sol_a.u[static_cast<std::size_t>(k)]).cwiseAbs().maxCoeff());
    for (int k = 1; k <= N; ++k) {
      dx = std::max(dx, (speed.x(k) - sol_a.x[static_cast<std::size_t>(k)]).cwiseAbs().maxCoeff());
      active += static_cast<double>((sol_a.lam_g[static_cast<std::size_t>(k)].head(qp.stage(k).ng).array() > 1e-3).count());
    }
  }
  const double n = static_cast<double>(qps.size());
  std::printf("%s (%zu QPs, %.1f active soft rows each, %d failed solves, HPIPM SPEED with var_init_scheme 0 failed on %d)\n",
              name, qps.size(), active / n, failures, init0_failures);
  std::printf("  median us: kinojgm portable %.1f, kinojgm %s %.1f, HPIPM SPEED %.1f, ROBUST %.1f\n", 1e6 * median(t_port),
              avx2 ? "AVX2" : "(no AVX2: portable)", 1e6 * median(t_avx), 1e6 * median(t_speed), 1e6 * median(t_robust));
  std::printf("  iterations: kinojgm %.2f, HPIPM SPEED %.2f; median ratio HPIPM SPEED / kinojgm portable %.2f, "
              "SPEED / kinojgm AVX2 %.2f, ROBUST / kinojgm AVX2 %.2f; max |du| %.1e, |dx| %.1e (at 1e-10: |du| %.1e)\n",
              its_ours / n, its_speed / n, median(r_port), median(r_avx), median(r_robust), du, dx, du_precise);
}

}  // namespace

int main(int argc, char** argv) {
  int reps = 500;
  bool same_numbers = false;
  bool fixed_tau = false;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--reps") == 0 && i + 1 < argc) {
      reps = std::max(1, std::atoi(argv[++i]));
    } else if (std::strcmp(argv[i], "--same-numbers") == 0) {
      same_numbers = true;
    } else if (std::strcmp(argv[i], "--fixed-step-fraction") == 0) {
      fixed_tau = true;
    } else {
      std::fprintf(stderr, "usage: hpipm_compare [--reps N] [--same-numbers] [--fixed-step-fraction]\n");
      return 2;
    }
  }
  std::printf("tolerances: %s; %d solves per solver and QP, alternating\n",
              same_numbers ? "the same numbers (HPIPM's dual ones absolute)" : "the same effective tolerances", reps);
  for (const int N : {10, 20, 40}) {
    char name[64];
    std::snprintf(name, sizeof(name), "bench N=%d", N);
    compare(name, {firstSqpQp(N)}, reps, same_numbers, fixed_tau);
  }
  for (const double inward : {0.0, 0.02, 0.05, 0.1}) {
    char name[80];
    std::snprintf(name, sizeof(name), "closed loop N=20, faces moved in %.2f m", inward);
    compare(name, closedLoopQps(20, inward), std::max(1, reps / 10), same_numbers, fixed_tau);
  }
  return 0;
}

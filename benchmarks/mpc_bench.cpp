// The multiple-shooting MPC: one real-time iteration (nominal NMPC, with an analytic
// residual, and GP-MPC with gp/ResidualModel learnt on the plant) in closed loop on
// sim/Plant, the full SQP, the same NLP solved by Ipopt, and
// the QP solver alone; horizon N in {10, 20, 40, 80} for the scaling.
//
// Scenario (shared by every case): a Gerono lemniscate at 3 m/s peak (A = 3 m,
// w = 0.7 rad/s, z = 2 m) with a constant wind of [0, 2, 0] m/s^2 given as e_f, and
// one 12-face polytope per stage (a 10-sided prism of inradius 0.06 m and +-0.06 m in
// z around that stage's reference point, i.e. a tight corridor that the drag-afflicted
// plant touches now and then), on the default plant (drag, 30 ms motor lag).
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <vector>

#include "kinojgm/gp/residual_model.hpp"
#include "kinojgm/mpc.hpp"
#include "kinojgm/sim.hpp"
#include "mpc_ipopt.hpp"
#include "mpc_nlp_reference.hpp"

namespace {
using namespace kinojgm;

/// World-frame linear drag mu = -D v with its exact Jacobian: the residual-model path
/// at the cost of an analytic residual (the GP's own cost is measured by BM_*_Gp).
struct LinearDragResidual {
  Vec3 d{0.3, 0.3, 0.1};
  Vec3 mean(const Eigen::Matrix<double, 13, 1>& x, Eigen::Matrix<double, 3, 13>* J = nullptr) const {
    if (J) {
      J->setZero();
      J->block<3, 3>(0, 3) = -Mat3(d.asDiagonal());
    }
    return -d.cwiseProduct(x.segment<3>(3));
  }
};

struct Scenario {
  double A{3.0}, w{0.7}, h{2.0};
  Vec3 wind{0.0, 2.0, 0.0};
  double tube{0.06};
  void at(double t, Vec3* p, Vec3* v, Vec3* a, Vec3* j) const {
    const double s1 = std::sin(w * t), c1 = std::cos(w * t), s2 = std::sin(2 * w * t), c2 = std::cos(2 * w * t);
    *p = Vec3(A * s1, 0.5 * A * s2, h);
    *v = Vec3(A * w * c1, A * w * c2, 0.0);
    *a = Vec3(-A * w * w * s1, -2.0 * A * w * w * s2, 0.0);
    *j = Vec3(-A * w * w * w * c1, -4.0 * A * w * w * w * c2, 0.0);
  }
  /// The reference state at t (the plant starts on the reference).
  Mpc<>::State stateAt(double t) const {
    const MpcReferencePoint r = window(t, 0, 0.05)[0];
    Mpc<>::State x;
    x << r.p, r.v, r.q.w(), r.q.x(), r.q.y(), r.q.z(), r.w;
    return x;
  }
  std::vector<MpcReferencePoint> window(double t0, int N, double dt) const {
    std::vector<MpcReferencePoint> r(N + 1);
    for (int k = 0; k <= N; ++k) {
      Vec3 p, v, a, j;
      at(t0 + k * dt, &p, &v, &a, &j);
      r[k] = flatReferencePoint(p, v, a, j, 0.0, 0.0, wind);
    }
    return r;
  }
  /// The 12-face polytope of a stage around reference point c.
  void polytope(const Vec3& c, Eigen::Matrix<double, -1, 3>* Ap, Eigen::VectorXd* bp) const {
    Ap->resize(12, 3);
    bp->resize(12);
    for (int i = 0; i < 10; ++i) {
      const double th = 2.0 * kPi * i / 10 + 0.1;
      Ap->row(i) << std::cos(th), std::sin(th), 0.0;
      (*bp)(i) = tube + Ap->row(i).dot(c);
    }
    Ap->row(10) << 0, 0, 1;
    (*bp)(10) = c.z() + tube;
    Ap->row(11) << 0, 0, -1;
    (*bp)(11) = -c.z() + tube;
  }
};

/// Precomputed closed-loop inputs per control step (reference, polytopes), so that the
/// timed loop does only the MPC's work.
struct StepData {
  std::vector<MpcReferencePoint> ref;
  std::vector<Eigen::Matrix<double, -1, 3>> A;
  std::vector<Eigen::VectorXd> b;
};

std::vector<StepData> precompute(const Scenario& sc, int N, double dt, int steps) {
  std::vector<StepData> d(steps);
  for (int s = 0; s < steps; ++s) {
    d[s].ref = sc.window(s * dt, N, dt);
    d[s].A.resize(N + 1);
    d[s].b.resize(N + 1);
    for (int k = 1; k <= N; ++k) sc.polytope(d[s].ref[k].p, &d[s].A[k], &d[s].b[k]);
  }
  return d;
}

template <class M>
void feed(M* mpc, const StepData& d) {
  mpc->setReference(d.ref);
  for (int k = 1; k <= mpc->horizon(); ++k) mpc->setPolytope(k, d.A[k], d.b[k]);
}

/// One real-time iteration per benchmark iteration, in closed loop with the plant (the
/// plant's integration is not timed). One full lap of the lemniscate is cycled.
template <class M>
void runRti(benchmark::State& state, M* mpc) {
  const int N = mpc->horizon();
  const double dt = mpc->options().dt;
  const Scenario sc;
  const int lap = static_cast<int>(std::round(2.0 * kPi / sc.w / dt));
  const std::vector<StepData> data = precompute(sc, N, dt, lap);
  Plant plant;
  const double m = plant.params().quad.mass;
  Vec3 p, v, a, j;
  plant.reset(sc.stateAt(0.0));
  int s = 0;
  long qp_iterations = 0, not_ok = 0, active = 0;
  double err2 = 0.0;
  long count = 0;
  for (auto _ : state) {
    feed(mpc, data[s]);
    const MpcSolution& sol = mpc->step(plant.state(), m * sc.wind);
    benchmark::DoNotOptimize(sol.u0.data());
    state.PauseTiming();
    qp_iterations += sol.qp_iterations;
    not_ok += sol.status != Status::kOk;
    const auto& y = mpc->qpSolution();
    for (int k = 1; k <= N; ++k) active += (y.lam_g[k].head(12).array() > 1e-3).count();
    plant.step(sol.u0, sc.wind, dt);
    s = (s + 1) % lap;
    sc.at(s * dt, &p, &v, &a, &j);
    err2 += (plant.position() - p).squaredNorm();
    ++count;
    state.ResumeTiming();
  }
  state.counters["qp_its"] = benchmark::Counter(static_cast<double>(qp_iterations) / count);
  state.counters["not_ok"] = benchmark::Counter(static_cast<double>(not_ok));
  state.counters["active_faces"] = benchmark::Counter(static_cast<double>(active) / count);
  state.counters["rmse_m"] = benchmark::Counter(std::sqrt(err2 / count));
}

/// The QP factorisation kernel of a benchmark argument, so that the kernels run in the
/// same process: 0 the portable default (Eigen lazy products), 1 the portable fused
/// kernel (fused_factorisation), 2 the AVX2+FMA kernel (QpKernel::kAvx2).
void setQpKernel(RiccatiIpmOptions* o, std::int64_t kernel) {
  o->fused_factorisation = kernel == 1;
  o->kernel = kernel == 2 ? QpKernel::kAvx2 : QpKernel::kPortable;
}

/// True (after SkipWithError) when the benchmark asks for the AVX2 kernel on a CPU
/// without it.
bool skipWithoutAvx2(benchmark::State& state, std::int64_t kernel) {
  if (kernel != 2 || detail::cpuHasAvx2Fma()) return false;
  state.SkipWithError("no AVX2+FMA on this CPU");
  return true;
}

MpcOptions benchOptions(int N, std::int64_t qp_kernel = 0) {
  MpcOptions o;
  o.horizon = N;
  o.max_polytope_faces = 12;
  setQpKernel(&o.qp, qp_kernel);
  return o;
}

void BM_MpcRtiStep_Nominal(benchmark::State& state) {
  Mpc<> mpc(benchOptions(static_cast<int>(state.range(0))));
  runRti(state, &mpc);
}
BENCHMARK(BM_MpcRtiStep_Nominal)->Arg(10)->Arg(20)->Arg(40)->Arg(80)->Unit(benchmark::kMicrosecond);

void BM_MpcRtiStep_LinearDrag(benchmark::State& state) {
  Mpc<LinearDragResidual> mpc(benchOptions(static_cast<int>(state.range(0))));
  runRti(state, &mpc);
}
BENCHMARK(BM_MpcRtiStep_LinearDrag)->Arg(20)->Unit(benchmark::kMicrosecond);

/// A ResidualModel learnt on the plant, as the tests do (nominal NMPC flying four
/// lemniscates of several sizes, headings and vertical motions up to about 3 m/s,
/// here in the scenario's wind given as e_f), fitted once per process (~3 s).
const ResidualModel& fittedResidualModel() {
  static const ResidualModel model = [] {
    const Scenario sc;
    const MpcOptions opt;
    struct Path {
      double A, w, heading, z_amp, z_w;
    };
    const Path paths[] = {{2.0, 1.0, 0.0, 0.6, 1.3}, {2.6, 0.8, 0.7, 0.6, 1.7}, {3.2, 0.7, 1.4, 0.5, 2.1},
                          {3.6, 0.62, 2.1, 0.4, 1.1}};
    std::vector<Transition> data;
    Plant plant;
    const Vec3 e_f = plant.params().quad.mass * sc.wind;
    for (const Path& pa : paths) {
      Mpc<> nmpc(opt);
      const Mat3 R = Eigen::AngleAxisd(pa.heading, Vec3::UnitZ()).toRotationMatrix();
      auto ref = [&](double t0) {
        std::vector<MpcReferencePoint> r(opt.horizon + 1);
        for (int k = 0; k <= opt.horizon; ++k) {
          const double t = t0 + k * opt.dt, w = pa.w, A = pa.A;
          const Vec3 p(A * std::sin(w * t), 0.5 * A * std::sin(2 * w * t), 2.0 + pa.z_amp * std::sin(pa.z_w * t));
          const Vec3 v(A * w * std::cos(w * t), A * w * std::cos(2 * w * t), pa.z_amp * pa.z_w * std::cos(pa.z_w * t));
          const Vec3 a(-A * w * w * std::sin(w * t), -2 * A * w * w * std::sin(2 * w * t),
                       -pa.z_amp * pa.z_w * pa.z_w * std::sin(pa.z_w * t));
          r[k] = flatReferencePoint(R * p, R * v, R * a, Vec3::Zero(), 0.0, 0.0, sc.wind);
        }
        return r;
      };
      const MpcReferencePoint r0 = ref(0.0)[0];
      Mpc<>::State x0;
      x0 << r0.p, r0.v, r0.q.w(), r0.q.x(), r0.q.y(), r0.q.z(), r0.w;
      plant.reset(x0);
      const int steps = static_cast<int>(2.0 * kPi / pa.w / opt.dt);
      for (int s = 0; s < steps; ++s) {
        nmpc.setReference(ref(s * opt.dt));
        const MpcSolution& sol = nmpc.step(plant.state(), e_f);
        Transition tr;
        tr.x = plant.state();
        tr.u = sol.u0;
        tr.e_f = e_f;
        tr.dt = opt.dt;
        plant.step(sol.u0, sc.wind, opt.dt);
        tr.x_next = plant.state();
        data.push_back(tr);
      }
    }
    ResidualModel m;
    const ResidualFitReport rep = m.fit(data);
    if (!rep.ok()) std::fprintf(stderr, "mpc_bench: ResidualModel fit failed: %s\n", rep.message.c_str());
    return m;
  }();
  return model;
}

/// The GP-MPC's RTI steps with the benchmark's options (arguments N, kernel), after
/// `adjust` changes them.
template <class Adjust>
void runRtiGp(benchmark::State& state, Adjust adjust) {
  const ResidualModel& gp = fittedResidualModel();
  if (!gp.fitted()) {
    state.SkipWithError("the ResidualModel could not be fitted");
    return;
  }
  if (skipWithoutAvx2(state, state.range(1))) return;
  MpcOptions o = benchOptions(static_cast<int>(state.range(0)), state.range(1));
  adjust(&o);
  Mpc<ResidualModel> mpc(o, QuadrotorParams{}, gp);
  runRti(state, &mpc);
}

void BM_MpcRtiStep_Gp(benchmark::State& state) {
  runRtiGp(state, [](MpcOptions*) {});
}
/// Second argument: the QP factorisation kernel (setQpKernel: 0 portable default,
/// 1 portable fused, 2 AVX2+FMA).
BENCHMARK(BM_MpcRtiStep_Gp)
    ->ArgsProduct({{10, 20, 40, 80}, {0, 1, 2}})
    ->ArgNames({"N", "kernel"})
    ->Unit(benchmark::kMicrosecond);

/// BM_MpcRtiStep_Gp with the fixed fraction to the boundary (RiccatiIpmOptions::
/// adaptive_step_fraction = false, tau = 0.995 at every iteration), the rule before the
/// adaptive one became the default, in the same process.
void BM_MpcRtiStep_Gp_FixedStepFraction(benchmark::State& state) {
  runRtiGp(state, [](MpcOptions* o) { o->qp.adaptive_step_fraction = false; });
}
BENCHMARK(BM_MpcRtiStep_Gp_FixedStepFraction)
    ->ArgsProduct({{10, 20}, {0, 2}})
    ->ArgNames({"N", "kernel"})
    ->Unit(benchmark::kMicrosecond);

/// The residual model alone: mean and Jacobian at a state of the scenario.
void BM_ResidualModelMeanAndJacobian(benchmark::State& state) {
  const ResidualModel& gp = fittedResidualModel();
  Mpc<>::State x = Scenario{}.stateAt(1.3);
  Eigen::Matrix<double, 3, 13> J;
  for (auto _ : state) {
    benchmark::DoNotOptimize(x.data());
    const Vec3 mu = gp.mean(x, &J);
    benchmark::DoNotOptimize(mu.data());
    benchmark::DoNotOptimize(J.data());
  }
}
BENCHMARK(BM_ResidualModelMeanAndJacobian);

/// The full-SQP problem: the state of the closed loop after 3.5 s (inside the tight
/// corridor at the fastest part of the lap), cold start from the reference.
struct SqpInstance {
  Mpc<>::State x0;
  StepData data;
  Vec3 e_f;
};
SqpInstance sqpInstance(int N) {
  const Scenario sc;
  const double dt = 0.05;
  Mpc<> mpc(benchOptions(N));
  const int steps = 70;
  const std::vector<StepData> data = precompute(sc, N, dt, steps + 1);
  Plant plant;
  plant.reset(sc.stateAt(0.0));
  const double m = plant.params().quad.mass;
  for (int s = 0; s < steps; ++s) {
    feed(&mpc, data[s]);
    plant.step(mpc.step(plant.state(), m * sc.wind).u0, sc.wind, dt);
  }
  return {plant.state(), data[steps], m * sc.wind};
}

void BM_MpcFullSqp(benchmark::State& state) {
  const int N = static_cast<int>(state.range(0));
  const SqpInstance inst = sqpInstance(N);
  Mpc<> mpc(benchOptions(N));
  feed(&mpc, inst.data);
  const MpcSolution* sol = nullptr;
  for (auto _ : state) {
    mpc.reset();
    sol = &mpc.solve(inst.x0, inst.e_f);
    benchmark::DoNotOptimize(sol->u0.data());
  }
  state.counters["sqp_its"] = benchmark::Counter(sol->sqp_iterations);
  state.counters["qp_its"] = benchmark::Counter(sol->qp_iterations);
  state.counters["cost"] = benchmark::Counter(sol->cost);
  state.counters["ok"] = benchmark::Counter(sol->status == Status::kOk);
}
BENCHMARK(BM_MpcFullSqp)->Arg(10)->Arg(20)->Arg(40)->Arg(80)->Unit(benchmark::kMillisecond);

void BM_Ipopt(benchmark::State& state) {
#ifndef KINOJGM_HAVE_IPOPT
  state.SkipWithError("Ipopt (coinor-libipopt-dev) not found at configure time: BM_Ipopt skipped");
#else
  const int N = static_cast<int>(state.range(0));
  const SqpInstance inst = sqpInstance(N);
  testing::MpcNlpProblem p;
  p.options = benchOptions(N);
  p.x0 = inst.x0;
  p.e_f = inst.e_f;
  p.reference = inst.data.ref;
  p.poly_A = inst.data.A;
  p.poly_b = inst.data.b;
  const testing::MpcNlp nlp(p);
  const testing::SparseNlp ip = testing::buildIpoptNlp(nlp, testing::referenceStart(nlp));
  const bool lbfgs = state.range(1) != 0;
  std::vector<std::pair<std::string, std::string>> opts;
  if (lbfgs) opts.emplace_back("hessian_approximation", "limited-memory");
  testing::IpoptOutcome out;
  for (auto _ : state) {
    out = testing::solveWithIpopt(ip, 1e-8, opts);
    benchmark::DoNotOptimize(out.f);
  }
  // The same NLP to the same cost: the relative cost difference to the full SQP.
  Mpc<> mpc(benchOptions(N));
  feed(&mpc, inst.data);
  const double sqp_cost = mpc.solve(inst.x0, inst.e_f).cost;
  state.counters["its"] = benchmark::Counter(out.iterations);
  state.counters["cost"] = benchmark::Counter(out.f);
  state.counters["rel_cost_vs_sqp"] = benchmark::Counter((out.f - sqp_cost) / sqp_cost);
  state.counters["ok"] = benchmark::Counter(out.ok());
  state.SetLabel(lbfgs ? "L-BFGS Hessian" : "Gauss-Newton Hessian");
#endif
}
BENCHMARK(BM_Ipopt)->Args({20, 0})->Args({20, 1})->Unit(benchmark::kMillisecond);

/// The QP of the first SQP iteration of the SQP instance (horizon N).
OcpQp<12, 4> firstSqpQp(int N) {
  const SqpInstance inst = sqpInstance(N);
  Mpc<> mpc(benchOptions(N));
  feed(&mpc, inst.data);
  MpcOptions one = benchOptions(N);
  one.sqp_max_iterations = 1;
  mpc.setOptions(one);
  mpc.solve(inst.x0, inst.e_f);
  return mpc.qp();
}

/// The QP solver alone, on the QP of the first SQP iteration of the SQP instance.
/// Second argument: the factorisation kernel (setQpKernel: 0 portable default,
/// 1 portable fused, 2 AVX2+FMA).
void BM_RiccatiIpmQp(benchmark::State& state) {
  if (skipWithoutAvx2(state, state.range(1))) return;
  const int N = static_cast<int>(state.range(0));
  const OcpQp<12, 4> qp = firstSqpQp(N);
  OcpQpSolution<12, 4> sol(qp);
  RiccatiIpmWorkspace<12, 4> ws(qp);
  RiccatiIpmOptions opt = MpcOptions::defaultQpOptions();
  setQpKernel(&opt, state.range(1));
  const RiccatiIpm<12, 4> solver(opt);
  OcpQpResult r;
  for (auto _ : state) {
    r = solver.solve(qp, &sol, &ws);
    benchmark::DoNotOptimize(r.iterations);
  }
  state.counters["its"] = benchmark::Counter(r.iterations);
  state.counters["us_per_it"] = benchmark::Counter(r.solve_time_s * 1e6 / std::max(1, r.iterations));
}
BENCHMARK(BM_RiccatiIpmQp)
    ->ArgsProduct({{10, 20, 40, 80}, {0, 1, 2}})
    ->ArgNames({"N", "kernel"})
    ->Unit(benchmark::kMicrosecond);

/// One phase of a RiccatiIpm iteration on the same QP, at the solver's cold start:
/// phase 0 factorise (fused kernel), 1 factorise (default kernel), 2 one Newton
/// back-substitution (right-hand sides, backward and forward sweeps, recovery of
/// the eliminated variables), 3 exact residuals, 4 factorise (AVX2+FMA kernel),
/// 5 one Newton back-substitution with the AVX2+FMA sweeps (after an AVX2 factorisation).
/// Counter ns_per_stage = time / N.
void BM_RiccatiIpmPhase(benchmark::State& state) {
  const int N = static_cast<int>(state.range(0));
  const int phase = static_cast<int>(state.range(1));
  if (skipWithoutAvx2(state, phase >= 4 ? 2 : 0)) return;
  const OcpQp<12, 4> qp = firstSqpQp(N);
  OcpQpSolution<12, 4> sol(qp);
  RiccatiIpmWorkspace<12, 4> ws(qp);
  RiccatiIpmOptions opt = MpcOptions::defaultQpOptions();
  if (phase >= 4) opt.kernel = QpKernel::kAvx2;
  detail::RiccatiIpmRun<12, 4> run(qp, sol, ws.stages, opt);
  run.initialise();
  OcpQpResult res;
  (void)run.residuals(&res);
  (void)run.factorise(opt.regularization);
  for (auto _ : state) {
    switch (phase) {
      case 0: benchmark::DoNotOptimize(run.factoriseFused(opt.regularization)); break;
      case 1: benchmark::DoNotOptimize(run.factoriseReference(opt.regularization)); break;
      case 2: run.newtonStep(0.0, false); break;
      case 4: benchmark::DoNotOptimize(run.factoriseAvx2(opt.regularization)); break;
      case 5: run.newtonStep(0.0, false); break;
      default: benchmark::DoNotOptimize(run.residuals(&res)); break;
    }
    benchmark::ClobberMemory();
  }
  state.counters["ns_per_stage"] =
      benchmark::Counter(static_cast<double>(N) * static_cast<double>(state.iterations()),
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_RiccatiIpmPhase)
    ->ArgsProduct({{20}, {0, 1, 2, 3, 4, 5}})
    ->ArgNames({"N", "phase"})
    ->Unit(benchmark::kMicrosecond);

}  // namespace

// benchmarks/hpipm_compare.cpp includes this file for its QP instances.
#ifndef KINOJGM_MPC_BENCH_NO_MAIN
BENCHMARK_MAIN();
#endif

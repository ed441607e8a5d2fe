// ExternalForceEstimator: time per IMU propagation and per odometry update, and its
// accuracy on the paper's Table II disturbance cases side by side with the demo's
// low-pass filter (examples/fly_forest.cpp: m R acc_B - thrust, 0.2 s time constant)
// on the same simulated flights, both scored against the simulator's truth.
//
//   build/benchmarks/estimation_bench                       # everything
//   build/benchmarks/estimation_bench --benchmark_filter=Accuracy
//
// Flights: sim/Plant (drag, 30 ms motor lag) circling at 2 m radius and 2 m/s under a
// position PD + attitude controller on the true state (the estimators only observe),
// sim/Imu at 200 Hz, sim/Odometry (pose, with drift) at 50 Hz, sim/Wind's n_f switched
// on at t = 2 s, 8 s per flight, seeds 1..10. Settling time: from the step until the
// e_f error stays below 10 % of |n_f| for good, on the clean step (Wind's noise off).
// RMSE: with Wind's noise (per-axis 0.25 m/s^2, norm bounded at 0.5, 20 Hz), from 1 s
// after the step to the end, against the true model error modelErrorForceW() / m;
// slow_*: against its slow part n_f + drag (the truth minus Wind's 20 Hz noise, which
// no estimator can predict beyond its 50 ms hold); walk02_*: the estimator with
// external_acc_walk = 0.2 instead of the default 1.6.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <vector>

#include "kinojgm/kinojgm.hpp"

namespace {
using namespace kinojgm;
using State13 = ExternalForceEstimator::State;

constexpr double kDt = 0.005;
constexpr int kOdometryEvery = 4;

struct Reference {
  Vec3 p, v, a;
};

Reference circle(double t) {
  const double r = 2.0, w = 1.0, c = std::cos(w * t), s = std::sin(w * t);
  return {Vec3(r * c, r * s, 2.0), Vec3(-r * w * s, r * w * c, 0.0), Vec3(-r * w * w * c, -r * w * w * s, 0.0)};
}

Eigen::Vector4d control(const Plant& plant, const Reference& ref) {
  const QuadrotorParams& qp = plant.params().quad;
  const Vec3 a_des = ref.a + 6.0 * (ref.p - plant.position()) + 4.0 * (ref.v - plant.velocity()) +
                     Vec3(0.0, 0.0, qp.gravity);
  const Mat3 R = plant.attitude().normalized().toRotationMatrix();
  const Vec3 z_des = a_des.normalized();
  const Vec3 y_des = z_des.cross(Vec3::UnitX()).normalized();
  Mat3 R_des;
  R_des << y_des.cross(z_des), y_des, z_des;
  const Mat3 E = 0.5 * (R_des.transpose() * R - R.transpose() * R_des);
  const Vec3 w = plant.bodyRates();
  const Vec3 J = qp.inertia_diag;
  const Vec3 tau = J.cwiseProduct(-100.0 * Vec3(E(2, 1), E(0, 2), E(1, 0)) - 15.0 * w) + w.cross(J.cwiseProduct(w));
  return qp.allocationMatrix().inverse() * Eigen::Vector4d(qp.mass * a_des.dot(R.col(2)), tau.x(), tau.y(), tau.z());
}

/// One recorded flight: the sensor stream plus the truth.
struct Recording {
  State13 x0;
  std::vector<ImuSample> imu;
  std::vector<Eigen::Vector4d> u;
  std::vector<OdometryMeasurement> fixes;  // fixes[k / 4] after imu[k] when k % 4 == 3
  std::vector<Vec3> e_true;                // model error / m at imu[k].t
  std::vector<Vec3> e_slow;                // the same without Wind's 20 Hz noise (n_f + drag)
  std::vector<Mat3> R_true;                // attitude at imu[k].t
  std::vector<State13> x_true;
};

Recording record(const Vec3& n_f, double noise_sigma, std::uint64_t seed, double duration, double t_step) {
  PlantParams pp;
  Plant plant(pp);
  const Reference r0 = circle(0.0);
  Recording rec;
  rec.x0 = Plant::Model::hoverState(r0.p);
  rec.x0.segment<3>(StateIndex::kV) = r0.v;
  static_cast<void>(plant.reset(rec.x0));
  WindParams wp;
  wp.nominal_acc = n_f;
  wp.noise_sigma = noise_sigma;
  wp.seed = seed;
  const Wind wind(wp);
  ImuParams ip;
  ip.seed = seed + 1000;
  Imu imu(ip);
  OdometryParams op;
  op.seed = seed + 2000;
  Odometry odo(op);
  const int n = static_cast<int>(std::lround(duration / kDt));
  for (int k = 0; k < n; ++k) {
    const double t = k * kDt;
    const Eigen::Vector4d u = control(plant, circle(t));
    static_cast<void>(plant.step(u, t >= t_step ? wind.acceleration(t) : Vec3::Zero(), kDt));
    rec.imu.push_back(imu.measure(plant, kDt));
    rec.u.push_back(u);
    if (k % kOdometryEvery == kOdometryEvery - 1) rec.fixes.push_back(odo.measure(plant, kOdometryEvery * kDt));
    rec.e_true.push_back(plant.modelErrorForceW() / pp.quad.mass);
    rec.e_slow.push_back(rec.e_true.back() - (t >= t_step ? wind.noise(t) : Vec3::Zero()));
    rec.R_true.push_back(plant.attitude().normalized().toRotationMatrix());
    rec.x_true.push_back(plant.state());
  }
  return rec;
}

/// The demo's estimate, in acceleration units: low-pass (tau = 0.2 s) of
/// R acc_B - R e_z sum(u_cmd) / m, with the true attitude R and the commanded thrust.
std::vector<Vec3> lowPass(const Recording& rec, double mass) {
  std::vector<Vec3> out;
  Vec3 e = Vec3::Zero();
  for (std::size_t k = 0; k < rec.imu.size(); ++k) {
    const Mat3& R = rec.R_true[k];
    const Vec3 measured = R * rec.imu[k].acc_B - R.col(2) * (rec.u[k].sum() / mass);
    e += (kDt / 0.2) * (measured - e);
    out.push_back(e);
  }
  return out;
}

struct EstimatorTrace {
  std::vector<Vec3> e_f;
  double p_rms{0.0}, v_rms{0.0}, theta_rms{0.0};
};

EstimatorTrace runEstimator(const Recording& rec, const ExternalForceEstimatorOptions& opts, double t_from) {
  ExternalForceEstimator est(opts, PlantParams{}.quad);
  static_cast<void>(est.initialize(rec.x0, 0.0));
  EstimatorTrace tr;
  int n = 0;
  for (std::size_t k = 0; k < rec.imu.size(); ++k) {
    static_cast<void>(est.propagate(rec.imu[k], rec.u[k]));
    if (k % kOdometryEvery == kOdometryEvery - 1) static_cast<void>(est.update(rec.fixes[k / kOdometryEvery]));
    tr.e_f.push_back(est.externalAcceleration());
    if (rec.imu[k].t >= t_from) {
      const State13& x = rec.x_true[k];
      tr.p_rms += (x.segment<3>(0) - est.position()).squaredNorm();
      tr.v_rms += (x.segment<3>(3) - est.velocity()).squaredNorm();
      const Quat q(x(6), x(7), x(8), x(9));
      tr.theta_rms += std::pow(est.attitude().angularDistance(q), 2);
      ++n;
    }
  }
  tr.p_rms = std::sqrt(tr.p_rms / n);
  tr.v_rms = std::sqrt(tr.v_rms / n);
  tr.theta_rms = std::sqrt(tr.theta_rms / n);
  return tr;
}

double rmse(const std::vector<Vec3>& est, const Recording& rec, double t0, bool slow = false) {
  double s = 0.0;
  int n = 0;
  for (std::size_t k = 0; k < est.size(); ++k)
    if (rec.imu[k].t >= t0) {
      s += (est[k] - (slow ? rec.e_slow[k] : rec.e_true[k])).squaredNorm();
      ++n;
    }
  return std::sqrt(s / n);
}

double settling(const std::vector<Vec3>& est, const Recording& rec, double t_step, double band) {
  double last = t_step;
  for (std::size_t k = 0; k < est.size(); ++k)
    if (rec.imu[k].t >= t_step && (est[k] - rec.e_true[k]).norm() > band) last = rec.imu[k].t;
  return last - t_step;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// ---------------------------------------------------------------------------
// Timing

/// A 20 s flight with the [-1, 2, 0] wind, recorded once.
const Recording& timingRecording() {
  static const Recording rec = record(Vec3(-1.0, 2.0, 0.0), 0.25, 7, 20.0, 0.0);
  return rec;
}

void BM_EstimatorPropagate(benchmark::State& state) {
  const Recording& rec = timingRecording();
  ExternalForceEstimator est(ExternalForceEstimatorOptions{}, PlantParams{}.quad);
  static_cast<void>(est.initialize(rec.x0, 0.0));
  std::size_t k = 0;
  for (auto _ : state) {
    if (k == rec.imu.size()) {  // once per 4000 samples
      static_cast<void>(est.initialize(rec.x0, 0.0));
      k = 0;
    }
    benchmark::DoNotOptimize(est.propagate(rec.imu[k], rec.u[k]));
    ++k;
  }
  benchmark::DoNotOptimize(est.externalAcceleration());
}
BENCHMARK(BM_EstimatorPropagate);

void BM_EstimatorUpdatePoseFix(benchmark::State& state) {
  // Manual timing: the four propagations between two fixes are not timed.
  const Recording& rec = timingRecording();
  ExternalForceEstimator est(ExternalForceEstimatorOptions{}, PlantParams{}.quad);
  static_cast<void>(est.initialize(rec.x0, 0.0));
  std::size_t k = 0;
  for (auto _ : state) {
    if (k + kOdometryEvery > rec.imu.size()) {
      static_cast<void>(est.initialize(rec.x0, 0.0));
      k = 0;
    }
    for (int i = 0; i < kOdometryEvery; ++i, ++k) static_cast<void>(est.propagate(rec.imu[k], rec.u[k]));
    const OdometryMeasurement& z = rec.fixes[k / kOdometryEvery - 1];
    const auto t0 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(est.update(z));
    const auto t1 = std::chrono::steady_clock::now();
    state.SetIterationTime(std::chrono::duration<double>(t1 - t0).count());
  }
}
BENCHMARK(BM_EstimatorUpdatePoseFix)->UseManualTime();

void BM_EstimatorFixPeriod(benchmark::State& state) {
  // One 50 Hz odometry period: four propagations and one pose update (CPU time is
  // meaningful here, unlike under manual timing); update ~ this - 4 x propagate.
  const Recording& rec = timingRecording();
  ExternalForceEstimator est(ExternalForceEstimatorOptions{}, PlantParams{}.quad);
  static_cast<void>(est.initialize(rec.x0, 0.0));
  std::size_t k = 0;
  for (auto _ : state) {
    if (k + kOdometryEvery > rec.imu.size()) {
      static_cast<void>(est.initialize(rec.x0, 0.0));
      k = 0;
    }
    for (int i = 0; i < kOdometryEvery; ++i, ++k) benchmark::DoNotOptimize(est.propagate(rec.imu[k], rec.u[k]));
    benchmark::DoNotOptimize(est.update(rec.fixes[k / kOdometryEvery - 1]));
  }
}
BENCHMARK(BM_EstimatorFixPeriod);

void BM_LowPassBaselineSample(benchmark::State& state) {
  // The demo's low-pass, per IMU sample (the attitude comes from the truth there).
  const Recording& rec = timingRecording();
  const double mass = PlantParams{}.quad.mass;
  Vec3 e = Vec3::Zero();
  std::size_t k = 0;
  for (auto _ : state) {
    if (k == rec.imu.size()) k = 0;
    const Mat3& R = rec.R_true[k];
    const Vec3 measured = R * rec.imu[k].acc_B - R.col(2) * (rec.u[k].sum() / mass);
    e += (kDt / 0.2) * (measured - e);
    benchmark::DoNotOptimize(e);
    ++k;
  }
}
BENCHMARK(BM_LowPassBaselineSample);

// ---------------------------------------------------------------------------
// Accuracy, Table II cases: arg 0 -> n_f = [0, 2, 0], arg 1 -> [-1, 2, 0] m/s^2.

void BM_AccuracyTableII(benchmark::State& state) {
  const Vec3 n_f = state.range(0) == 0 ? Vec3(0.0, 2.0, 0.0) : Vec3(-1.0, 2.0, 0.0);
  const double t_step = 2.0, duration = 8.0, mass = PlantParams{}.quad.mass;
  const int seeds = 10;
  std::vector<double> slow_est_lp, slow_est, slow_lp, slow_walk02, inst_walk02, set_walk02;
  std::vector<double> rms_est, rms_lp, rms_ratio, set_est, set_lp, set5_est, set5_lp, rms_nolag, p_rms, v_rms, th_rms;
  ExternalForceEstimatorOptions no_lag;
  no_lag.motor_time_constant = 0.0;
  ExternalForceEstimatorOptions slow_walk;  // a slower e_f: closer to the mean wind
  slow_walk.external_acc_walk = 0.2;
  for (auto _ : state) {
    for (int s = 1; s <= seeds; ++s) {
      const Recording noisy = record(n_f, 0.25, s, duration, t_step);
      const Recording clean = record(n_f, 0.0, s, duration, t_step);
      const EstimatorTrace est = runEstimator(noisy, ExternalForceEstimatorOptions{}, t_step + 1.0);
      const std::vector<Vec3> lp = lowPass(noisy, mass);
      rms_est.push_back(rmse(est.e_f, noisy, t_step + 1.0));
      rms_lp.push_back(rmse(lp, noisy, t_step + 1.0));
      rms_ratio.push_back(rms_est.back() / rms_lp.back());
      slow_est.push_back(rmse(est.e_f, noisy, t_step + 1.0, true));
      std::vector<Vec3> est_lp = est.e_f;  // the estimate through the demo's 0.2 s low-pass
      for (std::size_t k = 1; k < est_lp.size(); ++k)
        est_lp[k] = est_lp[k - 1] + (kDt / 0.2) * (est.e_f[k] - est_lp[k - 1]);
      slow_est_lp.push_back(rmse(est_lp, noisy, t_step + 1.0, true));
      slow_lp.push_back(rmse(lp, noisy, t_step + 1.0, true));
      const std::vector<Vec3> est_w02 = runEstimator(noisy, slow_walk, t_step + 1.0).e_f;
      slow_walk02.push_back(rmse(est_w02, noisy, t_step + 1.0, true));
      inst_walk02.push_back(rmse(est_w02, noisy, t_step + 1.0));
      set_walk02.push_back(settling(runEstimator(clean, slow_walk, 0.0).e_f, clean, t_step, 0.1 * n_f.norm()));
      rms_nolag.push_back(rmse(runEstimator(noisy, no_lag, t_step + 1.0).e_f, noisy, t_step + 1.0));
      p_rms.push_back(est.p_rms);
      v_rms.push_back(est.v_rms);
      th_rms.push_back(est.theta_rms);
      const std::vector<Vec3> est_clean = runEstimator(clean, ExternalForceEstimatorOptions{}, 0.0).e_f;
      const std::vector<Vec3> lp_clean = lowPass(clean, mass);
      set_est.push_back(settling(est_clean, clean, t_step, 0.1 * n_f.norm()));
      set_lp.push_back(settling(lp_clean, clean, t_step, 0.1 * n_f.norm()));
      set5_est.push_back(settling(est_clean, clean, t_step, 0.05 * n_f.norm()));
      set5_lp.push_back(settling(lp_clean, clean, t_step, 0.05 * n_f.norm()));
    }
  }
  state.counters["ef_rmse_est"] = median(rms_est);
  state.counters["ef_rmse_lowpass"] = median(rms_lp);
  state.counters["rmse_ratio"] = median(rms_ratio);
  state.counters["ef_rmse_est_no_lag_model"] = median(rms_nolag);
  state.counters["settle_est_s"] = median(set_est);
  state.counters["settle_lowpass_s"] = median(set_lp);
  state.counters["settle_est_max_s"] = *std::max_element(set_est.begin(), set_est.end());
  state.counters["slow_rmse_est"] = median(slow_est);
  state.counters["slow_rmse_lowpass"] = median(slow_lp);
  state.counters["slow_rmse_est_lowpassed"] = median(slow_est_lp);
  state.counters["walk02_rmse"] = median(inst_walk02);
  state.counters["walk02_slow_rmse"] = median(slow_walk02);
  state.counters["walk02_settle_s"] = median(set_walk02);
  state.counters["settle5_est_s"] = median(set5_est);
  state.counters["settle5_lowpass_s"] = median(set5_lp);
  state.counters["p_rmse_m"] = median(p_rms);
  state.counters["v_rmse_mps"] = median(v_rms);
  state.counters["att_rmse_rad"] = median(th_rms);
}
BENCHMARK(BM_AccuracyTableII)->Arg(0)->Arg(1)->Iterations(1)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();

// Tests of the estimation module (ExternalForceEstimator) and of sim/Odometry.
//
// The references are independent of the estimator: the simulator's ground truth
// (sim/Plant's state and modelErrorForceW(), the Imu's biases), chi-square quantiles
// computed here (Wilson-Hilferty), and Eigen's eigen-solver for definiteness.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <limits>
#include <vector>

#include "kinojgm/kinojgm.hpp"
#include "mpc_alloc_counter.hpp"

namespace kinojgm {
namespace {

using State13 = ExternalForceEstimator::State;
using Idx = EstimatorErrorIndex;

// ---------------------------------------------------------------------------
// A small closed loop: a position PD + geometric attitude controller on the true
// state (the estimator is only observed, never in the loop, so its errors cannot
// feed back into the truth).

struct Reference {
  Vec3 p{Vec3::Zero()}, v{Vec3::Zero()}, a{Vec3::Zero()};
};

/// Hover at `centre`, or (radius > 0) a horizontal circle at omega [rad/s].
Reference reference(double t, const Vec3& centre, double radius, double omega) {
  Reference r;
  r.p = centre;
  if (radius > 0.0) {
    const double c = std::cos(omega * t), s = std::sin(omega * t);
    r.p += Vec3(radius * c, radius * s, 0.3 * s);
    r.v = Vec3(-radius * omega * s, radius * omega * c, 0.3 * omega * c);
    r.a = Vec3(-radius * omega * omega * c, -radius * omega * omega * s, -0.3 * omega * omega * s);
  }
  return r;
}

/// `soft` scales the gains down for a controller sampled at 20 Hz.
Eigen::Vector4d control(const Plant& plant, const Reference& ref, double soft = 1.0) {
  const QuadrotorParams& qp = plant.params().quad;
  const Vec3 a_des = ref.a + 6.0 * soft * (ref.p - plant.position()) + 4.0 * soft * (ref.v - plant.velocity()) +
                     Vec3(0.0, 0.0, qp.gravity);
  const Mat3 R = plant.attitude().normalized().toRotationMatrix();
  const Vec3 z_des = a_des.normalized();
  const Vec3 y_des = z_des.cross(Vec3::UnitX()).normalized();
  Mat3 R_des;
  R_des.col(0) = y_des.cross(z_des);
  R_des.col(1) = y_des;
  R_des.col(2) = z_des;
  const Mat3 E = 0.5 * (R_des.transpose() * R - R.transpose() * R_des);
  const Vec3 e_R(E(2, 1), E(0, 2), E(1, 0));
  const Vec3 w = plant.bodyRates();
  const Vec3 J = qp.inertia_diag;
  const Vec3 tau = J.cwiseProduct(-100.0 * soft * soft * e_R - 15.0 * soft * w) + w.cross(J.cwiseProduct(w));
  const double thrust = qp.mass * a_des.dot(R.col(2));
  const Eigen::Vector4d wrench(thrust, tau.x(), tau.y(), tau.z());
  return qp.allocationMatrix().inverse() * wrench;
}

struct ScenarioConfig {
  double duration{8.0};     // [s]
  double imu_dt{0.005};     // 200 Hz
  int odometry_every{4};    // 50 Hz fixes
  double wind_step_t{0.0};  // the wind is off before this time [s]
  WindParams wind{};
  ImuParams imu{};
  OdometryParams odometry{};
  double radius{0.0};       // 0: hover
  double omega{1.0};
  std::uint64_t seed{1};
  double control_softness{1.0};
  bool known_drag{false};   // pass the true drag as known_acc_W
  ExternalForceEstimatorOptions options{};
};

/// Per-sample record of truth and estimate.
struct Sample {
  double t;
  Vec3 dp, dv, dtheta, def;  // truth - estimate
  Vec3 e_true, e_est;
  Eigen::Matrix<double, 18, 18> P;
  Vec3 b_a_true, b_a_est, b_g_true, b_g_est;
};

struct Flight {
  std::vector<Sample> samples;
  int failed_calls{0};
  int gated{0};
  Check final_health{};
};

Flight simulate(const ScenarioConfig& cfg) {
  PlantParams pp;
  Plant plant(pp);
  const Vec3 start(0.0, 0.0, 2.0);
  const Reference r0 = reference(0.0, start, cfg.radius, cfg.omega);
  State13 x0 = Plant::Model::hoverState(r0.p);
  x0.segment<3>(StateIndex::kV) = r0.v;
  EXPECT_TRUE(plant.reset(x0));
  WindParams wp = cfg.wind;
  wp.seed = cfg.seed;
  const Wind wind(wp);
  ImuParams ip = cfg.imu;
  ip.seed = cfg.seed + 1000;
  Imu imu(ip);
  OdometryParams op = cfg.odometry;
  op.seed = cfg.seed + 2000;
  Odometry odo(op);
  ExternalForceEstimator est(cfg.options, pp.quad);
  EXPECT_TRUE(est.initialize(x0, 0.0));

  Flight run;
  const int steps = static_cast<int>(std::lround(cfg.duration / cfg.imu_dt));
  run.samples.reserve(steps);
  const double m = pp.quad.mass;
  for (int k = 0; k < steps; ++k) {
    const double t = k * cfg.imu_dt;
    const Eigen::Vector4d u = control(plant, reference(t, start, cfg.radius, cfg.omega), cfg.control_softness);
    const Vec3 a_dist = t >= cfg.wind_step_t ? wind.acceleration(t) : Vec3::Zero();
    EXPECT_TRUE(plant.step(u, a_dist, cfg.imu_dt));
    const ImuSample s = imu.measure(plant, cfg.imu_dt);
    const Vec3 known = cfg.known_drag ? plant.dragAccelerationW() : Vec3::Zero();
    if (const Check c = est.propagate(s, u, known); !c) {
      ++run.failed_calls;
      ADD_FAILURE() << "propagate at t = " << t << ": " << c;
    }
    if ((k + 1) % cfg.odometry_every == 0) {
      if (const Check c = est.update(odo.measure(plant, cfg.odometry_every * cfg.imu_dt));
          c.status() == Status::kInfeasible) {
        ++run.gated;  // the 1 - 1e-6 gate rejects a good block about once in 10^6
      } else if (!c) {
        ++run.failed_calls;
        ADD_FAILURE() << "update at t = " << t << ": " << c << " (NIS " << est.diagnostics().nis << ")";
      }
    }
    Sample smp;
    smp.t = plant.time();
    smp.dp = plant.position() - est.position();
    smp.dv = plant.velocity() - est.velocity();
    const Quat dq = est.attitude().conjugate() * plant.attitude().normalized();
    smp.dtheta = mpc::so3Log(mpc::QuatCoeffs(dq.w(), dq.x(), dq.y(), dq.z()));
    smp.e_true = plant.modelErrorForceW() / m - known;
    smp.e_est = est.externalAcceleration();
    smp.def = smp.e_true - smp.e_est;
    smp.P = est.covariance();
    smp.b_a_true = imu.accelBias();
    smp.b_a_est = est.accelBias();
    smp.b_g_true = imu.gyroBias();
    smp.b_g_est = est.gyroBias();
    run.samples.push_back(smp);
  }
  run.final_health = est.health();
  return run;
}

double nees(const Vec3& e, const Eigen::Matrix<double, 18, 18>& P, int i) {
  return e.dot(P.block<3, 3>(i, i).ldlt().solve(e));
}

/// Chi-square quantile by the Wilson-Hilferty approximation (relative error below
/// 1 % for k >= 10 dof). z is the standard normal quantile.
double chi2Quantile(double k, double z) {
  const double h = 2.0 / (9.0 * k);
  return k * std::pow(1.0 - h + z * std::sqrt(h), 3.0);
}

double rms(const std::vector<Sample>& s, double t0, double t1, Vec3 Sample::*field) {
  double sum = 0.0;
  int n = 0;
  for (const Sample& x : s)
    if (x.t >= t0 && x.t <= t1) {
      sum += (x.*field).squaredNorm();
      ++n;
    }
  return n > 0 ? std::sqrt(sum / n) : std::numeric_limits<double>::quiet_NaN();
}

// ---------------------------------------------------------------------------
// Options and inputs

TEST(ExternalForceEstimatorOptions, DefaultsAreValidAndEachBadFieldIsNamed) {
  EXPECT_TRUE(ExternalForceEstimatorOptions{}.validate());
  ExternalForceEstimatorOptions o;
  o.accel_noise_density = 0.0;
  EXPECT_EQ(o.validate().status(), Status::kInvalidArgument);
  EXPECT_NE(o.validate().message().find("accel_noise_density"), std::string::npos);
  o = {};
  o.external_acc_walk = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(o.validate().message().find("external_acc_walk"), std::string::npos);
  o = {};
  o.initial_attitude_sigma = -1.0;
  EXPECT_FALSE(o.validate());
  o = {};
  o.max_consecutive_rejections = 0;
  EXPECT_FALSE(o.validate());
  o = {};
  o.innovation_gate = std::numeric_limits<double>::infinity();  // no gate is allowed
  EXPECT_TRUE(o.validate());
  o.motor_time_constant = -0.01;
  EXPECT_THROW(ExternalForceEstimator(o, QuadrotorParams{}), std::invalid_argument);
  QuadrotorParams bad_quad;
  bad_quad.mass = 0.0;
  EXPECT_THROW(ExternalForceEstimator(ExternalForceEstimatorOptions{}, bad_quad), std::invalid_argument);
}

TEST(ExternalForceEstimatorOptions, ImuConversionTurnsPerSampleSigmaIntoDensity) {
  ImuParams ip;
  ip.accel_noise_sigma = 0.04;
  ip.gyro_noise_sigma = 0.003;
  const ExternalForceEstimatorOptions o = estimatorOptionsForImu(ip, 0.01);
  EXPECT_DOUBLE_EQ(o.accel_noise_density, 0.004);
  EXPECT_DOUBLE_EQ(o.gyro_noise_density, 0.0003);
  // The defaults are ImuParams' defaults at 200 Hz.
  const ExternalForceEstimatorOptions d = estimatorOptionsForImu(ImuParams{}, 0.005);
  EXPECT_NEAR(d.accel_noise_density, ExternalForceEstimatorOptions{}.accel_noise_density, 1e-7);
  EXPECT_NEAR(d.gyro_noise_density, ExternalForceEstimatorOptions{}.gyro_noise_density, 1e-8);
}

TEST(OdometryMeasurement, RejectsNonFiniteValuesZeroQuaternionAndIndefiniteCovariance) {
  OdometryMeasurement z;
  EXPECT_TRUE(z.validate());
  z.p_W.x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(z.validate());
  z = {};
  z.has_attitude = true;
  z.q_W_B = Quat(0.0, 0.0, 0.0, 0.0);
  EXPECT_NE(z.validate().message().find("zero norm"), std::string::npos);
  z = {};
  z.cov_p(0, 1) = 1.0;  // not symmetric
  EXPECT_FALSE(z.validate());
  z = {};
  z.cov_p = Vec3(1e-4, 1e-4, -1e-4).asDiagonal();  // symmetric, indefinite
  EXPECT_FALSE(z.validate());
  z = {};
  z.cov_v = Mat3::Zero();  // unused block: not checked
  EXPECT_TRUE(z.validate());
  z.has_velocity = true;
  EXPECT_FALSE(z.validate());
}

TEST(Odometry, ReadsThePlantWithTheStatedNoiseAndNoDriftWhenDisabled) {
  Plant plant;
  ASSERT_TRUE(plant.reset(Plant::Model::hoverState(Vec3(1.0, 2.0, 3.0))));
  OdometryParams op;
  op.position_drift_walk = 0.0;
  op.yaw_drift_walk = 0.0;
  op.with_velocity = true;
  Odometry odo(op);
  double sp = 0.0, sa = 0.0;
  const int n = 4000;
  for (int i = 0; i < n; ++i) {
    const OdometryMeasurement z = odo.measure(plant, 0.02);
    ASSERT_TRUE(z.validate());
    ASSERT_TRUE(z.has_attitude && z.has_velocity);
    sp += (z.p_W - plant.position()).squaredNorm();
    const Quat dq = plant.attitude().conjugate() * z.q_W_B;
    sa += std::pow(2.0 * std::asin(std::min(1.0, dq.vec().norm())), 2);
  }
  EXPECT_NEAR(std::sqrt(sp / (3 * n)), op.position_sigma, 0.05 * op.position_sigma);
  EXPECT_NEAR(std::sqrt(sa / (3 * n)), op.attitude_sigma, 0.05 * op.attitude_sigma);
  EXPECT_EQ(odo.positionDrift(), Vec3::Zero());
  OdometryParams bad;
  bad.position_sigma = 0.0;
  EXPECT_THROW(Odometry{bad}, std::invalid_argument);
}

// ---------------------------------------------------------------------------
// Propagation against the simulator

TEST(ExternalForceEstimator, PropagationWithPerfectImuFollowsThePlantWithoutOdometry) {
  // No drag, lag, wind or IMU noise: the plant is the nominal model, so dead
  // reckoning on the commanded thrust and the gyro alone must follow it.
  PlantParams pp;
  pp.linear_drag.setZero();
  pp.quadratic_drag.setZero();
  pp.motor_time_constant = 0.0;
  Plant plant(pp);
  ASSERT_TRUE(plant.reset(Plant::Model::hoverState(Vec3(0, 0, 2))));
  ImuParams ip;
  ip.accel_noise_sigma = ip.gyro_noise_sigma = ip.accel_bias_walk = ip.gyro_bias_walk = 0.0;
  Imu imu(ip);
  ExternalForceEstimatorOptions o;
  o.motor_time_constant = 0.0;
  ExternalForceEstimator est(o, pp.quad);
  ASSERT_TRUE(est.initialize(plant.state(), 0.0));
  const double dt = 0.005;
  for (int k = 0; k < 400; ++k) {
    const double t = k * dt;
    // Open-loop manoeuvre: differential thrust rolls and pitches the vehicle.
    const double h = pp.quad.hoverThrust();
    const Eigen::Vector4d u(h + 0.02 * std::sin(3 * t), h - 0.02 * std::cos(2 * t), h - 0.02 * std::sin(3 * t),
                            h + 0.02 * std::cos(2 * t));
    ASSERT_TRUE(plant.step(u, Vec3::Zero(), dt));
    ASSERT_TRUE(est.propagate(imu.measure(plant, dt), u));
  }
  EXPECT_LT((est.position() - plant.position()).norm(), 5e-3);
  EXPECT_LT((est.velocity() - plant.velocity()).norm(), 5e-3);
  EXPECT_LT(est.attitude().angularDistance(plant.attitude()), 1e-3);
  EXPECT_LT(est.externalAcceleration().norm(), 0.02);
  EXPECT_LT((est.bodyRate() - plant.bodyRates()).norm(), 1e-3);
  EXPECT_EQ(est.diagnostics().propagations, 400);
}

TEST(ExternalForceEstimator, NeesOfPositionVelocityAndForceIsWithinChiSquareBoundsOverMonteCarloRuns) {
  // Table II disturbance [-1, 2, 0] m/s^2 with the bounded noise, circling at 2 m.
  const int runs = 24;
  std::vector<Flight> results;
  for (int r = 0; r < runs; ++r) {
    ScenarioConfig cfg;
    cfg.duration = 6.0;
    cfg.radius = 2.0;
    cfg.wind.nominal_acc = Vec3(-1.0, 2.0, 0.0);
    cfg.seed = 100 + r;
    // The odometry's drift is not modelled by the filter (a real VIO does not report
    // it either), so consistency is checked on white odometry noise only.
    cfg.odometry.position_drift_walk = 0.0;
    cfg.odometry.yaw_drift_walk = 0.0;
    results.push_back(simulate(cfg));
    ASSERT_EQ(results.back().failed_calls, 0);
    EXPECT_LE(results.back().gated, 2);
  }
  const std::size_t n = results[0].samples.size();
  const double lo = chi2Quantile(3.0 * runs, -1.959964) / runs;
  const double hi = chi2Quantile(3.0 * runs, 1.959964) / runs;
  for (int block : {Idx::kP, Idx::kV, Idx::kEf}) {
    double mean = 0.0;
    int inside = 0, counted = 0;
    for (std::size_t k = n / 6; k < n; ++k) {  // after the first second
      double avg = 0.0;
      for (const Flight& run : results) {
        const Sample& s = run.samples[k];
        const Vec3& e = block == Idx::kP ? s.dp : block == Idx::kV ? s.dv : s.def;
        avg += nees(e, s.P, block) / runs;
      }
      mean += avg;
      inside += (avg >= lo && avg <= hi);
      ++counted;
    }
    mean /= counted;
    const double frac = static_cast<double>(inside) / counted;
    RecordProperty("nees_block_" + std::to_string(block), std::to_string(mean) + " in-band " + std::to_string(frac));
    std::printf("block %d: mean NEES %.3f (3 ideal), fraction of steps within [%.2f, %.2f]: %.3f\n", block, mean, lo,
                hi, frac);
    EXPECT_GT(mean, lo) << "block " << block;
    EXPECT_LT(mean, hi) << "block " << block;
    // Per step, the run-average NEES must lie in the band most of the time. For e_f the
    // truth is not a random walk but Wind's noise, redrawn at the same 50 ms instants
    // in every run, so right after each redraw all runs are off together: a lower
    // fraction (measured 0.74 with this seed set) is expected and the bar is lower.
    EXPECT_GT(frac, block == Idx::kEf ? 0.65 : 0.9) << "block " << block;
  }
}


/// Time from t_step until the e_f error stays below `band` for good [s].
double settlingTime(const std::vector<Sample>& s, double t_step, double band) {
  double last_out = t_step;
  for (const Sample& x : s)
    if (x.t >= t_step && x.def.norm() > band) last_out = x.t;
  return last_out - t_step;
}

class WindStep : public ::testing::TestWithParam<Vec3> {};

TEST_P(WindStep, ForceEstimateSettlesWithin0p3sAndTracksTheNoisyWindWithinBound) {
  const Vec3 n_f = GetParam();
  ScenarioConfig cfg;
  cfg.duration = 6.0;
  cfg.wind_step_t = 2.0;
  cfg.wind.nominal_acc = n_f;
  // Settling on the clean step: within 10 % of the step for good.
  cfg.wind.noise_sigma = 0.0;
  const Flight clean = simulate(cfg);
  ASSERT_EQ(clean.failed_calls, 0);
  const double t_settle = settlingTime(clean.samples, cfg.wind_step_t, 0.1 * n_f.norm());
  // With the paper's noise (per-axis 0.25 m/s^2, norm bounded at 0.5, redrawn at 20 Hz):
  // the RMSE of e_f against the true instantaneous model error after settling.
  cfg.wind.noise_sigma = 0.25;
  const Flight noisy = simulate(cfg);
  ASSERT_EQ(noisy.failed_calls, 0);
  const double e_rms = rms(noisy.samples, cfg.wind_step_t + 1.0, cfg.duration, &Sample::def);
  std::printf("n_f [%.0f %.0f %.0f]: settling %.3f s, steady RMSE %.4f m/s^2\n", n_f.x(), n_f.y(), n_f.z(), t_settle,
              e_rms);
  EXPECT_LT(t_settle, 0.3);
  EXPECT_LT(e_rms, 0.1);
}

INSTANTIATE_TEST_SUITE_P(TableII, WindStep, ::testing::Values(Vec3(0.0, 2.0, 0.0), Vec3(-1.0, 2.0, 0.0)));

// ---------------------------------------------------------------------------
// Biases, known accelerations, motor lag

class BiasObservability : public ::testing::TestWithParam<double> {};

TEST_P(BiasObservability, ConstantAccelAndGyroBiasesAreEstimated) {
  ScenarioConfig cfg;
  cfg.duration = 15.0;
  cfg.radius = GetParam();  // 0: hovering, 2 m: circling
  cfg.wind.nominal_acc = Vec3(0.0, 2.0, 0.0);
  cfg.imu.accel_bias_init = Vec3(0.15, -0.1, 0.08);
  cfg.imu.gyro_bias_init = Vec3(0.01, -0.005, 0.008);
  cfg.imu.accel_bias_walk = 0.0;
  cfg.imu.gyro_bias_walk = 0.0;
  const Flight run = simulate(cfg);
  ASSERT_EQ(run.failed_calls, 0);
  const Sample& last = run.samples.back();
  const Vec3 ba_err = last.b_a_true - last.b_a_est;
  const Vec3 bg_err = last.b_g_true - last.b_g_est;
  std::printf("radius %.0f m: |b_a error| %.4f m/s^2 (bias %.3f), |b_g error| %.5f rad/s (bias %.4f)\n", cfg.radius,
              ba_err.norm(), last.b_a_true.norm(), bg_err.norm(), last.b_g_true.norm());
  EXPECT_LT(ba_err.norm(), 0.1 * last.b_a_true.norm());
  EXPECT_LT(bg_err.norm(), 0.1 * last.b_g_true.norm());
  // The bias is not mistaken for wind: e_f is right once the bias is known.
  EXPECT_LT(rms(run.samples, 10.0, cfg.duration, &Sample::def), 0.1);
  // And its covariance says so (3-sigma).
  EXPECT_LT(ba_err.norm(), 3.0 * std::sqrt(last.P.block<3, 3>(Idx::kBa, Idx::kBa).trace()));
}

INSTANTIATE_TEST_SUITE_P(HoverAndCircle, BiasObservability, ::testing::Values(0.0, 2.0));

TEST(ExternalForceEstimator, KnownAccelerationIsLeftOutOfTheForceEstimate) {
  // Circling at 3 m/s: the drag is about 1 m/s^2. Passed as known_acc_W, e_f must hold
  // only the wind; not passed, e_f holds drag + wind (the truth of simulate() follows).
  ScenarioConfig cfg;
  cfg.duration = 6.0;
  cfg.radius = 2.0;
  cfg.omega = 1.5;
  cfg.wind.nominal_acc = Vec3(-1.0, 2.0, 0.0);
  cfg.known_drag = true;
  const Flight with = simulate(cfg);
  cfg.known_drag = false;
  const Flight without = simulate(cfg);
  ASSERT_EQ(with.failed_calls + without.failed_calls, 0);
  double drag_rms = 0.0;
  int n = 0;
  for (std::size_t k = 0; k < with.samples.size(); ++k)
    if (with.samples[k].t > 1.0) {
      drag_rms += (without.samples[k].e_true - with.samples[k].e_true).squaredNorm();
      ++n;
    }
  drag_rms = std::sqrt(drag_rms / n);
  EXPECT_GT(drag_rms, 0.5);
  EXPECT_LT(rms(with.samples, 1.0, cfg.duration, &Sample::def), 0.1);
  EXPECT_LT(rms(without.samples, 1.0, cfg.duration, &Sample::def), 0.1);
}

/// Largest e_f error within 0.2 s after a +20 % collective thrust step at t = 1 s.
double thrustStepPeakError(double estimator_lag) {
  PlantParams pp;  // 30 ms motor lag
  Plant plant(pp);
  EXPECT_TRUE(plant.reset(Plant::Model::hoverState(Vec3(0, 0, 2))));
  ImuParams ip;
  Imu imu(ip);
  ExternalForceEstimatorOptions o;
  o.motor_time_constant = estimator_lag;
  ExternalForceEstimator est(o, pp.quad);
  EXPECT_TRUE(est.initialize(plant.state(), 0.0));
  Odometry odo;
  double peak = 0.0;
  for (int k = 0; k < 300; ++k) {
    const double t = k * 0.005;
    const Eigen::Vector4d u = Eigen::Vector4d::Constant(pp.quad.hoverThrust() * (t >= 1.0 ? 1.2 : 1.0));
    EXPECT_TRUE(plant.step(u, Vec3::Zero(), 0.005));
    EXPECT_TRUE(est.propagate(imu.measure(plant, 0.005), u));
    if ((k + 1) % 4 == 0) {
      EXPECT_TRUE(est.update(odo.measure(plant, 0.02)));
    }
    if (plant.time() > 1.0 && plant.time() < 1.2)
      peak = std::max(peak, (plant.modelErrorForceW() / pp.quad.mass - est.externalAcceleration()).norm());
  }
  return peak;
}

TEST(ExternalForceEstimator, ModellingTheMotorLagRemovesTheForceTransientOfAThrustStep) {
  // The command jumps by 0.2 m g; the rotors follow in 30 ms. Taking the command for
  // the thrust shows the difference as a false e_f of up to 0.2 g = 2 m/s^2.
  const double with_lag = thrustStepPeakError(0.03);
  const double without = thrustStepPeakError(0.0);
  std::printf("peak e_f error after a thrust step: %.3f m/s^2 with the lag model, %.3f without\n", with_lag, without);
  EXPECT_LT(with_lag, 0.15);
  EXPECT_GT(without, 1.0);
}

// ---------------------------------------------------------------------------
// Bad input, gating, divergence, covariance, allocation

struct Snapshot {
  State13 x;
  Vec3 e_f, b_a, b_g;
  ExternalForceEstimator::Covariance P;
  double t;
  explicit Snapshot(const ExternalForceEstimator& e)
      : x(e.state()), e_f(e.externalAcceleration()), b_a(e.accelBias()), b_g(e.gyroBias()), P(e.covariance()),
        t(e.time()) {}
  bool operator==(const Snapshot& o) const {
    return x == o.x && e_f == o.e_f && b_a == o.b_a && b_g == o.b_g && P == o.P && t == o.t;
  }
};

/// An estimator after 1 s of hover with IMU and odometry, plus its plant and sensors.
struct Rig {
  PlantParams pp{};
  Plant plant{pp};
  Imu imu{ImuParams{}};
  Odometry odo{OdometryParams{}};
  ExternalForceEstimator est{ExternalForceEstimatorOptions{}, pp.quad};
  Eigen::Vector4d u{Eigen::Vector4d::Constant(pp.quad.hoverThrust())};
  Rig() {
    EXPECT_TRUE(plant.reset(Plant::Model::hoverState(Vec3(0, 0, 2))));
    EXPECT_TRUE(est.initialize(plant.state(), 0.0));
    run(200);
  }
  ImuSample step() {
    EXPECT_TRUE(plant.step(u, Vec3(0.0, 1.0, 0.0), 0.005));
    return imu.measure(plant, 0.005);
  }
  void run(int n) {
    for (int k = 0; k < n; ++k) {
      EXPECT_TRUE(est.propagate(step(), u));
      if (k % 4 == 3) {
        EXPECT_TRUE(est.update(odo.measure(plant, 0.02)));
      }
    }
  }
};

TEST(ExternalForceEstimator, BadInputIsRefusedWithAStatusAndChangesNothing) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  {
    ExternalForceEstimator fresh(ExternalForceEstimatorOptions{}, QuadrotorParams{});
    EXPECT_EQ(fresh.propagate(ImuSample{}, Eigen::Vector4d::Ones()).status(), Status::kInvalidArgument);
    EXPECT_EQ(fresh.update(OdometryMeasurement{}).status(), Status::kInvalidArgument);
    EXPECT_EQ(fresh.health().status(), Status::kInvalidArgument);
    State13 x = Plant::Model::hoverState();
    x.segment<4>(StateIndex::kQ).setZero();
    EXPECT_EQ(fresh.initialize(x, 0.0).status(), Status::kInvalidArgument);
    x = Plant::Model::hoverState();
    x(0) = nan;
    EXPECT_EQ(fresh.initialize(x, 0.0).status(), Status::kInvalidArgument);
    EXPECT_FALSE(fresh.initialized());
  }
  Rig rig;
  const Snapshot before(rig.est);
  ImuSample s = rig.step();
  auto refused = [&](const Check& c, const char* what) {
    EXPECT_EQ(c.status(), Status::kInvalidArgument) << what;
    EXPECT_FALSE(c.message().empty()) << what;
    EXPECT_TRUE(Snapshot(rig.est) == before) << what;
  };
  ImuSample bad = s;
  bad.acc_B.x() = nan;
  refused(rig.est.propagate(bad, rig.u), "NaN accelerometer");
  bad = s;
  bad.gyro_B.z() = std::numeric_limits<double>::infinity();
  refused(rig.est.propagate(bad, rig.u), "Inf gyro");
  bad = s;
  bad.t = rig.est.time() - 0.001;
  refused(rig.est.propagate(bad, rig.u), "negative dt");
  bad.t = rig.est.time();
  refused(rig.est.propagate(bad, rig.u), "zero dt");
  bad.t = rig.est.time() + 0.5;
  refused(rig.est.propagate(bad, rig.u), "IMU gap");
  refused(rig.est.propagate(s, Eigen::Vector4d::Constant(nan)), "NaN thrust");
  refused(rig.est.propagate(s, rig.u, Vec3(nan, 0, 0)), "NaN known acceleration");

  OdometryMeasurement z = rig.odo.measure(rig.plant, 0.0);
  z.t = rig.est.time();
  OdometryMeasurement zb = z;
  zb.q_W_B = Quat(0, 0, 0, 0);
  refused(rig.est.update(zb), "zero quaternion");
  zb = z;
  zb.cov_p(2, 2) = -1e-4;
  refused(rig.est.update(zb), "indefinite covariance");
  zb = z;
  zb.cov_theta(0, 1) = 1e-3;
  refused(rig.est.update(zb), "asymmetric covariance");
  zb = z;
  zb.p_W.y() = nan;
  refused(rig.est.update(zb), "NaN position");
  zb = z;
  zb.t = rig.est.time() - 0.3;
  refused(rig.est.update(zb), "stale fix");
  zb.t = rig.est.time() + 0.05;
  refused(rig.est.update(zb), "fix from the future");
  zb.t = rig.est.time() - 0.01;  // older than the last fused fix (at the filter's time)
  refused(rig.est.update(zb), "out-of-order fix");

  // And the filter still works.
  EXPECT_TRUE(rig.est.propagate(s, rig.u));
  EXPECT_TRUE(rig.est.health());
}

TEST(ExternalForceEstimator, OutlierFixesAreGatedAndTooManyInARowMarkDivergenceUntilReinitialised) {
  Rig rig;
  rig.run(4);
  const long fused = rig.est.diagnostics().updates_fused;
  for (int i = 0; i < rig.est.options().max_consecutive_rejections; ++i) {
    EXPECT_TRUE(rig.est.propagate(rig.step(), rig.u));
    const Snapshot before(rig.est);
    OdometryMeasurement z = rig.odo.measure(rig.plant, 0.005);
    z.p_W.x() += 1.0;  // a 1 m jump: 100 sigma
    const Check c = rig.est.update(z);
    EXPECT_EQ(c.status(), Status::kInfeasible);
    EXPECT_TRUE(Snapshot(rig.est) == before);
    EXPECT_GT(rig.est.diagnostics().nis, rig.est.options().innovation_gate);
  }
  EXPECT_EQ(rig.est.diagnostics().updates_fused, fused);
  EXPECT_EQ(rig.est.diagnostics().updates_rejected, rig.est.options().max_consecutive_rejections);
  EXPECT_EQ(rig.est.health().status(), Status::kNumericalError);
  EXPECT_EQ(rig.est.propagate(rig.step(), rig.u).status(), Status::kNumericalError);
  // Re-initialised from the odometry, it works again.
  EXPECT_TRUE(rig.est.initialize(rig.plant.state(), rig.plant.time()));
  EXPECT_TRUE(rig.est.health());
  rig.run(40);
  EXPECT_LT((rig.est.position() - rig.plant.position()).norm(), 0.05);
  rig.est.reset();
  EXPECT_FALSE(rig.est.initialized());
  EXPECT_EQ(rig.est.propagate(rig.step(), rig.u).status(), Status::kInvalidArgument);
}

TEST(ExternalForceEstimator, CovarianceStaysSymmetricPositiveDefiniteOnALongFlight) {
  PlantParams pp;
  Plant plant(pp);
  ASSERT_TRUE(plant.reset(Plant::Model::hoverState(Vec3(0, 0, 2))));
  WindParams wp;
  wp.nominal_acc = Vec3(-1.0, 2.0, 0.0);
  wp.gust_amplitude = 0.5;
  const Wind wind(wp);
  Imu imu;
  OdometryParams op;
  op.with_velocity = true;
  Odometry odo(op);
  ExternalForceEstimator est(ExternalForceEstimatorOptions{}, pp.quad);
  ASSERT_TRUE(est.initialize(plant.state(), 0.0));
  double min_eig = std::numeric_limits<double>::infinity();
  for (int k = 0; k < 6000; ++k) {  // 30 s, circling
    const double t = k * 0.005;
    const Eigen::Vector4d u = control(plant, reference(t, Vec3(0, 0, 2), 2.0, 1.0));
    ASSERT_TRUE(plant.step(u, wind.acceleration(t), 0.005));
    ASSERT_TRUE(est.propagate(imu.measure(plant, 0.005), u));
    if (k % 4 == 3) {
      const Check c = est.update(odo.measure(plant, 0.02));
      ASSERT_TRUE(c || c.status() == Status::kInfeasible) << c;
    }
    if (k % 50 == 0) {
      const auto& P = est.covariance();
      ASSERT_TRUE(P == P.transpose()) << "t = " << t;
      const Eigen::SelfAdjointEigenSolver<ExternalForceEstimator::Covariance> eig(P);
      min_eig = std::min(min_eig, eig.eigenvalues().minCoeff());
    }
  }
  EXPECT_GT(min_eig, 0.0);
  EXPECT_TRUE(est.health());
}

TEST(ExternalForceEstimator, DelayedFixesAreShiftedToTheFilterTime) {
  // Fixes arrive 20 ms late while the vehicle flies at 2 m/s (4 cm of travel).
  PlantParams pp;
  Plant plant(pp);
  const Reference r0 = reference(0.0, Vec3(0, 0, 2), 2.0, 1.0);
  State13 x0 = Plant::Model::hoverState(r0.p);
  x0.segment<3>(StateIndex::kV) = r0.v;
  ASSERT_TRUE(plant.reset(x0));
  Imu imu;
  OdometryParams op;
  op.position_drift_walk = op.yaw_drift_walk = 0.0;
  Odometry odo(op);
  ExternalForceEstimator est(ExternalForceEstimatorOptions{}, pp.quad);
  ASSERT_TRUE(est.initialize(x0, 0.0));
  std::vector<OdometryMeasurement> queue;
  double err = 0.0;
  int n = 0;
  for (int k = 0; k < 1200; ++k) {
    const double t = k * 0.005;
    const Eigen::Vector4d u = control(plant, reference(t, Vec3(0, 0, 2), 2.0, 1.0));
    ASSERT_TRUE(plant.step(u, Vec3::Zero(), 0.005));
    ASSERT_TRUE(est.propagate(imu.measure(plant, 0.005), u));
    if (k % 4 == 3) queue.push_back(odo.measure(plant, 0.02));
    if (k % 4 == 3 && queue.size() > 1) {  // the fix of 4 samples ago
      const Check c = est.update(queue[queue.size() - 2]);
      ASSERT_TRUE(c) << c;
    }
    if (t > 1.0) {
      err += (est.position() - plant.position()).squaredNorm();
      ++n;
    }
  }
  EXPECT_LT(std::sqrt(err / n), 0.01);
}

TEST(ExternalForceEstimator, PropagateAndUpdateAllocateNothing) {
  Rig rig;
  std::vector<ImuSample> imu;
  std::vector<OdometryMeasurement> fixes;
  imu.reserve(400);
  fixes.reserve(100);
  for (int k = 0; k < 400; ++k) {
    imu.push_back(rig.step());
    if (k % 4 == 3) fixes.push_back(rig.odo.measure(rig.plant, 0.02));
  }
  int failures = 0;
  const testing::AllocationCounter counter;
  for (int k = 0; k < 400; ++k) {
    failures += !rig.est.propagate(imu[k], rig.u, Vec3(0.01, 0.0, 0.0));
    if (k % 4 == 3) failures += !rig.est.update(fixes[k / 4]);
  }
  const long allocations = counter.count();
  EXPECT_EQ(failures, 0);
  EXPECT_EQ(allocations, 0);
}

TEST(ExternalForceEstimator, SameSeedGivesBitIdenticalEstimates) {
  ScenarioConfig cfg;
  cfg.duration = 2.0;
  cfg.radius = 2.0;
  cfg.wind.nominal_acc = Vec3(-1.0, 2.0, 0.0);
  const Flight a = simulate(cfg), b = simulate(cfg);
  ASSERT_EQ(a.samples.size(), b.samples.size());
  for (std::size_t k = 0; k < a.samples.size(); ++k) {
    ASSERT_EQ(a.samples[k].e_est, b.samples[k].e_est);
    ASSERT_EQ(a.samples[k].P, b.samples[k].P);
  }
}

TEST(ExternalForceEstimator, WorksAtTheDemosTwentyHertzImuRateWithConvertedOptions) {
  // examples/fly_forest samples the IMU once per 50 ms control period; the options
  // then come from estimatorOptionsForImu(ImuParams{}, 0.05).
  ScenarioConfig cfg;
  cfg.duration = 10.0;
  cfg.imu_dt = 0.05;
  cfg.odometry_every = 1;
  cfg.control_softness = 0.4;
  cfg.radius = 1.0;
  cfg.omega = 0.5;
  cfg.wind_step_t = 2.0;
  cfg.wind.nominal_acc = Vec3(-1.0, 2.0, 0.0);
  cfg.options = estimatorOptionsForImu(ImuParams{}, 0.05);
  const Flight run = simulate(cfg);
  ASSERT_EQ(run.failed_calls, 0);
  EXPECT_LE(run.gated, 1);
  const double e_rms = rms(run.samples, 3.0, cfg.duration, &Sample::def);
  const double p_rms = rms(run.samples, 3.0, cfg.duration, &Sample::dp);
  std::printf("20 Hz: e_f RMSE %.4f m/s^2, position RMSE %.4f m\n", e_rms, p_rms);
  EXPECT_LT(e_rms, 0.15);
  EXPECT_LT(p_rms, 0.02);
}

}  // namespace
}  // namespace kinojgm

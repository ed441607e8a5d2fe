// table_gp_sparse: how well each real-time GP approximation predicts the
// acceleration residual of sim/Plant, against the exact GP on all the data.
//
//   table_gp_sparse [--train N] [--test N] [--seed S]
//
// Data: transitions of the default true plant (linear + quadratic drag, no motor
// lag effect) from random states of the paper's envelope (|v_i| <= 3 m/s, tilt <=
// 0.4 rad, any yaw), dt = 20 ms; the target is the body-x residual acceleration of
// the nominal RK4 step, the input the body velocity (3-D), as in ResidualModel.
// Hyper-parameters: type-II ML on a random subset of 400 (exact GP). Every row uses
// those hyper-parameters; the columns are the RMSE against the measured residual,
// the RMSE against the exact GP's mean (on all N), the mean negative log predictive
// density of the measured residual (variance + noise), and the query time of mean +
// variance (median of five passes over the test set).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "kinojgm/core/random.hpp"
#include "kinojgm/core/timing.hpp"
#include "kinojgm/gp.hpp"
#include "kinojgm/sim/plant.hpp"
#include "kinojgm_cli.hpp"

namespace {
using namespace kinojgm;
using Eigen::MatrixXd;
using Eigen::VectorXd;

struct Data {
  MatrixXd X;
  VectorXd y;
};

Data simulate(int n, std::uint64_t seed) {
  PlantParams pp;
  pp.motor_time_constant = 0.0;
  Plant plant(pp);
  const QuadrotorModel<double> nominal(pp.quad);
  Rng rng(seed);
  Data d{MatrixXd(n, 3), VectorXd(n)};
  for (int k = 0; k < n; ++k) {
    Transition t;
    t.x = QuadrotorModel<double>::hoverState(Vec3(0, 0, 2));
    t.x.segment<3>(StateIndex::kV) = rng.uniformVec3(Vec3::Constant(-3), Vec3::Constant(3));
    const Quat q = Eigen::AngleAxisd(rng.uniform(-kPi, kPi), Vec3::UnitZ()) *
                   Eigen::AngleAxisd(rng.uniform(-0.4, 0.4), Vec3::UnitY()) *
                   Eigen::AngleAxisd(rng.uniform(-0.4, 0.4), Vec3::UnitX());
    t.x.segment<4>(StateIndex::kQ) << q.w(), q.x(), q.y(), q.z();
    for (int i = 0; i < 4; ++i) t.u(i) = pp.quad.hoverThrust() + rng.uniform(-0.3, 0.3);
    t.dt = 0.02;
    plant.reset(t.x, t.u);
    plant.step(t.u, Vec3::Zero(), t.dt);
    t.x_next = plant.state();
    const auto s = ResidualModel::residualSample(nominal, t, ResidualFrame::kBody).value();
    d.X.row(k) = s.second.transpose();
    d.y(k) = s.first.x();
  }
  return d;
}

template <class Predictor>
void row(const char* name, const Predictor& p, const Data& test, const VectorXd& exact_mean, double noise_var) {
  const int n = static_cast<int>(test.y.size());
  double se = 0.0, de = 0.0, nlpd = 0.0;
  // Median of five timed passes over the test set (the machines are shared).
  double sink = 0.0;
  std::vector<double> passes;
  for (int pass = 0; pass < 5; ++pass) {
    Stopwatch sw;
    for (int i = 0; i < n; ++i) {
      double v = 0.0;
      const double m = p.meanAndVariance(test.X.row(i), &v);
      sink += m + v;
    }
    passes.push_back(1e6 * sw.seconds() / n);
  }
  std::sort(passes.begin(), passes.end());
  const double us = passes[2];
  for (int i = 0; i < n; ++i) {
    double v = 0.0;
    const double m = p.meanAndVariance(test.X.row(i), &v);
    se += (m - test.y(i)) * (m - test.y(i));
    de += (m - exact_mean(i)) * (m - exact_mean(i));
    const double s2 = v + noise_var;
    nlpd += 0.5 * std::log(2 * kPi * s2) + 0.5 * (m - test.y(i)) * (m - test.y(i)) / s2;
  }
  std::printf("| %s | %.5f | %.5f | %.3f | %.3f |%s\n", name, std::sqrt(se / n), std::sqrt(de / n), nlpd / n, us,
              std::isfinite(sink) ? "" : " (non-finite)");
}

// The exact GP through the same interface.
struct ExactAdapter {
  const GaussianProcess<RationalQuadraticKernel>& gp;
  mutable GaussianProcess<RationalQuadraticKernel>::Workspace ws;
  template <class Z>
  double meanAndVariance(const Eigen::MatrixBase<Z>& z, double* v) const {
    *v = gp.variance(z, &ws);
    return gp.mean(z);
  }
};

}  // namespace

int main(int argc, char** argv) {
  long long n_train = 2000, n_test = 1000, seed = 1;
  CLI::App app{"How well each real-time GP approximation predicts the acceleration residual of sim/Plant, "
               "against the exact GP on all the data.",
               "table_gp_sparse"};
  cli::addVersion(app);
  app.add_option("--train", n_train, "training transitions")->check(CLI::Range(1LL, 1000000LL))->capture_default_str();
  app.add_option("--test", n_test, "test transitions")->check(CLI::Range(1LL, 1000000LL))->capture_default_str();
  app.add_option("--seed", seed, "seed of the simulated data")->check(CLI::NonNegativeNumber)->capture_default_str();
  if (const int code = cli::parse(app, argc, argv); code >= 0) return code;
  const Data train = simulate(static_cast<int>(n_train), static_cast<std::uint64_t>(seed));
  const Data test = simulate(static_cast<int>(n_test), static_cast<std::uint64_t>(seed) + 1000);

  // Hyper-parameters on a subset of 400, then the exact GP on everything.
  const std::vector<int> sub = selectRandom(static_cast<int>(n_train), 400, static_cast<std::uint64_t>(seed));
  GaussianProcess<RationalQuadraticKernel> hyper(RationalQuadraticKernel(3));
  if (!hyper.fit(train.X(sub, Eigen::all), train.y(sub))) return 1;
  const HyperOptReport h = hyper.optimizeHyperparameters();
  if (!h.usable()) {
    std::fprintf(stderr, "table_gp_sparse: %s\n", h.message.c_str());
    return 1;
  }
  GpOptions o;
  o.noise_sigma = hyper.noiseSigma();
  GaussianProcess<RationalQuadraticKernel> exact(hyper.kernel(), o);
  if (!exact.fit(train.X, train.y)) return 1;
  VectorXd exact_mean(test.y.size());
  for (Eigen::Index i = 0; i < test.y.size(); ++i) exact_mean(i) = exact.mean(test.X.row(i));

  const RationalQuadraticKernel& k = hyper.kernel();
  std::printf("Body-x residual of sim/Plant, N = %lld training / %lld test transitions, seed %lld\n", n_train, n_test,
              seed);
  std::printf("Hyper-parameters (standardised): sigma_f %.3g, l = (%.3g, %.3g, %.3g), alpha %.3g, sigma_n %.3g\n",
              k.sigmaF(), k.lengthScales()(0), k.lengthScales()(1), k.lengthScales()(2), k.alpha(), hyper.noiseSigma());
  std::printf("Residual RMS %.4f m/s^2\n\n", std::sqrt(test.y.squaredNorm() / static_cast<double>(test.y.size())));
  std::printf("| predictor | RMSE vs measured [m/s^2] | RMSE vs exact GP [m/s^2] | NLPD | mean + variance [us] |\n");
  std::printf("| --- | --- | --- | --- | --- |\n");
  row("exact GP, N = all", ExactAdapter{exact, {}}, test, exact_mean, exact.noiseVariance());
  struct Variant {
    const char* label;
    SparseApproximation a;
    InducingSelection s;
  };
  const Variant variants[] = {
      {"FITC, greedy variance", SparseApproximation::kFitc, InducingSelection::kGreedyVariance},
      {"FITC, k-means++", SparseApproximation::kFitc, InducingSelection::kKMeansPlusPlus},
      {"DTC, greedy variance", SparseApproximation::kDtc, InducingSelection::kGreedyVariance},
      {"subset of data, distance-maximising (data_driven_mpc)", SparseApproximation::kSubsetOfData,
       InducingSelection::kDistanceMaximizing},
      {"subset of data, random", SparseApproximation::kSubsetOfData, InducingSelection::kRandom},
  };
  for (int m : {10, 20, 50}) {
    for (const Variant& v : variants) {
      SparseGaussianProcess<RationalQuadraticKernel> sp;
      SparseOptions so;
      so.num_inducing = m;
      so.approximation = v.a;
      so.selection = v.s;
      so.seed = static_cast<std::uint64_t>(seed);
      if (!sp.fit(exact, so)) return 1;
      // Greedy selection stops early once the data are explained; say so.
      std::string label = "M = " + std::to_string(m);
      if (sp.numInducing() != m) label += " (" + std::to_string(sp.numInducing()) + " used)";
      label += std::string(", ") + v.label;
      row(label.c_str(), sp, test, exact_mean, sp.noiseVariance());
    }
  }
  return 0;
}

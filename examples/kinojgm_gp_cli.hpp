#pragma once
// The kinojgm-gp command-line tool (examples/kinojgm-gp.cpp is its main()). The
// logic lives in this header so that tests/gp_io_test.cpp can run it in-process.
//
//   kinojgm-gp fit --data FILE.csv --out MODEL.json [--kernel rq|se] [--inducing M]
//                  [--selection greedy_variance|kmeans++|distance_maximizing|random]
//                  [--approximation fitc|dtc|subset_of_data] [--restarts R] [--seed S]
//                  [--max-evaluations N] [--hyper-samples K] [--allow-duplicates]
//                  [--fixed-hyper --sigma-f F --length-scale L[,L2,...] [--alpha A] --sigma-n S]
//   kinojgm-gp predict --model MODEL.json --query FILE.csv --out OUT.csv [--with-noise]
//
// fit: the CSV has a header row, the input columns, then one output column. By
// default the data are standardised and the hyper-parameters maximise the log
// marginal likelihood (NLopt L-BFGS, R seeded restarts) on at most K rows (a seeded
// random subset); the model is exact, or sparse with M inducing points over all
// rows. --fixed-hyper skips the optimisation and uses exactly the given
// hyper-parameters in the paper's parametrisation, on unstandardised data.
// predict: the query CSV holds the model's input columns (matched by name when the
// model knows them; by position only when the model has no names, or the header
// shares none of them and has exactly D columns); the output has columns
// mean,variance (the latent variance; --with-noise adds sigma_n^2).
//
// Limits: an exact model holds at most GpOptions::max_exact_samples (10000) rows;
// fit refuses more without --inducing, predict refuses such a model file. --out
// must not name an existing non-regular file (device, FIFO, symbolic link,
// directory). A fit whose likelihood evaluations are estimated to take more than a
// few seconds prints the estimate and then a progress line every few seconds to
// the error stream.
//
// The command line follows examples/kinojgm_cli.hpp (CLI11): `kinojgm-gp --help`,
// `kinojgm-gp fit --help` list every option with its default; --version.
//
// Exit status: 0 success, 1 failure (I/O, bad data, numerical), 2 usage error (the
// message names the flag or value).

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <ostream>
#include <string>
#include <system_error>
#include <type_traits>
#include <vector>

#include "kinojgm/core/timing.hpp"
#include "kinojgm/gp.hpp"
#include "kinojgm_cli.hpp"

namespace kinojgm {
namespace cli {

namespace detail {

// The --out check of the library's writers (kinojgm::detail::writeTextFile), made
// before any work: an existing path that is not a regular file is refused.
inline bool refuseOutput(const std::string& path, const char* command, std::ostream& err) {
  std::error_code ec;
  const std::filesystem::file_status st = std::filesystem::symlink_status(path, ec);
  if (ec || !std::filesystem::exists(st) || std::filesystem::is_regular_file(st)) return false;
  err << "kinojgm-gp " << command << ": --out '" << path
      << "' exists and is not a regular file (a device, FIFO, symbolic link or directory); refusing to replace it\n";
  return true;
}

struct FitArgs {
  std::string data, out;
  KernelKind kernel{KernelKind::kRationalQuadratic};
  int inducing{0};
  SparseOptions sparse{};
  int restarts{2};
  std::uint64_t seed{1};
  int max_evaluations{200};
  int hyper_samples{2000};
  bool allow_duplicates{false};
  bool fixed{false};
  double sigma_f{std::nan("")}, alpha{std::nan("")}, sigma_n{std::nan("")};
  std::vector<double> length_scales;
};

struct PredictArgs {
  std::string model, query, out;
  bool with_noise{false};
};

// Builds the kernel of --fixed-hyper for D inputs.
template <class Kernel>
Result<Kernel> fixedKernel(const FitArgs& a, int D) {
  if (a.length_scales.size() != 1 && static_cast<int>(a.length_scales.size()) != D)
    return Error(Status::kInvalidArgument, "--length-scale needs 1 or " + std::to_string(D) + " values, got " +
                                               std::to_string(a.length_scales.size()));
  Eigen::VectorXd l(D);
  for (int d = 0; d < D; ++d) l(d) = a.length_scales[a.length_scales.size() == 1 ? 0 : static_cast<std::size_t>(d)];
  if (!(a.sigma_f > 0.0) || !(l.array() > 0.0).all() || !(a.sigma_n > 0.0))
    return Error(Status::kInvalidArgument, "--sigma-f, --length-scale and --sigma-n must be > 0");
  if constexpr (std::is_same_v<Kernel, RationalQuadraticKernel>) {
    if (!(a.alpha > 0.0)) return Error(Status::kInvalidArgument, "--alpha must be > 0");
    return RationalQuadraticKernel(a.sigma_f, l, a.alpha);
  } else {
    return Kernel(a.sigma_f, l);
  }
}

template <class Kernel>
int runFit(const FitArgs& a, const CsvTable& table, std::ostream& out, std::ostream& err) {
  Stopwatch sw;
  const int D = static_cast<int>(table.columns.size()) - 1;
  const int N = static_cast<int>(table.values.rows());
  const Eigen::MatrixXd X = table.values.leftCols(D);
  const Eigen::VectorXd y = table.values.col(D);
  ModelInfo info;
  info.input_names.assign(table.columns.begin(), table.columns.end() - 1);
  info.output_name = table.columns.back();

  GpOptions gopt;
  gopt.allow_duplicate_inputs = a.allow_duplicates;
  Kernel kernel(D);
  if (a.fixed) {
    Result<Kernel> k = fixedKernel<Kernel>(a, D);
    if (!k) {
      err << "kinojgm-gp fit: " << k.message() << "\n";
      return 2;
    }
    kernel = *k;
    gopt.standardize_inputs = gopt.standardize_outputs = false;
    gopt.noise_sigma = a.sigma_n;
  }

  // Refuse early (before any O(N^2) work) an exact model larger than the limit.
  if (a.inducing == 0 && N > gopt.max_exact_samples) {
    err << "kinojgm-gp fit: " << N << " rows are more than an exact GP holds (GpOptions::max_exact_samples = "
        << gopt.max_exact_samples << ": 8 N^2 bytes, O(N^3) time); use a sparse model, e.g. --inducing 200\n";
    return 1;
  }

  // The exact GP that fixes (or learns) the hyper-parameters and the standardisation.
  GaussianProcess<Kernel> gp(kernel, gopt);
  double lml = std::nan("");
  int evaluations = 0;
  if (!a.fixed) {
    Eigen::MatrixXd Xh = X;
    Eigen::VectorXd yh = y;
    if (N > a.hyper_samples) {
      const std::vector<int> sub = selectRandom(N, a.hyper_samples, a.seed);
      Xh = X(sub, Eigen::all);
      yh = y(sub);
    }
    const FitReport f = gp.fit(Xh, yh);
    if (!f) {
      err << "kinojgm-gp fit: " << f.message << "\n";
      return 1;
    }
    HyperOptOptions h;
    h.restarts = a.restarts;
    h.seed = a.seed;
    h.max_evaluations = a.max_evaluations;
    // Estimate from one timed evaluation (with gradient, as L-BFGS calls it); long
    // fits get the estimate up front and a progress line every few seconds.
    Stopwatch probe;
    Eigen::VectorXd g;
    static_cast<void>(gp.logMarginalLikelihood(gp.logHyperparameters(), &g));
    const double per_eval = probe.seconds();
    const int max_evals = (a.restarts + 1) * a.max_evaluations;
    constexpr double kReportAbove = 5.0;  // [s]
    if (per_eval * max_evals > kReportAbove) {
      err << "kinojgm-gp fit: hyper-parameters on " << yh.size() << " rows: about " << per_eval
          << " s per likelihood evaluation, at most " << max_evals << " evaluations (up to about "
          << static_cast<long long>(per_eval * max_evals) << " s; --hyper-samples, --restarts and "
          << "--max-evaluations bound it)\n";
      double last = 0.0;
      h.progress = [&err, last](const HyperOptProgress& p) mutable {
        if (p.seconds - last < kReportAbove) return;
        last = p.seconds;
        err << "kinojgm-gp fit: start " << p.start + 1 << "/" << p.num_starts << ", " << p.evaluations << "/"
            << p.max_evaluations << " evaluations, best log likelihood " << p.best_log_marginal_likelihood << ", "
            << static_cast<long long>(p.seconds) << " s\n";
      };
    }
    const HyperOptReport r = gp.optimizeHyperparameters(h);
    if (!r.usable()) {
      err << "kinojgm-gp fit: " << r.message << "\n";
      return 1;
    }
    evaluations = r.evaluations;
    lml = r.log_marginal_likelihood;
    if (N > a.hyper_samples && a.inducing == 0) {
      // The exact model on all rows with the learnt hyper-parameters.
      GaussianProcess<Kernel> full(gp.kernel(), [&] {
        GpOptions o = gopt;
        o.noise_sigma = gp.noiseSigma();
        return o;
      }());
      const FitReport ff = full.fit(X, y);
      if (!ff) {
        err << "kinojgm-gp fit: " << ff.message << "\n";
        return 1;
      }
      gp = std::move(full);
      lml = gp.logMarginalLikelihood();
    }
  } else if (a.inducing == 0) {
    const FitReport f = gp.fit(X, y);
    if (!f) {
      err << "kinojgm-gp fit: " << f.message << "\n";
      return 1;
    }
    lml = f.log_marginal_likelihood;
  }
  info.log_marginal_likelihood = lml;

  Check saved;
  int support = N;
  if (a.inducing > 0) {
    SparseGaussianProcess<Kernel> sp;
    SparseOptions so = a.sparse;
    so.num_inducing = a.inducing;
    so.seed = a.seed;
    const Standardization st = a.fixed ? Standardization::identity(D) : gp.standardization();
    const FitReport f = sp.fit(X, y, gp.kernel(), gp.noiseSigma(), st, so);
    if (!f) {
      err << "kinojgm-gp fit: " << f.message << "\n";
      return 1;
    }
    support = sp.numInducing();
    saved = saveModel(a.out, sp, info);
  } else {
    saved = saveModel(a.out, gp, info);
  }
  if (!saved) {
    err << "kinojgm-gp fit: " << saved.message() << "\n";
    return 1;
  }
  const Kernel& k = gp.kernel();
  out << "kinojgm-gp fit: " << N << " samples, " << D << " inputs, kernel " << toString(Kernel::kKind) << "\n";
  out << "  sigma_f " << k.sigmaF() << ", length scales";
  for (int d = 0; d < D; ++d) out << " " << k.lengthScales()(d);
  if constexpr (std::is_same_v<Kernel, RationalQuadraticKernel>) out << ", alpha " << k.alpha();
  out << ", sigma_n " << gp.noiseSigma() << (a.fixed ? " (fixed, data units)\n" : " (standardised units)\n");
  if (std::isfinite(lml)) out << "  log marginal likelihood " << lml << "\n";
  if (!a.fixed) out << "  " << evaluations << " likelihood evaluations\n";
  out << "  model: " << (a.inducing > 0 ? "sparse " + std::string(toString(a.sparse.approximation)) + ", " : "exact, ")
      << support << (a.inducing > 0 ? " support points" : " training points") << " -> " << a.out << "\n";
  out << "  " << sw.seconds() << " s\n";
  return 0;
}

template <class Model>
int writePredictions(const Model& m, const Eigen::MatrixXd& Q, const PredictArgs& a, std::ostream& out,
                     std::ostream& err) {
  Eigen::VectorXd mean, variance;
  if (Check c = m.predict(Q, &mean, &variance); !c) {
    err << "kinojgm-gp predict: " << c.message() << "\n";
    return 1;
  }
  Eigen::MatrixXd res(Q.rows(), 2);
  res.col(0) = mean;
  res.col(1) = variance.array() + (a.with_noise ? m.noiseVariance() : 0.0);
  if (Check c = writeCsv(a.out, {"mean", "variance"}, res); !c) {
    err << "kinojgm-gp predict: " << c.message() << "\n";
    return 1;
  }
  out << "kinojgm-gp predict: " << Q.rows() << " predictions -> " << a.out << "\n";
  return 0;
}

template <class Kernel>
int runPredict(const PredictArgs& a, const kinojgm::detail::ParsedModel& m, const Eigen::MatrixXd& Q,
               std::ostream& out, std::ostream& err) {
  if (m.summary.type == ModelType::kGaussianProcess) {
    GpOptions o;
    o.allow_duplicate_inputs = true;
    Result<GaussianProcess<Kernel>> gp = kinojgm::detail::gaussianProcessFromRecord<Kernel>(m.record, nullptr, o);
    if (!gp) {
      err << "kinojgm-gp predict: " << a.model << ": " << gp.message() << "\n";
      return 1;
    }
    return writePredictions(*gp, Q, a, out, err);
  }
  Result<SparseGaussianProcess<Kernel>> sp = kinojgm::detail::sparseFromRecord<Kernel>(m.record);
  if (!sp) {
    err << "kinojgm-gp predict: " << sp.message() << "\n";
    return 1;
  }
  return writePredictions(*sp, Q, a, out, err);
}

// fit after the command line was parsed: the checks that span options, then the fit.
inline int fitCommand(const FitArgs& a, std::ostream& out, std::ostream& err) {
  const bool any_hyper = !std::isnan(a.sigma_f) || !std::isnan(a.alpha) || !std::isnan(a.sigma_n) ||
                         !a.length_scales.empty();
  if (refuseOutput(a.out, "fit", err)) return 1;
  if (any_hyper && !a.fixed) {
    err << "kinojgm-gp fit: --sigma-f, --length-scale, --alpha and --sigma-n require --fixed-hyper\n";
    return 2;
  }
  if (a.fixed) {
    const bool rq = a.kernel == KernelKind::kRationalQuadratic;
    if (std::isnan(a.sigma_f) || a.length_scales.empty() || std::isnan(a.sigma_n) || (rq && std::isnan(a.alpha))) {
      err << "kinojgm-gp fit: --fixed-hyper needs --sigma-f, --length-scale, --sigma-n"
          << (rq ? " and --alpha" : "") << "\n";
      return 2;
    }
    if (!rq && !std::isnan(a.alpha)) {
      err << "kinojgm-gp fit: --alpha applies to the rational-quadratic kernel only\n";
      return 2;
    }
  }
  Result<CsvTable> table = readCsv(a.data);
  if (!table) {
    err << "kinojgm-gp fit: " << table.message() << "\n";
    return 1;
  }
  if (table->columns.size() < 2) {
    err << "kinojgm-gp fit: " << a.data << " needs at least one input column and one output column, found "
        << table->columns.size() << " column(s)\n";
    return 1;
  }
  return a.kernel == KernelKind::kRationalQuadratic ? runFit<RationalQuadraticKernel>(a, *table, out, err)
                                                     : runFit<SquaredExponentialKernel>(a, *table, out, err);
}

// predict after the command line was parsed.
inline int predictCommand(const PredictArgs& a, std::ostream& out, std::ostream& err) {
  if (refuseOutput(a.out, "predict", err)) return 1;
  // The model file is read and parsed once.
  Result<std::string> text = kinojgm::detail::readTextFile(a.model);
  if (!text) {
    err << "kinojgm-gp predict: " << text.message() << "\n";
    return 1;
  }
  Result<kinojgm::detail::ParsedModel> parsed = kinojgm::detail::parseModelJson(*text);
  if (!parsed) {
    err << "kinojgm-gp predict: " << a.model << ": " << parsed.message() << "\n";
    return 1;
  }
  text = std::string();  // The parsed model is all that is needed from here on.
  const ModelSummary* s = &parsed->summary;
  if (s->type == ModelType::kResidualModel) {
    err << "kinojgm-gp predict: " << a.model
        << " holds a residual_model (three GPs over the vehicle state); use the C++ API (loadResidualModel)\n";
    return 1;
  }
  Result<CsvTable> q = readCsv(a.query);
  if (!q) {
    err << "kinojgm-gp predict: " << q.message() << "\n";
    return 1;
  }
  const int D = s->input_dim;
  Eigen::MatrixXd Q(q->values.rows(), D);
  const std::vector<std::string>& names = s->info.input_names;
  int matched = 0;
  for (const std::string& n : names) matched += q->columnIndex(n) >= 0 ? 1 : 0;
  const bool by_name = !names.empty() && matched == static_cast<int>(names.size());
  if (matched > 0 && !by_name) {
    // Some names match: matching the rest by position would feed one input's values
    // to another (a "vy,speed" query for a vx,vy model would use vy as vx).
    err << "kinojgm-gp predict: " << a.query << " names only " << matched << " of the model's inputs; missing:";
    for (const std::string& n : names)
      if (q->columnIndex(n) < 0) err << " '" << n << "'";
    err << "\n";
    return 1;
  }
  if (by_name) {
    for (int d = 0; d < D; ++d) Q.col(d) = q->values.col(q->columnIndex(names[static_cast<std::size_t>(d)]));
  } else if (static_cast<int>(q->columns.size()) == D) {
    Q = q->values;
  } else {
    err << "kinojgm-gp predict: " << a.query << " has " << q->columns.size() << " column(s); the model expects ";
    if (!names.empty()) {
      err << "the columns";
      for (const std::string& n : names) err << " '" << n << "'";
      err << " (missing:";
      for (const std::string& n : names)
        if (q->columnIndex(n) < 0) err << " '" << n << "'";
      err << ") or ";
    }
    err << D << " input column(s)\n";
    return 1;
  }
  return s->kernel == KernelKind::kRationalQuadratic ? runPredict<RationalQuadraticKernel>(a, *parsed, Q, out, err)
                                                      : runPredict<SquaredExponentialKernel>(a, *parsed, Q, out, err);
}

}  // namespace detail

/// Runs the tool on args (without the program name). Writes reports (and --help)
/// to `out` and errors to `err`; returns the exit status.
inline int runGpTool(const std::vector<std::string>& args, std::ostream& out, std::ostream& err) {
  CLI::App app{"Fits a Gaussian process to a CSV file and predicts with it (kinojgm model files, JSON).",
               "kinojgm-gp"};
  addVersion(app);
  app.require_subcommand(1);
  detail::FitArgs f;
  std::string kernel = "rq", selection = "greedy_variance", approximation = "fitc";
  CLI::App* fit = app.add_subcommand(
      "fit",
      "Fit a GP to a CSV file (header row, the input columns, then one output column) and save the model. By "
      "default the data are standardised and the hyper-parameters maximise the log marginal likelihood; "
      "--fixed-hyper uses the given ones on unstandardised data.");
  fit->add_option("--data", f.data, "training CSV")->required();
  fit->add_option("--out", f.out, "model file to write (JSON)")->required();
  fit->add_option("--kernel", kernel, "rq (rational quadratic) or se (squared exponential)")->capture_default_str();
  fit->add_option("--inducing", f.inducing, "inducing points of a sparse model (0: exact model)")
      ->check(CLI::Range(0, SparseGaussianProcess<RationalQuadraticKernel>::kMaxInducing))
      ->capture_default_str();
  fit->add_option("--selection", selection, "inducing points: greedy_variance, kmeans++, distance_maximizing, random")
      ->capture_default_str();
  fit->add_option("--approximation", approximation, "sparse predictor: fitc, dtc, subset_of_data")
      ->capture_default_str();
  fit->add_option("--restarts", f.restarts, "seeded restarts of the hyper-parameter search")
      ->check(CLI::Range(0, 1000000000))
      ->capture_default_str();
  addSeedOption(*fit, "--seed", &f.seed, "seed of the restarts, the subsets and the inducing points");
  fit->add_option("--max-evaluations", f.max_evaluations, "likelihood evaluations per start")
      ->check(CLI::Range(1, 1000000000))
      ->capture_default_str();
  fit->add_option("--hyper-samples", f.hyper_samples, "rows (a seeded random subset) the hyper-parameters are fitted on")
      ->check(CLI::Range(1, 1000000000))
      ->capture_default_str();
  fit->add_flag("--allow-duplicates", f.allow_duplicates, "accept repeated input rows");
  fit->add_flag("--fixed-hyper", f.fixed, "use --sigma-f, --length-scale, --alpha, --sigma-n as given (data units)");
  fit->add_option("--sigma-f", f.sigma_f, "signal standard deviation (with --fixed-hyper)")->check(CLI::PositiveNumber);
  fit->add_option("--length-scale", f.length_scales, "length scale L, or one per input L1,L2,... (with --fixed-hyper)")
      ->delimiter(',')
      ->check(CLI::PositiveNumber);
  fit->add_option("--alpha", f.alpha, "rational-quadratic shape (with --fixed-hyper)")->check(CLI::PositiveNumber);
  fit->add_option("--sigma-n", f.sigma_n, "noise standard deviation (with --fixed-hyper)")->check(CLI::PositiveNumber);

  detail::PredictArgs p;
  CLI::App* predict = app.add_subcommand(
      "predict",
      "Predict with a model file at the rows of a query CSV (its columns matched to the model's inputs by name, or "
      "by position when the model has no names); writes the columns mean,variance.");
  predict->add_option("--model", p.model, "model file (JSON)")->required();
  predict->add_option("--query", p.query, "query CSV")->required();
  predict->add_option("--out", p.out, "predictions CSV to write")->required();
  predict->add_flag("--with-noise", p.with_noise, "add the noise variance sigma_n^2 to the latent variance");

  if (args.empty()) {
    err << app.help();
    return kUsageError;
  }
  if (args[0].empty() || (args[0][0] != '-' && args[0] != "fit" && args[0] != "predict")) {
    err << "kinojgm-gp: unknown command '" << args[0] << "' (fit or predict)\nRun with --help for more information.\n";
    return kUsageError;
  }
  if (const int code = parse(app, args, out, err); code >= 0) return code;
  if (fit->parsed()) {
    Result<KernelKind> kk = parseKernelKind(kernel);
    if (!kk) {
      err << "kinojgm-gp fit: --kernel: " << kk.message() << "\n";
      return kUsageError;
    }
    f.kernel = *kk;
    Result<InducingSelection> sel = parseInducingSelection(selection);
    if (!sel) {
      err << "kinojgm-gp fit: --selection: " << sel.message() << "\n";
      return kUsageError;
    }
    f.sparse.selection = *sel;
    Result<SparseApproximation> ap = parseSparseApproximation(approximation);
    if (!ap) {
      err << "kinojgm-gp fit: --approximation: " << ap.message() << "\n";
      return kUsageError;
    }
    f.sparse.approximation = *ap;
    return detail::fitCommand(f, out, err);
  }
  return detail::predictCommand(p, out, err);
}

}  // namespace cli
}  // namespace kinojgm

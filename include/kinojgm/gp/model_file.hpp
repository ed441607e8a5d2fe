#pragma once
/// @file
/// Model files: save a fitted GaussianProcess, SparseGaussianProcess or
/// ResidualModel to JSON and load it back, so that a model trained offline can be
/// deployed. A malformed or truncated file gives a Status (kIoError, kParseError or
/// kNumericalError), never an exception or a crash.
///
/// Format (JSON, UTF-8; numbers are shortest round-trip decimals, so a saved and
/// reloaded model predicts bit-identically):
///
///     {
///       "format": "kinojgm-gp", "version": 1,
///       "type": "gaussian_process" | "sparse_gaussian_process" | "residual_model",
///
///       // gaussian_process and sparse_gaussian_process:
///       "kernel": {"kind": "rational_quadratic" | "squared_exponential",
///                  "sigma_f": 1.2, "length_scales": [0.5, 2.0],
///                  "alpha": 0.8},                         // rational_quadratic only
///       "noise_sigma": 0.1,                               // sigma_n, standardised units
///       "standardization": {"input_mean": [..D], "input_scale": [..D],
///                           "output_mean": 0.0, "output_scale": 1.0},
///       "input_names": ["vx", ...], "output_name": "ax",  // optional
///       "log_marginal_likelihood": -12.3,                 // optional, informative
///
///       // gaussian_process: the training set, standardised, oldest first
///       "jitter": 0.0,
///       "training_inputs": [[..D], ...], "training_targets": [..N],
///
///       // sparse_gaussian_process: the compiled predictor, standardised
///       "approximation": "fitc" | "dtc" | "subset_of_data",
///       "support": [[..D], ...],          // M support (inducing) points
///       "weights": [..M],                 // w
///       "variance_matrix": [[..M], ...],  // P (symmetric)
///
///       // residual_model:
///       "frame": "body" | "world", "residual_inputs": "velocity" | "axis_velocity",
///       "axes": [{sparse_gaussian_process members}, {..}, {..}]   // x, y, z
///     }
///
/// Hyper-parameters are in the paper's parametrisation (sigma_f, l_d, alpha), in
/// the standardised units the kernel sees; data units are recovered with the
/// standardisation: z = input_mean + input_scale z_s, y = output_mean + output_scale y_s.
/// Readers ignore unknown members and refuse other formats and versions.
///
/// Resource limits, checked before anything large is allocated: files above
/// detail::kMaxTextFileBytes (256 MiB) are refused with kIoError, documents with
/// more than 4,194,304 JSON values with kParseError, and an exact GP with more
/// training points than GpOptions::max_exact_samples (10000 by default) is refused
/// at load (use a sparse model instead).

#include <Eigen/Core>
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "kinojgm/core/result.hpp"
#include "kinojgm/gp/gaussian_process.hpp"
#include "kinojgm/gp/rational_quadratic_kernel.hpp"
#include "kinojgm/gp/residual_model.hpp"
#include "kinojgm/gp/sparse_gaussian_process.hpp"
#include "kinojgm/gp/squared_exponential_kernel.hpp"
#include "kinojgm/gp/standardization.hpp"

namespace kinojgm {

/// What a model file holds.
enum class ModelType {
  kGaussianProcess,        ///< "gaussian_process"
  kSparseGaussianProcess,  ///< "sparse_gaussian_process"
  kResidualModel,          ///< "residual_model"
};

/// Stable name, as in the file's "type".
std::string_view toString(ModelType t) noexcept;

/// Optional metadata of a model file.
struct ModelInfo {
  std::vector<std::string> input_names;  ///< One per input dimension, or empty.
  std::string output_name;               ///< May be empty.
  /// Log marginal likelihood of the fit, when known (NaN otherwise).
  double log_marginal_likelihood{std::numeric_limits<double>::quiet_NaN()};
};

/// The header of a model file: what inspectModel() reads without building it.
struct ModelSummary {
  ModelType type{ModelType::kGaussianProcess};
  KernelKind kernel{KernelKind::kRationalQuadratic};  ///< Of the GP (of every axis for residual models).
  int input_dim{0};                                   ///< D of the GP (of every axis).
  ModelInfo info;
};

namespace detail {

/// The content of one GP in a model file, independent of the Kernel type. Internal
/// to the model-file functions (templates below convert to and from it).
struct GpRecord {
  ModelType type{ModelType::kGaussianProcess};
  KernelKind kernel{KernelKind::kRationalQuadratic};
  double sigma_f{1.0};
  Eigen::VectorXd length_scales;
  double alpha{std::numeric_limits<double>::quiet_NaN()};  ///< Rational quadratic only.
  double noise_sigma{0.1};
  Standardization standardization;
  ModelInfo info;
  // kGaussianProcess
  double jitter{0.0};
  Eigen::MatrixXd inputs;
  Eigen::VectorXd targets;
  // kSparseGaussianProcess
  SparseApproximation approximation{SparseApproximation::kFitc};
  Eigen::MatrixXd support;
  Eigen::VectorXd weights;
  Eigen::MatrixXd variance_matrix;
};

/// A model file parsed once: its summary and either one GP record or, for a
/// residual model, its frame, inputs and three axis records.
struct ParsedModel {
  ModelSummary summary;
  GpRecord record;  ///< gaussian_process or sparse_gaussian_process.
  ResidualFrame frame{ResidualFrame::kBody};      ///< residual_model only.
  ResidualInputs inputs{ResidualInputs::kVelocity};  ///< residual_model only.
  GpRecord axes[3];                               ///< residual_model only.
};

/// Parses and validates any model file in one pass (what inspectModelJson() and
/// kinojgm-gp predict use, so the text is parsed once).
Result<ParsedModel> parseModelJson(std::string_view text);

/// Resource limit of readTextFile(): 256 MiB.
inline constexpr std::size_t kMaxTextFileBytes = std::size_t{256} << 20;

/// JSON of a record (type gaussian_process or sparse_gaussian_process).
std::string recordToJson(const GpRecord& r);
/// Parses and validates a record; kParseError with the offending field otherwise.
Result<GpRecord> recordFromJson(std::string_view text);
/// Reads a whole file; kIoError when it cannot be read or is larger than
/// kMaxTextFileBytes (checked while reading, so a huge file costs at most the limit).
Result<std::string> readTextFile(const std::string& path);
/// Writes a whole file (via a temporary and a rename, so a crash never leaves a
/// truncated model); kIoError on failure, and when `path` exists and is not a
/// regular file (a symbolic link, device, FIFO, socket or directory: the rename
/// would replace it).
Check writeTextFile(const std::string& path, const std::string& text);

template <class Kernel>
void fillKernel(const Kernel& k, GpRecord* r) {
  r->kernel = Kernel::kKind;
  r->sigma_f = k.sigmaF();
  r->length_scales = k.lengthScales();
  if constexpr (std::is_same_v<Kernel, RationalQuadraticKernel>) r->alpha = k.alpha();
}

/// The Kernel of a validated record, or kParseError when the file holds another kind.
template <class Kernel>
Result<Kernel> makeKernel(const GpRecord& r) {
  if (r.kernel != Kernel::kKind)
    return Error(Status::kParseError, "the model file holds a " + std::string(toString(r.kernel)) +
                                          " kernel, expected " + std::string(toString(Kernel::kKind)));
  if constexpr (std::is_same_v<Kernel, RationalQuadraticKernel>) {
    return RationalQuadraticKernel(r.sigma_f, r.length_scales, r.alpha);
  } else {
    return Kernel(r.sigma_f, r.length_scales);
  }
}

template <class Kernel>
GpRecord toRecord(const SparseGaussianProcess<Kernel>& gp, const ModelInfo& info) {
  GpRecord r;
  r.type = ModelType::kSparseGaussianProcess;
  fillKernel(gp.kernel(), &r);
  r.noise_sigma = gp.noiseSigma();
  r.standardization = gp.standardization();
  r.info = info;
  r.approximation = gp.approximation();
  r.support = gp.supportStandardized();
  r.weights = gp.weights();
  r.variance_matrix = gp.varianceMatrix();
  return r;
}

template <class Kernel>
Result<SparseGaussianProcess<Kernel>> sparseFromRecord(const GpRecord& r) {
  if (r.type != ModelType::kSparseGaussianProcess)
    return Error(Status::kParseError, "the model file holds a " + std::string(toString(r.type)) +
                                          ", expected a sparse_gaussian_process");
  Result<Kernel> k = makeKernel<Kernel>(r);
  if (!k) return Error(k.status(), k.message());
  SparseGaussianProcess<Kernel> gp;
  const Check c = gp.restore(*k, r.noise_sigma, r.standardization, r.approximation, r.support, r.weights,
                             r.variance_matrix);
  if (!c) return Error(Status::kParseError, "model file: " + c.message());
  return gp;
}

/// JSON of a residual model (its three axes as sparse records).
std::string residualToJson(ResidualFrame frame, ResidualInputs inputs, const GpRecord axes[3]);
/// Parses a residual-model file into its frame, inputs and three sparse records.
Check residualFromJson(std::string_view text, ResidualFrame* frame, ResidualInputs* inputs, GpRecord axes[3]);

}  // namespace detail

/// JSON text of a fitted exact GP (its standardised training set and
/// hyper-parameters). kInvalidArgument for an unfitted GP.
template <class Kernel>
Result<std::string> toJson(const GaussianProcess<Kernel>& gp, const ModelInfo& info = ModelInfo()) {
  if (!gp.fitted()) return Error(Status::kInvalidArgument, "toJson: the GP is not fitted");
  detail::GpRecord r;
  r.type = ModelType::kGaussianProcess;
  detail::fillKernel(gp.kernel(), &r);
  r.noise_sigma = gp.noiseSigma();
  r.standardization = gp.standardization();
  r.info = info;
  if (std::isnan(r.info.log_marginal_likelihood)) r.info.log_marginal_likelihood = gp.logMarginalLikelihood();
  r.jitter = gp.jitter();
  r.inputs = gp.standardizedInputs();
  r.targets = gp.standardizedTargets();
  return detail::recordToJson(r);
}

/// JSON text of a fitted sparse GP (its compiled predictor). kInvalidArgument for
/// an unfitted one.
template <class Kernel>
Result<std::string> toJson(const SparseGaussianProcess<Kernel>& gp, const ModelInfo& info = ModelInfo()) {
  if (!gp.fitted()) return Error(Status::kInvalidArgument, "toJson: the sparse GP is not fitted");
  return detail::recordToJson(detail::toRecord(gp, info));
}

/// JSON text of a fitted ResidualModel. kInvalidArgument for an unfitted one.
Result<std::string> toJson(const ResidualModel& model);

/// Writes toJson(model) to `path`; kIoError when the file cannot be written.
template <class Model>
Check saveModel(const std::string& path, const Model& model) {
  Result<std::string> text = toJson(model);
  if (!text) return Error(text.status(), text.message());
  return detail::writeTextFile(path, *text);
}
/// Same, with metadata (GPs only).
template <class Model>
Check saveModel(const std::string& path, const Model& model, const ModelInfo& info) {
  Result<std::string> text = toJson(model, info);
  if (!text) return Error(text.status(), text.message());
  return detail::writeTextFile(path, *text);
}

/// Reads the type, kernel, dimension and metadata of a model file or text.
Result<ModelSummary> inspectModelJson(std::string_view text);
Result<ModelSummary> inspectModel(const std::string& path);

namespace detail {
/// The exact GP of a parsed record (see gaussianProcessFromJson()).
template <class Kernel>
Result<GaussianProcess<Kernel>> gaussianProcessFromRecord(const GpRecord& r, ModelInfo* info,
                                                          const GpOptions& options) {
  if (r.type != ModelType::kGaussianProcess)
    return Error(Status::kParseError, "the model file holds a " + std::string(toString(r.type)) +
                                          ", expected a gaussian_process");
  Result<Kernel> k = makeKernel<Kernel>(r);
  if (!k) return Error(k.status(), k.message());
  if (Check c = options.validate(); !c) return Error(c.status(), c.message());
  // Checked here, before the GP (whose options must stay valid) is built.
  if (r.inputs.rows() > options.max_exact_samples)
    return Error(Status::kInvalidArgument,
                 "model file: the exact GP holds " + std::to_string(r.inputs.rows()) +
                     " training points, more than GpOptions::max_exact_samples = " +
                     std::to_string(options.max_exact_samples) +
                     " (it needs 8 N^2 bytes and O(N^3) time to load); refit it as a sparse model "
                     "(kinojgm-gp fit --inducing M) or raise the limit");
  GpOptions o = options;
  o.noise_sigma = r.noise_sigma;
  if (o.max_samples > 0 && o.max_samples < r.inputs.rows()) o.max_samples = static_cast<int>(r.inputs.rows());
  GaussianProcess<Kernel> gp(*k, o);
  const FitReport f = gp.restore(*k, r.noise_sigma, r.standardization, r.inputs, r.targets, r.jitter);
  if (!f) return Error(f.status == Status::kInvalidArgument ? Status::kParseError : f.status, "model file: " + f.message);
  if (info) *info = r.info;
  return gp;
}
}  // namespace detail

/// An exact GP from JSON text (its factor is recomputed with the stored jitter, so
/// predictions are bit-identical). `options` are the GP's options (capacity,
/// duplicate policy); standardisation flags are implied by the file.
/// kParseError for malformed content or another kernel or type; kInvalidArgument
/// when it holds more than options.max_exact_samples training points (checked
/// before allocating); kNumericalError when the stored model is not positive
/// definite or its factor cannot be allocated.
template <class Kernel>
Result<GaussianProcess<Kernel>> gaussianProcessFromJson(std::string_view text, ModelInfo* info = nullptr,
                                                        const GpOptions& options = GpOptions()) {
  Result<detail::GpRecord> r = detail::recordFromJson(text);
  if (!r) return Error(r.status(), r.message());
  return detail::gaussianProcessFromRecord<Kernel>(*r, info, options);
}

/// A sparse GP from JSON text. kParseError for malformed content or another kernel or type.
template <class Kernel>
Result<SparseGaussianProcess<Kernel>> sparseGaussianProcessFromJson(std::string_view text, ModelInfo* info = nullptr) {
  Result<detail::GpRecord> r = detail::recordFromJson(text);
  if (!r) return Error(r.status(), r.message());
  if (info) *info = r->info;
  return detail::sparseFromRecord<Kernel>(*r);
}

/// A ResidualModel from JSON text. kParseError for malformed content.
Result<ResidualModel> residualModelFromJson(std::string_view text);

/// File versions of the *FromJson functions; kIoError when the file cannot be read.
template <class Kernel>
Result<GaussianProcess<Kernel>> loadGaussianProcess(const std::string& path, ModelInfo* info = nullptr,
                                                    const GpOptions& options = GpOptions()) {
  Result<std::string> text = detail::readTextFile(path);
  if (!text) return Error(text.status(), text.message());
  return gaussianProcessFromJson<Kernel>(*text, info, options);
}
template <class Kernel>
Result<SparseGaussianProcess<Kernel>> loadSparseGaussianProcess(const std::string& path, ModelInfo* info = nullptr) {
  Result<std::string> text = detail::readTextFile(path);
  if (!text) return Error(text.status(), text.message());
  return sparseGaussianProcessFromJson<Kernel>(*text, info);
}
Result<ResidualModel> loadResidualModel(const std::string& path);

}  // namespace kinojgm

#include "kinojgm/gp/model_file.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <system_error>
#include <sstream>
#include <string>

#include "json.hpp"

namespace kinojgm {

std::string_view toString(ModelType t) noexcept {
  switch (t) {
    case ModelType::kGaussianProcess: return "gaussian_process";
    case ModelType::kSparseGaussianProcess: return "sparse_gaussian_process";
    case ModelType::kResidualModel: return "residual_model";
  }
  return "unknown";
}

namespace detail {
namespace {

constexpr std::string_view kFormat = "kinojgm-gp";
constexpr int kVersion = 1;

Error parseError(const std::string& path, const std::string& what) {
  return Error(Status::kParseError, "model file: " + (path.empty() ? std::string() : path + ": ") + what);
}

void indentTo(std::string* out, int indent) { out->append(static_cast<std::size_t>(indent), ' '); }

// The members of one GP record (without braces), each on its own line.
void appendRecordMembers(std::string* out, const GpRecord& r, int indent) {
  auto key = [&](std::string_view k) {
    indentTo(out, indent);
    appendString(out, k);
    *out += ": ";
  };
  key("kernel");
  *out += "{\"kind\": ";
  appendString(out, toString(r.kernel));
  *out += ", \"sigma_f\": ";
  appendNumber(out, r.sigma_f);
  *out += ", \"length_scales\": ";
  appendArray(out, r.length_scales);
  if (r.kernel == KernelKind::kRationalQuadratic) {
    *out += ", \"alpha\": ";
    appendNumber(out, r.alpha);
  }
  *out += "},\n";
  key("noise_sigma");
  appendNumber(out, r.noise_sigma);
  *out += ",\n";
  key("standardization");
  *out += "{\"input_mean\": ";
  appendArray(out, r.standardization.input_mean);
  *out += ", \"input_scale\": ";
  appendArray(out, r.standardization.input_scale);
  *out += ", \"output_mean\": ";
  appendNumber(out, r.standardization.output_mean);
  *out += ", \"output_scale\": ";
  appendNumber(out, r.standardization.output_scale);
  *out += "},\n";
  if (!r.info.input_names.empty()) {
    key("input_names");
    *out += "[";
    for (std::size_t i = 0; i < r.info.input_names.size(); ++i) {
      if (i) *out += ", ";
      appendString(out, r.info.input_names[i]);
    }
    *out += "],\n";
  }
  if (!r.info.output_name.empty()) {
    key("output_name");
    appendString(out, r.info.output_name);
    *out += ",\n";
  }
  if (std::isfinite(r.info.log_marginal_likelihood)) {
    key("log_marginal_likelihood");
    appendNumber(out, r.info.log_marginal_likelihood);
    *out += ",\n";
  }
  if (r.type == ModelType::kGaussianProcess) {
    key("jitter");
    appendNumber(out, r.jitter);
    *out += ",\n";
    key("training_inputs");
    appendMatrix(out, r.inputs, indent);
    *out += ",\n";
    key("training_targets");
    appendArray(out, r.targets);
    *out += "\n";
  } else {
    key("approximation");
    appendString(out, toString(r.approximation));
    *out += ",\n";
    key("support");
    appendMatrix(out, r.support, indent);
    *out += ",\n";
    key("weights");
    appendArray(out, r.weights);
    *out += ",\n";
    key("variance_matrix");
    appendMatrix(out, r.variance_matrix, indent);
    *out += "\n";
  }
}

void appendHeader(std::string* out, ModelType type) {
  *out += "{\n  \"format\": ";
  appendString(out, kFormat);
  *out += ",\n  \"version\": ";
  *out += std::to_string(kVersion);
  *out += ",\n  \"type\": ";
  appendString(out, toString(type));
  *out += ",\n";
}

Result<ModelType> parseHeader(const Json& doc) {
  if (!doc.is_object()) return parseError("", "the document is not a JSON object");
  Result<std::string> format = getString(doc, "format", "");
  if (!format) return parseError("", format.message());
  if (*format != kFormat) return parseError("", "format is '" + *format + "', expected 'kinojgm-gp'");
  Result<double> version = getNumber(doc, "version", "");
  if (!version) return parseError("", version.message());
  if (*version != kVersion)
    return parseError("", "version " + std::to_string(*version) + " is not supported (this reader knows version 1)");
  Result<std::string> type = getString(doc, "type", "");
  if (!type) return parseError("", type.message());
  for (ModelType t : {ModelType::kGaussianProcess, ModelType::kSparseGaussianProcess, ModelType::kResidualModel})
    if (*type == toString(t)) return t;
  return parseError("", "unknown type '" + *type + "'");
}

bool positiveFinite(double x) { return std::isfinite(x) && x > 0.0; }

// Reads and validates the members of one GP record of `type` from `obj`.
Result<GpRecord> parseRecord(const Json& obj, ModelType type, const std::string& path) {
  if (!obj.is_object()) return parseError(path, "expected an object");
  GpRecord r;
  r.type = type;
  const Json* kernel = findMember(obj, "kernel");
  if (!kernel || !kernel->is_object()) return parseError(path, "kernel: missing or not an object");
  const std::string kp = path.empty() ? "kernel" : path + ".kernel";
  Result<std::string> kind = getString(*kernel, "kind", kp);
  if (!kind) return Error(kind.status(), "model file: " + kind.message());
  Result<KernelKind> kk = parseKernelKind(*kind);
  if (!kk) return parseError(kp, "kind: " + kk.message());
  r.kernel = *kk;
  Result<double> sf = getNumber(*kernel, "sigma_f", kp);
  if (!sf) return Error(sf.status(), "model file: " + sf.message());
  if (!positiveFinite(*sf)) return parseError(kp, "sigma_f must be > 0");
  r.sigma_f = *sf;
  Result<Eigen::VectorXd> ls = getVector(*kernel, "length_scales", kp);
  if (!ls) return Error(ls.status(), "model file: " + ls.message());
  if (ls->size() < 1 || !(ls->array() > 0.0).all() || !ls->allFinite())
    return parseError(kp, "length_scales must hold at least one positive number");
  r.length_scales = *ls;
  if (r.kernel == KernelKind::kRationalQuadratic) {
    Result<double> a = getNumber(*kernel, "alpha", kp);
    if (!a) return Error(a.status(), "model file: " + a.message());
    if (!positiveFinite(*a)) return parseError(kp, "alpha must be > 0");
    r.alpha = *a;
  }
  const Eigen::Index D = r.length_scales.size();
  Result<double> noise = getNumber(obj, "noise_sigma", path);
  if (!noise) return Error(noise.status(), "model file: " + noise.message());
  if (!positiveFinite(*noise)) return parseError(path, "noise_sigma must be > 0");
  r.noise_sigma = *noise;

  const Json* st = findMember(obj, "standardization");
  if (!st || !st->is_object()) return parseError(path, "standardization: missing or not an object");
  const std::string sp = path.empty() ? "standardization" : path + ".standardization";
  Result<Eigen::VectorXd> im = getVector(*st, "input_mean", sp, D);
  if (!im) return Error(im.status(), "model file: " + im.message());
  Result<Eigen::VectorXd> is = getVector(*st, "input_scale", sp, D);
  if (!is) return Error(is.status(), "model file: " + is.message());
  Result<double> om = getNumber(*st, "output_mean", sp);
  if (!om) return Error(om.status(), "model file: " + om.message());
  Result<double> os = getNumber(*st, "output_scale", sp);
  if (!os) return Error(os.status(), "model file: " + os.message());
  r.standardization.input_mean = *im;
  r.standardization.input_scale = *is;
  r.standardization.output_mean = *om;
  r.standardization.output_scale = *os;
  if (Check c = r.standardization.validate(); !c) return parseError(sp, c.message());

  if (const Json* names = findMember(obj, "input_names")) {
    if (!names->is_array() || static_cast<Eigen::Index>(names->size()) != D)
      return parseError(path, "input_names: expected " + std::to_string(D) + " strings");
    for (const Json& n : *names) {
      if (!n.is_string()) return parseError(path, "input_names: expected strings");
      const std::string& name = n.get_ref<const std::string&>();
      for (const std::string& seen : r.info.input_names)
        if (seen == name) return parseError(path, "input_names: '" + name + "' appears twice");
      r.info.input_names.push_back(name);
    }
  }
  if (const Json* name = findMember(obj, "output_name")) {
    if (!name->is_string()) return parseError(path, "output_name: expected a string");
    r.info.output_name = name->get_ref<const std::string&>();
  }
  if (const Json* lml = findMember(obj, "log_marginal_likelihood")) {
    if (!lml->is_number()) return parseError(path, "log_marginal_likelihood: expected a number");
    r.info.log_marginal_likelihood = lml->get<double>();
  }

  if (type == ModelType::kGaussianProcess) {
    Result<double> j = getNumber(obj, "jitter", path);
    if (!j) return Error(j.status(), "model file: " + j.message());
    // A jitter beyond sigma_f^2 swamps the kernel (predictions collapse to the prior);
    // the GP's own schedule never goes past 1e-3 sigma_f^2 by default.
    if (!(*j >= 0.0) || !(*j <= r.sigma_f * r.sigma_f))
      return parseError(path, "jitter must be in [0, sigma_f^2]");
    r.jitter = *j;
    Result<Eigen::MatrixXd> X = getMatrix(obj, "training_inputs", path, -1, D);
    if (!X) return Error(X.status(), "model file: " + X.message());
    if (X->rows() < 1) return parseError(path, "training_inputs: no samples");
    Result<Eigen::VectorXd> y = getVector(obj, "training_targets", path, X->rows());
    if (!y) return Error(y.status(), "model file: " + y.message());
    r.inputs = std::move(*X);
    r.targets = std::move(*y);
  } else {
    Result<std::string> a = getString(obj, "approximation", path);
    if (!a) return Error(a.status(), "model file: " + a.message());
    Result<SparseApproximation> approx = parseSparseApproximation(*a);
    if (!approx) return parseError(path, "approximation: " + approx.message());
    r.approximation = *approx;
    Result<Eigen::MatrixXd> U = getMatrix(obj, "support", path, -1, D);
    if (!U) return Error(U.status(), "model file: " + U.message());
    const Eigen::Index M = U->rows();
    if (M < 1 || M > SparseGaussianProcess<RationalQuadraticKernel>::kMaxInducing)
      return parseError(path, "support: the number of points must be in [1, 1024]");
    Result<Eigen::VectorXd> w = getVector(obj, "weights", path, M);
    if (!w) return Error(w.status(), "model file: " + w.message());
    Result<Eigen::MatrixXd> P = getMatrix(obj, "variance_matrix", path, M, M);
    if (!P) return Error(P.status(), "model file: " + P.message());
    r.support = std::move(*U);
    r.weights = std::move(*w);
    r.variance_matrix = std::move(*P);
  }
  return r;
}

}  // namespace

std::string recordToJson(const GpRecord& r) {
  std::string out;
  appendHeader(&out, r.type);
  appendRecordMembers(&out, r, 2);
  out += "}\n";
  return out;
}

Result<GpRecord> recordFromJson(std::string_view text) {
  Result<Json> doc = parseJson(text);
  if (!doc) return parseError("", doc.message());
  Result<ModelType> type = parseHeader(*doc);
  if (!type) return Error(type.status(), type.message());
  if (*type == ModelType::kResidualModel)
    return parseError("", "the file holds a residual_model; load it with loadResidualModel()");
  return parseRecord(*doc, *type, "");
}

std::string residualToJson(ResidualFrame frame, ResidualInputs inputs, const GpRecord axes[3]) {
  std::string out;
  appendHeader(&out, ModelType::kResidualModel);
  out += "  \"frame\": ";
  appendString(&out, toString(frame));
  out += ",\n  \"residual_inputs\": ";
  appendString(&out, toString(inputs));
  out += ",\n  \"axes\": [\n";
  for (int i = 0; i < 3; ++i) {
    out += "    {\n";
    appendRecordMembers(&out, axes[i], 6);
    out += i < 2 ? "    },\n" : "    }\n";
  }
  out += "  ]\n}\n";
  return out;
}

namespace {
// The residual model held by a parsed document.
Check residualFromDocument(const Json* doc, ResidualFrame* frame, ResidualInputs* inputs, GpRecord axes[3]) {
  Result<ModelType> type = parseHeader(*doc);
  if (!type) return Error(type.status(), type.message());
  if (*type != ModelType::kResidualModel)
    return parseError("", "the file holds a " + std::string(toString(*type)) + ", expected a residual_model");
  Result<std::string> f = getString(*doc, "frame", "");
  if (!f) return Error(f.status(), "model file: " + f.message());
  if (*f == "body") {
    *frame = ResidualFrame::kBody;
  } else if (*f == "world") {
    *frame = ResidualFrame::kWorld;
  } else {
    return parseError("", "frame must be 'body' or 'world'");
  }
  Result<std::string> in = getString(*doc, "residual_inputs", "");
  if (!in) return Error(in.status(), "model file: " + in.message());
  if (*in == "velocity") {
    *inputs = ResidualInputs::kVelocity;
  } else if (*in == "axis_velocity") {
    *inputs = ResidualInputs::kAxisVelocity;
  } else {
    return parseError("", "residual_inputs must be 'velocity' or 'axis_velocity'");
  }
  const Json* ax = findMember(*doc, "axes");
  if (!ax || !ax->is_array() || ax->size() != 3)
    return parseError("", "axes: expected an array of three sparse GPs");
  for (int i = 0; i < 3; ++i) {
    Result<GpRecord> r = parseRecord((*ax)[static_cast<std::size_t>(i)], ModelType::kSparseGaussianProcess,
                                     "axes[" + std::to_string(i) + "]");
    if (!r) return Error(r.status(), r.message());
    axes[i] = std::move(*r);
  }
  return ok();
}
}  // namespace

Check residualFromJson(std::string_view text, ResidualFrame* frame, ResidualInputs* inputs, GpRecord axes[3]) {
  Result<Json> doc = parseJson(text);
  if (!doc) return parseError("", doc.message());
  return residualFromDocument(&*doc, frame, inputs, axes);
}

Result<ParsedModel> parseModelJson(std::string_view text) {
  Result<Json> doc = parseJson(text);
  if (!doc) return parseError("", doc.message());
  Result<ModelType> type = parseHeader(*doc);
  if (!type) return Error(type.status(), type.message());
  ParsedModel m;
  m.summary.type = *type;
  const GpRecord* first = nullptr;
  if (*type == ModelType::kResidualModel) {
    if (Check c = residualFromDocument(&*doc, &m.frame, &m.inputs, m.axes); !c) return Error(c.status(), c.message());
    first = &m.axes[0];
  } else {
    Result<GpRecord> r = parseRecord(*doc, *type, "");
    if (!r) return Error(r.status(), r.message());
    m.record = std::move(*r);
    first = &m.record;
  }
  m.summary.kernel = first->kernel;
  m.summary.input_dim = static_cast<int>(first->length_scales.size());
  m.summary.info = first->info;
  return m;
}

Result<std::string> readTextFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Error(Status::kIoError, "cannot open '" + path + "' for reading");
  std::string text;
  char buf[1 << 16];
  for (;;) {
    in.read(buf, sizeof(buf));
    const std::streamsize got = in.gcount();
    if (got <= 0) break;
    if (text.size() + static_cast<std::size_t>(got) > kMaxTextFileBytes)
      return Error(Status::kIoError, "'" + path + "' is larger than the " + std::to_string(kMaxTextFileBytes >> 20) +
                                         " MiB limit of kinojgm's model and CSV files");
    text.append(buf, static_cast<std::size_t>(got));
  }
  if (in.bad()) return Error(Status::kIoError, "error while reading '" + path + "'");
  return text;
}

Check writeTextFile(const std::string& path, const std::string& text) {
  // The temporary + rename below would silently replace a device node, a FIFO, a
  // directory entry or a symbolic link with a regular file: refuse anything that
  // exists and is not a regular file.
  std::error_code ec;
  const std::filesystem::file_status st = std::filesystem::symlink_status(path, ec);
  if (!ec && std::filesystem::exists(st) && !std::filesystem::is_regular_file(st))
    return Error(Status::kIoError, "'" + path + "' exists and is not a regular file (" +
                                       (std::filesystem::is_symlink(st) ? "a symbolic link" :
                                        std::filesystem::is_directory(st) ? "a directory" : "a device, FIFO or socket") +
                                       "); refusing to replace it");
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return Error(Status::kIoError, "cannot open '" + tmp + "' for writing");
    out << text;
    out.flush();
    if (!out) {
      std::remove(tmp.c_str());
      return Error(Status::kIoError, "error while writing '" + tmp + "'");
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    return Error(Status::kIoError, "cannot rename '" + tmp + "' to '" + path + "'");
  }
  return ok();
}

}  // namespace detail

Result<std::string> toJson(const ResidualModel& model) {
  if (!model.fitted()) return Error(Status::kInvalidArgument, "toJson: the residual model is not fitted");
  detail::GpRecord axes[3];
  for (int i = 0; i < 3; ++i) axes[i] = detail::toRecord(model.axis(i), ModelInfo());
  return detail::residualToJson(model.frame(), model.inputs(), axes);
}

Result<ResidualModel> residualModelFromJson(std::string_view text) {
  ResidualFrame frame{};
  ResidualInputs inputs{};
  detail::GpRecord records[3];
  if (Check c = detail::residualFromJson(text, &frame, &inputs, records); !c) return Error(c.status(), c.message());
  std::array<ResidualModel::Gp, 3> axes;
  for (int i = 0; i < 3; ++i) {
    Result<ResidualModel::Gp> g = detail::sparseFromRecord<RationalQuadraticKernel>(records[i]);
    if (!g) return Error(g.status(), "axes[" + std::to_string(i) + "]: " + g.message());
    axes[static_cast<std::size_t>(i)] = std::move(*g);
  }
  ResidualModel model;
  if (Check c = model.setAxes(frame, inputs, axes); !c) return Error(Status::kParseError, "model file: " + c.message());
  return model;
}

Result<ResidualModel> loadResidualModel(const std::string& path) {
  Result<std::string> text = detail::readTextFile(path);
  if (!text) return Error(text.status(), text.message());
  return residualModelFromJson(*text);
}

Result<ModelSummary> inspectModelJson(std::string_view text) {
  Result<detail::ParsedModel> m = detail::parseModelJson(text);
  if (!m) return Error(m.status(), m.message());
  return m->summary;
}

Result<ModelSummary> inspectModel(const std::string& path) {
  Result<std::string> text = detail::readTextFile(path);
  if (!text) return Error(text.status(), text.message());
  return inspectModelJson(*text);
}

}  // namespace kinojgm

// Model files (round trips, malformed and truncated files), CSV tables and the
// kinojgm-gp command-line tool, run in-process.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <system_error>
#include <vector>

#include "../examples/kinojgm_gp_cli.hpp"
#include "kinojgm/core/random.hpp"
#include "kinojgm/gp.hpp"

namespace kinojgm {
namespace {

using Eigen::MatrixXd;
using Eigen::VectorXd;
using RqGp = GaussianProcess<RationalQuadraticKernel>;
using SeGp = GaussianProcess<SquaredExponentialKernel>;
using RqSparse = SparseGaussianProcess<RationalQuadraticKernel>;

std::string tempPath(const std::string& name) { return ::testing::TempDir() + "kinojgm_gp_io_" + name; }

void writeFile(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary);
  f << text;
}

struct Data {
  MatrixXd X;
  VectorXd y;
};

Data data(int n, int dim, std::uint64_t seed) {
  Rng rng(seed);
  Data d{MatrixXd(n, dim), VectorXd(n)};
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < dim; ++k) d.X(i, k) = rng.uniform(-3, 3);
    d.y(i) = 2.0 + std::sin(d.X(i, 0)) + 0.05 * rng.normal();
  }
  return d;
}

// Queries of every kind of point: training inputs, in between, far away.
std::vector<VectorXd> queries(const Data& d) {
  std::vector<VectorXd> q;
  Rng rng(3);
  for (int i = 0; i < 10; ++i) q.push_back(d.X.row(i).transpose());
  for (int i = 0; i < 10; ++i) q.push_back(VectorXd::Random(d.X.cols()) * 5.0);
  return q;
}

// ---------------------------------------------------------------------------
// Round trips.

TEST(ModelFile, ExactGpRoundTripsBitIdentically) {
  const Data d = data(40, 2, 1);
  RqGp gp(RationalQuadraticKernel(2));
  ASSERT_TRUE(gp.fit(d.X, d.y));
  ASSERT_TRUE(gp.optimizeHyperparameters().usable());
  ModelInfo info;
  info.input_names = {"a", "b"};
  info.output_name = "y \"quoted\"";
  const std::string path = tempPath("exact.json");
  ASSERT_TRUE(saveModel(path, gp, info));
  ModelInfo read;
  const Result<RqGp> back = loadGaussianProcess<RationalQuadraticKernel>(path, &read);
  ASSERT_TRUE(back) << back.message();
  EXPECT_EQ(read.input_names, info.input_names);
  EXPECT_EQ(read.output_name, info.output_name);
  EXPECT_EQ(read.log_marginal_likelihood, gp.logMarginalLikelihood());
  EXPECT_EQ(back->logMarginalLikelihood(), gp.logMarginalLikelihood());
  for (const VectorXd& z : queries(d)) {
    EXPECT_EQ(back->mean(z), gp.mean(z));
    EXPECT_EQ(back->variance(z), gp.variance(z));
  }
  const Result<ModelSummary> s = inspectModel(path);
  ASSERT_TRUE(s);
  EXPECT_EQ(s->type, ModelType::kGaussianProcess);
  EXPECT_EQ(s->kernel, KernelKind::kRationalQuadratic);
  EXPECT_EQ(s->input_dim, 2);
}

TEST(ModelFile, SparseGpAndSquaredExponentialRoundTripBitIdentically) {
  const Data d = data(100, 3, 2);
  SeGp gp(SquaredExponentialKernel(3));
  ASSERT_TRUE(gp.fit(d.X, d.y));
  for (SparseApproximation a : {SparseApproximation::kFitc, SparseApproximation::kDtc, SparseApproximation::kSubsetOfData}) {
    SparseGaussianProcess<SquaredExponentialKernel> sp;
    SparseOptions o;
    o.approximation = a;
    ASSERT_TRUE(sp.fit(gp, o));
    const Result<std::string> text = toJson(sp);
    ASSERT_TRUE(text);
    const auto back = sparseGaussianProcessFromJson<SquaredExponentialKernel>(*text);
    ASSERT_TRUE(back) << back.message();
    EXPECT_EQ(back->approximation(), a);
    for (const VectorXd& z : queries(d)) {
      EXPECT_EQ(back->mean(z), sp.mean(z));
      EXPECT_EQ(back->variance(z), sp.variance(z));
    }
  }
  const Result<std::string> exact = toJson(gp);
  ASSERT_TRUE(exact);
  // The wrong kernel or type is refused with a message.
  const auto wrong_kernel = gaussianProcessFromJson<RationalQuadraticKernel>(*exact);
  EXPECT_EQ(wrong_kernel.status(), Status::kParseError);
  EXPECT_NE(wrong_kernel.message().find("squared_exponential"), std::string::npos);
  EXPECT_EQ(sparseGaussianProcessFromJson<SquaredExponentialKernel>(*exact).status(), Status::kParseError);
}

TEST(ModelFile, ResidualModelRoundTripsBitIdentically) {
  Rng rng(4);
  std::vector<Transition> log;
  const QuadrotorModel<double> model;
  for (int k = 0; k < 150; ++k) {
    Transition t;
    t.x = QuadrotorModel<double>::hoverState();
    t.x.segment<3>(StateIndex::kV) = rng.uniformVec3(Vec3::Constant(-3), Vec3::Constant(3));
    const Quat q = Eigen::AngleAxisd(rng.uniform(-3, 3), Vec3::UnitZ()) * Eigen::AngleAxisd(rng.uniform(-0.3, 0.3), Vec3::UnitX());
    t.x.segment<4>(StateIndex::kQ) << q.w(), q.x(), q.y(), q.z();
    t.u = model.hoverInput();
    t.dt = 0.02;
    t.x_next = model.rk4Step(t.x, t.u, Vec3::Zero(), t.dt);
    t.x_next.segment<3>(StateIndex::kV) -= t.dt * 0.3 * t.x.segment<3>(StateIndex::kV);
    log.push_back(t);
  }
  ResidualModelOptions o;
  o.hyper.restarts = 0;
  o.hyper.max_evaluations = 40;
  ResidualModel m(o);
  const auto fr = m.fit(log);
  ASSERT_TRUE(fr.ok()) << fr.message;
  const std::string path = tempPath("residual.json");
  ASSERT_TRUE(saveModel(path, m));
  const Result<ResidualModel> back = loadResidualModel(path);
  ASSERT_TRUE(back) << back.message();
  EXPECT_TRUE(back->fitted());
  EXPECT_EQ(back->frame(), m.frame());
  for (int k = 0; k < 10; ++k) {
    Eigen::Matrix<double, 3, 13> J1, J2;
    EXPECT_EQ(back->mean(log[k].x, &J1), m.mean(log[k].x, &J2));
    EXPECT_EQ(J1, J2);
    EXPECT_EQ(back->variance(log[k].x), m.variance(log[k].x));
  }
  const Result<ModelSummary> s = inspectModel(path);
  ASSERT_TRUE(s);
  EXPECT_EQ(s->type, ModelType::kResidualModel);
  EXPECT_EQ(s->input_dim, 3);
  EXPECT_EQ(loadGaussianProcess<RationalQuadraticKernel>(path).status(), Status::kParseError);
  EXPECT_EQ(toJson(ResidualModel()).status(), Status::kInvalidArgument);
}

// ---------------------------------------------------------------------------
// Malformed files.

std::string smallSparseJson() {
  const Data d = data(30, 2, 5);
  RqGp gp(RationalQuadraticKernel(2));
  EXPECT_TRUE(gp.fit(d.X, d.y));
  RqSparse sp;
  SparseOptions o;
  o.num_inducing = 5;
  EXPECT_TRUE(sp.fit(gp, o));
  return toJson(sp).value();
}

TEST(ModelFile, EveryTruncationGivesAParseErrorNeverACrash) {
  const std::string text = smallSparseJson();
  ASSERT_TRUE(sparseGaussianProcessFromJson<RationalQuadraticKernel>(text));
  // Every prefix that drops the closing brace is invalid JSON.
  const std::size_t close = text.rfind('}');
  for (std::size_t n = 0; n < close; ++n) {
    const auto r = sparseGaussianProcessFromJson<RationalQuadraticKernel>(std::string_view(text).substr(0, n));
    ASSERT_EQ(r.status(), Status::kParseError) << "prefix of " << n << " bytes";
    ASSERT_FALSE(r.message().empty());
  }
  const std::string path = tempPath("truncated.json");
  writeFile(path, text.substr(0, text.size() / 2));
  const auto r = loadSparseGaussianProcess<RationalQuadraticKernel>(path);
  EXPECT_EQ(r.status(), Status::kParseError);
  EXPECT_NE(r.message().find("line"), std::string::npos) << r.message();
}

TEST(ModelFile, CorruptedBytesGiveAStatusOrAValidModelNeverACrash) {
  const std::string text = smallSparseJson();
  Rng rng(6);
  const char junk[] = {'x', '"', '{', '}', '[', ']', ',', ':', '-', '0', '9', 'e', '.', ' ', '\\', '\0'};
  int rejected = 0;
  for (int t = 0; t < 3000; ++t) {
    std::string bad = text;
    const int edits = 1 + static_cast<int>(rng.uniformIndex(3));
    for (int e = 0; e < edits; ++e)
      bad[rng.uniformIndex(bad.size())] = junk[rng.uniformIndex(sizeof(junk))];
    const auto r = sparseGaussianProcessFromJson<RationalQuadraticKernel>(bad);
    if (!r) {
      ++rejected;
      EXPECT_TRUE(r.status() == Status::kParseError) << r.status() << ": " << r.message();
    } else {
      // Whatever was accepted is a usable model.
      EXPECT_TRUE(std::isfinite(r->mean(Eigen::Vector2d(0.1, 0.2))));
      EXPECT_TRUE(std::isfinite(r->variance(Eigen::Vector2d(0.1, 0.2))));
    }
  }
  EXPECT_GT(rejected, 1000);
}

TEST(ModelFile, SemanticErrorsAreNamed) {
  const std::string text = smallSparseJson();
  auto expectError = [](const std::string& s, const std::string& what) {
    const auto r = sparseGaussianProcessFromJson<RationalQuadraticKernel>(s);
    EXPECT_EQ(r.status(), Status::kParseError) << what;
    EXPECT_NE(r.message().find(what), std::string::npos) << r.message();
  };
  auto replace = [&](const std::string& from, const std::string& to) {
    std::string s = text;
    const std::size_t p = s.find(from);
    EXPECT_NE(p, std::string::npos) << from;
    return p == std::string::npos ? s : s.replace(p, from.size(), to);
  };
  expectError(replace("\"kinojgm-gp\"", "\"other\""), "format");
  expectError(replace("\"version\": 1", "\"version\": 2"), "version");
  expectError(replace("\"sigma_f\": ", "\"sigma_f\": -"), "sigma_f");
  expectError(replace("\"noise_sigma\"", "\"noise\""), "noise_sigma: missing");
  expectError(replace("\"fitc\"", "\"magic\""), "approximation");
  expectError(replace("\"weights\": [", "\"weights\": [1, "), "weights");
  expectError(replace("\"length_scales\": [", "\"length_scales\": [1, "), "input_mean");
  expectError(replace("\"type\": \"sparse_gaussian_process\"", "\"type\": \"gaussian_process\""), "jitter");
  expectError("", "line 1");
  expectError("[1, 2]", "not a JSON object");
  // Syntax errors name the line and column of the offending text.
  expectError("{\"format\": \"kinojgm-gp\"} trailing", "line 1, column 28");
  expectError("{\"format\": \"kinojgm-gp\"} trailing", "expected end of input");
  expectError(std::string(100, '[') + std::string(100, ']'), "deeper than 64");
  expectError("{\"a\": 1e999}", "out of range");
  expectError("{\"a\": NaN}", "line 1, column 7: syntax error");
  expectError("{\"a\":\n [1, 2,\n  ", "line 3, column 3");
  EXPECT_EQ(loadSparseGaussianProcess<RationalQuadraticKernel>(tempPath("does_not_exist.json")).status(),
            Status::kIoError);
  EXPECT_EQ(saveModel("/nonexistent-dir/model.json", RqGp(RationalQuadraticKernel(1))).status(),
            Status::kInvalidArgument);  // Unfitted.
}

// ---------------------------------------------------------------------------
// CSV.

TEST(CsvTable, ParsesHeaderAndNumbers) {
  const Result<CsvTable> t = parseCsv("\xEF\xBB\xBFvx, \"v,y\" ,out\r\n1, 2.5e-1 ,-3\r\n\r\n+4,5,6\n");
  ASSERT_TRUE(t) << t.message();
  EXPECT_EQ(t->columns, (std::vector<std::string>{"vx", "v,y", "out"}));
  EXPECT_EQ(t->values, (MatrixXd(2, 3) << 1, 0.25, -3, 4, 5, 6).finished());
  EXPECT_EQ(t->columnIndex("out"), 2);
  EXPECT_EQ(t->columnIndex("nope"), -1);
  const Result<std::string> text = toCsv(t->columns, t->values);
  ASSERT_TRUE(text);
  const Result<CsvTable> again = parseCsv(*text);
  ASSERT_TRUE(again);
  EXPECT_EQ(again->columns, t->columns);
  EXPECT_EQ(again->values, t->values);
}

TEST(CsvTable, BadFilesGiveParseErrorsThatNameTheProblem) {
  auto expectError = [](const std::string& s, const std::string& what) {
    const Result<CsvTable> t = parseCsv(s);
    EXPECT_EQ(t.status(), Status::kParseError) << s;
    EXPECT_NE(t.message().find(what), std::string::npos) << t.message();
  };
  expectError("", "empty file");
  expectError("\n\n", "empty file");
  expectError("a,b\n", "no data rows");
  expectError("a,b\n1,2\n3\n", "line 3: 1 fields, expected 2");
  expectError("a,b\n1,2,3\n", "more than the 2 fields");
  expectError("a,b\n1,x\n", "column 'b': 'x' is not a number");
  expectError("a,b\n1,nan\n", "not finite");
  expectError("a,b\n1,inf\n", "not finite");
  expectError("a,b\n1,\n", "column 'b' is empty");
  expectError("a,,c\n1,2,3\n", "empty column name");
  expectError("a,a\n1,2\n", "duplicate column name");
  expectError("\"a,b\n1\n", "unterminated");
  EXPECT_EQ(readCsv(tempPath("missing.csv")).status(), Status::kIoError);
}

// ---------------------------------------------------------------------------
// The kinojgm-gp tool.

struct ToolRun {
  int code;
  std::string out, err;
};

ToolRun tool(const std::vector<std::string>& args) {
  std::ostringstream out, err;
  const int code = cli::runGpTool(args, out, err);
  return {code, out.str(), err.str()};
}

std::string writeTrainingCsv(const std::string& name, int n, std::uint64_t seed) {
  const Data d = data(n, 2, seed);
  MatrixXd table(n, 3);
  table << d.X, d.y;
  const std::string path = tempPath(name);
  EXPECT_TRUE(writeCsv(path, {"vx", "vy", "ax"}, table));
  return path;
}

TEST(KinojgmGpTool, FitsAndPredictsLikeTheLibrary) {
  const std::string csv = writeTrainingCsv("train.csv", 60, 7);
  const std::string model = tempPath("tool_model.json");
  const ToolRun fit = tool({"fit", "--data", csv, "--kernel", "rq", "--out", model, "--restarts", "1"});
  ASSERT_EQ(fit.code, 0) << fit.err;
  EXPECT_NE(fit.out.find("log marginal likelihood"), std::string::npos);
  // The same fit through the API.
  const CsvTable t = readCsv(csv).value();
  RqGp gp(RationalQuadraticKernel(2));
  ASSERT_TRUE(gp.fit(t.values.leftCols(2), t.values.col(2)));
  HyperOptOptions h;
  h.restarts = 1;
  ASSERT_TRUE(gp.optimizeHyperparameters(h).usable());
  // Query by name, with the columns in another order and an extra one.
  const std::string query = tempPath("query.csv");
  writeFile(query, "extra,vy,vx\n9,0.5,-1\n9,2,2\n9,-2.5,0\n");
  const std::string pred = tempPath("pred.csv");
  const ToolRun p = tool({"predict", "--model", model, "--query", query, "--out", pred});
  ASSERT_EQ(p.code, 0) << p.err;
  const CsvTable out = readCsv(pred).value();
  ASSERT_EQ(out.columns, (std::vector<std::string>{"mean", "variance"}));
  ASSERT_EQ(out.values.rows(), 3);
  const MatrixXd Z = (MatrixXd(3, 2) << -1, 0.5, 2, 2, 0, -2.5).finished();
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(out.values(i, 0), gp.mean(Z.row(i)));
    EXPECT_EQ(out.values(i, 1), gp.variance(Z.row(i)));
  }
  // --with-noise adds sigma_n^2 in data units.
  const ToolRun pn = tool({"predict", "--model", model, "--query", query, "--out", pred, "--with-noise"});
  ASSERT_EQ(pn.code, 0) << pn.err;
  EXPECT_NEAR(readCsv(pred).value().values(0, 1), gp.variance(Z.row(0)) + gp.noiseVariance(), 1e-15);
}

TEST(KinojgmGpTool, FixedHyperParametersAreUsedExactlyOnRawData) {
  const std::string csv = writeTrainingCsv("train_fixed.csv", 50, 8);
  const std::string model = tempPath("fixed.json");
  const ToolRun fit = tool({"fit", "--data", csv, "--kernel", "rq", "--out", model, "--fixed-hyper", "--sigma-f", "1.5",
                        "--length-scale", "0.7,2", "--alpha", "3", "--sigma-n", "0.2"});
  ASSERT_EQ(fit.code, 0) << fit.err;
  const Result<RqGp> gp = loadGaussianProcess<RationalQuadraticKernel>(model);
  ASSERT_TRUE(gp) << gp.message();
  EXPECT_EQ(gp->kernel().sigmaF(), 1.5);
  EXPECT_EQ(gp->kernel().lengthScales(), (VectorXd(2) << 0.7, 2.0).finished());
  EXPECT_EQ(gp->kernel().alpha(), 3.0);
  EXPECT_EQ(gp->noiseSigma(), 0.2);
  EXPECT_TRUE(gp->standardization().isIdentity());
  // A single length scale is shared by every input; --inducing gives a sparse model.
  const std::string sparse = tempPath("fixed_sparse.json");
  const ToolRun s = tool({"fit", "--data", csv, "--kernel", "se", "--out", sparse, "--inducing", "10", "--fixed-hyper",
                      "--sigma-f", "1", "--length-scale", "0.9", "--sigma-n", "0.1"});
  ASSERT_EQ(s.code, 0) << s.err;
  const auto sp = loadSparseGaussianProcess<SquaredExponentialKernel>(sparse);
  ASSERT_TRUE(sp) << sp.message();
  EXPECT_EQ(sp->numInducing(), 10);
  EXPECT_EQ(sp->kernel().lengthScales(), VectorXd::Constant(2, 0.9));
}

TEST(KinojgmGpTool, ReportsClearErrors) {
  const std::string csv = writeTrainingCsv("train_err.csv", 20, 9);
  const std::string model = tempPath("err_model.json");
  auto expectError = [](const ToolRun& r, int code, const std::string& what) {
    EXPECT_EQ(r.code, code) << r.err;
    EXPECT_NE(r.err.find(what), std::string::npos) << r.err;
  };
  expectError(tool({}), 2, "Usage");
  expectError(tool({"train"}), 2, "unknown command 'train'");
  expectError(tool({"fit", "--data", csv}), 2, "--out is required");
  expectError(tool({"fit", "--data", csv, "--out", model, "--kernel", "matern"}), 2, "--kernel: unknown kernel");
  expectError(tool({"fit", "--data", csv, "--out", model, "--restarts", "two"}), 2, "--restarts");
  expectError(tool({"fit", "--data", csv, "--out", model, "--bogus"}), 2, "--bogus");
  expectError(tool({"fit", "--data", csv, "--out", model, "--seed", "-1"}), 2, "--seed: '-1' is not a seed");
  expectError(tool({"fit", "--data", csv, "--out", model, "--inducing", "-3"}), 2, "--inducing");
  expectError(tool({"fit", "--data", csv, "--out", model, "--sigma-f", "1"}), 2, "require --fixed-hyper");
  expectError(tool({"fit", "--data", csv, "--out", model, "--fixed-hyper", "--sigma-f", "1"}), 2, "--fixed-hyper needs");
  expectError(tool({"fit", "--data", csv, "--out", model, "--fixed-hyper", "--sigma-f", "1", "--length-scale", "1,2,3",
                    "--alpha", "1", "--sigma-n", "0.1"}),
              2, "--length-scale needs 1 or 2 values");
  expectError(tool({"fit", "--data", csv, "--out", model, "--kernel", "se", "--fixed-hyper", "--sigma-f", "1",
                    "--length-scale", "1", "--alpha", "1", "--sigma-n", "0.1"}),
              2, "--alpha applies");
  expectError(tool({"fit", "--data", tempPath("none.csv"), "--out", model}), 1, "cannot open");
  const std::string empty = tempPath("empty.csv");
  writeFile(empty, "");
  expectError(tool({"fit", "--data", empty, "--out", model}), 1, "empty file");
  const std::string nan = tempPath("nan.csv");
  writeFile(nan, "x,y\n1,2\n2,nan\n");
  expectError(tool({"fit", "--data", nan, "--out", model}), 1, "not finite");
  const std::string one = tempPath("one.csv");
  writeFile(one, "x\n1\n2\n");
  expectError(tool({"fit", "--data", one, "--out", model}), 1, "at least one input column");
  const std::string dup = tempPath("dup.csv");
  writeFile(dup, "x,y\n1,2\n1,3\n2,4\n");
  expectError(tool({"fit", "--data", dup, "--out", model}), 1, "duplicates");
  EXPECT_EQ(tool({"fit", "--data", dup, "--out", model, "--allow-duplicates"}).code, 0);
  // predict
  ASSERT_EQ(tool({"fit", "--data", csv, "--out", model, "--restarts", "0"}).code, 0);
  const std::string q = tempPath("q_missing.csv");
  writeFile(q, "vx,speed,z\n1,2,3\n");
  expectError(tool({"predict", "--model", model, "--query", q, "--out", tempPath("p.csv")}), 1, "missing: 'vy'");
  expectError(tool({"predict", "--model", tempPath("nomodel.json"), "--query", q, "--out", tempPath("p.csv")}), 1,
              "cannot open");
  expectError(tool({"predict", "--model", csv, "--query", q, "--out", tempPath("p.csv")}), 1, "model file");
  expectError(tool({"predict", "--model", model}), 2, "is required");
  // Positional columns when the names differ but the count matches.
  const std::string q2 = tempPath("q_positional.csv");
  writeFile(q2, "a,b\n1,2\n");
  EXPECT_EQ(tool({"predict", "--model", model, "--query", q2, "--out", tempPath("p2.csv")}).code, 0);
  EXPECT_EQ(tool({"--help"}).code, 0);
  const ToolRun help = tool({"fit", "--help"});
  EXPECT_EQ(help.code, 0);
  EXPECT_NE(help.out.find("--restarts"), std::string::npos) << help.out;  // with its default
  EXPECT_NE(help.out.find("=2"), std::string::npos) << help.out;
  const ToolRun version = tool({"--version"});
  EXPECT_EQ(version.code, 0);
  EXPECT_NE(version.out.find("kinojgm-gp " KINOJGM_VERSION), std::string::npos) << version.out;
}


// ---------------------------------------------------------------------------
// Issue 10: resource limits and contract gaps of the model files, CSV and tool.

// An exact-GP model file with n training points of one input, built as text (not
// through the library) so that it can exceed the limits the library enforces.
std::string exactModelJson(int n, double jitter = 0.0, const std::string& names = "") {
  std::string s = "{\"format\": \"kinojgm-gp\", \"version\": 1, \"type\": \"gaussian_process\",\n";
  s += "\"kernel\": {\"kind\": \"rational_quadratic\", \"sigma_f\": 1, \"length_scales\": [1], \"alpha\": 1},\n";
  s += "\"noise_sigma\": 0.1,\n";
  s += "\"standardization\": {\"input_mean\": [0], \"input_scale\": [1], \"output_mean\": 0, \"output_scale\": 1},\n";
  if (!names.empty()) s += "\"input_names\": " + names + ",\n";
  s += "\"jitter\": " + std::to_string(jitter) + ",\n\"training_inputs\": [";
  for (int i = 0; i < n; ++i) s += (i ? ",[" : "[") + std::to_string(i) + "]";
  s += "],\n\"training_targets\": [";
  for (int i = 0; i < n; ++i) s += (i ? ",0" : "0");
  s += "]}\n";
  return s;
}

TEST(ModelFile, AnExactModelAboveTheSampleLimitIsRefusedBeforeAllocating) {
  ASSERT_TRUE(gaussianProcessFromJson<RationalQuadraticKernel>(exactModelJson(5)));
  // 10001 points at the default limit of 10000 (the file is small: 120 kB; the
  // factor would take 800 MB and the load O(N^3)).
  const auto big = gaussianProcessFromJson<RationalQuadraticKernel>(exactModelJson(10001));
  EXPECT_EQ(big.status(), Status::kInvalidArgument);
  EXPECT_NE(big.message().find("10001 training points"), std::string::npos) << big.message();
  EXPECT_NE(big.message().find("--inducing"), std::string::npos) << big.message();
  // The limit is the caller's option, also with a max_samples window.
  GpOptions o;
  o.max_exact_samples = 4;
  EXPECT_EQ(gaussianProcessFromJson<RationalQuadraticKernel>(exactModelJson(5), nullptr, o).status(),
            Status::kInvalidArgument);
  o.max_samples = 3;  // Would be widened to 5 > 4: must not throw from the GP constructor.
  EXPECT_EQ(gaussianProcessFromJson<RationalQuadraticKernel>(exactModelJson(5), nullptr, o).status(),
            Status::kInvalidArgument);
}

TEST(ModelFile, ADocumentWithTooManyValuesIsRefusedWithoutParsingIt) {
  // 4,194,305 numbers in 8 MB: at ~125 bytes per parsed value this was 0.5 GB.
  std::string huge = "{\"a\": [0";
  huge.reserve(2 * detail::kMaxTextFileBytes / 64);
  for (std::size_t i = 0; i < (std::size_t{1} << 22); ++i) huge += ",0";
  huge += "]}";
  const auto r = sparseGaussianProcessFromJson<RationalQuadraticKernel>(huge);
  EXPECT_EQ(r.status(), Status::kParseError);
  EXPECT_NE(r.message().find("values (the model-file limit)"), std::string::npos) << r.message();
  // Commas inside strings are not values.
  std::string strings = "{\"format\": \"" + std::string(5000, ',') + "\"}";
  const auto s = sparseGaussianProcessFromJson<RationalQuadraticKernel>(strings);
  EXPECT_NE(s.message().find("format is"), std::string::npos) << s.message();
}

TEST(ModelFile, AHugeJitterOrDuplicateInputNamesAreRefused) {
  EXPECT_TRUE(gaussianProcessFromJson<RationalQuadraticKernel>(exactModelJson(5, 1e-6)));
  const auto j = gaussianProcessFromJson<RationalQuadraticKernel>(exactModelJson(5, 1e308));
  EXPECT_EQ(j.status(), Status::kParseError);
  EXPECT_NE(j.message().find("jitter must be in [0, sigma_f^2]"), std::string::npos) << j.message();
  EXPECT_TRUE(gaussianProcessFromJson<RationalQuadraticKernel>(exactModelJson(5, 0.0, "[\"vx\"]")));
  // A two-input model with one name repeated.
  std::string two = smallSparseJson();
  const std::size_t p = two.find("\"noise_sigma\"");
  ASSERT_NE(p, std::string::npos);
  two.insert(p, "\"input_names\": [\"vx\", \"vx\"], ");
  const auto d = sparseGaussianProcessFromJson<RationalQuadraticKernel>(two);
  EXPECT_EQ(d.status(), Status::kParseError);
  EXPECT_NE(d.message().find("'vx' appears twice"), std::string::npos) << d.message();
}

TEST(ModelFile, InspectionReadsTheSameSummaryAsTheModel) {
  const auto s = inspectModelJson(exactModelJson(5, 0.0, "[\"speed\"]"));
  ASSERT_TRUE(s) << s.message();
  EXPECT_EQ(s->type, ModelType::kGaussianProcess);
  EXPECT_EQ(s->input_dim, 1);
  ASSERT_EQ(s->info.input_names.size(), 1u);
  EXPECT_EQ(s->info.input_names[0], "speed");
  const auto parsed = detail::parseModelJson(smallSparseJson());
  ASSERT_TRUE(parsed) << parsed.message();
  EXPECT_EQ(parsed->summary.type, ModelType::kSparseGaussianProcess);
  EXPECT_EQ(parsed->summary.input_dim, 2);
  EXPECT_TRUE(detail::sparseFromRecord<RationalQuadraticKernel>(parsed->record));
}

TEST(ModelFile, WritersRefuseToReplaceWhatIsNotARegularFile) {
  const std::string target = tempPath("link_target.txt");
  writeFile(target, "keep me\n");
  const std::string link = tempPath("link.json");
  std::remove(link.c_str());
  std::error_code ec;
  std::filesystem::create_symlink(target, link, ec);
  ASSERT_FALSE(ec) << ec.message();
  const Check c = detail::writeTextFile(link, "x");
  EXPECT_EQ(c.status(), Status::kIoError);
  EXPECT_NE(c.message().find("not a regular file (a symbolic link)"), std::string::npos) << c.message();
  EXPECT_TRUE(std::filesystem::is_symlink(std::filesystem::symlink_status(link)));
  EXPECT_EQ(detail::readTextFile(target).value(), "keep me\n");
  // A device node (read-only check: /dev/null is never opened for writing).
  const Check dev = writeCsv("/dev/null", {"a"}, MatrixXd::Zero(1, 1));
  EXPECT_EQ(dev.status(), Status::kIoError);
  EXPECT_NE(dev.message().find("a device, FIFO or socket"), std::string::npos) << dev.message();
  // A directory.
  EXPECT_EQ(detail::writeTextFile(::testing::TempDir(), "x").status(), Status::kIoError);
  // A regular file is replaced as before.
  EXPECT_TRUE(detail::writeTextFile(target, "new\n"));
  EXPECT_EQ(detail::readTextFile(target).value(), "new\n");
  std::remove(link.c_str());
}

TEST(CsvTable, SignsAndMagnitudesAtTheEdgesOfTheDoubleRange) {
  auto parse1 = [](const std::string& cell) { return parseCsv("a\n" + cell + "\n"); };
  ASSERT_TRUE(parse1("+1"));
  EXPECT_EQ(parse1("+1")->values(0, 0), 1.0);
  EXPECT_EQ(parse1("-1")->values(0, 0), -1.0);
  for (const char* bad : {"+-1", "++1", "-+1", "--1", "+", "-"}) {
    const auto r = parse1(bad);
    EXPECT_EQ(r.status(), Status::kParseError) << bad;
    EXPECT_NE(r.message().find("is not a number"), std::string::npos) << bad << ": " << r.message();
  }
  // Below the double range: rounds to 0 (or a subnormal), as strtod does.
  ASSERT_TRUE(parse1("1e-400")) << parse1("1e-400").message();
  EXPECT_EQ(parse1("1e-400")->values(0, 0), 0.0);
  EXPECT_EQ(parse1("-1e-400")->values(0, 0), 0.0);
  EXPECT_EQ(parse1("4e-320")->values(0, 0), 4e-320);
  // Above it: a parse error that says so.
  const auto over = parse1("1e400");
  EXPECT_EQ(over.status(), Status::kParseError);
  EXPECT_NE(over.message().find("beyond the range of a double"), std::string::npos) << over.message();
}

TEST(KinojgmGpTool, AQueryNamingOnlySomeInputsIsRefused) {
  const std::string csv = writeTrainingCsv("train_names.csv", 20, 11);
  const std::string model = tempPath("names_model.json");
  ASSERT_EQ(tool({"fit", "--data", csv, "--out", model, "--restarts", "0"}).code, 0);
  // "vy,speed" for a vx,vy model: vy must not be used as vx by position.
  const std::string q = tempPath("q_partial.csv");
  writeFile(q, "vy,speed\n1,2\n");
  const ToolRun r = tool({"predict", "--model", model, "--query", q, "--out", tempPath("p_partial.csv")});
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("names only 1 of the model's inputs; missing: 'vx'"), std::string::npos) << r.err;
  // The full set in another order is matched by name.
  const std::string q2 = tempPath("q_swapped.csv");
  writeFile(q2, "vy,vx\n2,1\n");
  const std::string q3 = tempPath("q_ordered.csv");
  writeFile(q3, "vx,vy\n1,2\n");
  ASSERT_EQ(tool({"predict", "--model", model, "--query", q2, "--out", tempPath("p_swapped.csv")}).code, 0);
  ASSERT_EQ(tool({"predict", "--model", model, "--query", q3, "--out", tempPath("p_ordered.csv")}).code, 0);
  EXPECT_EQ(readCsv(tempPath("p_swapped.csv"))->values, readCsv(tempPath("p_ordered.csv"))->values);
}

TEST(KinojgmGpTool, OutputsThatAreNotRegularFilesAreRefusedBeforeAnyWork) {
  const std::string csv = writeTrainingCsv("train_out.csv", 20, 12);
  const ToolRun fit = tool({"fit", "--data", csv, "--out", "/dev/null"});
  EXPECT_EQ(fit.code, 1);
  EXPECT_NE(fit.err.find("exists and is not a regular file"), std::string::npos) << fit.err;
  const std::string model = tempPath("out_model.json");
  ASSERT_EQ(tool({"fit", "--data", csv, "--out", model, "--restarts", "0"}).code, 0);
  const std::string q = tempPath("q_out.csv");
  writeFile(q, "vx,vy\n1,2\n");
  const ToolRun pred = tool({"predict", "--model", model, "--query", q, "--out", ::testing::TempDir()});
  EXPECT_EQ(pred.code, 1);
  EXPECT_NE(pred.err.find("exists and is not a regular file"), std::string::npos) << pred.err;
}

TEST(KinojgmGpTool, AnExactFitAboveTheLimitIsRefusedAndNamesTheWayOut) {
  // 10001 rows of one input: refused before any hyper-parameter work.
  std::string text = "x,y\n";
  for (int i = 0; i < 10001; ++i) text += std::to_string(i) + "," + std::to_string(i % 7) + "\n";
  const std::string csv = tempPath("big.csv");
  writeFile(csv, text);
  const ToolRun r = tool({"fit", "--data", csv, "--out", tempPath("big_model.json")});
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("10001 rows are more than an exact GP holds"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--inducing"), std::string::npos) << r.err;
  // An exact model file above the limit is refused by predict.
  const std::string model = tempPath("big_exact.json");
  writeFile(model, exactModelJson(10001));
  const std::string q = tempPath("q_big.csv");
  writeFile(q, "x\n1\n");
  const ToolRun p = tool({"predict", "--model", model, "--query", q, "--out", tempPath("p_big.csv")});
  EXPECT_EQ(p.code, 1);
  EXPECT_NE(p.err.find("max_exact_samples"), std::string::npos) << p.err;
}


TEST(CsvTable, NamesThatNeedQuotesReadBackUnchanged) {
  // Found by the csv fuzzer's round trip: a quoted name with spaces at its ends
  // was written unquoted, and parseCsv() trimmed it.
  const std::vector<std::string> names = {" lead", "trail\t", "a,b", "say \"hi\"", "\xEF\xBB\xBF" "bom", "plain"};
  const MatrixXd values = MatrixXd::Constant(1, static_cast<Eigen::Index>(names.size()), 0.5);
  const Result<std::string> text = toCsv(names, values);
  ASSERT_TRUE(text) << text.message();
  const Result<CsvTable> back = parseCsv(*text);
  ASSERT_TRUE(back) << back.message();
  EXPECT_EQ(back->columns, names);
  EXPECT_EQ(back->values, values);
  // The fuzzer's input (fuzz/corpus/csv/crash-cr-in-name.csv): a last name "b \r"
  // lost its carriage return at the line end when written unquoted.
  const std::string input("\0)\"\x01\0\0\0)\"say ~\",a,b \r \n0,2,3\n", 29);
  const Result<CsvTable> t = parseCsv(input);
  ASSERT_TRUE(t) << t.message();
  ASSERT_EQ(t->columns.size(), 3u);
  EXPECT_EQ(t->columns[2], "b \r");
  const Result<CsvTable> again = parseCsv(toCsv(t->columns, t->values).value());
  ASSERT_TRUE(again) << again.message();
  EXPECT_EQ(again->columns, t->columns);
  EXPECT_EQ(again->values, t->values);
}

// ---------------------------------------------------------------------------
// Issue 17: files written by the hand-written JSON writer (tests/data/gp_model_v1,
// committed before the reader moved to nlohmann-json) still load identically.

std::string dataPath(const std::string& name) { return std::string(KINOJGM_TEST_DATA_DIR) + "/gp_model_v1/" + name; }

std::string readFile(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

TEST(ModelFile, NamesThatAreNotUtf8AreWrittenAsReplacementCharacters) {
  const Data d = data(10, 1, 3);
  RqGp gp(RationalQuadraticKernel(1));
  ASSERT_TRUE(gp.fit(d.X, d.y));
  ModelInfo info;
  info.input_names = {"v\xff"};
  const Result<std::string> text = toJson(gp, info);
  ASSERT_TRUE(text) << text.message();
  ModelInfo read;
  ASSERT_TRUE(gaussianProcessFromJson<RationalQuadraticKernel>(*text, &read));
  EXPECT_EQ(read.input_names, std::vector<std::string>{"v\xEF\xBF\xBD"});
}

TEST(ModelFile, FilesWrittenBeforeNlohmannLoadIdentically) {
  ModelInfo info;
  const auto exact = loadGaussianProcess<RationalQuadraticKernel>(dataPath("exact_rq.json"), &info);
  ASSERT_TRUE(exact) << exact.message();
  EXPECT_EQ(info.input_names, (std::vector<std::string>{"vx", "v \"y\""}));
  EXPECT_EQ(info.output_name, "ax");
  const auto sparse = loadSparseGaussianProcess<SquaredExponentialKernel>(dataPath("sparse_se.json"));
  ASSERT_TRUE(sparse) << sparse.message();
  const Result<CsvTable> pred = readCsv(dataPath("predictions.csv"));
  ASSERT_TRUE(pred) << pred.message();
  // Columns: sparse (0 for exact_rq.json, 1 for sparse_se.json), x0, x1, mean, variance.
  ASSERT_EQ(pred->values.rows(), 12);
  for (Eigen::Index i = 0; i < pred->values.rows(); ++i) {
    const VectorXd z = pred->values.row(i).segment(1, 2).transpose();
    const bool is_exact = pred->values(i, 0) == 0.0;
    EXPECT_EQ(is_exact ? exact->mean(z) : sparse->mean(z), pred->values(i, 3)) << "row " << i;
    EXPECT_EQ(is_exact ? exact->variance(z) : sparse->variance(z), pred->values(i, 4)) << "row " << i;
  }
  const Result<ResidualModel> residual = loadResidualModel(dataPath("residual.json"));
  ASSERT_TRUE(residual) << residual.message();
  const Result<CsvTable> rp = readCsv(dataPath("residual_predictions.csv"));
  ASSERT_TRUE(rp) << rp.message();
  ASSERT_EQ(rp->values.rows(), 4);
  for (Eigen::Index i = 0; i < rp->values.rows(); ++i) {
    QuadrotorModel<double>::State x = QuadrotorModel<double>::hoverState();
    x.segment<3>(StateIndex::kV) = rp->values.row(i).head<3>().transpose();
    EXPECT_EQ(residual->mean(x), Vec3(rp->values.row(i).segment<3>(3).transpose())) << "row " << i;
    EXPECT_EQ(residual->variance(x), Vec3(rp->values.row(i).segment<3>(6).transpose())) << "row " << i;
  }
  // Saving what was loaded gives the same bytes: the layout is unchanged.
  EXPECT_EQ(toJson(*exact, info).value(), readFile(dataPath("exact_rq.json")));
  EXPECT_EQ(toJson(*sparse).value(), readFile(dataPath("sparse_se.json")));
  EXPECT_EQ(toJson(*residual).value(), readFile(dataPath("residual.json")));
}

}  // namespace
}  // namespace kinojgm

// libFuzzer target: every model-file loader on arbitrary bytes. A load must end in
// a Status or in a model whose predictions can be evaluated; any crash, sanitizer
// report, uncaught exception or time-out is a finding (scripts/fuzz).
#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "kinojgm/gp.hpp"

namespace {

// Evaluates a loaded model at a few points and writes it back out: exercises the
// state a model file installs, not just the parser.
template <class Model>
void exercise(const Model& m) {
  const int d = m.inputDim();
  for (double v : {0.0, 1.0, -3.5}) {
    const Eigen::VectorXd z = Eigen::VectorXd::Constant(d, v);
    volatile double mean = m.mean(z);
    volatile double var = m.variance(z);
    static_cast<void>(mean);
    static_cast<void>(var);
  }
  static_cast<void>(kinojgm::toJson(m));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace kinojgm;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  static_cast<void>(inspectModelJson(text));
  // A small exact-GP limit keeps each input's O(N^3) load short; the limit itself
  // is what is being tested.
  GpOptions o;
  o.max_exact_samples = 200;
  o.allow_duplicate_inputs = true;
  if (auto gp = gaussianProcessFromJson<RationalQuadraticKernel>(text, nullptr, o)) exercise(*gp);
  if (auto gp = gaussianProcessFromJson<SquaredExponentialKernel>(text, nullptr, o)) exercise(*gp);
  if (auto sp = sparseGaussianProcessFromJson<RationalQuadraticKernel>(text)) exercise(*sp);
  if (auto sp = sparseGaussianProcessFromJson<SquaredExponentialKernel>(text)) exercise(*sp);
  if (auto rm = residualModelFromJson(text)) static_cast<void>(toJson(*rm));
  return 0;
}

#include "kinojgm/gp/gaussian_process.hpp"

#include <cmath>
#include <string>

namespace kinojgm {

Check GpOptions::validate() const {
  if (!(noise_sigma > 0.0) || !std::isfinite(noise_sigma))
    return Error(Status::kInvalidArgument, "GpOptions: noise_sigma must be finite and > 0");
  if (max_samples < 0) return Error(Status::kInvalidArgument, "GpOptions: max_samples must be >= 0");
  if (!(initial_jitter > 0.0) || !std::isfinite(initial_jitter))
    return Error(Status::kInvalidArgument, "GpOptions: initial_jitter must be finite and > 0");
  if (max_jitter_attempts < 0 || max_jitter_attempts > 20)
    return Error(Status::kInvalidArgument, "GpOptions: max_jitter_attempts must be in [0, 20]");
  if (max_exact_samples < 1 || max_exact_samples > kMaxExactSamplesLimit)
    return Error(Status::kInvalidArgument,
                 "GpOptions: max_exact_samples must be in [1, " + std::to_string(kMaxExactSamplesLimit) + "]");
  if (max_samples > max_exact_samples)
    return Error(Status::kInvalidArgument, "GpOptions: max_samples " + std::to_string(max_samples) +
                                               " exceeds max_exact_samples " + std::to_string(max_exact_samples));
  return ok();
}

}  // namespace kinojgm

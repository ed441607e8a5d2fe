#include "kinojgm/mpc/riccati_ipm.hpp"

#include <cmath>
#include <string>

namespace kinojgm {

Check RiccatiIpmOptions::validate() const {
  auto bad = [](const std::string& m) { return Check(Error(Status::kInvalidArgument, "RiccatiIpmOptions: " + m)); };
  if (max_iterations < 1) return bad("max_iterations must be >= 1");
  for (double tol : {tol_stat, tol_eq, tol_ineq, tol_comp})
    if (!std::isfinite(tol) || tol <= 0.0) return bad("tolerances must be finite and > 0");
  if (!std::isfinite(mu0) || mu0 <= 0.0) return bad("mu0 must be finite and > 0");
  if (!std::isfinite(init_slack) || init_slack <= 0.0) return bad("init_slack must be finite and > 0");
  if (!(step_fraction > 0.0 && step_fraction < 1.0)) return bad("step_fraction must be in (0, 1)");
  if (!std::isfinite(regularization) || regularization < 0.0) return bad("regularization must be finite and >= 0");
  if (!std::isfinite(warm_start_floor) || warm_start_floor <= 0.0)
    return bad("warm_start_floor must be finite and > 0");
  if (std::isnan(time_budget_s)) return bad("time_budget_s must not be NaN");
  if (Check c = detail::checkQpKernel(kernel, detail::cpuHasAvx2Fma()); !c) return c;
  return ok();
}

namespace detail {

Check checkQpKernel(QpKernel kernel, bool cpu_has_avx2_fma) {
  auto bad = [](const char* m) {
    return Check(Error(Status::kInvalidArgument, std::string("RiccatiIpmOptions: ") + m));
  };
  if (kernel != QpKernel::kPortable && kernel != QpKernel::kAuto && kernel != QpKernel::kAvx2)
    return bad("kernel must be kPortable, kAuto or kAvx2");
  if (kernel == QpKernel::kAvx2 && !cpu_has_avx2_fma)
    return bad("kernel kAvx2 needs a CPU with AVX2 and FMA (and an x86-64 GCC/Clang build)");
  return ok();
}

QpKernel resolveQpKernel(QpKernel kernel, bool cpu_has_avx2_fma) {
  return kernel != QpKernel::kPortable && cpu_has_avx2_fma ? QpKernel::kAvx2 : QpKernel::kPortable;
}

bool cpuHasAvx2Fma() {
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
  // Evaluated once; __builtin_cpu_init() makes the answer right even when the first
  // call comes from a static initialiser that runs before libgcc's own.
  static const bool has = [] {
    __builtin_cpu_init();
    return riccatiStageAvx2Compiled() && __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  }();
  return has;
#else
  return false;
#endif
}

}  // namespace detail

RiccatiIpmOptions RiccatiIpmOptions::precise() {
  RiccatiIpmOptions o;
  o.max_iterations = 100;
  o.tol_stat = o.tol_eq = o.tol_ineq = o.tol_comp = 1e-10;
  return o;
}

template class RiccatiIpm<12, 4>;
template class RiccatiIpmWorkspace<12, 4>;

}  // namespace kinojgm

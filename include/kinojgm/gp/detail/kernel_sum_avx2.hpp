#pragma once
/// @file
/// The AVX2 build of the rational-quadratic kernel's weighted sum (the GP mean and its
/// gradient, the residual model's hot path in every MPC step), with run-time dispatch.
/// Internal.
///
/// The library targets baseline x86-64 (SSE2), where detail::weightedKernelSum runs
/// the kernel's exp and log1p two doubles at a time (gp/detail/vector_math.hpp). This
/// kernel does four at a time with the same operations in the same order and no FMA
/// (its TU, src/gp/kernel_sum_avx2.cpp, is compiled with -mavx2 only), so its result
/// is bit for bit the SSE2 path's: the dispatch changes speed, never a value. That TU
/// includes no Eigen or standard-library template headers (see
/// kinojgm/mpc/riccati_stage_avx2.hpp for why). This header includes nothing.

namespace kinojgm {
namespace detail {

/// True when the AVX2 kernel is compiled in (x86-64 GCC/Clang) and the CPU running the
/// program has AVX2. Evaluated once.
bool rqKernelSumAvx2Available();

/// sum_j w_j k(u, x_j) for the rational-quadratic kernel
/// k = sf2 (1 + r^2 inv_two_alpha)^-alpha, r^2 = sum_d (q_d - x_jd)^2, over `rows`
/// support points (a multiple of 4; points column-major with leading dimension
/// `stride`, `dim` columns; w zero-padded to rows), q the query's scaled coordinates
/// (dim values). When grad is not null, adds sum_j w_j dk_j/dq_d to grad[d]. Exactly
/// detail::weightedKernelSum(RationalQuadraticKernel, ...) on an SSE2 build, bit for
/// bit. Call only when rqKernelSumAvx2Available().
double rqWeightedKernelSumAvx2(const double* q, const double* points, int stride, int rows, int dim, double sf2,
                               double alpha, double inv_two_alpha, const double* w, double* grad);

}  // namespace detail
}  // namespace kinojgm

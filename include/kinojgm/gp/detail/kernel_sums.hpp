#pragma once
/// @file
/// Vectorised kernel sums over a support set, shared by the exact and the sparse
/// GP predictors. Internal.

#include <Eigen/Core>

#include <type_traits>

#include "kinojgm/core/assert.hpp"
#include "kinojgm/gp/detail/kernel_sum_avx2.hpp"
#include "kinojgm/gp/stationary_kernel.hpp"

namespace kinojgm {

class RationalQuadraticKernel;

namespace detail {

/// Rounds n up to a multiple of kKernelChunk.
inline int paddedSize(int n) { return ((n + kKernelChunk - 1) / kKernelChunk) * kKernelChunk; }

/// Support points in the kernel's scaled space, u_j = z_s,j ./ l, stored column
/// per dimension so that kKernelChunk consecutive points of one dimension are
/// contiguous. The query's scaled coordinates are u_d = z_d a_d - b_d, which folds
/// the input standardisation into the length scales (a_d = 1 / (l_d s_d),
/// b_d = m_d a_d).
struct ScaledSupport {
  const double* points;  ///< Column-major, `stride` rows per dimension.
  int stride;            ///< Leading dimension (>= rows).
  int rows;              ///< Points to visit, a multiple of kKernelChunk.
  int dim;               ///< Input dimension D.
  const double* a;       ///< D scale factors.
  const double* b;       ///< D offsets.
};

/// sum_j w_j k(z, x_j) over the support (w zero-padded to s.rows). When grad is
/// not null it also adds sum_j w_j dk_j/du_d to grad[d] (D entries, gradient with
/// respect to the scaled query; multiply by a_d for d/dz_d). Allocation-free.
/// The portable path of weightedKernelSum() (SSE2 on x86-64).
template <class Kernel, class Z>
double weightedKernelSumPortable(const Kernel& kernel, const Eigen::MatrixBase<Z>& z, const ScaledSupport& s,
                                 const double* w, double* grad) {
  using Map = Eigen::Map<const KernelChunk>;
  KernelChunk acc = KernelChunk::Zero();
  KernelChunk k, slope, r2, diff;
  for (int c = 0; c < s.rows; c += kKernelChunk) {
    r2.setZero();
    for (int d = 0; d < s.dim; ++d) {
      diff = (z(d) * s.a[d] - s.b[d]) - Map(s.points + static_cast<std::ptrdiff_t>(d) * s.stride + c);
      r2 += diff * diff;
    }
    const Map wc(w + c);
    if (grad) {
      kernel.profile(r2, &k, &slope);
      const KernelChunk ws = 2.0 * wc * slope;
      for (int d = 0; d < s.dim; ++d) {
        diff = (z(d) * s.a[d] - s.b[d]) - Map(s.points + static_cast<std::ptrdiff_t>(d) * s.stride + c);
        grad[d] += (ws * diff).sum();
      }
    } else {
      kernel.profile(r2, &k, nullptr);
    }
    acc += wc * k;
  }
  return acc.sum();
}

/// weightedKernelSumPortable(), except that the rational-quadratic kernel runs
/// rqWeightedKernelSumAvx2 on CPUs with AVX2 (the same result, bit for bit) when the
/// input dimension is at most 16.
template <class Kernel, class Z>
double weightedKernelSum(const Kernel& kernel, const Eigen::MatrixBase<Z>& z, const ScaledSupport& s,
                         const double* w, double* grad) {
  if constexpr (std::is_same_v<Kernel, RationalQuadraticKernel>) {
    if (s.dim <= 16 && rqKernelSumAvx2Available()) {
      double q[16];
      for (int d = 0; d < s.dim; ++d) q[d] = z(d) * s.a[d] - s.b[d];
      return rqWeightedKernelSumAvx2(q, s.points, s.stride, s.rows, s.dim, kernel.signalVariance(), kernel.alpha(),
                                     0.5 / kernel.alpha(), w, grad);
    }
  }
  return weightedKernelSumPortable(kernel, z, s, w, grad);
}

/// out[j] = k(z, x_j) for j < s.rows. Allocation-free.
template <class Kernel, class Z>
void kernelVector(const Kernel& kernel, const Eigen::MatrixBase<Z>& z, const ScaledSupport& s, double* out) {
  using Map = Eigen::Map<const KernelChunk>;
  KernelChunk k, r2, diff;
  for (int c = 0; c < s.rows; c += kKernelChunk) {
    r2.setZero();
    for (int d = 0; d < s.dim; ++d) {
      diff = (z(d) * s.a[d] - s.b[d]) - Map(s.points + static_cast<std::ptrdiff_t>(d) * s.stride + c);
      r2 += diff * diff;
    }
    kernel.profile(r2, &k, nullptr);
    Eigen::Map<KernelChunk>(out + c) = k;
  }
}

}  // namespace detail
}  // namespace kinojgm

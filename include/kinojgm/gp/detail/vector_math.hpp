#pragma once
/// @file
/// Vectorised exp and log1p on a KernelChunk, for the kernels' hot path. Internal.
///
/// Eigen's packet exp and log on plain x86-64 (SSE2, no SSE4.1 rounding, which is
/// what a portable build targets) cost ~4.5 ns per double each; these cost about
/// a third of that because they are specialised to the kernels' domain (finite
/// arguments, log1p of x >= 0) and use the round-to-nearest "magic number" trick
/// instead of floor. Accuracy: within 2 ulp of std::exp and 3 ulp of std::log1p over the
/// domain (tested).

#include <cmath>
#include <cstdint>
#include <cstring>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "kinojgm/gp/detail/exp_log1p.hpp"
#include "kinojgm/gp/stationary_kernel.hpp"

namespace kinojgm {
namespace detail {

#if defined(__SSE2__)

/// The SSE2 policy of exp_log1p.hpp: two doubles per register.
struct Sse2Ops {
  using R = __m128d;
  static R set1(double v) { return _mm_set1_pd(v); }
  static R zero() { return _mm_setzero_pd(); }
  static R add(R a, R b) { return _mm_add_pd(a, b); }
  static R sub(R a, R b) { return _mm_sub_pd(a, b); }
  static R mul(R a, R b) { return _mm_mul_pd(a, b); }
  static R div(R a, R b) { return _mm_div_pd(a, b); }
  static R max(R a, R b) { return _mm_max_pd(a, b); }
  static R lt(R a, R b) { return _mm_cmplt_pd(a, b); }
  static R gt(R a, R b) { return _mm_cmpgt_pd(a, b); }
  static R eq(R a, R b) { return _mm_cmpeq_pd(a, b); }
  static R and_(R a, R b) { return _mm_and_pd(a, b); }
  static R or_(R a, R b) { return _mm_or_pd(a, b); }
  static R andnot(R mask, R v) { return _mm_andnot_pd(mask, v); }
  static R pow2(R t) {
    const __m128i bias = _mm_sub_epi64(_mm_set1_epi64x(1023), _mm_castpd_si128(_mm_set1_pd(kRoundMagic)));
    return _mm_castsi128_pd(_mm_slli_epi64(_mm_add_epi64(_mm_castpd_si128(t), bias), 52));
  }
  static R mantissaBits(R b) {
    const __m128i mant_mask = _mm_set1_epi64x(0x000FFFFFFFFFFFFFLL);
    return _mm_castsi128_pd(_mm_or_si128(_mm_and_si128(_mm_castpd_si128(b), mant_mask), _mm_castpd_si128(set1(1.0))));
  }
  static R exponent(R b) {
    // (bits >> 52) - 1023 is small: add it to the magic number's bits.
    const __m128i ei = _mm_sub_epi64(_mm_srli_epi64(_mm_castpd_si128(b), 52), _mm_set1_epi64x(1023));
    return _mm_sub_pd(_mm_castsi128_pd(_mm_add_epi64(ei, _mm_castpd_si128(set1(kRoundMagic)))), set1(kRoundMagic));
  }
};

/// exp(y) for two doubles (see expImpl for the domain).
inline __m128d expPd(__m128d y) { return expImpl<Sse2Ops>(y); }

/// log1p(x) for two doubles x >= 0 (finite).
inline __m128d log1pPd(__m128d x) { return log1pImpl<Sse2Ops>(x); }

#endif  // __SSE2__

/// out = exp(y) elementwise (see expPd for the domain).
inline void vexp(const KernelChunk& y, KernelChunk* out) {
#if defined(__SSE2__)
  static_assert(kKernelChunk % 2 == 0, "chunks hold pairs of doubles");
  for (int i = 0; i < kKernelChunk; i += 2) _mm_storeu_pd(out->data() + i, expPd(_mm_loadu_pd(y.data() + i)));
#else
  for (int i = 0; i < kKernelChunk; ++i) (*out)(i) = std::exp(y(i));
#endif
}

/// out = log1p(x) elementwise, x >= 0 finite.
inline void vlog1p(const KernelChunk& x, KernelChunk* out) {
#if defined(__SSE2__)
  for (int i = 0; i < kKernelChunk; i += 2) _mm_storeu_pd(out->data() + i, log1pPd(_mm_loadu_pd(x.data() + i)));
#else
  for (int i = 0; i < kKernelChunk; ++i) (*out)(i) = std::log1p(x(i));
#endif
}

}  // namespace detail
}  // namespace kinojgm

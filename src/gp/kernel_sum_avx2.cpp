// The AVX2 rational-quadratic kernel sum (see kinojgm/gp/detail/kernel_sum_avx2.hpp).
// Compiled with -mavx2 and without -mfma (top-level CMakeLists.txt): every operation
// below is the 4-wide twin of one in the SSE2 path: exp and log1p are the same
// templates (gp/detail/exp_log1p.hpp) over this TU's Avx2Ops, and the sum follows
// detail::weightedKernelSumPortable in the same order, so the results are identical.
// It includes no Eigen or standard-library template headers; every helper has
// internal linkage.
#include "kinojgm/gp/detail/kernel_sum_avx2.hpp"

#include "kinojgm/gp/detail/exp_log1p.hpp"

#if defined(__x86_64__) && defined(__AVX2__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>

namespace kinojgm {
namespace detail {
namespace {

/// The AVX2 policy of exp_log1p.hpp (the twin of vector_math.hpp's Sse2Ops): four
/// doubles per register. Internal linkage, so expImpl<Avx2Ops> is this TU's alone.
struct Avx2Ops {
  using R = __m256d;
  static R set1(double v) { return _mm256_set1_pd(v); }
  static R zero() { return _mm256_setzero_pd(); }
  static R add(R a, R b) { return _mm256_add_pd(a, b); }
  static R sub(R a, R b) { return _mm256_sub_pd(a, b); }
  static R mul(R a, R b) { return _mm256_mul_pd(a, b); }
  static R div(R a, R b) { return _mm256_div_pd(a, b); }
  static R max(R a, R b) { return _mm256_max_pd(a, b); }
  static R lt(R a, R b) { return _mm256_cmp_pd(a, b, _CMP_LT_OS); }
  static R gt(R a, R b) { return _mm256_cmp_pd(a, b, _CMP_GT_OS); }
  static R eq(R a, R b) { return _mm256_cmp_pd(a, b, _CMP_EQ_OQ); }
  static R and_(R a, R b) { return _mm256_and_pd(a, b); }
  static R or_(R a, R b) { return _mm256_or_pd(a, b); }
  static R andnot(R mask, R v) { return _mm256_andnot_pd(mask, v); }
  static R pow2(R t) {
    const __m256i bias = _mm256_sub_epi64(_mm256_set1_epi64x(1023), _mm256_castpd_si256(set1(kRoundMagic)));
    return _mm256_castsi256_pd(_mm256_slli_epi64(_mm256_add_epi64(_mm256_castpd_si256(t), bias), 52));
  }
  static R mantissaBits(R b) {
    const __m256i mant_mask = _mm256_set1_epi64x(0x000FFFFFFFFFFFFFLL);
    return _mm256_castsi256_pd(
        _mm256_or_si256(_mm256_and_si256(_mm256_castpd_si256(b), mant_mask), _mm256_castpd_si256(set1(1.0))));
  }
  static R exponent(R b) {
    const __m256i ei = _mm256_sub_epi64(_mm256_srli_epi64(_mm256_castpd_si256(b), 52), _mm256_set1_epi64x(1023));
    return _mm256_sub_pd(_mm256_castsi256_pd(_mm256_add_epi64(ei, _mm256_castpd_si256(set1(kRoundMagic)))),
                         set1(kRoundMagic));
  }
};

/// Eigen's sum of a 4-double array on SSE2: (a0 + a2) + (a1 + a3).
inline double sum4(__m256d v) {
  const __m128d h = _mm_add_pd(_mm256_castpd256_pd128(v), _mm256_extractf128_pd(v, 1));
  return _mm_cvtsd_f64(_mm_add_sd(h, _mm_unpackhi_pd(h, h)));
}

}  // namespace

bool rqKernelSumAvx2Available() {
  static const bool has = [] {
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx2") != 0;
  }();
  return has;
}

double rqWeightedKernelSumAvx2(const double* q, const double* points, int stride, int rows, int dim, double sf2,
                               double alpha, double inv_two_alpha, const double* w, double* grad) {
  using V = Avx2Ops;
  __m256d acc = _mm256_setzero_pd();
  const __m256d c_inv = V::set1(inv_two_alpha);
  const __m256d c_nalpha = V::set1(-alpha);
  const __m256d c_sf2 = V::set1(sf2);
  for (int c = 0; c < rows; c += 4) {
    __m256d r2 = _mm256_setzero_pd();
    for (int d = 0; d < dim; ++d) {
      const __m256d diff = _mm256_sub_pd(V::set1(q[d]), _mm256_loadu_pd(points + static_cast<long>(d) * stride + c));
      r2 = _mm256_add_pd(r2, _mm256_mul_pd(diff, diff));
    }
    const __m256d wc = _mm256_loadu_pd(w + c);
    const __m256d x = _mm256_mul_pd(r2, c_inv);
    const __m256d k = _mm256_mul_pd(c_sf2, expImpl<Avx2Ops>(_mm256_mul_pd(c_nalpha, log1pImpl<Avx2Ops>(x))));
    if (grad) {
      const __m256d slope = _mm256_div_pd(_mm256_mul_pd(V::set1(-0.5), k), _mm256_add_pd(V::set1(1.0), x));
      const __m256d ws = _mm256_mul_pd(_mm256_mul_pd(V::set1(2.0), wc), slope);
      for (int d = 0; d < dim; ++d) {
        const __m256d diff = _mm256_sub_pd(V::set1(q[d]), _mm256_loadu_pd(points + static_cast<long>(d) * stride + c));
        grad[d] += sum4(_mm256_mul_pd(ws, diff));
      }
    }
    acc = _mm256_add_pd(acc, _mm256_mul_pd(wc, k));
  }
  return sum4(acc);
}

}  // namespace detail
}  // namespace kinojgm

#else  // not x86-64 GCC/Clang with AVX2: never dispatched to

namespace kinojgm {
namespace detail {

bool rqKernelSumAvx2Available() { return false; }

double rqWeightedKernelSumAvx2(const double*, const double*, int, int, int, double, double, double, const double*,
                               double*) {
  return 0.0;
}

}  // namespace detail
}  // namespace kinojgm

#endif

// The AVX2 rational-quadratic kernel sum (see kinojgm/gp/detail/kernel_sum_avx2.hpp).
// Compiled with -mavx2 and without -mfma (top-level CMakeLists.txt): every operation
// below is the 4-wide twin of one in gp/detail/vector_math.hpp's expPd / log1pPd and
// detail::weightedKernelSum, in the same order, so the results are identical to the
// SSE2 path. It includes no Eigen or standard-library template headers; every helper
// has internal linkage.
#include "kinojgm/gp/detail/kernel_sum_avx2.hpp"

#if defined(__x86_64__) && defined(__AVX2__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>

namespace kinojgm {
namespace detail {
namespace {

// The constants of gp/detail/vector_math.hpp (repeated: that header includes Eigen).
constexpr double kLn2Hi = 6.93147180369123816490e-01;
constexpr double kLn2Lo = 1.90821492927058770002e-10;
constexpr double kLog2e = 1.44269504088896338700e+00;
constexpr double kRoundMagic = 6755399441055744.0;
constexpr double kSqrt2 = 1.41421356237309504880;

inline __m256d set1(double v) { return _mm256_set1_pd(v); }

/// expPd, four doubles.
inline __m256d expPd4(__m256d y) {
  const __m256d lo = set1(-708.39);
  const __m256d underflow = _mm256_cmp_pd(y, lo, _CMP_LT_OS);
  y = _mm256_max_pd(lo, y);
  const __m256d magic = set1(kRoundMagic);
  const __m256d t = _mm256_add_pd(_mm256_mul_pd(y, set1(kLog2e)), magic);
  const __m256d n = _mm256_sub_pd(t, magic);
  __m256d r = _mm256_sub_pd(y, _mm256_mul_pd(n, set1(kLn2Hi)));
  r = _mm256_sub_pd(r, _mm256_mul_pd(n, set1(kLn2Lo)));
  const __m256d r2 = _mm256_mul_pd(r, r);
  const __m256d r4 = _mm256_mul_pd(r2, r2);
  const __m256d r8 = _mm256_mul_pd(r4, r4);
  auto lin = [&](double c0, double c1) { return _mm256_add_pd(set1(c0), _mm256_mul_pd(set1(c1), r)); };
  const __m256d q0 = lin(1.0, 1.0);
  const __m256d q1 = lin(1.0 / 2.0, 1.0 / 6.0);
  const __m256d q2 = lin(1.0 / 24.0, 1.0 / 120.0);
  const __m256d q3 = lin(1.0 / 720.0, 1.0 / 5040.0);
  const __m256d q4 = lin(1.0 / 40320.0, 1.0 / 362880.0);
  const __m256d q5 = lin(1.0 / 3628800.0, 1.0 / 39916800.0);
  const __m256d q6 = lin(1.0 / 479001600.0, 1.0 / 6227020800.0);
  const __m256d u0 = _mm256_add_pd(q0, _mm256_mul_pd(q1, r2));
  const __m256d u1 = _mm256_add_pd(q2, _mm256_mul_pd(q3, r2));
  const __m256d u2 = _mm256_add_pd(q4, _mm256_mul_pd(q5, r2));
  const __m256d v0 = _mm256_add_pd(u0, _mm256_mul_pd(u1, r4));
  const __m256d v1 = _mm256_add_pd(u2, _mm256_mul_pd(q6, r4));
  const __m256d p = _mm256_add_pd(v0, _mm256_mul_pd(v1, r8));
  const __m256i bias = _mm256_sub_epi64(_mm256_set1_epi64x(1023), _mm256_castpd_si256(magic));
  const __m256i e = _mm256_slli_epi64(_mm256_add_epi64(_mm256_castpd_si256(t), bias), 52);
  const __m256d res = _mm256_mul_pd(p, _mm256_castsi256_pd(e));
  return _mm256_andnot_pd(underflow, res);
}

/// log1pPd, four doubles x >= 0 (finite).
inline __m256d log1pPd4(__m256d x) {
  const __m256d one = set1(1.0);
  const __m256d b = _mm256_add_pd(one, x);
  const __m256i bits = _mm256_castpd_si256(b);
  const __m256i mant_mask = _mm256_set1_epi64x(0x000FFFFFFFFFFFFFLL);
  __m256d m = _mm256_castsi256_pd(_mm256_or_si256(_mm256_and_si256(bits, mant_mask), _mm256_castpd_si256(one)));
  const __m256i magic_bits = _mm256_castpd_si256(set1(kRoundMagic));
  const __m256i ei = _mm256_sub_epi64(_mm256_srli_epi64(bits, 52), _mm256_set1_epi64x(1023));
  __m256d E = _mm256_sub_pd(_mm256_castsi256_pd(_mm256_add_epi64(ei, magic_bits)), set1(kRoundMagic));
  const __m256d big = _mm256_cmp_pd(m, set1(kSqrt2), _CMP_GT_OS);
  m = _mm256_sub_pd(m, _mm256_and_pd(big, _mm256_mul_pd(m, set1(0.5))));
  E = _mm256_add_pd(E, _mm256_and_pd(big, one));
  const __m256d small = _mm256_cmp_pd(E, _mm256_setzero_pd(), _CMP_EQ_OQ);
  const __m256d num = _mm256_or_pd(_mm256_and_pd(small, x), _mm256_andnot_pd(small, _mm256_sub_pd(m, one)));
  const __m256d den = _mm256_or_pd(_mm256_and_pd(small, _mm256_add_pd(x, set1(2.0))),
                                   _mm256_andnot_pd(small, _mm256_add_pd(m, one)));
  const __m256d s = _mm256_div_pd(num, den);
  const __m256d w = _mm256_mul_pd(s, s);
  const __m256d w2 = _mm256_mul_pd(w, w);
  const __m256d w4 = _mm256_mul_pd(w2, w2);
  const __m256d w8 = _mm256_mul_pd(w4, w4);
  auto lin = [&](double c0, double c1) { return _mm256_add_pd(set1(c0), _mm256_mul_pd(set1(c1), w)); };
  const __m256d a0 = _mm256_add_pd(lin(1.0 / 3.0, 1.0 / 5.0), _mm256_mul_pd(lin(1.0 / 7.0, 1.0 / 9.0), w2));
  const __m256d a1 = _mm256_add_pd(lin(1.0 / 11.0, 1.0 / 13.0), _mm256_mul_pd(lin(1.0 / 15.0, 1.0 / 17.0), w2));
  const __m256d p =
      _mm256_add_pd(_mm256_add_pd(a0, _mm256_mul_pd(a1, w4)), _mm256_mul_pd(lin(1.0 / 19.0, 1.0 / 21.0), w8));
  const __m256d two_s = _mm256_add_pd(s, s);
  const __m256d atanh2 = _mm256_add_pd(two_s, _mm256_mul_pd(_mm256_mul_pd(two_s, w), p));
  return _mm256_add_pd(_mm256_mul_pd(E, set1(kLn2Hi)), _mm256_add_pd(_mm256_mul_pd(E, set1(kLn2Lo)), atanh2));
}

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
  __m256d acc = _mm256_setzero_pd();
  const __m256d c_inv = set1(inv_two_alpha);
  const __m256d c_nalpha = set1(-alpha);
  const __m256d c_sf2 = set1(sf2);
  for (int c = 0; c < rows; c += 4) {
    __m256d r2 = _mm256_setzero_pd();
    for (int d = 0; d < dim; ++d) {
      const __m256d diff = _mm256_sub_pd(set1(q[d]), _mm256_loadu_pd(points + static_cast<long>(d) * stride + c));
      r2 = _mm256_add_pd(r2, _mm256_mul_pd(diff, diff));
    }
    const __m256d wc = _mm256_loadu_pd(w + c);
    const __m256d x = _mm256_mul_pd(r2, c_inv);
    const __m256d k = _mm256_mul_pd(c_sf2, expPd4(_mm256_mul_pd(c_nalpha, log1pPd4(x))));
    if (grad) {
      const __m256d slope = _mm256_div_pd(_mm256_mul_pd(set1(-0.5), k), _mm256_add_pd(set1(1.0), x));
      const __m256d ws = _mm256_mul_pd(_mm256_mul_pd(set1(2.0), wc), slope);
      for (int d = 0; d < dim; ++d) {
        const __m256d diff = _mm256_sub_pd(set1(q[d]), _mm256_loadu_pd(points + static_cast<long>(d) * stride + c));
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

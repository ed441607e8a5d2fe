#pragma once
/// @file
/// The kernels' vectorised exp and log1p, written once over a vector-operations
/// policy `V`, so that the SSE2 build (gp/detail/vector_math.hpp, two doubles) and the
/// AVX2 build (src/gp/kernel_sum_avx2.cpp, four) are the same sequence of IEEE
/// operations and give the same results bit for bit. Internal. Includes nothing, so
/// that the AVX2 TU can include it; each policy lives in the TU that uses it.
///
/// A policy provides the register type `R` and, element-wise: set1(c), zero(),
/// add, sub, mul, div, max (the second operand when either is NaN, as maxpd), the
/// comparisons lt, gt, eq (all-ones masks), and_, or_, andnot(mask, v) (~mask & v);
/// pow2(t) = 2^n for t = n + kRoundMagic (the exponent bits (n + 1023) << 52);
/// mantissaBits(b) = the double with b's mantissa and exponent 0 (in [1, 2));
/// exponent(b) = b's unbiased binary exponent as a double (b > 0 finite).

namespace kinojgm {
namespace detail {

inline constexpr double kLn2Hi = 6.93147180369123816490e-01;  // ln 2, high 32 bits (fdlibm).
inline constexpr double kLn2Lo = 1.90821492927058770002e-10;  // ln 2 - kLn2Hi.
inline constexpr double kLog2e = 1.44269504088896338700e+00;
inline constexpr double kRoundMagic = 6755399441055744.0;     // 1.5 * 2^52.
inline constexpr double kSqrtHalf = 0.70710678118654752440;
inline constexpr double kSqrt2 = 1.41421356237309504880;

/// exp(y) per element. y below -708.39 gives 0; y must be <= 709 and not NaN for a
/// meaningful result (NaN propagates).
template <class V>
typename V::R expImpl(typename V::R y) {
  using R = typename V::R;
  const R lo = V::set1(-708.39);
  const R underflow = V::lt(y, lo);
  y = V::max(lo, y);  // Second operand returned when it is NaN: NaN propagates.
  const R magic = V::set1(kRoundMagic);
  const R t = V::add(V::mul(y, V::set1(kLog2e)), magic);
  const R n = V::sub(t, magic);  // round(y / ln 2), exact.
  // r = y - n ln2 in two steps (n * kLn2Hi is exact for |n| < 2^21).
  R r = V::sub(y, V::mul(n, V::set1(kLn2Hi)));
  r = V::sub(r, V::mul(n, V::set1(kLn2Lo)));
  // exp(r), |r| <= ln2 / 2, by its Taylor series to r^13 (truncation < 1e-17),
  // evaluated with Estrin's scheme: depth ~8 instead of Horner's 26 dependent ops.
  const R r2 = V::mul(r, r);
  const R r4 = V::mul(r2, r2);
  const R r8 = V::mul(r4, r4);
  auto lin = [&](double c0, double c1) { return V::add(V::set1(c0), V::mul(V::set1(c1), r)); };
  const R q0 = lin(1.0, 1.0);
  const R q1 = lin(1.0 / 2.0, 1.0 / 6.0);
  const R q2 = lin(1.0 / 24.0, 1.0 / 120.0);
  const R q3 = lin(1.0 / 720.0, 1.0 / 5040.0);
  const R q4 = lin(1.0 / 40320.0, 1.0 / 362880.0);
  const R q5 = lin(1.0 / 3628800.0, 1.0 / 39916800.0);
  const R q6 = lin(1.0 / 479001600.0, 1.0 / 6227020800.0);
  const R u0 = V::add(q0, V::mul(q1, r2));
  const R u1 = V::add(q2, V::mul(q3, r2));
  const R u2 = V::add(q4, V::mul(q5, r2));
  const R v0 = V::add(u0, V::mul(u1, r4));
  const R v1 = V::add(u2, V::mul(q6, r4));
  const R p = V::add(v0, V::mul(v1, r8));
  // 2^n from the low bits of t, which hold n.
  return V::andnot(underflow, V::mul(p, V::pow2(t)));
}

/// log1p(x) per element, x >= 0 (finite).
template <class V>
typename V::R log1pImpl(typename V::R x) {
  using R = typename V::R;
  const R one = V::set1(1.0);
  const R b = V::add(one, x);
  // b = m 2^E with m in [1, 2), from the bits; then m in [sqrt(1/2), sqrt(2)).
  R m = V::mantissaBits(b);
  R E = V::exponent(b);
  const R big = V::gt(m, V::set1(kSqrt2));
  m = V::sub(m, V::and_(big, V::mul(m, V::set1(0.5))));
  E = V::add(E, V::and_(big, one));
  // log(m) = 2 atanh(s), s = (m - 1) / (m + 1). When E == 0 (b < sqrt 2) use
  // s = x / (2 + x), exact in x, so that tiny x keep full relative accuracy.
  const R small = V::eq(E, V::zero());
  const R num = V::or_(V::and_(small, x), V::andnot(small, V::sub(m, one)));
  const R den = V::or_(V::and_(small, V::add(x, V::set1(2.0))), V::andnot(small, V::add(m, one)));
  const R s = V::div(num, den);
  const R w = V::mul(s, s);  // w <= 0.0295
  // 2 atanh(s) = 2 s (1 + w/3 + w^2/5 + ... + w^10/21), truncation < 3e-17; the
  // bracket minus one is w p(w), p of degree 9 evaluated with Estrin's scheme.
  const R w2 = V::mul(w, w);
  const R w4 = V::mul(w2, w2);
  const R w8 = V::mul(w4, w4);
  auto lin = [&](double c0, double c1) { return V::add(V::set1(c0), V::mul(V::set1(c1), w)); };
  const R a0 = V::add(lin(1.0 / 3.0, 1.0 / 5.0), V::mul(lin(1.0 / 7.0, 1.0 / 9.0), w2));
  const R a1 = V::add(lin(1.0 / 11.0, 1.0 / 13.0), V::mul(lin(1.0 / 15.0, 1.0 / 17.0), w2));
  const R p = V::add(V::add(a0, V::mul(a1, w4)), V::mul(lin(1.0 / 19.0, 1.0 / 21.0), w8));
  // 2 s + 2 s w p, keeping the leading term exact.
  const R two_s = V::add(s, s);
  const R atanh2 = V::add(two_s, V::mul(V::mul(two_s, w), p));
  return V::add(V::mul(E, V::set1(kLn2Hi)), V::add(V::mul(E, V::set1(kLn2Lo)), atanh2));
}

}  // namespace detail
}  // namespace kinojgm

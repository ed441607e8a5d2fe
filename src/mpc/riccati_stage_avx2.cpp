// The AVX2+FMA per-stage Riccati factorisation (see kinojgm/mpc/riccati_stage_avx2.hpp).
// This file alone of the MPC is compiled with -mavx2 -mfma (top-level CMakeLists.txt)
// and is entered only after cpuHasAvx2Fma(). It deliberately includes neither Eigen
// nor standard-library headers with inline templates: an inline function instantiated
// here would carry AVX2 code and the linker could pick it for callers on CPUs without
// AVX2. Every helper has internal linkage.
#include "kinojgm/mpc/riccati_stage_avx2.hpp"

#if defined(__x86_64__) && defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>

// Complete unrolling of the fixed-size loops (GCC and Clang both read this pragma).
#define KINOJGM_UNROLL _Pragma("GCC unroll 16")

namespace kinojgm {
namespace detail {
namespace {

constexpr int kNx = 12;
constexpr int kNu = 4;
constexpr int kNz = kNx + kNu;  // rows of [B A]' and of the stage matrix G

// The columns of G (16 x 16) and of the work arrays are 4 blocks of 4 rows: one
// register each. Local arrays are 32-byte aligned; caller arrays are not assumed to be.
inline __m256d loadA(const double* p) { return _mm256_load_pd(p); }
inline __m256d loadU(const double* p) { return _mm256_loadu_pd(p); }
inline void storeA(double* p, __m256d v) { _mm256_store_pd(p, v); }

/// Transposes the 4 x 4 block whose columns are r0..r3 into o0..o3 (o_i = row i).
inline void transpose4(__m256d r0, __m256d r1, __m256d r2, __m256d r3, __m256d* o0, __m256d* o1, __m256d* o2,
                       __m256d* o3) {
  const __m256d t0 = _mm256_unpacklo_pd(r0, r1);  // r0[0] r1[0] r0[2] r1[2]
  const __m256d t1 = _mm256_unpackhi_pd(r0, r1);  // r0[1] r1[1] r0[3] r1[3]
  const __m256d t2 = _mm256_unpacklo_pd(r2, r3);
  const __m256d t3 = _mm256_unpackhi_pd(r2, r3);
  *o0 = _mm256_permute2f128_pd(t0, t2, 0x20);
  *o1 = _mm256_permute2f128_pd(t1, t3, 0x20);
  *o2 = _mm256_permute2f128_pd(t0, t2, 0x31);
  *o3 = _mm256_permute2f128_pd(t1, t3, 0x31);
}

/// Lane c of v in every lane (c a constant after unrolling).
inline __m256d lane(__m256d v, int c) {
  switch (c) {
    case 0: return _mm256_permute4x64_pd(v, 0x00);
    case 1: return _mm256_permute4x64_pd(v, 0x55);
    case 2: return _mm256_permute4x64_pd(v, 0xAA);
    default: return _mm256_permute4x64_pd(v, 0xFF);
  }
}

/// v with lane c replaced by that of w.
inline __m256d blendLane(__m256d v, __m256d w, int c) {
  switch (c) {
    case 0: return _mm256_blend_pd(v, w, 0x1);
    case 1: return _mm256_blend_pd(v, w, 0x2);
    case 2: return _mm256_blend_pd(v, w, 0x4);
    default: return _mm256_blend_pd(v, w, 0x8);
  }
}
inline double absScalar(double d) { return d < 0.0 ? -d : d; }

/// riccatiStage12x4Avx2 for n = 16 (the whole stage) or n = 4 (the input block only,
/// stage 0): every loop bound a constant, so that the loops unroll completely.
template <int n>
bool stage(const double* L1, const double* B, const double* A, const double* R, const double* S, const double* Qs,
           const double* du, double tiny, double* LuuInv, double* Lxu, double* L) {
  constexpr bool need_x = n == kNz;
  constexpr int nb = n / 4;

  // bat = [B A]' (16 x 12): bat(:, j) = row j of [B A].
  alignas(32) double bat[kNz * kNx];
  KINOJGM_UNROLL
  for (int rb = 0; rb < kNx / 4; ++rb) {
    KINOJGM_UNROLL
    for (int cb = 0; cb < nb; ++cb) {
      const double* src = cb == 0 ? B : A + kNx * 4 * (cb - 1);  // columns 4cb..4cb+3 of [B A]
      __m256d o0, o1, o2, o3;
      transpose4(loadU(src + 4 * rb), loadU(src + kNx + 4 * rb), loadU(src + 2 * kNx + 4 * rb),
                 loadU(src + 3 * kNx + 4 * rb), &o0, &o1, &o2, &o3);
      double* dst = bat + kNz * 4 * rb + 4 * cb;
      storeA(dst, o0);
      storeA(dst + kNz, o1);
      storeA(dst + 2 * kNz, o2);
      storeA(dst + 3 * kNz, o3);
    }
  }

  // wt = W' = [B A]' L1 (16 x 12): column c = sum_{j >= c} L1(j, c) bat(:, j), over
  // L1's lower triangle only. Two columns at a time share the loads of bat.
  alignas(32) double wt[kNz * kNx];
  KINOJGM_UNROLL
  for (int c = 0; c < kNx; c += 2) {
    __m256d a0[4], a1[4];
    const __m256d l00 = _mm256_set1_pd(L1[c + kNx * c]);
    KINOJGM_UNROLL
    for (int r = 0; r < nb; ++r) {
      a0[r] = _mm256_mul_pd(loadA(bat + kNz * c + 4 * r), l00);
      a1[r] = _mm256_setzero_pd();
    }
    KINOJGM_UNROLL
    for (int j = c + 1; j < kNx; ++j) {
      const __m256d l0 = _mm256_set1_pd(L1[j + kNx * c]);
      const __m256d l1 = _mm256_set1_pd(L1[j + kNx * (c + 1)]);
      KINOJGM_UNROLL
      for (int r = 0; r < nb; ++r) {
        const __m256d v = loadA(bat + kNz * j + 4 * r);
        a0[r] = _mm256_fmadd_pd(v, l0, a0[r]);
        a1[r] = _mm256_fmadd_pd(v, l1, a1[r]);
      }
    }
    KINOJGM_UNROLL
    for (int r = 0; r < nb; ++r) {
      storeA(wt + kNz * c + 4 * r, a0[r]);
      storeA(wt + kNz * (c + 1) + 4 * r, a1[r]);
    }
  }

  // S' (12 x 4), for the lower-left block of H.
  alignas(32) double st[kNx * kNu];
  if (need_x) {
    KINOJGM_UNROLL
    for (int q = 0; q < kNx / 4; ++q) {
      __m256d o0, o1, o2, o3;
      const double* src = S + kNu * 4 * q;  // columns 4q..4q+3 of S
      transpose4(loadU(src), loadU(src + kNu), loadU(src + 2 * kNu), loadU(src + 3 * kNu), &o0, &o1, &o2, &o3);
      storeA(st + 4 * q, o0);
      storeA(st + kNx + 4 * q, o1);
      storeA(st + 2 * kNx + 4 * q, o2);
      storeA(st + 3 * kNx + 4 * q, o3);
    }
  }

  // Lower part of G = H + W'W, H = [R + diag(du), S; S', Qs]: column b gets
  // sum_i wt(b, i) wt(:, i), by whole row blocks from the one holding b (the entries
  // above the diagonal in that block are formed too and never read).
  alignas(32) double g[kNz * kNz];
  KINOJGM_UNROLL
  for (int b = 0; b < n; ++b) {
    const int r0 = b / 4;
    __m256d acc[4];
    KINOJGM_UNROLL
    for (int r = r0; r < nb; ++r) {
      if (b < kNu)
        acc[r] = r == 0 ? loadU(R + kNu * b) : loadA(st + kNx * b + 4 * (r - 1));
      else
        acc[r] = loadU(Qs + kNx * (b - kNu) + 4 * (r - 1));
    }
    KINOJGM_UNROLL
    for (int i = 0; i < kNx; ++i) {
      const __m256d f = _mm256_set1_pd(wt[b + kNz * i]);
      KINOJGM_UNROLL
      for (int r = r0; r < nb; ++r) acc[r] = _mm256_fmadd_pd(loadA(wt + kNz * i + 4 * r), f, acc[r]);
    }
    KINOJGM_UNROLL
    for (int r = r0; r < nb; ++r) storeA(g + kNz * b + 4 * r, acc[r]);
    if (b < kNu) g[b + kNz * b] += du[b];
  }

  // Cholesky of G in place by 4-column blocks, left-looking (the same factor as
  // detail::lowerCholeskyInPlace with strict = NU, in another summation order): the
  // first NU pivots must be positive, a later one below tiny * max(1, |s_j|) (s = the
  // Schur complement's diagonal, after the input columns) gives a zero column; one
  // finiteness check of the sum of the pivots at the end. The diagonal block of the
  // current block column stays in registers, so that the chain from one pivot to the
  // next (the latency that bounds this factorisation) never goes through memory.
  alignas(32) double s[kNz] = {};
  bool zero[kNz] = {};
  double pivots = 0.0;
  KINOJGM_UNROLL
  for (int K = 0; K < nb; ++K) {
    const int k0 = 4 * K;
    // (a) The diagonal block minus the finished columns' contributions.
    __m256d D[4];
    KINOJGM_UNROLL
    for (int c = 0; c < 4; ++c) D[c] = loadA(g + kNz * (k0 + c) + k0);
    KINOJGM_UNROLL
    for (int m = 0; m < k0; ++m) {
      const __m256d lm = loadA(g + kNz * m + k0);  // L(k0..k0+3, m)
      KINOJGM_UNROLL
      for (int c = 0; c < 4; ++c) D[c] = _mm256_fnmadd_pd(lm, lane(lm, c), D[c]);
      if (m == kNu - 1) {
        // The Schur complement's diagonal (for the zero-pivot test).
        storeA(s + k0, _mm256_blend_pd(_mm256_blend_pd(D[0], D[1], 0x2), _mm256_blend_pd(D[2], D[3], 0x8), 0xC));
      }
    }
    // (b) Factor it in registers.
    __m256d inv[4];
    KINOJGM_UNROLL
    for (int c = 0; c < 4; ++c) {
      KINOJGM_UNROLL
      for (int p = 0; p < c; ++p) D[c] = _mm256_fnmadd_pd(D[p], lane(D[p], c), D[c]);
      const __m256d dv = lane(D[c], c);
      const double d = _mm256_cvtsd_f64(dv);
      const int j = k0 + c;
      pivots += d;
      if (j < kNu) {
        if (!(d > 0.0)) return false;
      } else if (d <= tiny * (absScalar(s[j]) > 1.0 ? absScalar(s[j]) : 1.0)) {
        zero[j] = true;
        D[c] = _mm256_setzero_pd();
        inv[c] = _mm256_setzero_pd();
        continue;
      }
      // sqrt(d) and 1 / d are independent, so their latencies overlap.
      const __m256d lv = _mm256_sqrt_pd(dv);
      inv[c] = _mm256_mul_pd(lv, _mm256_div_pd(_mm256_set1_pd(1.0), dv));
      D[c] = blendLane(_mm256_mul_pd(D[c], inv[c]), lv, c);
    }
    KINOJGM_UNROLL
    for (int c = 0; c < 4; ++c) storeA(g + kNz * (k0 + c) + k0, D[c]);
    // (c) The block rows below: minus the finished columns, then the triangular
    // solve with the diagonal block.
    KINOJGM_UNROLL
    for (int I = K + 1; I < nb; ++I) {
      __m256d P[4];
      KINOJGM_UNROLL
      for (int c = 0; c < 4; ++c) P[c] = loadA(g + kNz * (k0 + c) + 4 * I);
      KINOJGM_UNROLL
      for (int m = 0; m < k0; ++m) {
        const __m256d lm = loadA(g + kNz * m + 4 * I);
        const __m256d lk = loadA(g + kNz * m + k0);  // L(k0..k0+3, m)
        KINOJGM_UNROLL
        for (int c = 0; c < 4; ++c) P[c] = _mm256_fnmadd_pd(lm, lane(lk, c), P[c]);
      }
      KINOJGM_UNROLL
      for (int c = 0; c < 4; ++c) {
        KINOJGM_UNROLL
        for (int p = 0; p < c; ++p) P[c] = _mm256_fnmadd_pd(P[p], lane(D[p], c), P[c]);
        P[c] = zero[k0 + c] ? _mm256_setzero_pd() : _mm256_mul_pd(P[c], inv[c]);
        storeA(g + kNz * (k0 + c) + 4 * I, P[c]);
      }
    }
  }
  if (!(pivots - pivots == 0.0)) return false;  // a pivot was NaN or infinite

  // Luu^-1 by forward substitution, column by column (as fusedRiccatiStage).
  KINOJGM_UNROLL
  for (int j = 0; j < kNu; ++j) {
    KINOJGM_UNROLL
    for (int i = 0; i < j; ++i) LuuInv[i + kNu * j] = 0.0;
    LuuInv[j + kNu * j] = 1.0 / g[j + kNz * j];
    KINOJGM_UNROLL
    for (int i = j + 1; i < kNu; ++i) {
      double v = 0.0;
      KINOJGM_UNROLL
      for (int k = j; k < i; ++k) v -= g[i + kNz * k] * LuuInv[k + kNu * j];
      LuuInv[i + kNu * j] = v / g[i + kNz * i];
    }
  }
  if (!need_x) return true;
  KINOJGM_UNROLL
  for (int m = 0; m < kNu; ++m)
    KINOJGM_UNROLL
    for (int r = 0; r < kNx / 4; ++r) _mm256_storeu_pd(Lxu + kNx * m + 4 * r, loadA(g + kNz * m + kNu + 4 * r));
  // L: the lower-right block with its strictly upper part zeroed.
  KINOJGM_UNROLL
  for (int c = 0; c < kNx; ++c) {
    const double* src = g + kNz * (kNu + c) + kNu;
    double* dst = L + kNx * c;
    KINOJGM_UNROLL
    for (int i = 0; i < c; ++i) dst[i] = 0.0;
    KINOJGM_UNROLL
    for (int i = c; i < kNx; ++i) dst[i] = src[i];
  }
  return true;
}

// The Newton sweeps: 12-vectors are 3 registers, 4-vectors one.

/// [sum(a), sum(b), sum(c), sum(d)].
inline __m256d hsum4(__m256d a, __m256d b, __m256d c, __m256d d) {
  const __m256d t0 = _mm256_hadd_pd(a, b);  // a0+a1 b0+b1 a2+a3 b2+b3
  const __m256d t1 = _mm256_hadd_pd(c, d);
  return _mm256_add_pd(_mm256_permute2f128_pd(t0, t1, 0x20), _mm256_permute2f128_pd(t0, t1, 0x31));
}

inline void load12(const double* p, __m256d v[3]) {
  v[0] = loadU(p);
  v[1] = loadU(p + 4);
  v[2] = loadU(p + 8);
}
inline void store12(double* p, const __m256d v[3]) {
  _mm256_storeu_pd(p, v[0]);
  _mm256_storeu_pd(p + 4, v[1]);
  _mm256_storeu_pd(p + 8, v[2]);
}

/// out = M' v for M 12 x (4 ng), column-major (ld 12): ng registers of dot products.
/// lower: M is lower triangular (column c is zero above row c), whose zero blocks are
/// skipped.
template <int ng, bool lower>
inline void mulTransposed(const double* M, const __m256d v[3], __m256d* out) {
  KINOJGM_UNROLL
  for (int g = 0; g < ng; ++g) {
    __m256d s[4];
    KINOJGM_UNROLL
    for (int i = 0; i < 4; ++i) {
      const double* col = M + kNx * (4 * g + i);
      const int b0 = lower ? g : 0;
      s[i] = _mm256_mul_pd(loadU(col + 4 * b0), v[b0]);
      KINOJGM_UNROLL
      for (int b = b0 + 1; b < 3; ++b) s[i] = _mm256_fmadd_pd(loadU(col + 4 * b), v[b], s[i]);
    }
    out[g] = hsum4(s[0], s[1], s[2], s[3]);
  }
}

/// acc += M t for M 12 x (4 ng) column-major (ld 12), t in ng registers; lower as in
/// mulTransposed.
template <int ng, bool lower>
inline void addProduct(const double* M, const __m256d* t, __m256d acc[3]) {
  KINOJGM_UNROLL
  for (int g = 0; g < ng; ++g) {
    KINOJGM_UNROLL
    for (int i = 0; i < 4; ++i) {
      const double* col = M + kNx * (4 * g + i);
      const __m256d f = lane(t[g], i);
      KINOJGM_UNROLL
      for (int b = lower ? g : 0; b < 3; ++b) acc[b] = _mm256_fmadd_pd(loadU(col + 4 * b), f, acc[b]);
    }
  }
}

/// acc = p1 + L1 L1' v.
inline void applyP(const double* L1, const double* p1, const __m256d v[3], __m256d acc[3]) {
  __m256d t[3];
  mulTransposed<3, true>(L1, v, t);
  load12(p1, acc);
  addProduct<3, true>(L1, t, acc);
}

/// M v for a 4 x 4 lower-triangular M (column-major) and a register v.
inline __m256d lower4Times(const double* M, __m256d v) {
  __m256d r = _mm256_mul_pd(loadU(M), lane(v, 0));
  KINOJGM_UNROLL
  for (int c = 1; c < 4; ++c) r = _mm256_fmadd_pd(loadU(M + 4 * c), lane(v, c), r);
  return r;
}

}  // namespace

bool riccatiStageAvx2Compiled() { return true; }

void riccatiBackward12x4Avx2(const double* L1, const double* p1, const double* rdyn, const double* gr,
                             const double* gq, const double* A, const double* B, const double* LuuInv,
                             const double* Lxu, bool need_p, double* y, double* p) {
  __m256d v[3], h[3];
  load12(rdyn, v);
  applyP(L1, p1, v, h);
  __m256d bh;
  mulTransposed<1, false>(B, h, &bh);
  const __m256d yv = lower4Times(LuuInv, _mm256_add_pd(loadU(gr), bh));
  _mm256_storeu_pd(y, yv);
  if (!need_p) return;
  __m256d acc[3], ah[3];
  mulTransposed<3, false>(A, h, ah);
  load12(gq, acc);
  const __m256d ny = _mm256_sub_pd(_mm256_setzero_pd(), yv);
  KINOJGM_UNROLL
  for (int b = 0; b < 3; ++b) acc[b] = _mm256_add_pd(acc[b], ah[b]);
  addProduct<1, false>(Lxu, &ny, acc);
  store12(p, acc);
}

void riccatiForward12x4Avx2(const double* y, const double* Lxu, const double* LuuInv, const double* dx,
                            const double* rdyn, const double* A, const double* B, const double* L1,
                            const double* p1, bool need_dpi, double* du, double* dx1, double* dpi) {
  __m256d x[3];
  load12(dx, x);
  __m256d lx;
  mulTransposed<1, false>(Lxu, x, &lx);
  const __m256d z = _mm256_add_pd(loadU(y), lx);
  // LuuInv' z: dot products of LuuInv's columns with z.
  const __m256d luz = hsum4(_mm256_mul_pd(loadU(LuuInv), z), _mm256_mul_pd(loadU(LuuInv + 4), z),
                            _mm256_mul_pd(loadU(LuuInv + 8), z), _mm256_mul_pd(loadU(LuuInv + 12), z));
  const __m256d u = _mm256_sub_pd(_mm256_setzero_pd(), luz);
  _mm256_storeu_pd(du, u);
  __m256d n[3];
  load12(rdyn, n);
  addProduct<3, false>(A, x, n);  // x holds dx in 3 registers: the 3 "groups" of A's columns
  addProduct<1, false>(B, &u, n);
  store12(dx1, n);
  if (!need_dpi) return;
  __m256d d[3];
  applyP(L1, p1, n, d);
  store12(dpi, d);
}

bool riccatiStage12x4Avx2(const double* L1, const double* B, const double* A, const double* R, const double* S,
                          const double* Qs, const double* du, bool need_x, double tiny, double* LuuInv,
                          double* Lxu, double* L) {
  // Stage 0 (x fixed) needs only the input block: the first row block of everything.
  return need_x ? stage<kNz>(L1, B, A, R, S, Qs, du, tiny, LuuInv, Lxu, L)
                : stage<kNu>(L1, B, A, R, S, Qs, du, tiny, LuuInv, Lxu, L);
}

}  // namespace detail
}  // namespace kinojgm

#else  // not x86-64 with AVX2 and FMA: never dispatched to (cpuHasAvx2Fma() is false)

namespace kinojgm {
namespace detail {

bool riccatiStageAvx2Compiled() { return false; }

bool riccatiStage12x4Avx2(const double*, const double*, const double*, const double*, const double*,
                          const double*, const double*, bool, double, double*, double*, double*) {
  return false;
}

void riccatiBackward12x4Avx2(const double*, const double*, const double*, const double*, const double*,
                             const double*, const double*, const double*, const double*, bool, double*, double*) {}

void riccatiForward12x4Avx2(const double*, const double*, const double*, const double*, const double*,
                            const double*, const double*, const double*, const double*, bool, double*, double*,
                            double*) {}

}  // namespace detail
}  // namespace kinojgm

#endif

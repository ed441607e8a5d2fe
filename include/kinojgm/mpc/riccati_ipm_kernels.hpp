#pragma once
/// @file
/// Fixed-size kernels of RiccatiIpm's per-stage factorisation: the fused
/// square-root Riccati step
///
///     [Luu 0; Lxu L_k] = chol([R + D, S; S', Q] + W'W),  W = L_{k+1}'[B A]
///
/// (Frison and Diehl's factorisation, as RiccatiIpm's file comment states it): one
/// product forms W, one product the whole (NU + NX)^2 matrix R + D + B'PB,
/// S' + A'PB, Q + A'PA (no separate L'B, L'A, Lxu Lxu' products), and one
/// right-looking Cholesky, whose updates are contiguous axpys, factors it in place
/// with a single finiteness check for the whole factorisation. Templated on the
/// sizes; no allocation.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

namespace kinojgm {
namespace detail {

/// In-place lower Cholesky G = L L' of the symmetric matrix whose lower triangle G
/// holds (the strictly upper part is not read and is left as is), right-looking:
/// each column's update of the trailing matrix is a contiguous axpy, which
/// vectorises without reassociating sums. The first `strict` pivots must be
/// positive (else false: not positive definite); a later pivot d_j <= tiny *
/// max(1, |s_j|), where s_j is that diagonal entry after the first `strict`
/// eliminations (the Schur complement's diagonal), makes column j zero, as
/// semiCholesky does. False when any pivot is not finite (one check at the end).
template <int N>
bool lowerCholeskyInPlace(Eigen::Matrix<double, N, N>* Gp, int strict, double tiny) {
  Eigen::Matrix<double, N, N>& G = *Gp;
  Eigen::Matrix<double, N, 1> s = G.diagonal();
  double pivots = 0.0;  // sum of every pivot: non-finite iff one of them is
  for (int j = 0; j < N; ++j) {
    if (j == strict && strict > 0) s = G.diagonal();
    double* cj = G.col(j).data();
    const double d = cj[j];
    pivots += d;
    if (j < strict) {
      if (!(d > 0.0)) return false;
    } else if (d <= tiny * std::max(1.0, std::abs(s(j)))) {
      for (int i = j; i < N; ++i) cj[i] = 0.0;  // zero column, no update
      continue;
    }
    const double l = std::sqrt(d);
    const double inv = 1.0 / l;
    cj[j] = l;
    for (int i = j + 1; i < N; ++i) cj[i] *= inv;
    for (int b = j + 1; b < N; ++b) {
      double* cb = G.col(b).data();
      const double f = cj[b];
      for (int a = b; a < N; ++a) cb[a] -= cj[a] * f;
    }
  }
  return std::isfinite(pivots);
}

/// One stage of the square-root Riccati recursion (fused kernel). Inputs: L1 the
/// lower Cholesky factor of P_{k+1}; the stage's B, A, R, S (NU x NX) and Qs = Q plus
/// the soft-row Hessian; du the diagonal added to R (barrier terms and
/// regularisation). With `need_x` false only the input block is factored (stage 0,
/// whose x is fixed). Outputs: LuuInv = Luu^-1, and when need_x Lxu = (S' + A'PB)
/// Luu^-T and L with L L' = Q + A'PA - Lxu Lxu' (pivots below `tiny` clamped to zero
/// columns). W = L1'[B A] is one triangular product, W'W one symmetric update (both
/// as contiguous axpys), and the lower Cholesky of
/// [R + D + Wu'Wu, .; S' + Wx'Wu, Qs + Wx'Wx] gives [Luu 0; Lxu L] at once. False for
/// non-finite data or R + D + B'PB not positive definite.
template <int NX, int NU>
bool fusedRiccatiStage(const Eigen::Matrix<double, NX, NX>& L1, const Eigen::Matrix<double, NX, NU>& B,
                       const Eigen::Matrix<double, NX, NX>& A, const Eigen::Matrix<double, NU, NU>& R,
                       const Eigen::Matrix<double, NU, NX>& S, const Eigen::Matrix<double, NX, NX>& Qs,
                       const Eigen::Matrix<double, NU, 1>& du, bool need_x, double tiny,
                       Eigen::Matrix<double, NU, NU>* LuuInv, Eigen::Matrix<double, NX, NU>* Lxu,
                       Eigen::Matrix<double, NX, NX>* L) {
  constexpr int NZ = NU + NX;
  Eigen::Matrix<double, NZ, NZ> G;
  if (need_x) {
    // Wt = W' = [B A]' L1, column c = sum_{j >= c} L1(j, c) [B A]'(:, j): axpys of
    // contiguous columns over L1's lower half only (the triangular product).
    Eigen::Matrix<double, NZ, NX> BAt;
    BAt.template topRows<NU>() = B.transpose();
    BAt.template bottomRows<NX>() = A.transpose();
    Eigen::Matrix<double, NZ, NX> Wt;
    for (int c = 0; c < NX; ++c) {
      double* out = Wt.col(c).data();
      for (int a = 0; a < NZ; ++a) out[a] = 0.0;
      for (int j = c; j < NX; ++j) {
        const double l = L1(j, c);
        const double* in = BAt.col(j).data();
        for (int a = 0; a < NZ; ++a) out[a] += l * in[a];
      }
    }
    // Lower triangle of H + W'W (a symmetric rank-NX update by axpys): column b
    // gets sum_i Wt(b, i) Wt(b:, i).
    G.template topLeftCorner<NU, NU>() = R;
    G.diagonal().template head<NU>() += du;
    G.template bottomLeftCorner<NX, NU>() = S.transpose();
    G.template bottomRightCorner<NX, NX>() = Qs;
    for (int i = 0; i < NX; ++i) {
      const double* wi = Wt.col(i).data();
      for (int b = 0; b < NZ; ++b) {
        double* gb = G.col(b).data();
        const double f = wi[b];
        for (int a = b; a < NZ; ++a) gb[a] += wi[a] * f;
      }
    }
    if (!lowerCholeskyInPlace<NZ>(&G, NU, tiny)) return false;
  } else {
    Eigen::Matrix<double, NX, NU> W;
    W.noalias() = L1.transpose().lazyProduct(B);
    Eigen::Matrix<double, NU, NU> Guu = R;
    Guu.noalias() += W.transpose().lazyProduct(W);
    Guu.diagonal() += du;
    if (!lowerCholeskyInPlace<NU>(&Guu, NU, tiny)) return false;
    G.template topLeftCorner<NU, NU>() = Guu;
  }
  // Luu^-1 by forward substitution, column by column.
  LuuInv->setZero();
  for (int j = 0; j < NU; ++j) {
    (*LuuInv)(j, j) = 1.0 / G(j, j);
    for (int i = j + 1; i < NU; ++i) {
      double v = 0.0;
      for (int k = j; k < i; ++k) v -= G(i, k) * (*LuuInv)(k, j);
      (*LuuInv)(i, j) = v / G(i, i);
    }
  }
  if (!need_x) return true;
  *Lxu = G.template bottomLeftCorner<NX, NU>();
  *L = G.template bottomRightCorner<NX, NX>().template triangularView<Eigen::Lower>();
  return true;
}

}  // namespace detail
}  // namespace kinojgm

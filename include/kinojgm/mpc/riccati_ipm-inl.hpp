#pragma once
/// @file
/// Implementation of RiccatiIpm (included by riccati_ipm.hpp).

#include <algorithm>
#include <cmath>
#include <limits>

#include "kinojgm/core/timing.hpp"
#include "kinojgm/mpc/riccati_ipm.hpp"
#include "kinojgm/mpc/riccati_ipm_kernels.hpp"
#include "kinojgm/mpc/riccati_stage_avx2.hpp"

namespace kinojgm {

template <int NX, int NU>
RiccatiIpmWorkspace<NX, NU>::RiccatiIpmWorkspace(const OcpQp<NX, NU>& qp) : stages(qp.horizon() + 1) {
  for (int k = 0; k <= qp.horizon(); ++k) {
    const int c = qp.stage(k).capacity();
    auto& w = stages[k];
    for (Eigen::VectorXd* v : {&w.t_g, &w.t_s, &w.d_g, &w.d_s, &w.h, &w.w, &w.beta, &w.rc_g, &w.rc_s, &w.r_s,
                               &w.rho_g, &w.rho_s, &w.Cdx, &w.gamma, &w.cdx, &w.ds, &w.dt_g, &w.dt_s, &w.dl_g, &w.dl_s, &w.cr_g,
                               &w.cr_s})
      v->setZero(c);
  }
}

template <int NX, int NU>
bool RiccatiIpmWorkspace<NX, NU>::fits(const OcpQp<NX, NU>& qp) const {
  if (static_cast<int>(stages.size()) != qp.horizon() + 1) return false;
  for (int k = 0; k <= qp.horizon(); ++k)
    if (stages[k].t_g.size() != qp.stage(k).capacity()) return false;
  return true;
}

template <int NX, int NU>
RiccatiIpm<NX, NU>::RiccatiIpm(const RiccatiIpmOptions& options) : options_(options) {
  const Check c = options.validate();
  if (!c) throw std::invalid_argument(c.message());
}

template <int NX, int NU>
Check RiccatiIpm<NX, NU>::setOptions(const RiccatiIpmOptions& options) {
  Check c = options.validate();
  if (c) options_ = options;
  return c;
}

namespace detail {

/// True when RiccatiIpm<NX, NU> runs the AVX2 kernel for `kernel` on this CPU.
template <int NX, int NU>
bool runsAvx2Kernel(QpKernel kernel) {
  return NX == 12 && NU == 4 && resolveQpKernel(kernel, cpuHasAvx2Fma()) == QpKernel::kAvx2;
}

}  // namespace detail

template <int NX, int NU>
QpKernel RiccatiIpm<NX, NU>::kernel() const {
  return detail::runsAvx2Kernel<NX, NU>(options_.kernel) ? QpKernel::kAvx2 : QpKernel::kPortable;
}

namespace detail {

/// Lower Cholesky factor L (L L' = A) of a symmetric positive semi-definite matrix,
/// with pivots below `tiny` (rounding in a Schur complement of a nearly singular
/// matrix) clamped to zero, so that L is always a factor of a PSD matrix within
/// rounding. Fixed sizes, no allocation. Returns false for a non-finite pivot.
template <int N>
bool semiCholesky(const Eigen::Matrix<double, N, N>& A, Eigen::Matrix<double, N, N>* Lp, double tiny) {
  Eigen::Matrix<double, N, N>& L = *Lp;
  L.setZero();
  for (int j = 0; j < N; ++j) {
    double d = A(j, j);
    for (int k = 0; k < j; ++k) d -= L(j, k) * L(j, k);
    if (!std::isfinite(d)) return false;
    if (d <= tiny * std::max(1.0, std::abs(A(j, j)))) continue;  // zero column
    L(j, j) = std::sqrt(d);
    const double inv = 1.0 / L(j, j);
    for (int i = j + 1; i < N; ++i) {
      double v = A(i, j);
      for (int k = 0; k < j; ++k) v -= L(i, k) * L(j, k);
      L(i, j) = v * inv;
    }
  }
  return true;
}

/// Inverse of a lower-triangular matrix with a positive diagonal.
template <int N>
void lowerInverse(const Eigen::Matrix<double, N, N>& L, Eigen::Matrix<double, N, N>* Li) {
  Li->setZero();
  for (int j = 0; j < N; ++j) {
    (*Li)(j, j) = 1.0 / L(j, j);
    for (int i = j + 1; i < N; ++i) {
      double v = 0.0;
      for (int k = j; k < i; ++k) v -= L(i, k) * (*Li)(k, j);
      (*Li)(i, j) = v / L(i, i);
    }
  }
}

/// The work of one RiccatiIpm::solve, split into the phases of an iteration. A plain
/// struct of references so that the solver itself stays const and stateless.
template <int NX, int NU>
class RiccatiIpmRun {
 public:
  using Qp = OcpQp<NX, NU>;
  using Solution = OcpQpSolution<NX, NU>;
  using Work = RiccatiIpmStageWork<NX, NU>;
  using MatXX = typename Work::MatXX;
  using MatUX = typename Work::MatUX;
  using MatUU = typename Work::MatUU;
  using VecX = typename Work::VecX;
  using VecU = typename Work::VecU;
  using MatXU = Eigen::Matrix<double, NX, NU>;

  RiccatiIpmRun(const Qp& qp, Solution& sol, std::vector<Work>& ws, const RiccatiIpmOptions& opt)
      : qp_(qp), sol_(sol), ws_(ws), opt_(opt), N_(qp.horizon()), avx2_(runsAvx2Kernel<NX, NU>(opt.kernel)) {}

  /// Starting point: inputs (warm or zero), states simulated, slacks and multipliers
  /// lifted to the interior. Also counts the inequalities.
  void initialise() {
    m_ = 0;
    scale_ = 1.0;
    for (int k = 0; k <= N_; ++k) {
      const auto& st = qp_.stage(k);
      scale_ = std::max(scale_, st.q.template lpNorm<Eigen::Infinity>());
      if (k < N_) scale_ = std::max(scale_, st.r.template lpNorm<Eigen::Infinity>());
      if (st.ng > 0) scale_ = std::max(scale_, st.zl.head(st.ng).template lpNorm<Eigen::Infinity>());
    }
    sol_.x[0] = qp_.x0;
    for (int k = 0; k < N_; ++k) {
      const auto& st = qp_.stage(k);
      Work& w = ws_[k];
      for (int j = 0; j < NU; ++j) {
        w.mlb(j) = std::isfinite(st.lbu(j)) ? 1.0 : 0.0;
        w.mub(j) = std::isfinite(st.ubu(j)) ? 1.0 : 0.0;
        w.lb(j) = w.mlb(j) > 0 ? st.lbu(j) : 0.0;
        w.ub(j) = w.mub(j) > 0 ? st.ubu(j) : 0.0;
      }
      m_ += static_cast<int>(w.mlb.sum() + w.mub.sum());
      if (!opt_.warm_start) {
        sol_.u[k].setZero();
        sol_.pi[k].setZero();
      }
      // Start strictly inside the input box (by init_slack, or at the middle of a
      // narrower box), so that t = c(v) holds from the start and every later iterate
      // stays strictly feasible for the bounds.
      const double margin = opt_.warm_start ? opt_.warm_start_floor : opt_.init_slack;
      for (int j = 0; j < NU; ++j) {
        double& u = sol_.u[k](j);
        const double lo = w.mlb(j) > 0 ? w.lb(j) : -INFINITY, hi = w.mub(j) > 0 ? w.ub(j) : INFINITY;
        const double m = std::min(margin, 0.5 * (hi - lo));
        u = std::min(std::max(u, lo + m), hi - m);
      }
      // States start at zero (cold) or at the given point (warm), not simulated: an
      // open-loop simulation of unstable dynamics over a long horizon gives a start far
      // from the constraints' interior. The dynamics residual then closes with the
      // first full Newton step (as in HPIPM).
      if (!opt_.warm_start) sol_.x[k + 1].setZero();
      const VecU c_lb = sol_.u[k] - w.lb;
      const VecU c_ub = w.ub - sol_.u[k];
      for (int j = 0; j < NU; ++j) {
        initPair(w.mlb(j), c_lb(j), &w.t_lb(j), &sol_.lam_lbu[k](j));
        initPair(w.mub(j), c_ub(j), &w.t_ub(j), &sol_.lam_ubu[k](j));
      }
    }
    for (int k = 1; k <= N_; ++k) {
      const auto& st = qp_.stage(k);
      Work& w = ws_[k];
      m_ += 2 * st.ng;
      // The column band of the soft rows: their Hessian term C'WC touches only it.
      int lo = NX, hi = 0;
      for (int i = 0; i < st.ng; ++i)
        for (int c = 0; c < NX; ++c)
          if (st.C(i, c) != 0.0) {
            lo = std::min(lo, c);
            hi = std::max(hi, c + 1);
          }
      w.col_lo = lo < hi ? lo : 0;
      w.col_hi = lo < hi ? hi : 0;
      for (int i = 0; i < st.ng; ++i) {
        const double viol = st.C.row(i).dot(sol_.x[k]) - st.d(i);
        double& s = sol_.s[k](i);
        if (opt_.warm_start) {
          s = std::max({s, viol + opt_.warm_start_floor, opt_.warm_start_floor});
          initPair(1.0, s - viol, &w.t_g(i), &sol_.lam_g[k](i));
          initPair(1.0, s, &w.t_s(i), &sol_.lam_s[k](i));
          continue;
        }
        // Cold start near the central path of the slack's own optimality condition
        // zl + Zl s = lam_g + lam_s: an inactive row ends with s = 0 and lam_s = zl, so
        // s starts at mu0 / zl (lam_s t_s = mu0) and lam_g at mu0 / t_g, capped so that
        // lam_s keeps at least half of the penalty slope.
        const double slope0 = st.zl(i) + st.Zl(i) * std::max(viol, 0.0);
        const double eps = std::min(opt_.init_slack, opt_.mu0 / std::max(slope0, 1e-12));
        s = std::max(viol, 0.0) + eps;
        const double slope = st.zl(i) + st.Zl(i) * s;
        w.t_g(i) = s - viol;
        w.t_s(i) = s;
        double& lg = sol_.lam_g[k](i);
        double& ls = sol_.lam_s[k](i);
        lg = std::min(opt_.mu0 / w.t_g(i), 0.5 * slope);
        ls = std::max(slope - lg, opt_.mu0 / w.t_s(i) * 1e-3);
      }
    }
  }

  /// Residuals at the current iterate; returns false if one is not finite.
  bool residuals(OcpQpResult* res) {
    double rs = 0.0, re = 0.0, ri = 0.0, rm = 0.0, musum = 0.0;
    for (int k = 0; k <= N_; ++k) {
      const auto& st = qp_.stage(k);
      Work& w = ws_[k];
      if (k < N_) {
        const VecU& u = sol_.u[k];
        w.ru.noalias() = st.R.lazyProduct(u);
        w.ru.noalias() += st.S.lazyProduct(sol_.x[k]);
        w.ru += st.r;
        w.ru.noalias() += st.B.transpose().lazyProduct(sol_.pi[k]);
        w.ru -= sol_.lam_lbu[k].cwiseProduct(w.mlb) - sol_.lam_ubu[k].cwiseProduct(w.mub);
        rs = std::max(rs, w.ru.template lpNorm<Eigen::Infinity>());
        w.rdyn.noalias() = st.A.lazyProduct(sol_.x[k]);
        w.rdyn.noalias() += st.B.lazyProduct(u);
        w.rdyn += st.b - sol_.x[k + 1];
        re = std::max(re, w.rdyn.template lpNorm<Eigen::Infinity>());
        w.rc_lb = (u - w.lb - w.t_lb).cwiseProduct(w.mlb);
        w.rc_ub = (w.ub - u - w.t_ub).cwiseProduct(w.mub);
        ri = std::max({ri, w.rc_lb.template lpNorm<Eigen::Infinity>(), w.rc_ub.template lpNorm<Eigen::Infinity>()});
        const VecU m_lb = sol_.lam_lbu[k].cwiseProduct(w.t_lb).cwiseProduct(w.mlb);
        const VecU m_ub = sol_.lam_ubu[k].cwiseProduct(w.t_ub).cwiseProduct(w.mub);
        musum += m_lb.sum() + m_ub.sum();
        rm = std::max({rm, m_lb.maxCoeff(), m_ub.maxCoeff()});
      }
      if (k == 0) continue;
      w.rx.noalias() = st.Q.lazyProduct(sol_.x[k]);
      w.rx += st.q - sol_.pi[k - 1];
      if (k < N_) {
        w.rx.noalias() += st.S.transpose().lazyProduct(sol_.u[k]);
        w.rx.noalias() += st.A.transpose().lazyProduct(sol_.pi[k]);
      }
      const int ng = st.ng;
      if (ng > 0) {
        const auto lg = sol_.lam_g[k].head(ng).array();
        const auto ls = sol_.lam_s[k].head(ng).array();
        const auto sv = sol_.s[k].head(ng).array();
        addCtv(st, w, sol_.lam_g[k].data(), &w.rx);
        mulC(st, w, sol_.x[k], w.Cdx.data());
        w.r_s.head(ng) = st.Zl.head(ng).array() * sv + st.zl.head(ng).array() - lg - ls;
        w.rc_g.head(ng) = st.d.head(ng).array() - w.Cdx.head(ng).array() + sv - w.t_g.head(ng).array();
        w.rc_s.head(ng) = sv - w.t_s.head(ng).array();
        rs = std::max(rs, w.r_s.head(ng).template lpNorm<Eigen::Infinity>());
        ri = std::max({ri, w.rc_g.head(ng).template lpNorm<Eigen::Infinity>(),
                       w.rc_s.head(ng).template lpNorm<Eigen::Infinity>()});
        const auto mg = lg * w.t_g.head(ng).array();
        const auto ms = ls * w.t_s.head(ng).array();
        musum += mg.sum() + ms.sum();
        rm = std::max({rm, mg.maxCoeff(), ms.maxCoeff()});
      }
      rs = std::max(rs, w.rx.template lpNorm<Eigen::Infinity>());
    }
    res->res_stat = rs;
    res->res_eq = re;
    res->res_ineq = ri;
    res->res_comp = rm;
    mu_ = m_ > 0 ? musum / m_ : 0.0;
    return std::isfinite(rs) && std::isfinite(re) && std::isfinite(ri) && std::isfinite(rm);
  }

  /// After a step alpha of an exact Newton direction every linear residual (dual,
  /// dynamics, inequality) is multiplied by 1 - alpha; this updates them without the
  /// matrix-vector products of residuals().
  void scaleResiduals(double f, OcpQpResult* res) {
    for (int k = 0; k <= N_; ++k) {
      Work& w = ws_[k];
      if (k < N_) {
        w.ru *= f;
        w.rdyn *= f;
        w.rc_lb *= f;
        w.rc_ub *= f;
      }
      if (k == 0) continue;
      w.rx *= f;
      const int ng = qp_.stage(k).ng;
      w.r_s.head(ng) *= f;
      w.rc_g.head(ng) *= f;
      w.rc_s.head(ng) *= f;
    }
    res->res_stat *= f;
    res->res_eq *= f;
    res->res_ineq *= f;
  }

  /// Complementarity (max and mean of lam t) at the current iterate.
  bool complementarity(OcpQpResult* res) {
    double rm = 0.0, musum = 0.0;
    for (int k = 0; k <= N_; ++k) {
      const Work& w = ws_[k];
      if (k < N_) {
        const VecU m_lb = sol_.lam_lbu[k].cwiseProduct(w.t_lb).cwiseProduct(w.mlb);
        const VecU m_ub = sol_.lam_ubu[k].cwiseProduct(w.t_ub).cwiseProduct(w.mub);
        musum += m_lb.sum() + m_ub.sum();
        rm = std::max({rm, m_lb.maxCoeff(), m_ub.maxCoeff()});
      }
      const int ng = qp_.stage(k).ng;
      if (ng > 0) {
        const auto mg = sol_.lam_g[k].head(ng).array() * w.t_g.head(ng).array();
        const auto ms = sol_.lam_s[k].head(ng).array() * w.t_s.head(ng).array();
        musum += mg.sum() + ms.sum();
        rm = std::max({rm, mg.maxCoeff(), ms.maxCoeff()});
      }
    }
    res->res_comp = rm;
    mu_ = m_ > 0 ? musum / m_ : 0.0;
    return std::isfinite(rm);
  }

  bool converged(const OcpQpResult& r) const {
    return r.res_stat <= opt_.tol_stat * scale_ && r.res_eq <= opt_.tol_eq && r.res_ineq <= opt_.tol_ineq &&
           r.res_comp <= opt_.tol_comp * scale_;
  }

  /// The scale of the dual quantities: max(1, largest gradient entry, largest linear
  /// penalty); stationarity and complementarity tolerances are relative to it.
  double scale() const { return scale_; }

  /// Barrier-augmented Riccati factorisation in square-root form (HPIPM's): with
  /// P_{k+1} = L L', every reduced input Hessian R + D_u + (L'B)'(L'B) is at least R,
  /// so it is positive definite by construction, and each P_k is carried as the
  /// Cholesky factor of its Schur complement. False only for non-finite data or an R
  /// that is not positive definite.
  bool factorise(double reg) {
    if (avx2_) return factoriseAvx2(reg);
    return opt_.fused_factorisation ? factoriseFused(reg) : factoriseReference(reg);
  }

  /// The terminal stage's factor: L_N L_N' = Q_N plus its soft rows' Hessian (shared by
  /// factoriseReference() and factoriseAvx2(); factoriseFused() uses its own Cholesky).
  bool factoriseTerminal() {
    const auto& st = qp_.stage(N_);
    Work& w = ws_[N_];
    MatXX M = st.Q;
    addSoftHessian(N_, st, &w, &M);
    return semiCholesky(M, &w.L, kTinyPivot);
  }

  /// Stage k's input-bound barrier terms (stored in its Work as d_lb, d_ub) plus the
  /// regularisation: the diagonal every factorisation adds to R + B'PB.
  VecU inputBarrier(int k, double reg) {
    Work& w = ws_[k];
    w.d_lb = sol_.lam_lbu[k].cwiseQuotient(w.t_lb).cwiseProduct(w.mlb);
    w.d_ub = sol_.lam_ubu[k].cwiseQuotient(w.t_ub).cwiseProduct(w.mub);
    return w.d_lb + w.d_ub + VecU::Constant(reg);
  }

  /// factorise() with the AVX2+FMA stage kernel (detail::riccatiStage12x4Avx2, the
  /// math of factoriseFused()): the same factors as factoriseReference() up to
  /// rounding. Dimensions other than <12, 4>, or a CPU without AVX2 and FMA, run
  /// factoriseReference() instead.
  bool factoriseAvx2(double reg) {
    if constexpr (NX == 12 && NU == 4) {
      if (!cpuHasAvx2Fma()) return factoriseReference(reg);
      if (!factoriseTerminal()) return false;
      for (int k = N_ - 1; k >= 0; --k) {
        const auto& st = qp_.stage(k);
        Work& w = ws_[k];
        const VecU du = inputBarrier(k, reg);
        // x_0 is fixed: stage 0 needs no Q block (the kernel does not read it).
        MatXX Qs = st.Q;
        if (k > 0) addSoftHessian(k, st, &w, &Qs);
        if (!riccatiStage12x4Avx2(ws_[k + 1].L.data(), st.B.data(), st.A.data(), st.R.data(), st.S.data(), Qs.data(),
                                  du.data(), k > 0, kTinyPivot, w.LuuInv.data(), w.Lxu.data(), w.L.data()))
          return false;
      }
      return true;
    } else {
      return factoriseReference(reg);
    }
  }

  /// factorise() with the fused fixed-size kernel (detail::fusedRiccatiStage): the
  /// same factors as factoriseReference() up to rounding.
  bool factoriseFused(double reg) {
    {
      const auto& st = qp_.stage(N_);
      Work& w = ws_[N_];
      Eigen::Matrix<double, NX, NX> G = st.Q;
      addSoftHessian(N_, st, &w, &G);
      if (!lowerCholeskyInPlace<NX>(&G, 0, kTinyPivot)) return false;
      w.L = G.template triangularView<Eigen::Lower>();
    }
    for (int k = N_ - 1; k >= 0; --k) {
      const auto& st = qp_.stage(k);
      Work& w = ws_[k];
      const VecU du = inputBarrier(k, reg);
      MatXX Qs = st.Q;  // x_0 is fixed: stage 0 needs no Q block
      if (k > 0) addSoftHessian(k, st, &w, &Qs);
      if (!fusedRiccatiStage<NX, NU>(ws_[k + 1].L, st.B, st.A, st.R, st.S, Qs, du, k > 0, kTinyPivot, &w.LuuInv,
                                     &w.Lxu, &w.L))
        return false;
    }
    return true;
  }

  /// The default per-stage factorisation (Eigen lazy products and semiCholesky),
  /// also the reference of factoriseFused() in the tests
  /// (RiccatiIpmOptions::fused_factorisation = false).
  bool factoriseReference(double reg) {
    if (!factoriseTerminal()) return false;
    for (int k = N_ - 1; k >= 0; --k) {
      const auto& st = qp_.stage(k);
      Work& w = ws_[k];
      const MatXX& L1 = ws_[k + 1].L;
      MatXU LtB;
      LtB.noalias() = L1.transpose().lazyProduct(st.B);
      MatUU Ruu = st.R;
      Ruu.noalias() += LtB.transpose().lazyProduct(LtB);
      Ruu.diagonal() += inputBarrier(k, reg);
      MatUU Luu;
      if (!semiCholesky(Ruu, &Luu, 0.0) || !(Luu.diagonal().array() > 0.0).all()) return false;
      lowerInverse(Luu, &w.LuuInv);
      if (k == 0) break;  // x_0 is fixed: P_0 is not needed.
      MatXX LtA;
      LtA.noalias() = L1.transpose().lazyProduct(st.A);
      MatXU Mxu = st.S.transpose();
      Mxu.noalias() += LtA.transpose().lazyProduct(LtB);
      w.Lxu.noalias() = Mxu.lazyProduct(w.LuuInv.transpose());
      // Only the lower triangle is formed: semiCholesky reads nothing else.
      MatXX M;
      M.template triangularView<Eigen::Lower>() = LtA.transpose().lazyProduct(LtA);
      M.template triangularView<Eigen::Lower>() -= w.Lxu.lazyProduct(w.Lxu.transpose());
      M.template triangularView<Eigen::Lower>() += st.Q;
      addSoftHessian(k, st, &w, &M);
      if (!semiCholesky(M, &w.L, kTinyPivot)) return false;
    }
    return true;
  }

  /// P v = L (L' v) for the cost-to-go Hessian of stage k.
  VecX applyP(int k, const VecX& v) const {
    const MatXX& L = ws_[k].L;
    const VecX t = L.transpose().lazyProduct(v);
    return L.lazyProduct(t);
  }

  /// One Newton solve with the current factorisation. `sigma_mu` is the centring
  /// target; `corrector` adds Mehrotra's second-order term (stored in cr_*).
  void newtonStep(double sigma_mu, bool corrector) {
    // The predictor needs no multiplier step for the dynamics (only the corrector's
    // step is taken), which saves one P-product per stage.
    const bool need_dpi = corrector || m_ == 0;
    // Right-hand sides: r_d + sum_i rho_i grad c_i, with the soft slacks eliminated.
    for (int k = 0; k <= N_; ++k) {
      const auto& st = qp_.stage(k);
      Work& w = ws_[k];
      if (k < N_) {
        w.rho_lb = rhoVec(sol_.lam_lbu[k], w.t_lb, w.rc_lb, corrector ? &w.cr_lb : nullptr, sigma_mu, w.mlb);
        w.rho_ub = rhoVec(sol_.lam_ubu[k], w.t_ub, w.rc_ub, corrector ? &w.cr_ub : nullptr, sigma_mu, w.mub);
        w.gr = w.ru + w.rho_lb - w.rho_ub;
      }
      if (k == 0) continue;
      w.gq = w.rx;
      const int ng = st.ng;
      if (ng == 0) continue;
      // The rows' terms element-wise over all rows (vectorised divisions), then one pass
      // adding gamma_i C_i' to gq. Every element sees the same operations in the same
      // order as one fused pass per row would.
      const auto lg = sol_.lam_g[k].head(ng).array(), ls = sol_.lam_s[k].head(ng).array();
      const auto tg = w.t_g.head(ng).array(), ts = w.t_s.head(ng).array();
      if (corrector) {
        w.rho_g.head(ng).array() = (lg * (tg + w.rc_g.head(ng).array()) - sigma_mu + w.cr_g.head(ng).array()) / tg;
        w.rho_s.head(ng).array() = (ls * (ts + w.rc_s.head(ng).array()) - sigma_mu + w.cr_s.head(ng).array()) / ts;
      } else {
        w.rho_g.head(ng).array() = (lg * (tg + w.rc_g.head(ng).array()) - sigma_mu + 0.0) / tg;
        w.rho_s.head(ng).array() = (ls * (ts + w.rc_s.head(ng).array()) - sigma_mu + 0.0) / ts;
      }
      w.beta.head(ng).array() = w.r_s.head(ng).array() + w.rho_g.head(ng).array() + w.rho_s.head(ng).array();
      w.gamma.head(ng).array() =
          -w.rho_g.head(ng).array() + w.d_g.head(ng).array() * w.beta.head(ng).array() / w.h.head(ng).array();
      addCtv(st, w, w.gamma.data(), &w.gq);
    }
    // Backward vector recursion, then forward substitution from dx_0 = 0.
    ws_[N_].p = ws_[N_].gq;
    ws_[0].dx.setZero();
    if constexpr (NX == 12 && NU == 4) {
      if (avx2_) {
        sweepsAvx2(need_dpi);
        recoverSteps();
        return;
      }
    }
    for (int k = N_ - 1; k >= 0; --k) {
      const auto& st = qp_.stage(k);
      Work& w = ws_[k];
      const Work& w1 = ws_[k + 1];
      const VecX hv = w1.p + applyP(k + 1, w.rdyn);
      VecU rt = w.gr;
      rt.noalias() += st.B.transpose().lazyProduct(hv);
      w.y.noalias() = w.LuuInv.lazyProduct(rt);
      if (k == 0) break;
      w.p = w.gq;
      w.p.noalias() += st.A.transpose().lazyProduct(hv);
      w.p.noalias() -= w.Lxu.lazyProduct(w.y);
    }
    for (int k = 0; k < N_; ++k) {
      const auto& st = qp_.stage(k);
      Work& w = ws_[k];
      Work& w1 = ws_[k + 1];
      // du = K dx + kff = -Luu^-T (y + Lxu' dx).
      VecU z = w.y;
      if (k > 0) z.noalias() += w.Lxu.transpose().lazyProduct(w.dx);
      w.du.noalias() = -w.LuuInv.transpose().lazyProduct(z);
      w1.dx = w.rdyn;
      w1.dx.noalias() += st.A.lazyProduct(w.dx);
      w1.dx.noalias() += st.B.lazyProduct(w.du);
      if (need_dpi) w.dpi = w1.p + applyP(k + 1, w1.dx);
    }
    recoverSteps();
  }

  /// newtonStep()'s two sweeps with the AVX2+FMA stage kernels
  /// (detail::riccatiBackward12x4Avx2, riccatiForward12x4Avx2): the same math.
  void sweepsAvx2(bool need_dpi) {
    for (int k = N_ - 1; k >= 0; --k) {
      const auto& st = qp_.stage(k);
      Work& w = ws_[k];
      const Work& w1 = ws_[k + 1];
      riccatiBackward12x4Avx2(w1.L.data(), w1.p.data(), w.rdyn.data(), w.gr.data(), w.gq.data(), st.A.data(),
                              st.B.data(), w.LuuInv.data(), w.Lxu.data(), k > 0, w.y.data(), w.p.data());
    }
    for (int k = 0; k < N_; ++k) {
      const auto& st = qp_.stage(k);
      Work& w = ws_[k];
      Work& w1 = ws_[k + 1];
      riccatiForward12x4Avx2(w.y.data(), w.Lxu.data(), w.LuuInv.data(), w.dx.data(), w.rdyn.data(), st.A.data(),
                             st.B.data(), w1.L.data(), w1.p.data(), need_dpi, w.du.data(), w1.dx.data(),
                             w.dpi.data());
    }
  }

  /// The eliminated variables (slacks and multipliers) of the Newton step from du, dx.
  void recoverSteps() {
    for (int k = 0; k <= N_; ++k) {
      const auto& st = qp_.stage(k);
      Work& w = ws_[k];
      if (k < N_) {
        w.dt_lb = (w.du + w.rc_lb).cwiseProduct(w.mlb);
        w.dl_lb = (-w.rho_lb - w.d_lb.cwiseProduct(w.du)).cwiseProduct(w.mlb);
        w.dt_ub = (w.rc_ub - w.du).cwiseProduct(w.mub);
        w.dl_ub = (-w.rho_ub + w.d_ub.cwiseProduct(w.du)).cwiseProduct(w.mub);
      }
      const int ng = st.ng;
      if (ng == 0) continue;
      mulC(st, w, w.dx, w.cdx.data());
      const auto cdx = w.cdx.head(ng).array(), dg = w.d_g.head(ng).array();
      auto ds = w.ds.head(ng).array();
      ds = (dg * cdx - w.beta.head(ng).array()) / w.h.head(ng).array();
      w.dt_g.head(ng).array() = ds - cdx + w.rc_g.head(ng).array();
      w.dl_g.head(ng).array() = -w.rho_g.head(ng).array() - dg * (ds - cdx);
      w.dt_s.head(ng).array() = ds + w.rc_s.head(ng).array();
      w.dl_s.head(ng).array() = -w.rho_s.head(ng).array() - w.d_s.head(ng).array() * ds;
    }
  }

  /// Largest alpha in (0, 1] keeping every t and lam non-negative.
  double maxStep() const {
    double a = 1.0;
    // min over dv_i < 0 of -v_i / dv_i, dividing only where the quotient can be below
    // the current bound: for dv_i < 0, -v_i / dv_i < a <=> -v_i > a dv_i, tested with a
    // relative margin far above rounding, so that every quotient that can lower the
    // bound is computed exactly (the same minimum as dividing everywhere).
    auto limit = [&a](const auto& v, const auto& dv) {
      const int n = static_cast<int>(v.size());
      for (int i = 0; i < n; ++i) {
        const double d = dv(i);
        if (d < 0.0 && -v(i) >= a * d * (1.0 + 1e-9)) a = std::min(a, -v(i) / d);
      }
    };
    for (int k = 0; k <= N_; ++k) {
      const Work& w = ws_[k];
      if (k < N_) {
        limit(w.t_lb.array(), w.dt_lb.array());
        limit(sol_.lam_lbu[k].array(), w.dl_lb.array());
        limit(w.t_ub.array(), w.dt_ub.array());
        limit(sol_.lam_ubu[k].array(), w.dl_ub.array());
      }
      const int ng = qp_.stage(k).ng;
      if (ng > 0) {
        limit(w.t_g.head(ng).array(), w.dt_g.head(ng).array());
        limit(sol_.lam_g[k].head(ng).array(), w.dl_g.head(ng).array());
        limit(w.t_s.head(ng).array(), w.dt_s.head(ng).array());
        limit(sol_.lam_s[k].head(ng).array(), w.dl_s.head(ng).array());
      }
    }
    return a;
  }

  /// Complementarity after a step alpha, and stores the second-order terms
  /// dlam * dt of this (affine) step for the corrector.
  double affineMu(double alpha) {
    double sum = 0.0;
    for (int k = 0; k <= N_; ++k) {
      Work& w = ws_[k];
      if (k < N_) {
        sum += ((sol_.lam_lbu[k] + alpha * w.dl_lb).cwiseProduct(w.t_lb + alpha * w.dt_lb)).cwiseProduct(w.mlb).sum();
        sum += ((sol_.lam_ubu[k] + alpha * w.dl_ub).cwiseProduct(w.t_ub + alpha * w.dt_ub)).cwiseProduct(w.mub).sum();
        w.cr_lb = w.dl_lb.cwiseProduct(w.dt_lb);
        w.cr_ub = w.dl_ub.cwiseProduct(w.dt_ub);
      }
      const int ng = qp_.stage(k).ng;
      if (ng > 0) {
        sum += ((sol_.lam_g[k].head(ng).array() + alpha * w.dl_g.head(ng).array()) *
                (w.t_g.head(ng).array() + alpha * w.dt_g.head(ng).array()))
                   .sum();
        sum += ((sol_.lam_s[k].head(ng).array() + alpha * w.dl_s.head(ng).array()) *
                (w.t_s.head(ng).array() + alpha * w.dt_s.head(ng).array()))
                   .sum();
        w.cr_g.head(ng) = w.dl_g.head(ng).cwiseProduct(w.dt_g.head(ng));
        w.cr_s.head(ng) = w.dl_s.head(ng).cwiseProduct(w.dt_s.head(ng));
      }
    }
    return m_ > 0 ? sum / m_ : 0.0;
  }

  void update(double alpha) {
    for (int k = 0; k <= N_; ++k) {
      Work& w = ws_[k];
      if (k < N_) {
        sol_.u[k] += alpha * w.du;
        sol_.pi[k] += alpha * w.dpi;
        w.t_lb += alpha * w.dt_lb;
        w.t_ub += alpha * w.dt_ub;
        sol_.lam_lbu[k] += alpha * w.dl_lb;
        sol_.lam_ubu[k] += alpha * w.dl_ub;
      }
      if (k > 0) sol_.x[k] += alpha * w.dx;
      const int ng = qp_.stage(k).ng;
      if (ng > 0) {
        sol_.s[k].head(ng) += alpha * w.ds.head(ng);
        w.t_g.head(ng) += alpha * w.dt_g.head(ng);
        w.t_s.head(ng) += alpha * w.dt_s.head(ng);
        sol_.lam_g[k].head(ng) += alpha * w.dl_g.head(ng);
        sol_.lam_s[k].head(ng) += alpha * w.dl_s.head(ng);
      }
    }
  }

  int numInequalities() const { return m_; }
  double mu() const { return mu_; }

  double slackSum() const {
    double s = 0.0;
    for (int k = 1; k <= N_; ++k) s += sol_.s[k].head(qp_.stage(k).ng).sum();
    return s;
  }

 private:
  /// Cold or warm starting values of one (t, lam) pair for a constraint value c.
  void initPair(double mask, double c, double* t, double* lam) const {
    if (mask == 0.0) {
      *t = 1.0;
      *lam = 0.0;
      return;
    }
    // c > 0 except for a degenerate box (lbu == ubu): then the start is infeasible
    // for that bound and the residual c - t closes over the iterations.
    if (opt_.warm_start) {
      *t = c > 0.0 ? c : opt_.warm_start_floor;
      *lam = std::max(*lam, opt_.warm_start_floor);
    } else {
      *t = c > 0.0 ? c : opt_.init_slack;
      *lam = opt_.mu0 / *t;
    }
  }

  static VecU rhoVec(const VecU& lam, const VecU& t, const VecU& rc, const VecU* cr, double sigma_mu,
                     const VecU& mask) {
    VecU num = lam.cwiseProduct(t + rc) - VecU::Constant(sigma_mu);
    if (cr) num += *cr;
    return num.cwiseQuotient(t).cwiseProduct(mask);
  }

  /// Adds sum_i w_i C_i' C_i (soft rows after slack elimination) to H, and stores the
  /// barrier weights of the stage's soft rows. Only the column band of the rows is
  /// touched.
  void addSoftHessian(int k, const typename Qp::Stage& st, Work* w, MatXX* H) const {
    const int ng = st.ng;
    if (ng == 0) return;
    const int lo = w->col_lo, n = w->col_hi - w->col_lo;
    w->d_g.head(ng) = sol_.lam_g[k].head(ng).cwiseQuotient(w->t_g.head(ng));
    w->d_s.head(ng) = sol_.lam_s[k].head(ng).cwiseQuotient(w->t_s.head(ng));
    w->h.head(ng) = st.Zl.head(ng) + w->d_g.head(ng) + w->d_s.head(ng);
    w->w.head(ng) = w->d_g.head(ng).array() * (st.Zl.head(ng) + w->d_s.head(ng)).array() / w->h.head(ng).array();
    if (n == 3) {
      // The position rows' band: the 6 entries of the lower triangle in registers (the
      // same operations, in the same row order, as the general loop below).
      double h00 = (*H)(lo, lo), h10 = (*H)(lo + 1, lo), h11 = (*H)(lo + 1, lo + 1);
      double h20 = (*H)(lo + 2, lo), h21 = (*H)(lo + 2, lo + 1), h22 = (*H)(lo + 2, lo + 2);
      for (int i = 0; i < ng; ++i) {
        const double wi = w->w(i);
        const double* c = st.C.row(i).data() + lo;
        const double w0 = wi * c[0], w1 = wi * c[1], w2 = wi * c[2];
        h00 += w0 * c[0];
        h10 += w1 * c[0];
        h11 += w1 * c[1];
        h20 += w2 * c[0];
        h21 += w2 * c[1];
        h22 += w2 * c[2];
      }
      (*H)(lo, lo) = h00;
      (*H)(lo + 1, lo) = h10;
      (*H)(lo + 1, lo + 1) = h11;
      (*H)(lo + 2, lo) = h20;
      (*H)(lo + 2, lo + 1) = h21;
      (*H)(lo + 2, lo + 2) = h22;
    } else {
      for (int i = 0; i < ng; ++i) {
        const double wi = w->w(i);
        const double* c = st.C.row(i).data() + lo;
        for (int a = 0; a < n; ++a) {
          const double wca = wi * c[a];
          for (int b = 0; b <= a; ++b) (*H)(lo + a, lo + b) += wca * c[b];
        }
      }
    }
    for (int a = 0; a < n; ++a)
      for (int b = 0; b < a; ++b) (*H)(lo + b, lo + a) = (*H)(lo + a, lo + b);
  }

  /// y += C' v over the stage's soft rows (column band only), row after row: each
  /// element of y gets its terms in row order. The band of the position rows (3
  /// columns) keeps its accumulators in registers.
  static void addCtv(const typename Qp::Stage& st, const Work& w, const double* v, VecX* y) {
    const int lo = w.col_lo, n = w.col_hi - w.col_lo;
    if (n == 3) {
      double y0 = (*y)(lo), y1 = (*y)(lo + 1), y2 = (*y)(lo + 2);
      for (int i = 0; i < st.ng; ++i) {
        const double* c = st.C.row(i).data() + lo;
        const double vi = v[i];
        y0 += vi * c[0];
        y1 += vi * c[1];
        y2 += vi * c[2];
      }
      (*y)(lo) = y0;
      (*y)(lo + 1) = y1;
      (*y)(lo + 2) = y2;
      return;
    }
    for (int i = 0; i < st.ng; ++i) {
      const double* c = st.C.row(i).data() + lo;
      const double vi = v[i];
      for (int a = 0; a < n; ++a) (*y)(lo + a) += vi * c[a];
    }
  }

  /// out = C x over the stage's soft rows (column band only).
  static void mulC(const typename Qp::Stage& st, const Work& w, const VecX& x, double* out) {
    const int lo = w.col_lo, n = w.col_hi - w.col_lo;
    for (int i = 0; i < st.ng; ++i) {
      const double* c = st.C.row(i).data() + lo;
      double acc = 0.0;
      for (int a = 0; a < n; ++a) acc += c[a] * x(lo + a);
      out[i] = acc;
    }
  }

  const Qp& qp_;
  Solution& sol_;
  std::vector<Work>& ws_;
  const RiccatiIpmOptions& opt_;
  const int N_;
  const bool avx2_;  ///< factorise() runs factoriseAvx2().
  static constexpr double kTinyPivot = 1e-13;
  int m_{0};
  double scale_{1.0};
  double mu_{0.0};
};

}  // namespace detail

namespace detail {
/// Iterations between exact recomputations of the residuals.
inline constexpr int kExactResidualPeriod = 5;
}  // namespace detail

template <int NX, int NU>
OcpQpResult RiccatiIpm<NX, NU>::solve(const Qp& qp, Solution* sol, Workspace* ws) const {
  Stopwatch watch;
  const Deadline deadline(options_.time_budget_s);
  OcpQpResult res;
  const int N = qp.horizon();
  if (sol == nullptr || ws == nullptr || sol->horizon() != N || !ws->fits(qp)) {
    res.status = Status::kInvalidArgument;
    res.message = "RiccatiIpm: solution or workspace not sized for this QP";
    return res;
  }
  for (int k = 0; k <= N; ++k) {
    if (sol->s[k].size() != qp.stage(k).capacity()) {
      res.status = Status::kInvalidArgument;
      res.message = "RiccatiIpm: solution not sized for this QP";
      return res;
    }
  }
  if (!qp.x0.allFinite()) {
    res.status = Status::kInvalidArgument;
    res.message = "RiccatiIpm: x0 is not finite";
    return res;
  }
  for (int k = 0; k < N; ++k) {
    if ((qp.stage(k).lbu.array() > qp.stage(k).ubu.array()).any()) {
      res.status = Status::kInfeasible;
      res.message = "RiccatiIpm: an input lower bound exceeds its upper bound";
      return res;
    }
  }

  detail::RiccatiIpmRun<NX, NU> run(qp, *sol, ws->stages, options_);
  run.initialise();
  // Exact residuals at the start, every few iterations, after an inexact (regularised)
  // step and before declaring convergence; in between they are updated by the exact
  // scaling of a Newton step (see scaleResiduals).
  bool exact = true;
  int since_exact = 0;
  for (int it = 0;; ++it) {
    res.iterations = it;
    const bool finite = exact ? run.residuals(&res) : run.complementarity(&res);
    if (!finite) {
      res.status = Status::kNumericalError;
      res.message = "RiccatiIpm: non-finite iterate";
      break;
    }
    if (run.converged(res)) {
      if (!exact) {
        exact = true;
        --it;
        continue;  // confirm with exact residuals
      }
      res.status = Status::kOk;
      break;
    }
    if (it >= options_.max_iterations) {
      res.status = Status::kMaxIterations;
      res.message = "RiccatiIpm: iteration limit reached";
      break;
    }
    if (deadline.expired()) {
      res.status = Status::kTimeout;
      res.message = "RiccatiIpm: time budget exhausted";
      break;
    }
    // Near convergence the barrier terms reach 1e10 and more, and rounding can make a
    // reduced Hessian indefinite: retry with a growing primal regularisation (the
    // residuals stay exact, so this only makes the Newton step inexact).
    bool factorised = run.factorise(options_.regularization);
    bool regularised = false;
    for (double reg = std::max(options_.regularization, 1e-12) * 1e3; !factorised && reg < 1e2; reg *= 1e3) {
      factorised = run.factorise(reg);
      regularised = true;
    }
    if (!factorised) {
      res.status = Status::kNumericalError;
      res.message = "RiccatiIpm: reduced input Hessian not positive definite";
      break;
    }
    if (run.numInequalities() == 0) {
      run.newtonStep(0.0, false);
      run.update(1.0);
      exact = true;
      continue;
    }
    // Mehrotra predictor (affine scaling) ...
    run.newtonStep(0.0, false);
    const double a_aff = run.maxStep();
    const double mu = run.mu();
    const double mu_aff = run.affineMu(a_aff);
    const double ratio = mu > 0.0 ? mu_aff / mu : 0.0;
    const double sigma = std::min(1.0, ratio * ratio * ratio);
    // ... and corrector, with the same factorisation. Centring below a tenth of the
    // complementarity tolerance buys nothing and makes the barrier terms needlessly
    // ill-conditioned, so the target is floored there.
    run.newtonStep(std::max(sigma * mu, 0.1 * options_.tol_comp * run.scale()), true);
    const double tau = options_.adaptive_step_fraction ? std::max(options_.step_fraction, 1.0 - mu / run.scale())
                                                       : options_.step_fraction;
    const double alpha = std::min(1.0, tau * run.maxStep());
    if (!(alpha > 0.0)) {
      res.status = Status::kNumericalError;
      res.message = "RiccatiIpm: zero step length";
      break;
    }
    run.update(alpha);
    if (regularised || ++since_exact >= detail::kExactResidualPeriod) {
      exact = true;
      since_exact = 0;
    } else {
      exact = false;
      run.scaleResiduals(1.0 - alpha, &res);
    }
  }
  res.slack_sum = run.slackSum();
  res.solve_time_s = watch.seconds();
  return res;
}

// The quadrotor MPC's dimensions are compiled once into the library.
extern template class RiccatiIpm<12, 4>;
extern template class RiccatiIpmWorkspace<12, 4>;

}  // namespace kinojgm

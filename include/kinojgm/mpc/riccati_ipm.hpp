#pragma once
/// @file
/// RiccatiIpm: a primal-dual interior-point solver for OcpQp whose Newton systems are
/// solved by a Riccati recursion, so that one iteration costs O(N (NX + NU)^3) and the
/// whole solve grows linearly with the horizon N. The algorithm is Mehrotra's
/// predictor-corrector (S. Mehrotra, SIAM J. Optim. 2(4), 1992) in the form HPIPM uses
/// for optimal control (G. Frison, M. Diehl, "HPIPM: a high-performance quadratic
/// programming framework for model predictive control", IFAC 2020), written here with
/// fixed-size Eigen matrices.
///
/// Per iteration: one Riccati factorisation of the barrier-augmented KKT system and
/// two back-substitutions (predictor and corrector). The soft-constraint slacks are
/// eliminated row by row before the recursion, the input bounds enter as diagonal
/// terms. The workspace is caller-owned and sized once; solve() never allocates.

#include <Eigen/Core>
#include <cstdint>
#include <stdexcept>
#include <vector>

#include "kinojgm/core/result.hpp"
#include "kinojgm/mpc/ocp_qp.hpp"

namespace kinojgm {

/// Which build of RiccatiIpm's per-stage factorisation runs: a speed choice only, the
/// factors agree to rounding (tests/mpc_qp_test.cpp measures it). Only the MPC's
/// dimensions, RiccatiIpm<12, 4>, have the AVX2 kernel; every other instantiation runs
/// the portable one whatever this says.
enum class QpKernel : std::uint8_t {
  kPortable,  ///< Baseline x86-64 code (Eigen lazy products, or fused_factorisation's kernel).
  kAuto,      ///< The AVX2+FMA kernel when the CPU has AVX2 and FMA (checked at run time), else portable.
  kAvx2,      ///< The AVX2+FMA kernel; validate() rejects it on a CPU (or build) without AVX2 and FMA.
};

/// Options of RiccatiIpm. The primal tolerances (tol_eq, tol_ineq) are absolute, in the
/// units of the states and constraints; the dual ones (tol_stat, tol_comp) are relative
/// to the QP's dual scale max(1, |q|_inf, |r|_inf, max zl), so that a QP with large
/// weights or penalties is not asked for more digits than one with small ones.
struct RiccatiIpmOptions {
  int max_iterations{40};       ///< Newton iterations before kMaxIterations, >= 1.
  double tol_stat{1e-6};        ///< Stationarity tolerance (inf-norm of the Lagrangian gradient), relative.
  double tol_eq{1e-8};          ///< Dynamics residual tolerance.
  double tol_ineq{1e-8};        ///< Inequality residual tolerance (inf-norm of c(v) - t).
  double tol_comp{1e-8};        ///< Complementarity tolerance (max_i lam_i t_i), relative.
  double mu0{1.0};              ///< Cold start: every pair starts with lam_i t_i = mu0.
  double init_slack{1.0};       ///< Cold start: inequality slacks t_i start at >= this.
  /// Fraction-to-the-boundary factor tau in (0, 1): each step goes at most this
  /// fraction of the way to the nearest bound of a slack or multiplier. With
  /// adaptive_step_fraction it is the floor of the adaptive factor.
  double step_fraction{0.995};
  /// tau_k = max(step_fraction, 1 - mu_k / scale) at iteration k, mu_k the mean
  /// complementarity of the iterate and scale the QP's dual scale (below): the steps
  /// go nearer the boundary as the iterates converge (Nocedal & Wright's tau_k -> 1,
  /// IPOPT's max(0.99, 1 - mu)), which saves the last of the few iterations an RTI
  /// step needs (3.16 -> 2.33 per step on the GP-MPC benchmark at N = 20, the same
  /// tolerances; docs/BENCHMARKS.md). false: tau = step_fraction at every iteration.
  bool adaptive_step_fraction{true};
  double regularization{1e-10}; ///< Added to the diagonal of every reduced input Hessian.
  /// Start from the primal-dual point in the solution argument (states, inputs,
  /// multipliers, slacks) instead of a cold start (zero states and inputs, multipliers
  /// centred at mu0).
  bool warm_start{false};
  /// Warm start: multipliers and slacks are lifted to at least this.
  double warm_start_floor{1e-3};
  /// Wall-time budget [s]; past it the solve stops with kTimeout. <= 0: none.
  double time_budget_s{0.0};
  /// Per-stage factorisation kernel: false (default) the Eigen lazy-product one;
  /// true the fused fixed-size kernel (detail::fusedRiccatiStage), an experiment
  /// that is still about 1.8x slower per stage (docs/BENCHMARKS.md, "Hot kernels").
  /// Both give the same factors up to rounding (tests/mpc_qp_test.cpp).
  bool fused_factorisation{false};
  /// Build of the per-stage factorisation (detail::riccatiStage12x4Avx2 for kAvx2):
  /// portable by default, so that results stay those of the baseline code; when the
  /// AVX2 kernel runs, fused_factorisation is not used.
  QpKernel kernel{QpKernel::kPortable};

  /// Ok, or kInvalidArgument naming the first invalid field (kernel kAvx2 on a CPU or
  /// build without AVX2 and FMA is one).
  Check validate() const;

  /// Tight tolerances (1e-10) and a larger iteration limit: for tests and offline use.
  static RiccatiIpmOptions precise();
};

namespace detail {
/// RiccatiIpmOptions::validate()'s rule for `kernel`, given whether the CPU has AVX2
/// and FMA (the seam that lets tests check the rule on any CPU): kAvx2 needs them.
Check checkQpKernel(QpKernel kernel, bool cpu_has_avx2_fma);
/// The kernel that runs for `kernel`: kAvx2 when it is kAuto or kAvx2 and the CPU has
/// AVX2 and FMA, else kPortable.
QpKernel resolveQpKernel(QpKernel kernel, bool cpu_has_avx2_fma);

/// Per-stage workspace of RiccatiIpm (fixed-size parts; soft rows use pre-sized
/// dynamic vectors of the stage's capacity).
template <int NX, int NU>
struct RiccatiIpmStageWork {
  using MatXX = Eigen::Matrix<double, NX, NX>;
  using MatUX = Eigen::Matrix<double, NU, NX>;
  using MatUU = Eigen::Matrix<double, NU, NU>;
  using VecX = Eigen::Matrix<double, NX, 1>;
  using VecU = Eigen::Matrix<double, NU, 1>;

  using MatXU = Eigen::Matrix<double, NX, NU>;
  // Riccati factorisation (square-root form).
  MatXX L{MatXX::Zero()};          ///< Cholesky factor of the cost-to-go Hessian P_k = L L'.
  MatXU Lxu{MatXU::Zero()};        ///< (S + B' P_{k+1} A)' Luu^-T.
  MatUU LuuInv{MatUU::Identity()}; ///< Inverse Cholesky factor of R + B' P_{k+1} B + barrier.
  VecX p{VecX::Zero()};            ///< Cost-to-go gradient of the Newton system.
  VecU y{VecU::Zero()};            ///< Luu^-1 times the reduced input gradient.
  // Residuals and Newton step.
  VecX rx{VecX::Zero()}, gq{VecX::Zero()}, rdyn{VecX::Zero()}, dx{VecX::Zero()}, dpi{VecX::Zero()};
  VecU ru{VecU::Zero()}, gr{VecU::Zero()}, du{VecU::Zero()};
  // Input bounds: masks (1 where the bound exists), finite bound values, slacks.
  VecU mlb{VecU::Zero()}, mub{VecU::Zero()}, lb{VecU::Zero()}, ub{VecU::Zero()};
  VecU t_lb{VecU::Ones()}, t_ub{VecU::Ones()}, d_lb{VecU::Zero()}, d_ub{VecU::Zero()};
  VecU rc_lb{VecU::Zero()}, rc_ub{VecU::Zero()}, rho_lb{VecU::Zero()}, rho_ub{VecU::Zero()};
  VecU dt_lb{VecU::Zero()}, dt_ub{VecU::Zero()}, dl_lb{VecU::Zero()}, dl_ub{VecU::Zero()};
  VecU cr_lb{VecU::Zero()}, cr_ub{VecU::Zero()};
  // Soft rows (capacity-sized).
  Eigen::VectorXd t_g, t_s, d_g, d_s, h, w, beta, rc_g, rc_s, r_s, rho_g, rho_s, Cdx, gamma, cdx, ds, dt_g,
      dt_s, dl_g, dl_s, cr_g, cr_s;
  int col_lo{0};  ///< First state column any soft row of this stage touches.
  int col_hi{0};  ///< One past the last.
};
}  // namespace detail

/// Caller-owned workspace of RiccatiIpm for QPs of one set of dimensions (horizon and
/// soft-row capacities). Construct once; solve() reuses it without allocating.
template <int NX, int NU>
class RiccatiIpmWorkspace {
 public:
  /// Sized for `qp` (and any QP of the same horizon and capacities).
  explicit RiccatiIpmWorkspace(const OcpQp<NX, NU>& qp);
  /// True when `qp` has the dimensions this workspace was sized for.
  bool fits(const OcpQp<NX, NU>& qp) const;

  /// Internal per-stage data (exposed for the solver only).
  std::vector<detail::RiccatiIpmStageWork<NX, NU>> stages;
};

/// Mehrotra predictor-corrector interior-point method for OcpQp with a Riccati
/// recursion for the Newton systems (see the file comment for references).
///
/// Every inequality c_i(v) >= 0 (input bounds, soft rows and their slacks) gets a
/// slack t_i and a multiplier lam_i; each iteration eliminates (t, lam), then the
/// soft slacks s (row by row: a soft row adds w_i C_i'C_i to Q), then solves the
/// remaining equality-constrained QP in (x, u) by the square-root Riccati recursion
/// (HPIPM's), with P_{k+1} = L L':
///
///     [Luu 0; Lxu L_k] = chol([R + D_u, S; S', Q + C'WC] + [B A]'L L'[B A]),
///
/// so P_k = L_k L_k' and the reduced input Hessian R + D_u + B'PB is never below R
/// (positive definite by construction, however ill-conditioned the barrier terms
/// become), then a forward substitution from the fixed x_0. The cold start is
/// HPIPM's: zero states and inputs (inputs moved inside their box), the dynamics
/// residual closing with the first full step. Cost per iteration: about
/// N (3 NX^3 + 4 NX^2 NU) flops for the factorisation plus O(N NX^2) for the two
/// solves; memory O(N NX^2).
///
/// Thread safety: solve() is const; give each thread its own workspace and solution.
template <int NX, int NU>
class RiccatiIpm {
 public:
  using Qp = OcpQp<NX, NU>;
  using Solution = OcpQpSolution<NX, NU>;
  using Workspace = RiccatiIpmWorkspace<NX, NU>;

  /// @throws std::invalid_argument with RiccatiIpmOptions::validate()'s message.
  explicit RiccatiIpm(const RiccatiIpmOptions& options = RiccatiIpmOptions{});

  const RiccatiIpmOptions& options() const { return options_; }
  /// The factorisation kernel solve() runs (kPortable or kAvx2): options().kernel
  /// resolved on this CPU, kPortable for dimensions other than <12, 4>.
  QpKernel kernel() const;
  /// Replaces the options; kInvalidArgument (nothing changed) if they are invalid.
  Check setOptions(const RiccatiIpmOptions& options);

  /// Solves `qp` into `sol` (which also holds the warm start, if enabled), using `ws`.
  /// Status: kOk (all tolerances met), kMaxIterations, kTimeout, kInfeasible (some
  /// lbu > ubu: the only way a QP with soft state constraints can be infeasible),
  /// kNumericalError (a reduced Hessian not positive definite, or a non-finite
  /// iterate), kInvalidArgument (sol or ws not sized for qp, or a non-finite x0).
  /// On every status but the last, `sol` holds the last iterate, which strictly
  /// satisfies the input bounds (the start is placed inside the box, except for a
  /// degenerate box lbu == ubu), so an early stop still gives applicable inputs; its
  /// dynamics residual is that of the start times prod(1 - alpha) over the steps taken
  /// (zero after any full step).
  /// Allocation-free.
  OcpQpResult solve(const Qp& qp, Solution* sol, Workspace* ws) const;

 private:
  RiccatiIpmOptions options_;
};

}  // namespace kinojgm

#include "kinojgm/mpc/riccati_ipm-inl.hpp"

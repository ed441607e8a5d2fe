#pragma once
/// @file
/// Mpc: the paper's multiple-shooting model predictive controller for the quadrotor,
/// solved by Gauss-Newton SQP over the Riccati interior-point QP solver, with an
/// optional learned residual in the dynamics (GP-MPC) or none (the NMPC baseline).

#include <Eigen/Core>
#include <string>
#include <type_traits>
#include <vector>

#include "kinojgm/core/result.hpp"
#include "kinojgm/core/types.hpp"
#include "kinojgm/model/quadrotor_model.hpp"
#include "kinojgm/model/quadrotor_params.hpp"
#include "kinojgm/mpc/error_state.hpp"
#include "kinojgm/mpc/mpc_options.hpp"
#include "kinojgm/mpc/mpc_reference.hpp"
#include "kinojgm/mpc/ocp_qp.hpp"
#include "kinojgm/mpc/residual.hpp"
#include "kinojgm/mpc/riccati_ipm.hpp"

namespace kinojgm {

/// What one MPC call returns. Owned by the Mpc and overwritten by its next call; its
/// buffers are sized once, so returning it never allocates.
struct MpcSolution {
  /// kOk; kMaxIterations (QP or SQP iteration limit: the plan is the last iterate,
  /// applicable); kTimeout (time budget: likewise); kNotConverged (SQP line search
  /// failed: the last accepted iterate); kNumericalError, kInfeasible (the QP failed:
  /// the plan is the fallback); kInvalidArgument (bad input: the fallback).
  Status status{Status::kNotConverged};
  std::string message;  ///< Empty on kOk.
  /// True when the plan is the previous plan shifted by one interval (returned after
  /// a failure or bad input, so the caller always has a usable command).
  bool fallback{false};
  Eigen::Vector4d u0{Eigen::Vector4d::Zero()};  ///< The command to apply now: u[0] [N].
  std::vector<Eigen::Matrix<double, 13, 1>> x;  ///< Planned states x_0..x_N.
  std::vector<Eigen::Vector4d> u;               ///< Planned rotor thrusts u_0..u_{N-1} [N].
  int sqp_iterations{0};  ///< SQP iterations (1 for a real-time iteration).
  int qp_iterations{0};   ///< Interior-point iterations, summed over the SQP iterations.
  /// KKT residuals: of the NLP for solve(), of the (last) QP for a real-time iteration.
  double res_stat{0.0};
  double res_eq{0.0};    ///< Dynamics: largest shooting gap of the NLP (solve) or QP residual (RTI).
  double res_ineq{0.0};  ///< Inequality residual.
  double res_comp{0.0};  ///< Complementarity.
  double cost{0.0};      ///< NLP objective of the plan, soft-constraint penalties included.
  /// Soft-constraint violation of the plan: sum over stages and rows of
  /// max(0, g_i(x_k)) (polytope rows in m, speed rows in m/s, the tilt rows
  /// dimensionless, see MpcOptions::max_tilt); zero when every corridor, speed and
  /// tilt constraint holds.
  double slack_sum{0.0};
  double slack_max{0.0};  ///< Largest single violation.
  double preparation_time_s{0.0};  ///< Linearisation (preparation phase) [s].
  double feedback_time_s{0.0};     ///< QP solve and update (feedback phase) [s].
  double time_s{0.0};              ///< Whole call [s].
  /// True for kOk.
  explicit operator bool() const { return status == Status::kOk; }
};

/// Multiple-shooting MPC of the quadrotor: the KinoJGM paper's GP-augmented trajectory
/// optimisation and tracking (its GP-MPC, after Torrente et al. 2021, "Data-driven MPC
/// for quadrotors"), templated on the residual model: Mpc<> (NoResidual) is the nominal
/// NMPC baseline of Wu et al. 2021, Mpc<ResidualModel> (gp/residual_model.hpp) the
/// GP-MPC.
///
/// Optimal control problem, horizon N, interval T_s, e_f held over the horizon:
///
///     min  sum_{k<N} 1/2 |r(x_k) |^2_W + 1/2 w_u |u_k - u_hover|^2 + 1/2 |r(x_N)|^2_{W_N}
///          + sum_{k>=1, i} (rho_1 s_ki + 1/2 rho_2 s_ki^2)
///     s.t. x_0 = x_hat,  x_{k+1} = f_RK(x_k, u_k, e_f) + B_d mu(x_k),
///          T_min <= u_k <= T_max,
///          A_k p_k - b_k <= s_k,  |v_k| - v_max <= s_k,
///          +-b_a(q_k) - tan(tilt_max / 2) (1 + b_z(q_k)) <= s_k (a = x, y),  s_k >= 0,
///
/// with the error r = [p - p_r, v - v_r, 2 sgn(w_e) vec(q_r^-1 (x) q), w - w_r] (a
/// quaternion error vector, never a difference of quaternions) and the penalties
/// exact (L1) plus a small quadratic term, so the QP is always feasible and the slacks
/// are reported (MpcSolution::slack_sum).
///
/// Solution method: Gauss-Newton SQP in the 12-dimensional error state (see
/// error_state.hpp for why), each QP solved by RiccatiIpm in O(N). The linearisation
/// is exact: model/'s analytic RK4 Jacobians, the residual's Jacobian, and the
/// derivatives of the manifold operations (x (+) dx, the gap F (-) x_{k+1}). The QP
/// Hessian is the Gauss-Newton one, J'WJ, plus the (convex) curvature of the speed
/// rows weighted by their last multipliers; the dynamics' second derivatives are
/// left out, so the full SQP converges linearly (3 iterations near the reference,
/// tens when the multipliers are large, e.g. a start far off the path).
/// Without a previous plan (first call, reset(), or a non-finite iterate) the iterate
/// starts at the reference states with hover thrust.
/// - Real-time iteration (step(), or preparation() then feedback()): one QP per control
///   step (Diehl et al. 2005). preparation() linearises at the shifted previous plan
///   before the state is known; feedback() solves the QP for the measured state and
///   applies the full step. The interior-point QP depends on x_hat through every
///   iteration, so the feedback phase is the QP solve.
/// - Full SQP (solve()): iterates to the NLP's KKT tolerances with a backtracking
///   line search on the L1 merit function cost + nu sum_k |gap_k|_1 (nu above the
///   largest dynamics multiplier).
///
/// Every call (step(), feedback(), solve()) is one control period: afterwards the
/// iterate is shifted by one interval (x_k <- x_{k+1}, u_k <- u_{k+1}, the last state
/// simulated with the last input), which warm-starts the next call. After a failure
/// the returned plan is that shifted previous plan (MpcSolution::fallback), the QP's
/// warm start is discarded, a non-finite iterate is re-initialised from the
/// reference, and the next call starts clean.
///
/// Cost per real-time iteration: N RK4 steps with Jacobians (+ N residual
/// evaluations) and one QP; no heap allocation after construction (if the Residual's
/// mean() does not allocate). Not thread-safe; one Mpc per controller. Measured
/// (docs/BENCHMARKS.md): 0.17 ms (NMPC) and 0.15 ms (GP-MPC) per step at N = 20 with a
/// 12-face polytope per stage, linear in N.
///
/// Closed loop on sim/Plant at 20 Hz with the defaults (tests/mpc_test.cpp): hover
/// under a 2 m/s^2 wind given as e_f holds within 1 cm; the 3 m/s lemniscate is
/// tracked with RMSE 0.062 m (stated bound 0.10 m) by the NMPC on the drag-afflicted
/// plant and 0.0073 m by the GP-MPC; with a corridor the path leaves by 0.6 m, the true
/// plant stays within 0.10 m of the polytopes (0.08 m measured; the margin comes from
/// the plant's 30 ms motor lag, which the model lacks: without it, 0.1 mm).
///
/// @tparam Residual residual policy (see residual.hpp); NoResidual compiles it out.
template <class Residual = NoResidual>
class Mpc {
 public:
  using Model = QuadrotorModel<double>;
  using State = Model::State;  ///< x = [p, v, q (w, x, y, z), w] (13).
  using Input = Model::Input;  ///< Four rotor thrusts [N].
  using Qp = OcpQp<12, 4>;
  using QpSolution = OcpQpSolution<12, 4>;
  /// Position polytope rows, one face a_i' p <= b_i per row.
  using FaceMatrix = Eigen::Matrix<double, Eigen::Dynamic, 3>;
  /// True when the prediction model includes a residual.
  static constexpr bool kHasResidual = !std::is_same_v<Residual, NoResidual>;

  /// Allocates every buffer for options.horizon and options.max_polytope_faces.
  /// @throws std::invalid_argument with MpcOptions::validate()'s or
  /// QuadrotorParams::validate()'s message.
  explicit Mpc(const MpcOptions& options = MpcOptions{}, const QuadrotorParams& params = QuadrotorParams{},
               Residual residual = Residual{});

  const MpcOptions& options() const { return options_; }
  /// Replaces the options at run time (weights, penalties, tolerances, budgets).
  /// kInvalidArgument, nothing changed, if they are invalid or change the horizon,
  /// dt or max_polytope_faces (those size the buffers: construct a new Mpc).
  Check setOptions(const MpcOptions& options);
  const Model& model() const { return model_; }
  const Residual& residual() const { return residual_; }
  /// Mutable access, e.g. to refit a learned residual between calls.
  Residual& residual() { return residual_; }
  int horizon() const { return N_; }

  /// Sets the time-indexed reference, reference[k] for stage k = 0..N (N + 1
  /// points; reference[k] is the target at t + k T_s). kInvalidArgument (nothing
  /// changed) for a wrong length, non-finite entries or a zero quaternion.
  /// Allocation-free.
  Check setReference(const std::vector<MpcReferencePoint>& reference);
  /// Sets the position polytope A p <= b of stage k in 1..N (rows of A are face
  /// normals, any scaling). It stays until replaced or cleared. kInvalidArgument
  /// (nothing changed) for k outside 1..N, more rows than max_polytope_faces,
  /// mismatched sizes or non-finite entries. Allocation-free.
  Check setPolytope(int k, const Eigen::Ref<const FaceMatrix>& A, const Eigen::Ref<const Eigen::VectorXd>& b);
  /// Removes the polytope of every stage.
  void clearPolytopes();

  /// Real-time iteration, preparation phase: linearises the OCP at the current
  /// (shifted) iterate with external force e_f [N] (world frame). kInvalidArgument for
  /// a non-finite e_f or no reference; kNumericalError if the linearisation is not
  /// finite.
  Check preparation(const Vec3& e_f);
  /// Real-time iteration, feedback phase: solves the prepared QP for the measured
  /// state x0, applies the step, returns the plan, shifts the iterate.
  const MpcSolution& feedback(const State& x0);
  /// One real-time iteration with x0 known up front: linearises with x_0 = x0 (so the
  /// first stage is linearised at the true state), then feedback(x0).
  const MpcSolution& step(const State& x0, const Vec3& e_f);
  /// Full SQP from x0 to the NLP's KKT tolerances (MpcOptions::sqp_*), then shifts.
  const MpcSolution& solve(const State& x0, const Vec3& e_f);
  /// Forgets the warm start: the next call initialises from the reference.
  void reset();

  /// The last solution (also returned by the calls above).
  const MpcSolution& solution() const { return sol_; }
  /// The last QP, in error-state coordinates (for diagnostics and tests): for solve()
  /// its data are the linearisation at the returned plan.
  const Qp& qp() const { return qp_; }
  /// The last QP's primal-dual solution; after solve() its multipliers are the NLP's
  /// (pi: dynamics, lam_lbu / lam_ubu: input bounds, lam_g / lam_s: soft rows).
  const QpSolution& qpSolution() const { return qp_sol_; }
  /// The NLP objective (cost plus soft penalties) of a plan x_0..x_N, u_0..u_{N-1}
  /// against the current reference and polytopes. kInvalidArgument when no
  /// reference is set, x does not hold N + 1 states or u N inputs, or an entry is
  /// NaN or infinite.
  Result<double> cost(const std::vector<State>& x, const std::vector<Input>& u) const;

 private:
  static const MpcOptions& validated(const MpcOptions& o);
  // cost() without its checks (the solver's own plans have the right sizes).
  double objective(const std::vector<State>& x, const std::vector<Input>& u) const;
  void initialiseFromReference();
  bool linearise(const Vec3& e_f);
  void stageCost(int k, const State& x, typename Qp::Stage* st) const;
  double stateCost(int k, const State& x) const;
  double softPenalty(int k, const State& x, double* sum, double* max) const;
  void softRows(int k, const State& x, typename Qp::Stage* st) const;
  State predict(const State& x, const Input& u) const;
  bool applyStep(double alpha, std::vector<State>* X, std::vector<Input>* U) const;
  double merit(const std::vector<State>& X, const std::vector<Input>& U, double nu) const;
  double qpObjective() const;
  double nlpResiduals(MpcSolution* s) const;
  void storeMultipliers();
  void writeSolution(Status status, const char* message, bool fallback);
  void shift();
  bool checkState(const State& x0, State* normalised) const;
  const MpcSolution& fail(Status status, const char* message);

  MpcOptions options_;
  Model model_;
  Residual residual_;
  int N_;
  Input u_hover_;
  Qp qp_;
  QpSolution qp_sol_;
  RiccatiIpmWorkspace<12, 4> qp_ws_;
  RiccatiIpm<12, 4> ipm_;
  std::vector<State> X_, X_trial_;
  std::vector<Input> U_, U_trial_;
  std::vector<State> ref_;  ///< Reference as full states (unit quaternions).
  std::vector<FaceMatrix> poly_A_;
  std::vector<Eigen::VectorXd> poly_b_;
  std::vector<int> poly_n_;
  std::vector<double> lam_speed_;  ///< Speed-row multipliers of the last QP (its Hessian term).
  Vec3 e_f_{Vec3::Zero()};
  double nu_{0.0};
  bool has_reference_{false};
  bool initialised_{false};
  bool prepared_{false};
  bool qp_warm_{false};
  bool reinit_pending_{false};  ///< A failure left the iterate unusable: start over next call.
  MpcSolution sol_;
};

}  // namespace kinojgm

#include "kinojgm/mpc/mpc-inl.hpp"

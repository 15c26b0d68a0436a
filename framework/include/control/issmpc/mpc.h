#pragma once
// Model predictive control on a recurrent model of any class (issmpc/model.h; the paper's Section "Model
// Predictive Control design" for the LSTM, docs/paper-notes.md#mpc-prediction-indices to
// docs/paper-notes.md#mpc-paper-test; other classes: docs/models.md#control) and the `mpc_solver`
// plugin category. Everything here is in the model's normalised
// units (u, y ∈ [−1, 1] over the admissible range); the closed loop converts.
//
//   min_U J(U) = Σ_{i=0}^{N−1} ( ‖χ(k+i) − χ̄‖²_Q + ‖u(k+i) − ū‖²_R ) + ‖Δ(k+N)‖²_P     eq. (mpc:costfunction)
//   s.t. u_min ≤ u(k+i) ≤ u_max,  χ(k+i+1) = f(χ(k+i), u(k+i)),  χ(k) = χ̂(k)            eq. (mpc:fist_mpc),
//   docs/paper-notes.md#mpc-prediction-indices
//
// with Δ = [‖x − x̄‖, ‖ξ − ξ̄‖]ᵀ (eq. delta_X). Single shooting: the decision variable is
// U = [u(k); …; u(k+N−1)] (N·n_u). For the LSTM, P is diagonal (the lstm class library), so
// ‖Δ‖²_P = p₁‖x − x̄‖² + p₂‖ξ − ξ̄‖²: the 2-norms of Δ, not differentiable at 0 (docs/paper-notes.md#delta-nonsmooth),
// only ever appear squared, and the whole cost is a smooth sum of squares. In general the terminal cost is ‖χ(k+N) −
// χ̄‖²_{P_χ} with P_χ on the model's state (TerminalWeight::P_chi; the paper's P is P_χ = diag(p₁ I, p₂ I)); the class
// supplies its own or the framework's default is used (ComputeModelTerminalWeight, docs/models.md#terminal-ingredient).
//
// Shaped as the seam of docs/architecture.md: MpcSolver::Solve is the non-virtual entry that validates, times and calls
// the plugin's private DoSolve; results carry a status enum and a message.
#include <memory>
#include <string>

#include <Eigen/Core>

#include "issmpc/model.h"
#include "issmpc/plugin.h"

namespace issmpc {

/// Tuning of the MPC (scenario section `mpc`).
struct MpcSettings {
  int horizon_steps = 10;  ///< N ≥ 1 (paper: 10)
  Eigen::MatrixXd Q;       ///< state_dim × state_dim (the LSTM: 2n_x), symmetric positive definite; empty = I (paper)
  Eigen::MatrixXd R;       ///< n_u × n_u, symmetric positive definite; empty = 5·I (paper, R = 5)
  Eigen::VectorXd u_min;  ///< normalised input bounds within [−1, 1], u_min < u_max; empty = −1 (eq. model:bound_u)
  Eigen::VectorXd u_max;  ///< empty = +1
  /// Bounds on the predicted outputs y(k+i) + d̂, i = 1..N (normalised, n_y entries each; −∞ / +∞ or
  /// empty: none): hard inequality constraints of the NLP (MpcNlp::Constraints), which only solvers
  /// with general constraints take (MpcSolver::CheckConstraintSupport).
  Eigen::VectorXd y_min, y_max;
  static constexpr double kDefaultStateWeight = 1.0;  ///< empty Q = this · I (paper: Q = I; mpc.q_diagonal)
  static constexpr double kDefaultInputWeight = 5.0;  ///< empty R = this · I (paper: R = 5; mpc.r_diagonal)
  /// Fills the empty fields with the defaults for `model`; returns "" when valid, else what is wrong
  /// and what is allowed.
  std::string Complete(const RecurrentModel& model);
};

/// An equilibrium (ū, χ̄, ȳ) of the model: χ̄ = f(χ̄, ū), ȳ = g(χ̄) (normalised; the LSTM:
/// ȳ = C ξ̄ + b_y).
struct ModelEquilibrium {
  Eigen::VectorXd u, chi, y;
};

/// The steady state χ̄ of the model under a constant input, or why it was not found.
struct SteadyStateResult {
  enum class Status { kConverged, kNotConverged };
  Status status = Status::kNotConverged;
  Eigen::VectorXd chi;  ///< χ̄ (when converged; else the last iterate)
  std::string message;  ///< when not converged: the residual after max_iterations
  bool ok() const { return status == Status::kConverged; }
};

/// The steady state χ̄ of the model under the constant input u (fixed-point iteration from χ = 0,
/// polished by Newton steps; for a δISS model the map is a contraction — Thm 2 for the LSTM,
/// docs/models.md for the GRU — so it converges from any start). Not converging to 1e-12 in
/// `max_iterations` is a status; a wrong-sized or non-finite u, an empty model or max_iterations < 1
/// is a misuse (std::invalid_argument).
SteadyStateResult SolveSteadyState(const RecurrentModel& model, const Eigen::VectorXd& u, int max_iterations = 100000);
/// SolveSteadyState's χ̄; throws std::runtime_error (its message) when it did not converge.
Eigen::VectorXd SteadyState(const RecurrentModel& model, const Eigen::VectorXd& u, int max_iterations = 100000);

/// An equilibrium for a set-point, or why there is none with ū in the bounds.
struct EquilibriumResult {
  enum class Status { kFound, kUnreachable, kNoSteadyState };
  Status status = Status::kUnreachable;
  ModelEquilibrium equilibrium;  ///< when found
  std::string message;           ///< when not: the reachable output range (normalised), or the steady state's residual
  bool ok() const { return status == Status::kFound; }
};

/// (ū, χ̄) for the set-point ȳ with ū within [u_min, u_max] (paper, Section "Control": u(k) = ū,
/// χ(k+1) = χ(k) = χ̄, y(k) = ȳ). Requires n_u = n_y, a finite ȳ of n_y entries and u_min < u_max of
/// n_u entries each (else std::invalid_argument). A ȳ out of reach is a status whose message names
/// the reachable output range (normalised).
EquilibriumResult FindEquilibrium(const RecurrentModel& model, const Eigen::VectorXd& y_bar,
                                  const Eigen::VectorXd& u_min, const Eigen::VectorXd& u_max);

/// FindEquilibrium's equilibrium; throws std::runtime_error (its message) when there is none.
ModelEquilibrium ComputeEquilibrium(const RecurrentModel& model, const Eigen::VectorXd& y_bar,
                                    const Eigen::VectorXd& u_min, const Eigen::VectorXd& u_max);

/// The terminal weight of `model`'s MPC for the state weight Q at the target: the class's own
/// (RecurrentModel::ControlTerminalWeight; the LSTM: the paper's P, target-independent) or, when it
/// supplies none, the default of docs/models.md#terminal-ingredient: P_χ solving the discrete
/// Lyapunov equation AᵀP_χA − P_χ + (1 + 10⁻⁶) q I = 0 for the linearisation A = ∂f/∂χ at (χ̄, ū)
/// when A is Schur (ρ(A) < 1: a local terminal cost, `kind` "lyapunov_linearization"); when it is
/// not, P_χ = Q (`kind` "state_weight", no terminal guarantee, the description says so). Throws
/// what the class's hook throws (InputError: e.g. an LSTM that is not δISS), std::invalid_argument
/// for a Q or target of the wrong size.
/// With target = null: the class's own, or (none supplied) P_χ = Q marked depends_on_target, to be
/// computed again once there is a target.
TerminalWeight ComputeModelTerminalWeight(const RecurrentModel& model, const Eigen::MatrixXd& Q,
                                          const ModelEquilibrium* target);

/// A bound-constrained NLP in sum-of-squares form, the interface every `mpc_solver` plugin solves:
///   min_z f(z) = ‖r(z)‖² + constant_cost(),  lower ≤ z ≤ upper.
/// Not thread-safe (implementations keep preallocated work arrays); one instance per controller.
class MpcNlp {
 public:
  virtual ~MpcNlp() = default;
  virtual int num_variables() const = 0;
  virtual int num_residuals() const = 0;
  virtual const Eigen::VectorXd& lower() const = 0;
  virtual const Eigen::VectorXd& upper() const = 0;
  /// The part of f that does not depend on z.
  virtual double constant_cost() const { return 0.0; }
  /// f(z) and, if `gradient` is not null, ∇f(z) (size num_variables()), exact.
  virtual double Cost(const double* z, double* gradient) = 0;
  /// r(z) (size num_residuals()) and, if `jacobian_row_major` is not null, ∂r/∂z
  /// (num_residuals() × num_variables(), row-major), exact.
  virtual void Residuals(const double* z, double* residuals, double* jacobian_row_major) = 0;
  /// The exact Hessian ∇²f(z) (num_variables()², row-major, symmetric). Only when
  /// has_exact_hessian(); otherwise it throws std::logic_error.
  virtual void Hessian(const double* z, double* hessian_row_major) = 0;
  /// false: the problem offers the Gauss–Newton Hessian only (e.g. an MPC over a model class without
  /// a second-order kernel, issmpc/model.h); every solver plugin then uses GaussNewtonHessian (or a
  /// quasi-Newton approximation) and says so in its message; an explicit request for the exact
  /// Hessian is refused by the plugin's option validation (InputError).
  virtual bool has_exact_hessian() const { return true; }
  /// The Gauss–Newton Hessian 2 JᵀJ (num_variables()², row-major): positive semidefinite.
  virtual void GaussNewtonHessian(const double* z, double* hessian_row_major);
  /// General inequality constraints c(z) ≤ 0 besides the bounds (e.g. output bounds); 0: none.
  virtual int num_constraints() const { return 0; }
  /// c(z) (size num_constraints()) and, if `jacobian_row_major` is not null, ∂c/∂z
  /// (num_constraints() × num_variables(), row-major), exact. Never called when there are none.
  virtual void Constraints(const double* /*z*/, double* /*c*/, double* /*jacobian_row_major*/) {}
};

/// The MPC problem of eqs. (mpc:fist_mpc)–(mpc:costfunction), single shooting over U.
/// Residuals: r = [L_Rᵀ(u(k+i) − ū), i = 0..N−1;  L_Qᵀ(χ(k+i) − χ̄), i = 1..N−1;
/// √p₁ (x(k+N) − x̄); √p₂ (ξ(k+N) − ξ̄)] with Q = L_Q L_Qᵀ, R = L_R L_Rᵀ (Cholesky); the i = 0 state
/// term is constant_cost(). Until SetTarget / SetInitialState the target and χ(k) are zero.
/// Gradient by the adjoint (backward) recursion through the horizon; Jacobian by forward
/// sensitivities; exact Hessian by forward-over-adjoint (directional second derivatives) when the
/// model class's horizon kernel has them (ModelHorizonKernel::has_second_order), else Gauss–Newton
/// only. The terminal residual is L_Pᵀ(χ(k+N) − χ̄) with P_χ = L_P L_Pᵀ (√p per entry for a diagonal
/// P_χ: the paper's √p₁ (x(k+N) − x̄), √p₂ (ξ(k+N) − ξ̄)).
/// All work arrays are allocated in the constructor: the per-step calls do not allocate.
class MpcProblem final : public MpcNlp {
 public:
  /// Throws InputError when the settings are invalid for the model (see MpcSettings::Complete),
  /// std::invalid_argument when the terminal weight P_chi is not a symmetric positive definite
  /// state_dim × state_dim matrix (a diagonal one, as the paper's, takes a faster path). The model is
  /// copied (Clone).
  MpcProblem(const RecurrentModel& model, MpcSettings settings, const TerminalWeight& terminal);
  ~MpcProblem() override;
  MpcProblem(const MpcProblem&) = delete;
  MpcProblem& operator=(const MpcProblem&) = delete;

  const RecurrentModel& model() const;
  const TerminalWeight& terminal_weight() const;
  /// Replaces the terminal weight (the same checks as the constructor; no allocation when the form
  /// is unchanged).
  void SetTerminalWeight(const TerminalWeight& terminal);
  const MpcSettings& settings() const;
  int horizon_steps() const;
  /// The equilibrium to steer to (sizes n_u, state_dim, n_y).
  void SetTarget(const ModelEquilibrium& target);
  /// χ(k) = χ̂(k) (size state_dim).
  void SetInitialState(const Eigen::VectorXd& chi0);
  /// d̂ added to the predicted outputs in the output constraints (n_y; zero until set).
  void SetOutputOffset(const Eigen::VectorXd& d_hat);
  const Eigen::VectorXd& initial_state() const;
  /// The predicted states χ(k), …, χ(k+N) for U: a state_dim × (N+1) matrix (resized if needed).
  void Predict(const double* z, Eigen::MatrixXd* chi) const;

  int num_variables() const override;
  int num_residuals() const override;
  const Eigen::VectorXd& lower() const override;
  const Eigen::VectorXd& upper() const override;
  double constant_cost() const override;
  double Cost(const double* z, double* gradient) override;
  void Residuals(const double* z, double* residuals, double* jacobian_row_major) override;
  void Hessian(const double* z, double* hessian_row_major) override;
  bool has_exact_hessian() const override;
  /// One row per finite bound of settings().y_max / y_min and stage i = 1..N, in stage order:
  /// y_j(k+i) + d̂_j − y_max,j and y_min,j − y_j(k+i) − d̂_j; the Jacobian ±C_χ,j ∂χ(k+i)/∂U by the
  /// forward sensitivities.
  int num_constraints() const override;
  void Constraints(const double* z, double* c, double* jacobian_row_major) override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Common budget of one solve (scenario section `mpc`), mapped by each plugin onto its own tests.
/// One solve's budget (scenario keys mpc.max_iterations, mpc.max_solve_time_s, mpc.tolerance, whose
/// defaults are these).
struct MpcSolverBudget {
  int max_iterations = 200;  ///< solver iterations, ≥ 1
  double max_time_s = 2.0;   ///< wall-clock limit of one solve, > 0
  double tolerance = 1e-8;   ///< convergence tolerance, > 0 (Ipopt: tol; NLopt: ftol_rel and xtol_rel; Ceres: function
                             ///< and gradient tolerance)
  /// Checked by MpcSolver::Solve, not handed to the plugin: a point the solver calls solved or
  /// acceptable must have a projected-gradient residual ‖Π(z − ∇f(z)) − z‖∞ ≤ optimality_tolerance
  /// (ProjectedGradientResidual), else the solve is kNumericalFailure, a recorded event, and the
  /// controller falls back. Costs one gradient evaluation per solve; off by default.
  bool check_optimality = false;
  /// > 0, in units of ∇f (the MPC cost of eq. mpc:costfunction on normalised inputs). The default
  /// passes every in-tree solver's converged points on the paper's loop, NLopt's included, whose
  /// relative-tolerance stop leaves residuals above 1e-3 (docs/paper-notes.md#optimality-check).
  double optimality_tolerance = 1e-2;
  std::string Validate() const;  ///< "" when valid
};

/// ‖Π(z − g) − z‖∞ with Π the projection onto [lower, upper] and g = ∇f(z): zero exactly at a
/// first-order (KKT) point of the box-constrained problem min f(z), lower ≤ z ≤ upper.
/// NaN when an entry is not finite.
double ProjectedGradientResidual(const Eigen::Ref<const Eigen::VectorXd>& z,
                                 const Eigen::Ref<const Eigen::VectorXd>& gradient,
                                 const Eigen::Ref<const Eigen::VectorXd>& lower,
                                 const Eigen::Ref<const Eigen::VectorXd>& upper);

enum class MpcSolveStatus {
  kSolved,            ///< the solver's convergence test passed at `tolerance`
  kAcceptable,        ///< converged to a looser, solver-specific tolerance (e.g. Ipopt's acceptable level)
  kIterationLimit,    ///< max_iterations reached
  kTimeLimit,         ///< max_time_s reached
  kNumericalFailure,  ///< the solver stopped on a numerical problem (non-finite values, line-search failure, …)
  kInvalidInput,      ///< wrong sizes or non-finite start (found by Solve before the plugin runs)
  kFailed,            ///< any other failure (the message says which)
};
const char* ToString(MpcSolveStatus status);

struct MpcSolveResult {
  MpcSolveStatus status = MpcSolveStatus::kFailed;
  std::string message;
  Eigen::VectorXd z;     ///< the solver's final point (within the bounds), size num_variables()
  double objective = 0;  ///< f(z), re-evaluated by Solve() from the NLP (not the solver's own number)
  int iterations = 0;
  int cost_evaluations = 0;  ///< calls of MpcNlp::Cost/Residuals made by the solver (counted by Solve())
  double solve_time_s = 0;   ///< wall time of DoSolve
  /// The point may be applied: kSolved or kAcceptable, and finite.
  bool usable() const { return status == MpcSolveStatus::kSolved || status == MpcSolveStatus::kAcceptable; }
};

class MpcSolver : public PluginObject {
 public:
  static constexpr PluginCategory kCategory = PluginCategory::kMpcSolver;
  /// Solves `nlp` from the warm start `z0` (size num_variables(), finite; projected onto the
  /// bounds). Validates the inputs (kInvalidInput with a message otherwise, DoSolve not called),
  /// times DoSolve, counts evaluations, checks that the final point is finite and within the bounds
  /// (kNumericalFailure otherwise) and re-evaluates its objective; a solve that took longer than
  /// budget.max_time_s is kTimeLimit (too late for its sample) whatever the plugin reported. A
  /// problem without an exact Hessian that the plugin cannot take (CheckHessianSupport) is
  /// kInvalidInput. A plugin
  /// that returns without a message breaks the seam's contract: kFailed, saying so. With
  /// budget.check_optimality a usable point must pass the projected-gradient test.
  /// Never throws for a solver failure.
  void Solve(MpcNlp& nlp, const Eigen::VectorXd& z0, const MpcSolverBudget& budget, MpcSolveResult* result);
  /// "" when the plugin, as configured, solves problems with (true) or without (false) an exact
  /// Hessian (MpcNlp::has_exact_hessian); else why not, e.g. "hessian: exact" was asked for a
  /// Gauss–Newton-only problem. Cheap: the control stage asks it at validation, and Solve refuses
  /// such a problem with kInvalidInput and this message. The default takes both.
  std::string CheckHessianSupport(bool has_exact_hessian) const;
  /// "" when the plugin, as configured, takes `num_constraints` general inequality constraints
  /// (MpcNlp::Constraints) besides the bounds; else why not. The default takes none (a bound-only
  /// solver); Solve refuses such a problem with kInvalidInput and this message.
  std::string CheckConstraintSupport(int num_constraints) const;

 private:
  virtual std::string DoCheckHessianSupport(bool /*has_exact_hessian*/) const { return ""; }
  /// CheckConstraintSupport's answer for num_constraints > 0; the default refuses.
  virtual std::string DoCheckConstraintSupport(int num_constraints) const;
  /// On entry result->z = the projected z0; on return result->z is the solver's final point and
  /// status, message, iterations are set. May throw std::exception: Solve() turns it into kFailed.
  virtual void DoSolve(MpcNlp& nlp, const MpcSolverBudget& budget, MpcSolveResult* result) = 0;
};

/// What one receding-horizon step did.
struct MpcStepRecord {
  Eigen::VectorXd u;  ///< the input applied at this step (normalised)
  MpcSolveStatus status = MpcSolveStatus::kFailed;
  bool fallback = false;  ///< the solve was not usable: u is the shifted previous plan's move (or ū)
  int iterations = 0;
  double objective = 0;  ///< f of the plan applied: the solver's point, or the shifted plan on fallback
  double solve_time_s = 0;
  std::string message;  ///< the solver's message when the solve was not usable
};

/// The receding-horizon controller of eq. (mpc:receiding) with warm start from the shifted previous
/// solution and a fallback that never aborts: when a solve is not usable, the controller applies
/// the next move of the previous plan (or ū when there is none) and records the event.
class MpcController {
 public:
  /// Throws InputError when the settings are invalid or the class's terminal weight is refused (an
  /// LSTM that is not δISS), std::invalid_argument when `solver` is null or `budget` is invalid.
  /// The terminal weight is ComputeModelTerminalWeight's: the class's own, or the default computed
  /// again at every set-point. The model is copied.
  MpcController(const RecurrentModel& model, MpcSettings settings, MpcSolver* solver, MpcSolverBudget budget);
  ~MpcController();
  MpcController(const MpcController&) = delete;
  MpcController& operator=(const MpcController&) = delete;

  const TerminalWeight& terminal_weight() const;
  const MpcProblem& problem() const;
  /// Computes and sets the equilibrium for ȳ (normalised; with output bounds, ȳ projected into them);
  /// throws std::runtime_error naming the reachable range when there is none (ComputeEquilibrium).
  /// The current plan is kept as the warm start.
  const ModelEquilibrium& SetSetpoint(const Eigen::VectorXd& y_bar);
  const ModelEquilibrium& equilibrium() const;
  /// Offset-free MPC (docs/paper-notes.md#offset-free): the target becomes the equilibrium whose
  /// output is ȳ − d̂, for the set-point ȳ of the last SetSetpoint and the output-disturbance estimate
  /// d̂ (normalised, n_y finite entries; std::invalid_argument otherwise), continued from the current
  /// target by a Newton step or two on ū (no allocation after the first call). kFound: reached.
  /// kUnreachable: ȳ − d̂ is out of reach with ū in the bounds, and the target is the nearest
  /// reachable equilibrium (ū at a bound). kNoSteadyState: a steady state did not converge or the
  /// continuation stalled, and the target is kept. The terminal weight stays the one computed at the
  /// set-point's target. `message` (may be null; formatting it allocates) says why when not kFound.
  EquilibriumResult::Status SetOutputDisturbance(const Eigen::VectorXd& d_hat, std::string* message = nullptr);
  /// Why the last SetOutputDisturbance did not reach its target ("" when it did, or none was made).
  std::string TargetMessage() const;
  /// One step from χ̂(k): solve, apply the first move (eq. mpc:receiding). Allocation-free after the
  /// first call apart from what the solver plugin allocates.
  void Step(const Eigen::VectorXd& chi_hat, MpcStepRecord* record);
  /// The current plan U(k|k) (N·n_u; empty before the first Step).
  const Eigen::VectorXd& plan() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace issmpc

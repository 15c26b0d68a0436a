// The `mpc_solver` seam (mpc.h): MpcSolver::Solve, the budget check, the status names and the
// Gauss–Newton Hessian every MpcNlp gets for free. Shaped like Drake's SolverInterface (docs/architecture.md, "The
// seam"): the non-virtual entry validates, projects the warm start, counts and times, and turns every solver outcome
// into a status value; plugins implement only DoSolve.
#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "issmpc/mpc.h"
#include "issmpc/text.h"

namespace issmpc {

namespace {

/// Forwards every call to the wrapped NLP and counts the evaluations of f or r made by the solver
/// (MpcSolveResult::cost_evaluations: Cost, Residuals and GaussNewtonHessian calls; exact Hessians
/// are not counted). Lives on Solve()'s stack: no allocation.
class CountingNlp final : public MpcNlp {
 public:
  explicit CountingNlp(MpcNlp& inner) : inner_(inner) {}
  int evaluations() const { return evaluations_; }

  int num_variables() const override { return inner_.num_variables(); }
  int num_residuals() const override { return inner_.num_residuals(); }
  const Eigen::VectorXd& lower() const override { return inner_.lower(); }
  const Eigen::VectorXd& upper() const override { return inner_.upper(); }
  double constant_cost() const override { return inner_.constant_cost(); }
  double Cost(const double* z, double* gradient) override {
    ++evaluations_;
    return inner_.Cost(z, gradient);
  }
  void Residuals(const double* z, double* residuals, double* jacobian_row_major) override {
    ++evaluations_;
    inner_.Residuals(z, residuals, jacobian_row_major);
  }
  void Hessian(const double* z, double* hessian_row_major) override { inner_.Hessian(z, hessian_row_major); }
  bool has_exact_hessian() const override { return inner_.has_exact_hessian(); }
  // Forwarded (not the base's 2JᵀJ on this wrapper) so that an NLP's own override is used; it
  // counts as one residual evaluation, which is what the base implementation makes.
  void GaussNewtonHessian(const double* z, double* hessian_row_major) override {
    ++evaluations_;
    inner_.GaussNewtonHessian(z, hessian_row_major);
  }
  int num_constraints() const override { return inner_.num_constraints(); }
  void Constraints(const double* z, double* c, double* jacobian_row_major) override {
    inner_.Constraints(z, c, jacobian_row_major);
  }

 private:
  MpcNlp& inner_;
  int evaluations_ = 0;
};

/// Relative slack within which a final point outside the bounds is taken as rounding and projected
/// silently: 1e-9·(1 + |bound|).
double BoundSlack(double bound) { return 1e-9 * (1.0 + std::abs(bound)); }

void ResetResult(MpcSolveResult* result) {
  result->status = MpcSolveStatus::kFailed;
  result->message.clear();  // keeps its capacity
  result->objective = 0;
  result->iterations = 0;
  result->cost_evaluations = 0;
  result->solve_time_s = 0;
}

void Invalid(MpcSolveResult* result, std::string message) {
  result->status = MpcSolveStatus::kInvalidInput;
  result->message = std::move(message);
  result->z.resize(0);  // there is no point to report
}

/// "" when the NLP's sizes and bounds are usable, else what is wrong.
std::string CheckNlp(const MpcNlp& nlp) {
  const int n = nlp.num_variables();
  if (n < 1) return "the NLP has " + std::to_string(n) + " variables; at least 1 is needed";
  if (nlp.num_residuals() < 0) return "the NLP reports " + std::to_string(nlp.num_residuals()) + " residuals (>= 0)";
  const Eigen::VectorXd& lo = nlp.lower();
  const Eigen::VectorXd& hi = nlp.upper();
  if (lo.size() != n || hi.size() != n) {
    return "the NLP's bounds have " + std::to_string(lo.size()) + " (lower) and " + std::to_string(hi.size()) +
           " (upper) entries; both must have num_variables() = " + std::to_string(n);
  }
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(lo[i]) || !std::isfinite(hi[i])) {
      return "bound " + std::to_string(i) + " is not finite: [" + Num(lo[i], 9) + ", " + Num(hi[i], 9) +
             "]; the MPC's input bounds must be finite numbers";
    }
    if (lo[i] > hi[i]) {
      return "bound " + std::to_string(i) + " is empty: lower " + Num(lo[i], 9) + " > upper " + Num(hi[i], 9) +
             "; lower <= upper is required";
    }
  }
  return "";
}

}  // namespace

const char* ToString(MpcSolveStatus status) {
  switch (status) {
    case MpcSolveStatus::kSolved:
      return "solved";
    case MpcSolveStatus::kAcceptable:
      return "acceptable";
    case MpcSolveStatus::kIterationLimit:
      return "iteration_limit";
    case MpcSolveStatus::kTimeLimit:
      return "time_limit";
    case MpcSolveStatus::kNumericalFailure:
      return "numerical_failure";
    case MpcSolveStatus::kInvalidInput:
      return "invalid_input";
    case MpcSolveStatus::kFailed:
      return "failed";
  }
  return "?";
}

std::string MpcSolverBudget::Validate() const {
  if (max_iterations < 1) {
    return "max_iterations must be an integer >= 1, got " + std::to_string(max_iterations);
  }
  if (!(max_time_s > 0) || !std::isfinite(max_time_s)) {
    return "max_time_s must be a finite number > 0 (seconds of wall time per solve), got " + Num(max_time_s, 9);
  }
  if (!(tolerance > 0) || !std::isfinite(tolerance)) {
    return "tolerance must be a finite number > 0, got " + Num(tolerance, 9);
  }
  if (!(optimality_tolerance > 0) || !std::isfinite(optimality_tolerance)) {
    return "optimality_tolerance must be a finite number > 0, got " + Num(optimality_tolerance, 9);
  }
  return "";
}

double ProjectedGradientResidual(const Eigen::Ref<const Eigen::VectorXd>& z,
                                 const Eigen::Ref<const Eigen::VectorXd>& gradient,
                                 const Eigen::Ref<const Eigen::VectorXd>& lower,
                                 const Eigen::Ref<const Eigen::VectorXd>& upper) {
  double r = 0;
  for (Eigen::Index i = 0; i < z.size(); ++i) {
    const double d = std::abs(std::clamp(z[i] - gradient[i], lower[i], upper[i]) - z[i]);
    if (!std::isfinite(d)) return std::numeric_limits<double>::quiet_NaN();
    r = std::max(r, d);
  }
  return r;
}

void MpcNlp::GaussNewtonHessian(const double* z, double* hessian_row_major) {
  // f = ‖r‖² + c  ⇒  ∇f = 2 Jᵀ r,  ∇²f = 2 JᵀJ + 2 Σ_k r_k ∇²r_k ≈ 2 JᵀJ (Gauss–Newton).
  // The buffers are per thread and only grow, so after the first call of a given size this does
  // not allocate (MpcNlp is not thread-safe, but two NLPs on two threads must not share storage).
  const int n = num_variables();
  const int m = num_residuals();
  thread_local std::vector<double> residuals, jacobian;
  if (residuals.size() < static_cast<std::size_t>(m)) residuals.resize(m);
  if (jacobian.size() < static_cast<std::size_t>(m) * n) jacobian.resize(static_cast<std::size_t>(m) * n);
  Eigen::Map<Eigen::MatrixXd, Eigen::Unaligned, Eigen::OuterStride<>> H(hessian_row_major, n, n,
                                                                        Eigen::OuterStride<>(n));
  if (m == 0) {
    H.setZero();
    return;
  }
  Residuals(z, residuals.data(), jacobian.data());
  // The row-major m×n J is the column-major n×m Jᵀ.
  const Eigen::Map<const Eigen::MatrixXd> Jt(jacobian.data(), n, m);
  // 2 JᵀJ is symmetric, so its row-major and column-major layouts coincide.
  H.noalias() = 2.0 * Jt * Jt.transpose();
}

namespace {
/// The projected-gradient test of budget.check_optimality (one gradient evaluation; the gradient's
/// storage is per thread and only grows, so a solve of a size seen before does not allocate).
void CheckOptimality(MpcNlp& nlp, const MpcSolverBudget& budget, MpcSolveResult* result) {
  thread_local Eigen::VectorXd gradient;
  const Eigen::Index n = result->z.size();
  if (gradient.size() < n) gradient.resize(n);
  auto g = gradient.head(n);
  try {
    nlp.Cost(result->z.data(), g.data());
  } catch (const std::exception& e) {
    result->status = MpcSolveStatus::kFailed;
    result->message = std::string("the NLP threw when the optimality check evaluated the gradient: ") + e.what();
    return;
  }
  const double residual = ProjectedGradientResidual(result->z, g, nlp.lower(), nlp.upper());
  if (residual <= budget.optimality_tolerance) return;  // also false for a NaN residual: fails below
  result->message = std::string("the solver reported ") + ToString(result->status) +
                    ", but the point is not optimal: ‖Π(z − ∇f) − z‖∞ = " + Num(residual, 3) +
                    " > mpc.optimality_tolerance = " + Num(budget.optimality_tolerance, 3) +
                    " (solver: " + result->message + ")";
  result->status = MpcSolveStatus::kNumericalFailure;
}
}  // namespace

std::string MpcSolver::CheckHessianSupport(bool has_exact_hessian) const {
  return DoCheckHessianSupport(has_exact_hessian);
}

std::string MpcSolver::CheckConstraintSupport(int num_constraints) const {
  return num_constraints > 0 ? DoCheckConstraintSupport(num_constraints) : "";
}

std::string MpcSolver::DoCheckConstraintSupport(int /*num_constraints*/) const {
  return "this solver takes the input bounds only; output constraints (mpc.output_min, mpc.output_max) need a "
         "solver with general constraints (ipopt, or nlopt with algorithm LD_SLSQP)";
}

namespace {
/// Largest constraint value max_j c_j(z) (≤ 0 when feasible); −∞ without constraints.
double MaxConstraint(MpcNlp& nlp, const Eigen::VectorXd& z, Eigen::VectorXd* work) {
  const int m = nlp.num_constraints();
  if (m == 0) return -std::numeric_limits<double>::infinity();
  work->resize(m);
  nlp.Constraints(z.data(), work->data(), nullptr);
  return work->maxCoeff();
}
// The start's problem (wrong size, not finite), or "".
std::string CheckStart(const Eigen::VectorXd& z0, int n) {
  if (z0.size() != n) {
    return "the start z0 has " + std::to_string(z0.size()) + " entries; the NLP has " + std::to_string(n) +
           " variables (N·n_u)";
  }
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(z0[i])) {
      return "the start z0 is not finite: entry " + std::to_string(i) + " is " + Num(z0[i], 9) +
             "; a finite warm start is required";
    }
  }
  return "";
}

// The solver's final point: right size, finite, in the box; rounding-sized bound violations are
// projected in place. Its problem, or "".
std::string CheckFinalPoint(const Eigen::VectorXd& lo, const Eigen::VectorXd& hi, Eigen::VectorXd* z_ptr) {
  Eigen::VectorXd& z = *z_ptr;
  const Eigen::Index n = lo.size();
  if (z.size() != n) {
    return "the solver returned a point of " + std::to_string(z.size()) + " entries, expected " + std::to_string(n);
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    double& zi = z[i];
    if (!std::isfinite(zi)) {
      return "the solver's final point is not finite (entry " + std::to_string(i) + " = " + Num(zi, 9) + ")";
    }
    if (zi < lo[i]) {
      if (lo[i] - zi > BoundSlack(lo[i])) {
        return "the solver's final point violates lower bound " + std::to_string(i) + ": " + Num(zi, 9) + " < " +
               Num(lo[i], 9);
      }
      zi = lo[i];
    } else if (zi > hi[i]) {
      if (zi - hi[i] > BoundSlack(hi[i])) {
        return "the solver's final point violates upper bound " + std::to_string(i) + ": " + Num(zi, 9) + " > " +
               Num(hi[i], 9);
      }
      zi = hi[i];
    }
  }
  return "";
}

/// Step 1 of Solve: the NLP's sizes and bounds, a finite start, the budget, and whether `solver`
/// takes this NLP (its Hessian, its constraints). "" when the solve may go ahead, else what is wrong.
std::string CheckSolveInputs(const MpcSolver& solver, const MpcNlp& nlp, const Eigen::VectorXd& z0,
                             const MpcSolverBudget& budget) {
  std::string error = CheckNlp(nlp);
  if (!error.empty()) return error;
  error = CheckStart(z0, nlp.num_variables());
  if (!error.empty()) return error;
  error = budget.Validate();
  if (!error.empty()) return "solver budget: " + error;
  if (!nlp.has_exact_hessian()) {  // a plugin configured for the exact Hessian cannot solve this one
    error = solver.CheckHessianSupport(false);
    if (!error.empty()) return error;
  }
  if (nlp.num_constraints() > 0) return solver.CheckConstraintSupport(nlp.num_constraints());
  return "";
}

/// " (solver: <its message>)", appended to a failure the seam found, or "" when the solver said nothing.
std::string SolverSaid(const MpcSolveResult& result) {
  return result.message.empty() ? "" : " (solver: " + result.message + ")";
}

/// Step 4 of Solve: the final point must have the right size, be finite and lie in the box
/// (rounding-sized violations are projected). Otherwise the failure is reported and the projected
/// start handed back instead, so that z is always a finite point within the bounds (the header's promise).
void CheckFinalPointOrRestore(const Eigen::VectorXd& z0, const Eigen::VectorXd& lo, const Eigen::VectorXd& hi,
                              MpcSolveResult* result) {
  const std::string point_error = CheckFinalPoint(lo, hi, &result->z);
  if (point_error.empty()) return;
  const std::string solver_said = SolverSaid(*result);
  result->status = MpcSolveStatus::kNumericalFailure;
  result->message = point_error + solver_said;
  result->z.resize(lo.size());
  result->z = z0.cwiseMax(lo).cwiseMin(hi);
}

/// Step 5 of Solve: the objective from the NLP itself (f includes constant_cost()), not the
/// solver's number. False when the NLP threw (the result is then final: kFailed, objective NaN).
bool EvaluateObjective(MpcNlp& nlp, MpcSolveResult* result) {
  try {
    result->objective = nlp.Cost(result->z.data(), nullptr);
  } catch (const std::exception& e) {
    if (result->status != MpcSolveStatus::kFailed) {
      result->status = MpcSolveStatus::kFailed;
      result->message = std::string("the NLP threw when the objective was re-evaluated: ") + e.what();
    }
    result->objective = std::numeric_limits<double>::quiet_NaN();
    return false;
  }
  if (!std::isfinite(result->objective) && result->usable()) {
    result->status = MpcSolveStatus::kNumericalFailure;
    result->message = "the objective at the solver's final point is not finite (" + Num(result->objective, 9) + ")";
  }
  return true;
}

/// Step 6 of Solve, with general constraints: a point that violates one by more than 1e-6 is a failure.
void CheckConstraintsHold(MpcNlp& nlp, MpcSolveResult* result) {
  thread_local Eigen::VectorXd c;  // sized once per thread and size: no allocation per solve
  const double worst = MaxConstraint(nlp, result->z, &c);
  if (worst <= 1e-6) return;
  const std::string solver_said = SolverSaid(*result);
  result->status = MpcSolveStatus::kNumericalFailure;
  result->message = "the solver's final point violates a constraint by " + Num(worst, 9) + " (> 1e-6)" + solver_said;
}

/// Step 7 of Solve: the time budget is the seam's promise, not the plugin's: a point that arrives
/// after max_time_s is too late for the sample it was computed for (scenario key mpc.max_solve_time_s),
/// whatever the plugin reported. The point stays (finite, in the box) for whoever wants to look at it.
void CheckTimeBudget(const MpcSolverBudget& budget, MpcSolveResult* result) {
  if (!(result->usable() && result->solve_time_s > budget.max_time_s)) return;
  const std::string solver_said = SolverSaid(*result);
  result->status = MpcSolveStatus::kTimeLimit;
  result->message = "the solve took " + Num(result->solve_time_s, 9) +
                    " s, over the budget max_time_s = " + Num(budget.max_time_s, 9) + " s" + solver_said;
}
}  // namespace

void MpcSolver::Solve(MpcNlp& nlp, const Eigen::VectorXd& z0, const MpcSolverBudget& budget, MpcSolveResult* result) {
  if (result == nullptr) throw std::invalid_argument("MpcSolver::Solve: result must not be null");
  ResetResult(result);

  // 1. Inputs: sizes, bounds, a finite start, the budget. Nothing reaches the plugin otherwise.
  std::string input_error = CheckSolveInputs(*this, nlp, z0, budget);
  if (!input_error.empty()) return Invalid(result, std::move(input_error));
  const int n = nlp.num_variables();
  const Eigen::VectorXd& lo = nlp.lower();
  const Eigen::VectorXd& hi = nlp.upper();

  // 2. The warm start, projected onto the box (reuses result->z's storage when the size is the same).
  result->z.resize(n);
  result->z = z0.cwiseMax(lo).cwiseMin(hi);

  // 3. The plugin, counted and timed; an exception is a status, never an escape.
  CountingNlp counted(nlp);
  const auto start = std::chrono::steady_clock::now();
  try {
    DoSolve(counted, budget, result);
  } catch (const std::exception& e) {
    result->status = MpcSolveStatus::kFailed;
    result->message = std::string("the solver threw: ") + e.what();
  } catch (...) {
    result->status = MpcSolveStatus::kFailed;
    result->message = "the solver threw a non-standard exception";
  }
  result->solve_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  result->cost_evaluations = counted.evaluations();
  if (result->iterations < 0) result->iterations = 0;
  if (result->message.empty()) {
    result->message = std::string("the solver plugin returned status '") + ToString(result->status) +
                      "' without a message (every outcome must say what happened): treated as failed";
    result->status = MpcSolveStatus::kFailed;
  }

  // 4.–7. The final point, the objective, optimality and constraints, the time budget. A "solved"
  // point that is not a first-order point is a failure (budget.check_optimality; the projected-gradient
  // test is the bound-constrained problem's, so not with general constraints).
  CheckFinalPointOrRestore(z0, lo, hi, result);
  if (!EvaluateObjective(nlp, result)) return;
  if (budget.check_optimality && result->usable() && nlp.num_constraints() == 0) CheckOptimality(nlp, budget, result);
  if (result->usable() && nlp.num_constraints() > 0) CheckConstraintsHold(nlp, result);
  CheckTimeBudget(budget, result);
}

}  // namespace issmpc

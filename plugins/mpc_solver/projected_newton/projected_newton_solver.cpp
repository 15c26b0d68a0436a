// mpc_solver/projected_newton: Bertsekas' projected Newton method for the MPC's bound-constrained
// NLP (mpc.h: min f(U) = ‖r(U)‖² + c over u_min ≤ U ≤ u_max, the single-shooting form of eqs.
// (mpc:fist_mpc)–(mpc:costfunction)), written for this problem's size and structure: a few dozen
// variables, only simple bounds, cheap exact derivatives.
//
// D. P. Bertsekas, "Projected Newton methods for optimization problems with simple constraints",
// SIAM J. Control Optim. 20(2), 1982. One iteration at z (inside the box), with g = ∇f(z):
//   1. w = ‖z − P(z − g)‖₂ (P: projection onto the box), ε_i = min(ε̄ (u_i − l_i), w);
//      A = {i : z_i ≤ l_i + ε_i, g_i > 0} ∪ {i : z_i ≥ u_i − ε_i, g_i < 0}, the ε-active set
//      (fixed inputs, l_i = u_i, are always in A); F = the others.
//   2. d_F = −H_FF⁻¹ g_F (H: the Gauss–Newton Hessian 2JᵀJ, or the exact ∇²f, Levenberg-shifted on
//      F until its Cholesky factor exists), d_A = −g_A / H_ii (a scaled gradient step).
//   3. Armijo search along the projection arc z(α) = P(z + α d), α = 1, ½, ¼, …:
//      f(z) − f(z(α)) ≥ σ (α Σ_F −g_i d_i + Σ_A g_i (z_i − z_i(α)))     (Bertsekas' eq. (27)).
// Near a solution that satisfies strict complementarity A is the optimal active set and the steps
// are Newton steps on the free inputs (quadratic convergence with the exact Hessian, fast linear
// with Gauss–Newton on this small-residual problem).
//
// Stopping (`tolerance` of the scenario's mpc section, τ): solved when the projected gradient
// ‖z − P(z − ∇f)‖∞ ≤ τ (1 + |f|), or when a full step (α = 1) lowered f by at most τ (1 + |f|) (the
// relative function test of NLopt's ftol_rel and Ceres' function_tolerance); acceptable when a
// backtracked step lowered f by at most that and the projected gradient is below √τ (1 + |f|).
//
// Cost per iteration with the Gauss–Newton Hessian: one Residuals call with the Jacobian (it yields
// f, ∇f = 2Jᵀr and 2JᵀJ), plus one cost-only rollout per rejected trial step. Every work array is
// sized on the first solve of a size; a solve of the same size allocates nothing.
#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include "issmpc/error.h"
#include "issmpc/mpc.h"
#include "issmpc/options.h"
#include "issmpc/plugin.h"

namespace {

using issmpc::MpcNlp;
using issmpc::MpcSolveResult;
using issmpc::MpcSolveStatus;
using issmpc::OptionSpec;
using Clock = std::chrono::steady_clock;
using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
/// Doubles of one packed operand of the Gauss–Newton rank update (64 KB: half Eigen's stack limit).
constexpr int kPackedDoubles = 8192;

std::vector<OptionSpec> Schema() {
  return {
      OptionSpec::String("hessian", "gauss_newton",
                         "gauss_newton: 2JᵀJ from the residual Jacobian (positive semidefinite, one forward-"
                         "sensitivity pass gives f, the gradient and the Hessian); exact: the exact Hessian of f "
                         "(forward-over-adjoint; Levenberg-shifted where it is not positive definite)",
                         {"gauss_newton", "exact"}),
      OptionSpec::Double("armijo_sigma", 1e-4,
                         "sufficient-decrease fraction σ of the Armijo test along the projection arc", 0.0, 0.5, true),
      OptionSpec::Int("max_backtracks", 30, "step halvings tried per iteration before the line search gives up", 1, 60),
      OptionSpec::Double("active_set_epsilon", 1e-3,
                         "ε̄: an input within min(ε̄ (u_max − u_min), ‖z − P(z − ∇f)‖₂) of a bound, with the "
                         "gradient pointing out of the box, is in the ε-active set",
                         0.0, 0.5),
  };
}

class ProjectedNewtonSolver final : public issmpc::MpcSolver {
 public:
  explicit ProjectedNewtonSolver(const issmpc::Options& o)
      : exact_hessian_(o.GetString("hessian") == "exact"),
        sigma_(o.GetDouble("armijo_sigma")),
        max_backtracks_(static_cast<int>(o.GetInt("max_backtracks"))),
        epsilon_bar_(o.GetDouble("active_set_epsilon")) {}

 private:
  void Prepare(int n, int m) {
    if (n == n_ && m == m_) return;
    n_ = n;
    m_ = m;
    z_.resize(n);
    g_.resize(n);
    g_trial_.resize(n);
    d_.resize(n);
    trial_.resize(n);
    r_.resize(m);
    r_trial_.resize(m);
    J_.resize(m, n);
    J_trial_.resize(m, n);
    H_.resize(n, n);
    reduced_.resize(n, n);
    // Sizes the factor's storage (and sets its status: copying an LLT(n), whose status is not yet
    // set, is undefined behaviour that UBSan reports).
    reduced_.setIdentity();
    llt_.compute(reduced_);
    active_.assign(static_cast<std::size_t>(n), 0);
  }

  std::string DoCheckHessianSupport(bool has_exact_hessian) const override {
    if (has_exact_hessian || !exact_hessian_) return "";
    return "mpc_solver projected_newton: hessian: exact was asked for, but this MPC has no exact Hessian (its model "
           "class has no second-order kernel: Gauss-Newton only); use hessian: gauss_newton (the default)";
  }

  /// f, ∇f and the Hessian at `z` into (f, g, H); Gauss–Newton from (r, J), which it also fills.
  double Evaluate(MpcNlp& nlp, const Eigen::VectorXd& z, Eigen::VectorXd* r, RowMatrix* J, Eigen::VectorXd* g) {
    if (exact_hessian_) return nlp.Cost(z.data(), g->data());
    nlp.Residuals(z.data(), r->data(), J->data());
    g->noalias() = 2.0 * J->transpose() * *r;
    return r->squaredNorm() + nlp.constant_cost();
  }
  void FillHessian(MpcNlp& nlp) {
    if (exact_hessian_) {
      nlp.Hessian(z_.data(), H_.data());  // row-major = column-major for a symmetric matrix
    } else {
      // 2JᵀJ as a symmetric rank update: half the flops of the product; only the lower triangle is
      // filled, which is all that Direction() and the Cholesky factorisation read. By blocks of rows of
      // J, so that each update's packed operands (rows × n doubles) stay on the stack: Eigen packs them
      // on the heap above EIGEN_STACK_ALLOCATION_LIMIT (128 KB), which one update of all the rows of a
      // large problem (an MHE window of 140 variables and 150 residuals) exceeds. An MPC of the paper's
      // size (10 variables, 150 residuals) is one block.
      H_.setZero();
      const int rows = std::max(1, kPackedDoubles / n_);
      for (int r0 = 0; r0 < m_; r0 += rows) {
        H_.selfadjointView<Eigen::Lower>().rankUpdate(J_.middleRows(r0, std::min(rows, m_ - r0)).transpose(), 2.0);
      }
    }
  }

  /// ‖z − P(z − g)‖∞ and ‖·‖₂ of the projected gradient.
  void ProjectedGradient(const Eigen::VectorXd& lo, const Eigen::VectorXd& hi, double* inf_norm,
                         double* two_norm) const {
    double inf = 0, sq = 0;
    for (int i = 0; i < n_; ++i) {
      const double step = z_[i] - std::clamp(z_[i] - g_[i], lo[i], hi[i]);
      inf = std::max(inf, std::abs(step));
      sq += step * step;
    }
    *inf_norm = inf;
    *two_norm = std::sqrt(sq);
  }

  /// Step 1–2: the ε-active set and the projected Newton direction d. Returns the Levenberg shift used.
  double Direction(const Eigen::VectorXd& lo, const Eigen::VectorXd& hi, double w) {
    double diag_scale = 0;
    for (int i = 0; i < n_; ++i) diag_scale = std::max(diag_scale, std::abs(H_(i, i)));
    const double tiny = 1e-12 * (1.0 + diag_scale);
    for (int i = 0; i < n_; ++i) {
      const double eps = std::min(epsilon_bar_ * (hi[i] - lo[i]), w);
      active_[i] = lo[i] == hi[i] || (z_[i] <= lo[i] + eps && g_[i] > 0) || (z_[i] >= hi[i] - eps && g_[i] < 0);
    }
    double shift = 0;
    for (int attempt = 0; attempt < 40; ++attempt) {
      reduced_ = H_;
      for (int i = 0; i < n_; ++i) {
        if (active_[i]) {
          reduced_.row(i).setZero();
          reduced_.col(i).setZero();
          reduced_(i, i) = std::max(H_(i, i), tiny);
        } else {
          reduced_(i, i) += shift;
        }
      }
      llt_.compute(reduced_);
      if (llt_.info() == Eigen::Success) break;
      shift = shift == 0 ? 1e-8 * (1.0 + diag_scale) : 10 * shift;
    }
    if (llt_.info() != Eigen::Success) {  // not even a shifted factor: a scaled steepest-descent step
      for (int i = 0; i < n_; ++i) d_[i] = -g_[i] / std::max(std::abs(H_(i, i)), tiny);
      return std::numeric_limits<double>::infinity();
    }
    d_ = -g_;
    for (int i = 0; i < n_; ++i) {
      if (lo[i] == hi[i]) d_[i] = 0;
    }
    llt_.solveInPlace(d_);
    return shift;
  }

  /// How the iterations ended: the status and why (a static text for the message).
  struct Stop {
    MpcSolveStatus status;
    const char* why;
  };

  void DoSolve(MpcNlp& nlp, const issmpc::MpcSolverBudget& budget, MpcSolveResult* result) override {
    const Clock::time_point start = Clock::now();
    const int n = nlp.num_variables(), m = nlp.num_residuals();
    if (m == 0 || (nlp.upper() - nlp.lower()).maxCoeff() == 0.0) {
      result->status = MpcSolveStatus::kSolved;
      result->message = m == 0 ? "no residuals: f is constant" : "all variables are fixed";
      return;
    }
    Prepare(n, m);
    z_ = result->z;
    const double f = Evaluate(nlp, z_, &r_, &J_, &g_);
    if (!std::isfinite(f) || !g_.allFinite()) {
      result->status = MpcSolveStatus::kNumericalFailure;
      result->message = "projected Newton: f or its gradient is not finite at the start";
      return;
    }
    int iterations = 0;
    double shift = 0;
    const Stop stop = Iterate(nlp, budget, start, f, &iterations, &shift);
    result->z = z_;
    result->iterations = iterations;
    result->status = stop.status;
    WriteMessage(stop.why, n, shift, result);
  }

  /// The iterations from z_ (where f, r_, J_, g_ were evaluated) until a stopping test holds;
  /// counts them in *iterations and keeps the largest Levenberg shift in *shift.
  Stop Iterate(MpcNlp& nlp, const issmpc::MpcSolverBudget& budget, Clock::time_point start, double f, int* iterations,
               double* shift) {
    const Eigen::VectorXd& lo = nlp.lower();
    const Eigen::VectorXd& hi = nlp.upper();
    const double tol = budget.tolerance;
    while (true) {
      double pg_inf = 0, pg_two = 0;
      ProjectedGradient(lo, hi, &pg_inf, &pg_two);
      if (pg_inf <= tol * (1.0 + std::abs(f))) return {MpcSolveStatus::kSolved, "projected gradient below tolerance"};
      if (*iterations >= budget.max_iterations) {
        return {MpcSolveStatus::kIterationLimit, "iteration budget max_iterations reached"};
      }
      if (std::chrono::duration<double>(Clock::now() - start).count() >= budget.max_time_s) {
        return {MpcSolveStatus::kTimeLimit, "wall-clock budget max_time_s reached"};
      }
      FillHessian(nlp);
      if (!H_.allFinite()) return {MpcSolveStatus::kNumericalFailure, "the Hessian is not finite"};
      *shift = std::max(*shift, Direction(lo, hi, pg_two));
      double f_trial = 0;
      bool full_step = false;
      const bool accepted = LineSearch(nlp, lo, hi, f, &f_trial, &full_step);
      ++*iterations;
      if (!accepted) return LineSearchFailure(pg_inf, f, tol);
      const double f_previous = f;
      f = MoveToTrial(nlp, full_step, f_trial);
      if (!std::isfinite(f) || !g_.allFinite()) {
        return {MpcSolveStatus::kNumericalFailure, "f or its gradient is not finite at an accepted point"};
      }
      if (f_previous - f <= tol * (1.0 + std::abs(f))) {
        if (full_step) return {MpcSolveStatus::kSolved, "relative decrease of a full step below tolerance"};
        // A backtracked step that no longer lowers f: near a weakly active bound (an input next to
        // its bound with a vanishing multiplier) the ε-active set can change from step to step and
        // the iterates creep. Accept when the projected gradient is below sqrt(τ)(1 + |f|).
        if (pg_inf <= std::sqrt(tol) * (1.0 + std::abs(f))) {
          return {MpcSolveStatus::kAcceptable,
                  "stalled (relative decrease below tolerance) with the projected gradient below sqrt(tolerance)"};
        }
      }
    }
  }

  /// A line search that found no step: acceptable when the projected gradient is below √τ (1 + |f|).
  static Stop LineSearchFailure(double pg_inf, double f, double tol) {
    if (pg_inf <= std::sqrt(tol) * (1.0 + std::abs(f))) {
      return {MpcSolveStatus::kAcceptable, "line search stalled with the projected gradient below sqrt(tolerance)"};
    }
    return {MpcSolveStatus::kNumericalFailure, "line search failed after max_backtracks step halvings"};
  }

  /// z_ ← the accepted trial point; f there. A full step's derivatives are the trial's (swapped in,
  /// no copy); a backtracked one is evaluated again with derivatives.
  double MoveToTrial(MpcNlp& nlp, bool full_step, double f_trial) {
    if (full_step) {
      z_.swap(trial_);
      r_.swap(r_trial_);
      J_.swap(J_trial_);
      g_.swap(g_trial_);
      return f_trial;
    }
    z_ = trial_;
    return Evaluate(nlp, z_, &r_, &J_, &g_);
  }

  /// Step 3: Armijo along the projection arc from z_ along d_; the accepted point is in trial_ (and
  /// *f_trial). The full step is evaluated with derivatives (it is usually accepted, and then they
  /// are the next iteration's); backtracked trials cost-only.
  bool LineSearch(MpcNlp& nlp, const Eigen::VectorXd& lo, const Eigen::VectorXd& hi, double f, double* f_trial,
                  bool* full_step) {
    double free_decrease = 0;  // Σ_F −g_i d_i ≥ 0
    for (int i = 0; i < n_; ++i) {
      if (!active_[i]) free_decrease -= g_[i] * d_[i];
    }
    double alpha = 1;
    for (int bt = 0; bt <= max_backtracks_; ++bt, alpha *= 0.5) {
      for (int i = 0; i < n_; ++i) trial_[i] = std::clamp(z_[i] + alpha * d_[i], lo[i], hi[i]);
      *f_trial = bt == 0 ? Evaluate(nlp, trial_, &r_trial_, &J_trial_, &g_trial_) : nlp.Cost(trial_.data(), nullptr);
      if (!std::isfinite(*f_trial)) continue;
      double required = alpha * free_decrease;
      for (int i = 0; i < n_; ++i) {
        if (active_[i]) required += g_[i] * (z_[i] - trial_[i]);
      }
      if (f - *f_trial >= sigma_ * required) {
        *full_step = bt == 0;
        return true;
      }
    }
    return false;
  }

  void WriteMessage(const char* why, int n, double shift, MpcSolveResult* result) {
    int num_active = 0;
    for (int i = 0; i < n_; ++i) num_active += active_[i] ? 1 : 0;
    // snprintf into a fixed buffer and assign: after the first solve the message's capacity suffices,
    // so a solve allocates nothing.
    char text[256];
    int len = std::snprintf(text, sizeof(text), "projected Newton (%s Hessian): %s; %d of %d inputs in the active set",
                            exact_hessian_ ? "exact" : "Gauss-Newton", why, num_active, n);
    if (shift > 0 && len > 0 && len < static_cast<int>(sizeof(text))) {
      std::snprintf(text + len, sizeof(text) - len, "; Levenberg shift up to %.3g", shift);
    }
    result->message.assign(text);
  }

  bool exact_hessian_;
  double sigma_;
  int max_backtracks_;
  double epsilon_bar_;
  int n_ = -1, m_ = -1;
  Eigen::VectorXd z_, g_, g_trial_, d_, trial_, r_, r_trial_;
  RowMatrix J_, J_trial_;
  Eigen::MatrixXd H_, reduced_;
  Eigen::LLT<Eigen::MatrixXd> llt_;
  std::vector<char> active_;
};

}  // namespace

ISSMPC_PLUGIN_ENTRY(registrar) {
  issmpc::PluginDescriptor descriptor;
  descriptor.name = "projected_newton";
  descriptor.description =
      "Bertsekas' projected Newton method (epsilon-active set, Gauss-Newton or exact Hessian, Armijo search along "
      "the projection arc) on the MPC's bound-constrained NLP; no third-party solver";
  descriptor.options = Schema();
  descriptor.allocation_free_after_first_solve = true;  // Prepare() sizes the work arrays once per size
  registrar.Add<issmpc::MpcSolver, ProjectedNewtonSolver>(std::move(descriptor));
}

// mpc_solver/ceres: the MPC's NLP (mpc.h: f(U) = ‖r(U)‖² + c over u_min ≤ u ≤ u_max, the
// single-shooting form of eqs. (mpc:fist_mpc)–(mpc:costfunction)) is a bounded nonlinear least-squares
// problem, so it is handed to Ceres Solver's trust-region minimiser (Levenberg–Marquardt by
// default) with the input bounds as parameter bounds (Ceres projects its steps onto the box,
// Coleman–Li style). Ceres minimises ½‖r‖², which has the same minimiser as f; the objective of
// the result is re-evaluated from the NLP by MpcSolver::Solve.
//
// One residual block of num_residuals() rows on one parameter block of num_variables() entries,
// with the NLP's exact Jacobian (row-major, the layout Ceres expects); dense QR. The Problem is built
// once per size and reused, the bounds updated per solve. Around Ceres sits an active-set loop
// (DoSolve): Ceres' projected steps stall at active bounds, so inputs at a bound whose gradient
// points out of the box are held there by a SubsetManifold while Ceres solves for the others (fixed
// inputs, u_min = u_max, are held the same way, as Ceres refuses equal bounds).
// Nothing is printed: logging_type = SILENT, minimizer_progress_to_stdout = false.
#include <ceres/ceres.h>

#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <limits>
#include <memory>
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

/// r(U) with ∂r/∂U from the bound NLP. Returns false on a non-finite value, which makes Ceres
/// reject the step (or fail cleanly at the start) instead of continuing with NaN.
class ResidualFunction final : public ceres::CostFunction {
 public:
  ResidualFunction(int num_residuals, int num_variables) : n_(num_variables) {
    set_num_residuals(num_residuals);
    mutable_parameter_block_sizes()->push_back(num_variables);
  }
  void Bind(MpcNlp* nlp) {
    nlp_ = nlp;
    pending_ = nullptr;
  }
  /// An exception thrown by the NLP during the solve (Ceres is not told about it: Evaluate returns
  /// false, the iteration callback aborts, and DoSolve re-throws it for MpcSolver::Solve to report).
  std::exception_ptr pending() const { return pending_; }

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    if (pending_) return false;
    double* jacobian = jacobians != nullptr ? jacobians[0] : nullptr;
    try {
      nlp_->Residuals(parameters[0], residuals, jacobian);
    } catch (...) {
      pending_ = std::current_exception();
      return false;
    }
    const int m = num_residuals();
    for (int k = 0; k < m; ++k) {
      if (!std::isfinite(residuals[k])) return false;
    }
    if (jacobian != nullptr) {
      for (int k = 0; k < m * n_; ++k) {
        if (!std::isfinite(jacobian[k])) return false;
      }
    }
    return true;
  }

 private:
  int n_;
  MpcNlp* nlp_ = nullptr;
  mutable std::exception_ptr pending_;
};

std::vector<OptionSpec> Schema() {
  const double kInf = std::numeric_limits<double>::infinity();
  return {
      OptionSpec::String("trust_region_strategy", "levenberg_marquardt",
                         "Ceres' trust_region_strategy_type: levenberg_marquardt or dogleg (Powell's, "
                         "traditional); both keep the iterates within the input bounds",
                         {"levenberg_marquardt", "dogleg"}),
      OptionSpec::Double("initial_trust_region_radius", 1e4,
                         "Ceres' initial_trust_region_radius (for Levenberg-Marquardt the inverse of the initial "
                         "damping; Ceres' default 1e4 makes the first step nearly Gauss-Newton)",
                         0.0, kInf, true),
      OptionSpec::Int("max_active_set_rounds", 30,
                      "rounds of the active-set loop around Ceres (inputs at a bound with an outward gradient are "
                      "held there and Ceres solves for the rest, since Ceres' projected steps stall at active "
                      "bounds; a round also ends when an input reaches a bound); the iterations of all rounds "
                      "count against max_iterations",
                      1, 1000),
      OptionSpec::Bool("jacobi_scaling", true,
                       "Ceres' jacobi_scaling: scale the columns of the Jacobian (the inputs u(k+i)) to unit "
                       "norm before the linear solve"),
  };
}

class CeresMpcSolver final : public issmpc::MpcSolver {
 public:
  explicit CeresMpcSolver(const issmpc::Options& o) : watcher_(this) {
    const std::string& strategy = o.GetString("trust_region_strategy");
    if (strategy == "levenberg_marquardt") {
      options_.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
    } else if (strategy == "dogleg") {
      options_.trust_region_strategy_type = ceres::DOGLEG;
    } else {
      throw issmpc::InputError("mpc_solver ceres: trust_region_strategy '" + strategy +
                               "' is not one of levenberg_marquardt, dogleg");
    }
    options_.minimizer_type = ceres::TRUST_REGION;
    options_.linear_solver_type = ceres::DENSE_QR;
    options_.initial_trust_region_radius = o.GetDouble("initial_trust_region_radius");
    options_.max_trust_region_radius = std::max(options_.max_trust_region_radius, options_.initial_trust_region_radius);
    options_.jacobi_scaling = o.GetBool("jacobi_scaling");
    options_.num_threads = 1;  // the MPC is small; the closed loops run in parallel instead
    options_.logging_type = ceres::SILENT;
    options_.minimizer_progress_to_stdout = false;
    // x_ is written back after every step, so that the watcher sees the iterate.
    options_.update_state_every_iteration = true;
    options_.callbacks.push_back(&watcher_);
    max_rounds_ = static_cast<int>(o.GetInt("max_active_set_rounds"));
  }

 private:
  /// Builds the Problem when the sizes changed since the last solve (bounds and the held set are
  /// updated per solve on the same Problem).
  void Prepare(const MpcNlp& nlp) {
    const int n = nlp.num_variables();
    const int m = nlp.num_residuals();
    if (problem_ != nullptr && n == n_ && m == m_) return;
    n_ = n;
    m_ = m;
    problem_.reset();
    manifold_.reset();
    manifold_set_.clear();
    x_.assign(n, 0.0);  // the parameter block: Ceres keys it by address, so x_ is never resized below
    held_.assign(n, 0);
    watched_.assign(n, 0);
    indices_.reserve(n);
    r_.resize(m);
    J_.resize(m, n);
    g_.resize(n);
    residual_ = std::make_unique<ResidualFunction>(m, n);
    ceres::Problem::Options po;
    po.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    po.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;  // manifold_ is replaced per active set
    problem_ = std::make_unique<ceres::Problem>(po);
    problem_->AddResidualBlock(residual_.get(), nullptr, x_.data());
  }

  /// Holds the inputs marked in held_ constant (a SubsetManifold); rebuilt only when the set changed.
  void ApplyHeldSet() {
    indices_.clear();
    for (int i = 0; i < n_; ++i) {
      if (held_[i]) indices_.push_back(i);
    }
    if (indices_ == manifold_set_) return;
    std::unique_ptr<ceres::Manifold> next;
    if (!indices_.empty()) next = std::make_unique<ceres::SubsetManifold>(n_, indices_);
    problem_->SetManifold(x_.data(), next.get());
    manifold_ = std::move(next);
    manifold_set_ = indices_;
  }

  /// g = ∂(½‖r‖²)/∂z = Jᵀr at x_ (the sign test of the active set; one counted evaluation).
  void Gradient(MpcNlp& nlp) {
    nlp.Residuals(x_.data(), r_.data(), J_.data());
    g_.noalias() = J_.transpose() * r_;
  }

  /// Updates the held set from the KKT signs at x_: a free input at a bound whose gradient points
  /// out of the box is held there; a held input whose gradient points into the box is released
  /// (|g| above the tolerance, so that a zero multiplier does not flip back and forth). Returns
  /// whether the set changed.
  bool UpdateHeldSet(const MpcNlp& nlp, double release_tolerance) {
    const Eigen::VectorXd& lo = nlp.lower();
    const Eigen::VectorXd& hi = nlp.upper();
    bool changed = false;
    for (int i = 0; i < n_; ++i) {
      if (lo[i] == hi[i]) continue;  // fixed by the NLP: always held
      const bool at_lower = x_[i] <= lo[i], at_upper = x_[i] >= hi[i];
      if (held_[i]) {
        if ((at_lower && g_[i] < -release_tolerance) || (at_upper && g_[i] > release_tolerance)) {
          held_[i] = 0;
          changed = true;
        }
      } else if ((at_lower && g_[i] > 0) || (at_upper && g_[i] < 0)) {
        held_[i] = 1;
        changed = true;
      }
    }
    return changed;
  }

  /// Called after every Ceres iteration: aborts once the NLP has thrown, and ends the round when an
  /// input that was free and off its bounds at the start of the round has reached a bound, so
  /// that the active set is revised at once instead of after Ceres' projected steps have stalled.
  class RoundWatcher final : public ceres::IterationCallback {
   public:
    explicit RoundWatcher(CeresMpcSolver* solver) : solver_(solver) {}
    ceres::CallbackReturnType operator()(const ceres::IterationSummary& summary) override {
      CeresMpcSolver& s = *solver_;
      if (s.residual_ && s.residual_->pending()) return ceres::SOLVER_ABORT;
      if (summary.iteration == 0 || !summary.step_is_successful) return ceres::SOLVER_CONTINUE;
      for (int i = 0; i < s.n_; ++i) {
        if (s.watched_[i] && (s.x_[i] <= (*s.lower_)[i] || s.x_[i] >= (*s.upper_)[i])) {
          stopped = true;
          return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
        }
      }
      return ceres::SOLVER_CONTINUE;
    }
    bool stopped = false;

   private:
    CeresMpcSolver* solver_;
  };

  MpcSolveStatus MapTermination() const {
    switch (summary_.termination_type) {
      case ceres::CONVERGENCE:
      case ceres::USER_SUCCESS:
        return MpcSolveStatus::kSolved;
      case ceres::NO_CONVERGENCE:
        // Ceres' two budget messages: "Maximum number of iterations reached. …" and
        // "Maximum solver time reached. …".
        return summary_.message.find("time") != std::string::npos ? MpcSolveStatus::kTimeLimit
                                                                  : MpcSolveStatus::kIterationLimit;
      case ceres::FAILURE:
      case ceres::USER_FAILURE:
        return MpcSolveStatus::kNumericalFailure;
      default:
        return MpcSolveStatus::kFailed;
    }
  }

  /// How the active-set loop ended (on DoSolve's stack).
  struct ActiveSetOutcome {
    int iterations = 0;  ///< Ceres iterations over all rounds
    int rounds = 0;      ///< rounds completed (one left by a break is not counted)
    MpcSolveStatus status = MpcSolveStatus::kIterationLimit;
    bool settled = false;           ///< Ceres converged and the KKT signs kept the held set
    bool ceres_ran = false;         ///< ceres::Solve was called at least once
    bool out_of_budget = false;     ///< the budget ran out between rounds
    bool rounds_exhausted = false;  ///< the set still changed after max_active_set_rounds
  };

  void DoSolve(MpcNlp& nlp, const issmpc::MpcSolverBudget& budget, MpcSolveResult* result) override {
    const Clock::time_point start = Clock::now();
    const int n = nlp.num_variables();
    if (nlp.num_residuals() == 0 || (nlp.upper() - nlp.lower()).maxCoeff() == 0.0) {
      // f is constant, or every input is fixed: the projected start is optimal.
      result->status = MpcSolveStatus::kSolved;
      result->message = nlp.num_residuals() == 0 ? "no residuals: f is constant" : "all variables are fixed";
      return;
    }
    Prepare(nlp);
    SetBounds(nlp.lower(), nlp.upper());
    std::copy_n(result->z.data(), n, x_.begin());
    residual_->Bind(&nlp);
    struct UnbindOnExit {
      ResidualFunction* f;
      ~UnbindOnExit() { f->Bind(nullptr); }
    } unbind{residual_.get()};

    // Ceres keeps the iterates in the box by projecting its steps, which stalls when an optimum has
    // active bounds (the step of the free inputs is computed as if the clamped ones could move). An
    // outer active-set loop removes that: the inputs at a bound with the gradient pointing out of
    // the box (KKT: positive multiplier) are held there, Ceres solves for the others, and the
    // signs are checked again, until the set no longer changes. The start's own active set (a
    // saturated warm start) is taken at once.
    Gradient(nlp);
    if (!r_.allFinite() || !J_.allFinite()) {
      // Checked here because Ceres reports a failed first evaluation through glog on stderr.
      result->status = MpcSolveStatus::kNumericalFailure;
      result->message = "Ceres not started: the residuals or their Jacobian are not finite at the start";
      return;
    }
    UpdateHeldSet(nlp, budget.tolerance);
    options_.function_tolerance = budget.tolerance;
    options_.gradient_tolerance = budget.tolerance;
    options_.parameter_tolerance = budget.tolerance;
    const ActiveSetOutcome outcome = RunActiveSetLoop(nlp, budget, start);
    std::copy_n(x_.begin(), n, result->z.data());
    result->iterations = outcome.iterations;
    result->status = outcome.status;
    WriteMessage(outcome, n, result);
  }

  /// The parameter bounds from the NLP's; fixed inputs (lo = hi, which Ceres refuses) are unbounded
  /// for Ceres and held by the manifold instead.
  void SetBounds(const Eigen::VectorXd& lo, const Eigen::VectorXd& hi) {
    constexpr double kNoBound = std::numeric_limits<double>::max();  // Ceres' "unbounded"
    for (int i = 0; i < n_; ++i) {
      const bool fixed = lo[i] == hi[i];
      problem_->SetParameterLowerBound(x_.data(), i, fixed ? -kNoBound : lo[i]);
      problem_->SetParameterUpperBound(x_.data(), i, fixed ? kNoBound : hi[i]);
      held_[i] = fixed ? 1 : 0;
    }
  }

  /// The rounds of the active-set loop from x_ and the held set: Ceres on the free inputs, then the
  /// KKT signs, until the set is settled, Ceres stops, the budget or max_active_set_rounds runs out.
  ActiveSetOutcome RunActiveSetLoop(MpcNlp& nlp, const issmpc::MpcSolverBudget& budget, Clock::time_point start) {
    const Eigen::VectorXd& lo = nlp.lower();
    const Eigen::VectorXd& hi = nlp.upper();
    ActiveSetOutcome out;
    lower_ = &lo;
    upper_ = &hi;
    for (; out.rounds < max_rounds_ && !out.settled; ++out.rounds) {
      ApplyHeldSet();
      for (int i = 0; i < n_; ++i) watched_[i] = !held_[i] && x_[i] > lo[i] && x_[i] < hi[i];
      watcher_.stopped = false;
      if (static_cast<int>(manifold_set_.size()) < n_) {
        const double left_s = budget.max_time_s - std::chrono::duration<double>(Clock::now() - start).count();
        if (out.iterations >= budget.max_iterations || left_s <= 0) {
          out.status =
              out.iterations >= budget.max_iterations ? MpcSolveStatus::kIterationLimit : MpcSolveStatus::kTimeLimit;
          out.out_of_budget = true;
          break;
        }
        options_.max_num_iterations = budget.max_iterations - out.iterations;
        options_.max_solver_time_in_seconds = left_s;
        ceres::Solve(options_, problem_.get(), &summary_);
        out.ceres_ran = true;
        if (residual_->pending()) std::rethrow_exception(residual_->pending());  // Solve() reports it
        // summary_.iterations holds iteration 0 (the start) and one entry per step, accepted or not.
        out.iterations += std::max(0, static_cast<int>(summary_.iterations.size()) - 1);
        out.status = MapTermination();
        if (out.status != MpcSolveStatus::kSolved) break;
      }
      Gradient(nlp);
      // Settled: Ceres converged (not stopped by the watcher) and the KKT signs keep the set.
      out.settled = !UpdateHeldSet(nlp, budget.tolerance) && !watcher_.stopped;
      if (out.settled) out.status = MpcSolveStatus::kSolved;
    }
    lower_ = upper_ = nullptr;
    // The loop ran out of rounds (a Ceres stop or a budget break leaves it earlier).
    out.rounds_exhausted = !out.settled && !out.out_of_budget && out.rounds == max_rounds_ &&
                           (out.status == MpcSolveStatus::kSolved || !out.ceres_ran);
    if (out.rounds_exhausted) out.status = MpcSolveStatus::kIterationLimit;
    return out;
  }

  /// result->message: how the loop ended, the held inputs and the rounds.
  void WriteMessage(const ActiveSetOutcome& outcome, int n, MpcSolveResult* result) const {
    result->message = "Ceres: ";
    if (manifold_set_.size() == static_cast<std::size_t>(n) && outcome.settled) {
      result->message += "every input at an active bound";
    } else if (outcome.out_of_budget) {
      result->message += outcome.status == MpcSolveStatus::kTimeLimit ? "wall-clock budget max_time_s reached"
                                                                      : "iteration budget max_iterations reached";
      result->message += outcome.ceres_ran ? " between active-set rounds" : " before Ceres started";
    } else if (outcome.rounds_exhausted) {
      result->message += "the active set still changed after max_active_set_rounds";
    } else {
      result->message += ceres::TerminationTypeToString(summary_.termination_type);
      result->message += " (";
      result->message += summary_.message;
      result->message += ")";
    }
    result->message += "; ";
    result->message += std::to_string(manifold_set_.size());
    result->message += " held at bounds, ";
    result->message += std::to_string(outcome.rounds);
    result->message += " active-set rounds";
  }

  ceres::Solver::Options options_;
  ceres::Solver::Summary summary_;
  int max_rounds_ = 30;
  std::unique_ptr<ResidualFunction> residual_;  // declared before problem_: outlives it
  RoundWatcher watcher_;
  std::unique_ptr<ceres::Manifold> manifold_;  // outlives problem_ (destroyed after it)
  std::unique_ptr<ceres::Problem> problem_;
  std::vector<double> x_;
  std::vector<char> held_, watched_;
  const Eigen::VectorXd* lower_ = nullptr;  // the bound NLP's bounds during a solve (for the watcher)
  const Eigen::VectorXd* upper_ = nullptr;
  std::vector<int> indices_, manifold_set_;
  Eigen::VectorXd r_, g_;
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> J_;
  int n_ = -1, m_ = -1;
};

}  // namespace

ISSMPC_PLUGIN_ENTRY(registrar) {
  issmpc::PluginDescriptor descriptor;
  descriptor.name = "ceres";
  descriptor.description =
      "Ceres Solver bounded Levenberg-Marquardt (dense QR, exact residual Jacobian) on the MPC's sum of squares, with "
      "an active-set loop for saturated inputs";
  descriptor.options = Schema();
  registrar.Add<issmpc::MpcSolver, CeresMpcSolver>(std::move(descriptor));
}

// trainer/ceres: trains the LSTM of eq. (model:lstm) on the loss of Section "Identification"
// (ERRATA.md item 9) with Ceres Solver, in one of two ways:
//
//  - "lm": trust-region Levenberg–Marquardt on the free-run simulation residuals. The residuals of
//    experiment e are scaled by 1/√(E·(T_e − washout)·n_y), so ½‖e‖² = ½·(1/E)Σ_e MSE_e: the
//    least-squares cost is exactly half the MSE term of the loss. The Jacobian is the exact
//    forward-sensitivity Jacobian of TrainingProblem::ExperimentResiduals. The δISS penalty adds two
//    residuals (see DeltaIssSurrogate for why it is a smooth surrogate of the ERRATA item 9 term).
//  - "lbfgs": Ceres' GradientProblemSolver (L-BFGS directions, Wolfe line search) on the full loss
//    L(θ) = TrainingProblem::Loss with its exact BPTT gradient, penalty as in ERRATA item 9.
//
// Both report every Ceres iteration (iteration 0 = the initial network included) to the framework's
// TrainingMonitor with the *true* loss L(θ) and its parts, so logs of every trainer are comparable,
// and both stop when the monitor says so (wall-clock budget). No numeric differentiation anywhere.
//
// Ceres headers stay in this file (STYLE.md: third-party headers only inside the plugin that wraps them).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <exception>
#include <memory>
#include <string>
#include <vector>

#include <ceres/ceres.h>
#include <Eigen/Core>

#include "issmpc/certificate.h"
#include "issmpc/error.h"
#include "issmpc/lstm.h"
#include "issmpc/options.h"
#include "issmpc/parallel.h"
#include "issmpc/plugin.h"
#include "issmpc/trainer.h"

namespace {

using issmpc::LstmModel;
using issmpc::OptionSpec;
using issmpc::TrainingMonitor;
using issmpc::TrainingProblem;
using issmpc::TrainingStatus;

// ---- options --------------------------------------------------------------------------------------

// Defaults measured on the paper's data set (scenarios/ph_dataset.yaml: 15 × 2000 training samples,
// n_x = 7, 260 weights) on a shared 2-core machine; see the table in the commit that set them.
std::vector<OptionSpec> Schema() {
  return {
      OptionSpec::String("method", "lm",
                         "optimiser: 'lm' = Ceres trust-region Levenberg-Marquardt on the free-run simulation "
                         "residuals (exact forward-sensitivity Jacobian) plus a smooth delta-ISS surrogate residual; "
                         "'lbfgs' = Ceres GradientProblemSolver (L-BFGS, Wolfe line search) on the full loss "
                         "L(theta) of eq. (example:loss_tot) with ERRATA.md item 9 and its exact gradient",
                         {"lm", "lbfgs"}),
      OptionSpec::String("linear_solver", "dense_normal_cholesky",
                         "lm only: Ceres linear solver of the LM step; 'dense_normal_cholesky' forms J^T J "
                         "(260 x 260 for n_x = 7) and is about 3x faster than 'dense_qr' on the paper's "
                         "29250 x 260 Jacobian with the same iterates up to rounding (LM damping keeps J^T J + D "
                         "well conditioned)",
                         {"dense_qr", "dense_normal_cholesky"}),
      OptionSpec::Double("penalty_weight", 1.0,
                         "lm only: w of the delta-ISS surrogate residuals e_j = sqrt(w)*max(r_j + clearance, 0), "
                         "j = 1, 2 (ERRATA.md item 9's piecewise-linear term is not a least-squares residual); "
                         "the surrogate adds w*max(r_j + clearance, 0)^2 to the MSE, whose slope 2*w*s exceeds the "
                         "paper's rho_plus = 4e-3 once the clearance is violated by s > rho_plus/(2w) = 0.002, i.e. "
                         "it dominates as soon as it is active; zero cost inside the certified region",
                         0.0, 1e8, true),
      OptionSpec::Double("function_tolerance", 1e-6,
                         "Ceres function_tolerance: stop when |cost change| / cost < this (dimensionless)", 0.0, 1.0),
      OptionSpec::Double("gradient_tolerance", 1e-10,
                         "Ceres gradient_tolerance: stop when the max-norm of the projected gradient < this", 0.0,
                         1.0),
      OptionSpec::Double("parameter_tolerance", 1e-8,
                         "Ceres parameter_tolerance: stop when |step| < this * (|theta| + this)", 0.0, 1.0),
      OptionSpec::Double("initial_trust_region_radius", 1e4,
                         "lm only: initial trust-region radius (the inverse of the initial LM damping), > 0", 0.0,
                         1e16, true),
      OptionSpec::Int("lbfgs_rank", 20, "lbfgs only: number of correction pairs of the L-BFGS Hessian approximation",
                      1, 1000),
      OptionSpec::Int("early_stopping_patience", 0,
                      "stop a restart after this many iterations without improvement of the validation MSE "
                      "(the paper's early-stopping rule); 0 = off",
                      0, 1e9),
  };
}

struct Settings {
  bool lm = true;
  ceres::LinearSolverType linear_solver = ceres::DENSE_NORMAL_CHOLESKY;
  double penalty_weight = 1.0;
  double function_tolerance = 1e-6, gradient_tolerance = 1e-10, parameter_tolerance = 1e-8;
  double initial_trust_region_radius = 1e4;
  int lbfgs_rank = 20;
  int early_stopping_patience = 0;
};

Settings SettingsFrom(const issmpc::Options& o) {
  Settings s;
  s.lm = o.GetString("method") == "lm";
  s.linear_solver = o.GetString("linear_solver") == "dense_qr" ? ceres::DENSE_QR : ceres::DENSE_NORMAL_CHOLESKY;
  s.penalty_weight = o.GetDouble("penalty_weight");
  s.function_tolerance = o.GetDouble("function_tolerance");
  s.gradient_tolerance = o.GetDouble("gradient_tolerance");
  s.parameter_tolerance = o.GetDouble("parameter_tolerance");
  s.initial_trust_region_radius = o.GetDouble("initial_trust_region_radius");
  s.lbfgs_rank = static_cast<int>(o.GetInt("lbfgs_rank"));
  s.early_stopping_patience = static_cast<int>(o.GetInt("early_stopping_patience"));
  return s;
}

// ---- LM residuals ---------------------------------------------------------------------------------

// The scaled simulation residuals of all training experiments, stacked in one residual block.
//
// One block rather than one per experiment: Ceres' ProgramEvaluator sums the cost and gradient of
// residual blocks into per-thread partial sums whose assignment to threads is dynamic, so with
// several blocks and num_threads > 1 the cost differs in the last bits from run to run, the trust
// region radius follows, and the weights are not reproducible. Here the experiments are evaluated
// in parallel by issmpc::ParallelFor (each into its own rows of Ceres' Jacobian, each with its own
// scratch evaluator inside TrainingProblem), Ceres runs single-threaded, and the result is the same
// bit for bit for every thread count. The Jacobian rows are written in place, never copied by us.
class SimulationResiduals final : public ceres::CostFunction {
 public:
  SimulationResiduals(const TrainingProblem& problem, const LstmModel& shape)
      : problem_(problem), model_(shape), ok_(problem.num_train(), 1) {
    const int E = problem.num_train();
    int rows = 0;
    for (int e = 0; e < E; ++e) {
      row_offset_.push_back(rows);
      rows += problem.num_residuals(e);
      scale_.push_back(1.0 / std::sqrt(static_cast<double>(E) * problem.num_residuals(e)));
    }
    set_num_residuals(rows);
    mutable_parameter_block_sizes()->push_back(shape.num_params());
  }

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    double* jac = jacobians != nullptr ? jacobians[0] : nullptr;
    const std::ptrdiff_t P = model_.num_params();
    model_.SetParams(parameters[0]);
    try {
      issmpc::ParallelFor(problem_.num_train(), problem_.options().jobs, [&](int e) {
        const std::ptrdiff_t off = row_offset_[e], n = problem_.num_residuals(e);
        problem_.ExperimentResiduals(model_, e, residuals + off, jac ? jac + off * P : nullptr);
        Eigen::Map<Eigen::VectorXd> r(residuals + off, n);
        r *= scale_[e];
        bool ok = r.allFinite();
        if (jac) {
          Eigen::Map<Eigen::VectorXd> J(jac + off * P, n * P);
          J *= scale_[e];
          ok = ok && J.allFinite();
        }
        ok_[e] = ok;
      });
    } catch (const std::exception& ex) {
      error_ = ex.what();
      return false;
    }
    // Reject non-finite values here: Ceres would otherwise log the whole 29250 × 260 block.
    for (char ok : ok_) {
      if (!ok) {
        non_finite_ = true;
        return false;
      }
    }
    return true;
  }

  bool saw_non_finite() const { return non_finite_; }
  const std::string& error() const { return error_; }

 private:
  const TrainingProblem& problem_;
  mutable LstmModel model_;  // scratch; Ceres never evaluates one block concurrently with itself
  std::vector<std::ptrdiff_t> row_offset_;
  std::vector<double> scale_;
  mutable std::vector<char> ok_;  // one flag per experiment (each task writes its own)
  mutable bool non_finite_ = false;
  mutable std::string error_;
};

// The δISS penalty as least-squares residuals. ERRATA.md item 9's term ρ⁺max(r_j+ε, 0) − ρ⁻min(r_j+ε, 0)
// is piecewise linear in r_j: it is not the square of a smooth residual, and LM's Gauss–Newton model
// of it would be wrong on both sides of the kink. The surrogate
//   e_j = √w · max(r_j + ε, 0),   j ∈ {1, 2}
// is zero inside the certified region with clearance ε (r_j ≤ −ε) and adds w·(r_j + ε)² to the MSE
// outside: C¹, and its Gauss–Newton model is exact. It drops the small ρ⁻ pull back from deep
// inside the region (an over-fulfilled network costs nothing extra) — a δISS network with better
// fit is never penalised for its margin. The monitor still sees the true ERRATA item 9 loss.
// Its Jacobian is √w·∂r_j/∂θ from issmpc::DeltaIssResidualGradients (a subgradient at ties of the
// ∞-norm rows or of singular values).
class DeltaIssSurrogate final : public ceres::CostFunction {
 public:
  DeltaIssSurrogate(const TrainingProblem& problem, const LstmModel& shape, double weight)
      : model_(shape), u_max_(problem.options().u_max), clearance_(problem.options().clearance),
        sqrt_w_(std::sqrt(weight)) {
    set_num_residuals(2);
    mutable_parameter_block_sizes()->push_back(shape.num_params());
  }

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    model_.SetParams(parameters[0]);
    double* jac = jacobians != nullptr ? jacobians[0] : nullptr;
    double r[2];
    issmpc::DeltaIssResidualGradients(model_, u_max_, &r[0], &r[1], jac ? &grad_[0] : nullptr,
                                      jac ? &grad_[1] : nullptr);
    const int P = model_.num_params();
    for (int j = 0; j < 2; ++j) {
      const double s = r[j] + clearance_;
      if (!std::isfinite(s)) return false;
      residuals[j] = s > 0 ? sqrt_w_ * s : 0.0;
      if (jac) {
        Eigen::Map<Eigen::RowVectorXd> row(jac + static_cast<std::ptrdiff_t>(j) * P, P);
        if (s > 0) {
          row = sqrt_w_ * grad_[j].transpose();
        } else {
          row.setZero();
        }
        if (!row.allFinite()) return false;
      }
    }
    return true;
  }

 private:
  mutable LstmModel model_;
  mutable Eigen::VectorXd grad_[2];
  double u_max_, clearance_, sqrt_w_;
};

// ---- L-BFGS objective -----------------------------------------------------------------------------

// L(θ) with its exact gradient. Keeps the value and parts of the last evaluation, so the iteration
// callback does not evaluate the loss a second time at the accepted point.
class FullLoss final : public ceres::FirstOrderFunction {
 public:
  FullLoss(const TrainingProblem& problem, const LstmModel& shape)
      : problem_(problem), model_(shape), grad_(shape.num_params()), last_theta_(shape.num_params()) {}

  bool Evaluate(const double* parameters, double* cost, double* gradient) const override {
    model_.SetParams(parameters);
    last_valid_ = false;
    try {
      *cost = problem_.Loss(model_, gradient ? &grad_ : nullptr, &last_parts_);
    } catch (const std::exception& ex) {
      error_ = ex.what();
      return false;
    }
    if (!std::isfinite(*cost) || (gradient && !grad_.allFinite())) {
      non_finite_ = true;
      return false;
    }
    if (gradient) Eigen::Map<Eigen::VectorXd>(gradient, grad_.size()) = grad_;
    std::copy(parameters, parameters + last_theta_.size(), last_theta_.data());
    last_loss_ = *cost;
    last_valid_ = true;
    return true;
  }
  int NumParameters() const override { return model_.num_params(); }

  /// The loss and parts at θ if θ is the last point evaluated.
  bool Cached(const double* theta, double* loss, TrainingProblem::LossParts* parts) const {
    if (!last_valid_ || std::memcmp(theta, last_theta_.data(), sizeof(double) * last_theta_.size()) != 0) {
      return false;
    }
    *loss = last_loss_;
    *parts = last_parts_;
    return true;
  }
  bool saw_non_finite() const { return non_finite_; }
  const std::string& error() const { return error_; }

 private:
  const TrainingProblem& problem_;
  mutable LstmModel model_;
  mutable Eigen::VectorXd grad_, last_theta_;
  mutable TrainingProblem::LossParts last_parts_;
  mutable double last_loss_ = 0;
  mutable bool last_valid_ = false, non_finite_ = false;
  mutable std::string error_;
};

// ---- iteration callback ---------------------------------------------------------------------------

// Reports each Ceres iteration to the monitor. Ceres copies the iterate into `theta` before it runs
// this callback (update_state_every_iteration = true puts its state-updating callback first).
class Reporter final : public ceres::IterationCallback {
 public:
  Reporter(const TrainingProblem& problem, const LstmModel& shape, const double* theta, int restart,
           TrainingMonitor* monitor, int patience, const FullLoss* cache)
      : problem_(problem), model_(shape), theta_(theta), restart_(restart), monitor_(monitor),
        patience_(patience), cache_(cache) {}

  ceres::CallbackReturnType operator()(const ceres::IterationSummary& summary) override {
    // A rejected step leaves the iterate where it was: its loss is already known.
    if (!have_loss_ || summary.step_is_successful) {
      model_.SetParams(theta_);
      if (cache_ == nullptr || !cache_->Cached(theta_, &loss_, &parts_)) {
        loss_ = problem_.Loss(model_, nullptr, &parts_);
      }
      have_loss_ = true;
    }
    if (!monitor_->Report(restart_, summary.iteration, model_, loss_, parts_)) {
      if (!std::isfinite(loss_) || !model_.AllFinite()) {
        Stop(TrainingStatus::kNonFiniteLoss);
        return ceres::SOLVER_ABORT;
      }
      Stop(TrainingStatus::kTimeLimit);
      return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
    }
    if (patience_ > 0 && monitor_->iterations_since_improvement() >= patience_) {
      Stop(TrainingStatus::kEarlyStopped);
      return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
    }
    return ceres::SOLVER_CONTINUE;
  }

  /// True when this callback stopped the solver, with the reason in stop_status().
  bool stopped() const { return stopped_; }
  TrainingStatus stop_status() const { return stop_; }

 private:
  void Stop(TrainingStatus s) {
    stopped_ = true;
    stop_ = s;
  }
  const TrainingProblem& problem_;
  LstmModel model_;
  const double* theta_;
  int restart_;
  TrainingMonitor* monitor_;
  int patience_;
  const FullLoss* cache_;
  bool have_loss_ = false;
  double loss_ = 0;
  TrainingProblem::LossParts parts_;
  bool stopped_ = false;
  TrainingStatus stop_ = TrainingStatus::kFailed;
};

std::string StopText(TrainingStatus s, const issmpc::TrainingOptions& o, int patience) {
  switch (s) {
    case TrainingStatus::kTimeLimit:
      return "wall-clock budget of " + std::to_string(o.max_wall_time_s) + " s reached; ";
    case TrainingStatus::kEarlyStopped:
      return "validation MSE did not improve for " + std::to_string(patience) + " iterations; ";
    case TrainingStatus::kNonFiniteLoss:
      return "the loss became non-finite; ";
    default:
      return "";
  }
}

// Maps Ceres' termination to the framework's status. `stopped` is our own stop (callback), if any.
TrainingStatus StatusFrom(ceres::TerminationType termination, const Reporter& reporter, bool iterations_exhausted,
                          bool saw_non_finite) {
  if (reporter.stopped()) return reporter.stop_status();
  switch (termination) {
    case ceres::CONVERGENCE:
      return TrainingStatus::kConverged;
    case ceres::NO_CONVERGENCE:
      return iterations_exhausted ? TrainingStatus::kIterationLimit : TrainingStatus::kTimeLimit;
    case ceres::FAILURE:
    case ceres::USER_FAILURE:
    default:
      return saw_non_finite ? TrainingStatus::kNonFiniteLoss : TrainingStatus::kFailed;
  }
}

// ---- the trainer ----------------------------------------------------------------------------------

class CeresTrainer final : public issmpc::Trainer {
 public:
  explicit CeresTrainer(const issmpc::Options& options) : settings_(SettingsFrom(options)) {}

 private:
  TrainingStatus DoTrain(const TrainingProblem& problem, const LstmModel& initial, int restart,
                         TrainingMonitor* monitor, std::string* message) override {
    return settings_.lm ? TrainLm(problem, initial, restart, monitor, message)
                        : TrainLbfgs(problem, initial, restart, monitor, message);
  }

  // Wall-clock left for this restart; Ceres' own time limit is a backstop for the monitor's check,
  // which only runs between iterations.
  static double TimeLeft(const issmpc::TrainingOptions& o, const TrainingMonitor& monitor) {
    return std::max(1e-3, o.max_wall_time_s - monitor.elapsed_s());
  }

  TrainingStatus TrainLm(const TrainingProblem& problem, const LstmModel& initial, int restart,
                         TrainingMonitor* monitor, std::string* message) const {
    const issmpc::TrainingOptions& o = problem.options();
    std::vector<double> theta(initial.num_params());
    initial.GetParams(theta.data());

    SimulationResiduals simulation(problem, initial);
    DeltaIssSurrogate penalty(problem, initial, settings_.penalty_weight);
    ceres::Problem::Options problem_options;
    problem_options.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    ceres::Problem ls(problem_options);
    ls.AddResidualBlock(&simulation, nullptr, theta.data());
    ls.AddResidualBlock(&penalty, nullptr, theta.data());

    Reporter reporter(problem, initial, theta.data(), restart, monitor, settings_.early_stopping_patience, nullptr);
    ceres::Solver::Options so;
    so.minimizer_type = ceres::TRUST_REGION;
    so.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
    so.linear_solver_type = settings_.linear_solver;
    so.num_threads = 1;  // parallel over experiments inside SimulationResiduals (reproducible)
    so.max_num_iterations = o.max_iterations;
    so.max_solver_time_in_seconds = TimeLeft(o, *monitor);
    so.function_tolerance = settings_.function_tolerance;
    so.gradient_tolerance = settings_.gradient_tolerance;
    so.parameter_tolerance = settings_.parameter_tolerance;
    so.initial_trust_region_radius = settings_.initial_trust_region_radius;
    so.logging_type = ceres::SILENT;
    so.minimizer_progress_to_stdout = false;
    so.update_state_every_iteration = true;
    so.callbacks.push_back(&reporter);
    std::string invalid;
    if (!so.IsValid(&invalid)) throw issmpc::InputError("trainer 'ceres': invalid Ceres options: " + invalid);

    ceres::Solver::Summary summary;
    ceres::Solve(so, &ls, &summary);
    if (!simulation.error().empty()) throw std::runtime_error("trainer 'ceres': " + simulation.error());
    const bool exhausted = summary.num_successful_steps + summary.num_unsuccessful_steps >= o.max_iterations;
    const TrainingStatus status = StatusFrom(summary.termination_type, reporter, exhausted, simulation.saw_non_finite());
    *message = StopText(reporter.stopped() ? reporter.stop_status() : status, o, settings_.early_stopping_patience) +
               summary.BriefReport() + " (" + summary.message + ")";
    return status;
  }

  TrainingStatus TrainLbfgs(const TrainingProblem& problem, const LstmModel& initial, int restart,
                            TrainingMonitor* monitor, std::string* message) const {
    const issmpc::TrainingOptions& o = problem.options();
    std::vector<double> theta(initial.num_params());
    initial.GetParams(theta.data());

    auto* loss = new FullLoss(problem, initial);  // owned by `gp`
    ceres::GradientProblem gp(loss);
    Reporter reporter(problem, initial, theta.data(), restart, monitor, settings_.early_stopping_patience, loss);
    ceres::GradientProblemSolver::Options so;
    so.line_search_direction_type = ceres::LBFGS;
    so.line_search_type = ceres::WOLFE;
    so.max_lbfgs_rank = settings_.lbfgs_rank;
    so.max_num_iterations = o.max_iterations;
    so.max_solver_time_in_seconds = TimeLeft(o, *monitor);
    so.function_tolerance = settings_.function_tolerance;
    so.gradient_tolerance = settings_.gradient_tolerance;
    so.parameter_tolerance = settings_.parameter_tolerance;
    so.logging_type = ceres::SILENT;
    so.minimizer_progress_to_stdout = false;
    so.update_state_every_iteration = true;
    so.callbacks.push_back(&reporter);
    std::string invalid;
    if (!so.IsValid(&invalid)) throw issmpc::InputError("trainer 'ceres': invalid Ceres options: " + invalid);

    ceres::GradientProblemSolver::Summary summary;
    ceres::Solve(so, gp, theta.data(), &summary);
    if (!loss->error().empty()) throw std::runtime_error("trainer 'ceres': " + loss->error());
    const bool exhausted = static_cast<int>(summary.iterations.size()) - 1 >= o.max_iterations;
    const TrainingStatus status = StatusFrom(summary.termination_type, reporter, exhausted, loss->saw_non_finite());
    *message = StopText(reporter.stopped() ? reporter.stop_status() : status, o, settings_.early_stopping_patience) +
               summary.BriefReport() + " (" + summary.message + ")";
    return status;
  }

  Settings settings_;
};

}  // namespace

ISSMPC_PLUGIN_ENTRY(registrar) {
  issmpc::PluginDescriptor descriptor;
  descriptor.category = issmpc::PluginCategory::kTrainer;
  descriptor.name = "ceres";
  descriptor.description =
      "Ceres Solver: Levenberg-Marquardt on the free-run residuals (exact Jacobian) or L-BFGS on the full loss";
  descriptor.options = Schema();
  registrar.Add<issmpc::Trainer, CeresTrainer>(std::move(descriptor));
}

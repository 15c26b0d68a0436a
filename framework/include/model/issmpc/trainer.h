#pragma once
// The `trainer` plugin category and the training problem every trainer solves (paper, Section
// "Identification"; docs/paper-notes.md#loss-sign, docs/paper-notes.md#loss-mse):
//   L(θ) = (1/E) Σ_e MSE_e(θ) + Σ_{j=1,2} [ ρ⁺ max(r_j + ε, 0) − ρ⁻ min(r_j + ε, 0) ]
// where MSE_e is the mean squared error of the free run of the LSTM over training experiment e (from
// the zero state, after a washout), in normalised units, and r1, r2 are the δISS residuals of
// Prop. 2. A mini-batch trainer (the paper's RMSProp) uses one experiment's MSE_e in place of the mean.
#include <Eigen/Core>
#include <chrono>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "issmpc/certificate.h"
#include "issmpc/dataset.h"
#include "issmpc/lstm.h"
#include "issmpc/plugin.h"

namespace issmpc {
namespace internal {
struct TrainingProblemAccess;
}  // namespace internal

/// Settings common to every trainer (scenario section `identification`). The defaults are the
/// scenario's: the scenario schema takes them from here (tests/defaults_test.cpp compares them).
struct TrainingOptions {
  int nx = 7;  ///< LSTM size n_x (paper: 7)
  int washout_steps =
      50;  ///< initial samples of each experiment left out of the MSE (the zero initial state is forgotten), >= 0
  double rho_plus = 4e-3;          ///< ρ⁺: weight of a violated δISS residual (paper: 4·10⁻³)
  double rho_minus = 2e-5;         ///< ρ⁻: weight of an over-fulfilled residual (paper: 2·10⁻⁵)
  double clearance = 0.05;         ///< ε: the penalty is minimal at r = −ε (docs/paper-notes.md#loss-sign), >= 0
  double u_max = 1.0;              ///< input bound of the certificate (normalised: 1)
  std::uint64_t seed = 1;          ///< initial weights, mini-batch order
  int max_iterations = 300;        ///< iterations (ceres) or epochs (rmsprop)
  double max_wall_time_s = 600.0;  ///< wall-clock budget, > 0
  int restarts = 1;                ///< independent initialisations; the best on validation is kept
  int jobs = 0;                    ///< threads for the experiments' loss evaluations (0 = all cores)
  bool progress = false;           ///< progress line on the terminal (only on a TTY)
  /// Empty when valid, else what is wrong.
  std::string Validate() const;
};

/// Normalised training data and the loss. Thread-safe for concurrent const calls.
class TrainingProblem {
 public:
  /// Normalises the data set with its own normalisation. Throws InputError if a split is empty or
  /// an experiment is not longer than the washout.
  TrainingProblem(const Dataset& dataset, const TrainingOptions& options);
  ~TrainingProblem();
  TrainingProblem(const TrainingProblem&) = delete;
  TrainingProblem& operator=(const TrainingProblem&) = delete;

  const TrainingOptions& options() const;
  int nx() const { return options().nx; }
  int nu() const;
  int ny() const;
  int num_train() const;
  int num_validation() const;
  /// Number of residuals of training experiment e: (T_e − washout)·n_y.
  int num_residuals(int e) const;
  int total_residuals() const;

  struct LossParts {
    double mse = 0;      ///< training MSE term
    double penalty = 0;  ///< δISS penalty term
    double r1 = 0, r2 = 0;
  };
  /// Full loss L(θ) and, if `gradient` is given, ∂L/∂θ (overwritten). Experiments in parallel.
  double Loss(const LstmModel& model, Eigen::VectorXd* gradient, LossParts* parts = nullptr) const;
  /// Smoothed loss for gradient-based trainers: the same MSE term plus the penalty with r_j replaced by
  /// the smooth upper bounds r̃_j of SmoothDeltaIssResidualGradients (certificate.h) and the hinge
  /// max(s, 0) of docs/paper-notes.md#loss-sign by its upper bound δ·log(1 + exp(s/δ)); C¹ (indeed C^∞ away from
  /// degenerate cases) in θ, ≥ Loss, and equal to Loss for `smoothing` δ = 0. `gradient` (overwritten)
  /// is that of the smoothed loss; `parts` holds the EXACT mse, penalty, r1, r2 (so that
  /// parts->mse + parts->penalty = Loss(θ)). Throws std::invalid_argument if δ < 0 or not finite.
  double SmoothedLoss(const LstmModel& model, double smoothing, Eigen::VectorXd* gradient,
                      LossParts* parts = nullptr) const;
  /// The smoothed δISS penalty alone (gradient overwritten); r̃1, r̃2 (upper bounds of r1, r2) if given.
  double SmoothedPenalty(const LstmModel& model, double smoothing, Eigen::VectorXd* gradient, double* r1_smooth,
                         double* r2_smooth) const;
  /// Mini-batch loss MSE_e + penalty for one training experiment (gradient overwritten).
  double ExperimentLoss(const LstmModel& model, int e, Eigen::VectorXd* gradient, LossParts* parts = nullptr) const;
  /// The δISS penalty alone (gradient overwritten).
  double Penalty(const LstmModel& model, Eigen::VectorXd* gradient, double* r1, double* r2) const;
  /// Residuals of training experiment e (free run minus measurement, k ≥ washout) and, if given,
  /// the row-major Jacobian; storage of num_residuals(e) and num_residuals(e)·num_params.
  void ExperimentResiduals(const LstmModel& model, int e, double* residuals, double* jacobian_row_major) const;
  /// Mean MSE over the validation split (the early-stopping / model-selection criterion).
  double ValidationMse(const LstmModel& model) const;
  /// Mean FIT [%] (eq. example:fit) over the validation split, free run from the zero state after washout.
  double ValidationFit(const LstmModel& model) const;

  /// A random initial network (seeded) scaled so that it starts δISS-certified with clearance.
  LstmModel InitialModel(std::uint64_t seed) const;

 private:
  // The normalised experiments, the per-experiment evaluators and the fault-injection counter of the
  // robustness tests live in training.cpp; the tests reach the counter through a framework-internal
  // header that is not installed.
  friend struct internal::TrainingProblemAccess;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// FIT [%] = 100 (1 − ‖y_m − y‖ / ‖y_m − mean(y_m)‖), eq. (example:fit), over all channels.
double FitPercent(const Eigen::MatrixXd& y_measured, const Eigen::MatrixXd& y_model);

enum class TrainingStatus {
  kConverged,       ///< the optimiser's own convergence test
  kEarlyStopped,    ///< validation MSE did not improve for the set number of epochs
  kIterationLimit,  ///< max_iterations reached
  kTimeLimit,       ///< max_wall_time_s reached
  kNonFiniteLoss,   ///< diverged: the loss became NaN/Inf; the best finite model so far is kept
  kFailed,          ///< nothing usable (e.g. non-finite from the start)
};
const char* ToString(TrainingStatus status);

/// One line of the per-iteration log.
struct TrainingIteration {
  int restart = 0;
  int iteration = 0;
  double loss = 0, mse = 0, r1 = 0, r2 = 0;
  double validation_mse = 0, validation_fit_percent = 0;
  double wall_time_s = 0;
};

struct TrainingResult {
  TrainingStatus status = TrainingStatus::kFailed;
  std::string message = "Train was not called.";
  LstmModel model;     ///< the selected model (best validation MSE seen), finite
  int iterations = 0;  ///< summed over restarts
  int best_restart = 0;
  double best_validation_mse = 0;
  double wall_time_s = 0;
  std::vector<TrainingIteration> log;
  bool usable() const { return status != TrainingStatus::kFailed && model.nx() > 0 && model.AllFinite(); }
};

/// What a trainer reports to, each iteration. The framework's monitor keeps the log, shows progress,
/// tracks the best model on validation and answers whether to stop (budget).
class TrainingMonitor {
 public:
  ~TrainingMonitor();
  TrainingMonitor(const TrainingMonitor&) = delete;
  TrainingMonitor& operator=(const TrainingMonitor&) = delete;
  /// Records an iteration of `model` (computes validation MSE/FIT); keeps it if it is the best so
  /// far. Returns false when the trainer must stop (wall-clock budget); a non-finite `loss` is recorded and
  /// also returns false.
  bool Report(int restart, int iteration, const LstmModel& model, double loss, const TrainingProblem::LossParts& parts);
  /// Seconds since training started.
  double elapsed_s() const;
  bool out_of_time() const;
  /// Iterations since the validation MSE last improved (for early stopping).
  int iterations_since_improvement() const;

 private:
  // Only Trainer::Train makes a monitor and starts its restarts; plugins get a pointer to it. Its
  // clock, best-so-far and early-stopping counters live in training.cpp.
  friend class Trainer;
  TrainingMonitor(const TrainingProblem& problem, const TrainingOptions& options, TrainingResult* result);
  /// Starts the count of iterations without improvement afresh (before each restart).
  void StartRestart();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

class Trainer : public PluginObject {
 public:
  static constexpr PluginCategory kCategory = PluginCategory::kTrainer;
  /// Validates the options, times the call, runs the trainer's restarts and returns the model with
  /// the best validation MSE. Never returns a non-finite model as usable.
  TrainingResult Train(const TrainingProblem& problem);

 private:
  /// Trains from `initial` (restart index `restart`), reporting each iteration to `monitor` and
  /// stopping when it returns false. Returns the status of this restart with a message.
  virtual TrainingStatus DoTrain(const TrainingProblem& problem, const LstmModel& initial, int restart,
                                 TrainingMonitor* monitor, std::string* message) = 0;
};

}  // namespace issmpc

#pragma once
// The `trainer` plugin category and the training problem every trainer solves (paper, Section
// "Identification"; docs/paper-notes.md#loss-sign, docs/paper-notes.md#loss-mse), for any model
// class of the model seam (issmpc/model.h, RecurrentModel):
//   L(θ) = (1/E) Σ_e MSE_e(θ) + (1/L) Σ_j [ ρ⁺ max(ν_j + ε, 0) − ρ⁻ min(ν_j + ε, 0) ]
// where MSE_e is the mean squared error of the free run of the model over training experiment e (from
// the zero state, after a washout), in normalised units, computed by the class's sequence evaluator
// (ModelSequenceEvaluator); ν_j are the class's stability residuals (RecurrentModel::StabilityResiduals:
// the LSTM's δISS residuals r1, r2 of Prop. 2, the GRU's ν_δISS of docs/models.md#gru-penalty, every
// layer's for a stack), and L is the number of layers (the penalty of a stack is the mean of its
// layers' penalties, docs/models.md#deep-networks; L = 1 for the paper's LSTM, whose loss is the
// paper's exactly). A mini-batch trainer (the paper's RMSProp) uses one experiment's MSE_e in place of
// the mean. Everything here is generic: a trainer sees the model only through the seam.
#include <Eigen/Core>
#include <chrono>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "issmpc/dataset.h"
#include "issmpc/model.h"
#include "issmpc/model_file.h"
#include "issmpc/plugin.h"

namespace issmpc {
namespace internal {
struct TrainingProblemAccess;
}  // namespace internal

/// Settings common to every trainer (scenario section `identification`). The defaults are the
/// scenario's: the scenario schema takes them from here (tests/defaults_test.cpp compares them).
struct TrainingOptions {
  /// The model class trained: a model plugin's name (`issmpc plugins`, category model). Default: the
  /// paper's LSTM, the class of the pipeline's first model files (model_file.h).
  std::string model_class = kLegacyModelClass;
  int nx = 7;  ///< state size of a one-layer model when `layers` is empty (the paper's LSTM: n_x = 7)
  /// State size of each layer (ModelShape::layers); empty: one layer of `nx` states. When given, it is
  /// the shape and nx is not used (a scenario that writes both, differently, is refused).
  std::vector<int> layers;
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
  /// `layers`, or {nx} when it is empty.
  std::vector<int> Layers() const;
};

/// Normalised training data and the loss. Thread-safe for concurrent const calls.
class TrainingProblem {
 public:
  /// Normalises the data set with its own normalisation; the model class options.model_class is
  /// made by `registry`, which must outlive the problem and every model it makes (the class's code
  /// lives in a plugin module of the registry). Throws InputError if the class is not loaded (the
  /// registry's unknown-plugin message), if it cannot take the shape, if a split is empty or an
  /// experiment is not longer than the washout.
  TrainingProblem(const Dataset& dataset, const TrainingOptions& options, const PluginRegistry& registry);
  ~TrainingProblem();
  TrainingProblem(const TrainingProblem&) = delete;
  TrainingProblem& operator=(const TrainingProblem&) = delete;

  const TrainingOptions& options() const;
  /// The shape of every model of this problem: n_u, n_y of the data, options().Layers().
  const ModelShape& shape() const;
  int nu() const;
  int ny() const;
  int num_train() const;
  int num_validation() const;
  /// Number of residuals of training experiment e: (T_e − washout)·n_y.
  int num_residuals(int e) const;
  int total_residuals() const;

  struct LossParts {
    double mse = 0;      ///< training MSE term
    double penalty = 0;  ///< stability penalty term (divided by the number of layers)
    /// The class's stability residuals ν_j (RecurrentModel::StabilityResiduals, exact; the names are
    /// the certificate's residual_names). Negative: certified.
    Eigen::VectorXd residuals;
    /// The first two residuals, for the LSTM's printouts (its r1, r2 of Prop. 2); NaN where the class
    /// has fewer.
    double r1 = 0, r2 = 0;
  };
  /// Full loss L(θ) and, if `gradient` is given, ∂L/∂θ (overwritten). Experiments in parallel. Each
  /// experiment has a sequence evaluator of its own, on a copy of a model of `model`'s class and
  /// shape that takes `model`'s θ at each call (the copy is made again for a model of another class,
  /// shape or parameter count).
  double Loss(const RecurrentModel& model, Eigen::VectorXd* gradient, LossParts* parts = nullptr) const;
  /// Smoothed loss for gradient-based trainers: the same MSE term plus the penalty with ν_j replaced by
  /// the class's smooth upper bounds ν̃_j (StabilityResiduals with smoothing δ; the LSTM's are
  /// SmoothDeltaIssResidualGradients of certificate.h) and the hinge max(s, 0) of
  /// docs/paper-notes.md#loss-sign by its upper bound δ·log(1 + exp(s/δ)); C¹ (indeed C^∞ away from
  /// degenerate cases) in θ, and equal to Loss for `smoothing` δ = 0. It is ≥ Loss where the residuals
  /// are violated; on the over-fulfilled side the small pull back −ρ⁻·(ν + ε) is taken at ν̃ ≥ ν, so
  /// there it may lie below Loss by up to ρ⁻·Σ_j (ν̃_j − ν_j). `gradient` (overwritten)
  /// is that of the smoothed loss; `parts` holds the EXACT mse, penalty and residuals (so that
  /// parts->mse + parts->penalty = Loss(θ)). Throws std::invalid_argument if δ < 0 or not finite.
  double SmoothedLoss(const RecurrentModel& model, double smoothing, Eigen::VectorXd* gradient,
                      LossParts* parts = nullptr) const;
  /// The smoothed penalty alone (gradient overwritten); the smooth upper bounds ν̃_j if `residuals`.
  double SmoothedPenalty(const RecurrentModel& model, double smoothing, Eigen::VectorXd* gradient,
                         Eigen::VectorXd* residuals) const;
  /// Mini-batch loss MSE_e + penalty for one training experiment (gradient overwritten).
  double ExperimentLoss(const RecurrentModel& model, int e, Eigen::VectorXd* gradient,
                        LossParts* parts = nullptr) const;
  /// The stability penalty alone (gradient overwritten); the exact residuals ν_j if `residuals`.
  double Penalty(const RecurrentModel& model, Eigen::VectorXd* gradient, Eigen::VectorXd* residuals) const;
  /// Residuals of training experiment e (free run minus measurement, k ≥ washout) and, if given,
  /// the row-major Jacobian (ModelSequenceEvaluator::Residuals); storage of num_residuals(e) and
  /// num_residuals(e)·num_params. Calls for different e may run concurrently.
  void ExperimentResiduals(const RecurrentModel& model, int e, double* residuals, double* jacobian_row_major) const;
  /// Mean MSE over the validation split (the early-stopping / model-selection criterion).
  double ValidationMse(const RecurrentModel& model) const;
  /// Mean FIT [%] (eq. example:fit) over the validation split, free run from the zero state after washout.
  double ValidationFit(const RecurrentModel& model) const;

  /// A random initial network of the class and shape (seeded) that starts certified with clearance:
  /// RecurrentModel::InitializeForTraining (its "Training init" block in issmpc/model.h).
  std::unique_ptr<RecurrentModel> InitialModel(std::uint64_t seed) const;

 private:
  // The normalised experiments, the per-experiment evaluators and the fault-injection counter of the
  // robustness tests live in training.cpp; the tests reach the counter through a framework-internal
  // header that is not installed.
  friend struct internal::TrainingProblemAccess;
  /// The penalty of a stack divided by its number of layers (and its gradient, if given).
  static double PerLayer(const RecurrentModel& model, double penalty, Eigen::VectorXd* gradient);
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// FIT [%] of each output j (column): 100 (1 − ‖y_m,j − y_j‖ / ‖y_m,j − mean(y_m,j)‖), eq. (example:fit).
/// A constant measured output gets 100 when the model matches it exactly, else −∞.
Eigen::VectorXd FitPercentPerOutput(const Eigen::MatrixXd& y_measured, const Eigen::MatrixXd& y_model);
/// FIT [%] of several outputs: the mean of FitPercentPerOutput (one output: its FIT).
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
  double loss = 0, mse = 0, r1 = 0, r2 = 0;  ///< r1, r2: LossParts' (the LSTM's residuals)
  std::vector<double> residuals;             ///< every stability residual (LossParts::residuals)
  double validation_mse = 0, validation_fit_percent = 0;
  double wall_time_s = 0;
};

struct TrainingResult {
  TrainingStatus status = TrainingStatus::kFailed;
  std::string message = "Train was not called.";
  /// The selected model (best validation MSE seen, certified before uncertified), of the problem's
  /// class and shape; null when none was reported.
  std::unique_ptr<RecurrentModel> model;
  int iterations = 0;  ///< summed over restarts
  int best_restart = 0;
  double best_validation_mse = 0;
  double wall_time_s = 0;
  std::vector<TrainingIteration> log;
  bool usable() const {
    return status != TrainingStatus::kFailed && model != nullptr && model->state_dim() > 0 && model->AllFinite();
  }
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
  bool Report(int restart, int iteration, const RecurrentModel& model, double loss,
              const TrainingProblem::LossParts& parts);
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
  /// Trains from `initial` (restart index `restart`; a model of problem.shape() of the problem's
  /// class, which the trainer copies with Clone to change), reporting each iteration to `monitor` and
  /// stopping when it returns false. Returns the status of this restart with a message.
  virtual TrainingStatus DoTrain(const TrainingProblem& problem, const RecurrentModel& initial, int restart,
                                 TrainingMonitor* monitor, std::string* message) = 0;
};

}  // namespace issmpc

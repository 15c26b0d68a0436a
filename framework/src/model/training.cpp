#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <typeinfo>

#include "issmpc/error.h"
#include "issmpc/parallel.h"
#include "issmpc/progress.h"
#include "issmpc/trainer.h"
#include "training_testing.h"

namespace issmpc {

std::string TrainingOptions::Validate() const {
  if (model_class.empty()) return "model_class must name a model plugin";
  if (nx < 1) return "nx must be >= 1";
  for (std::size_t l = 0; l < layers.size(); ++l) {
    if (layers[l] < 1) return "layers[" + std::to_string(l) + "] = " + std::to_string(layers[l]) + " must be >= 1";
  }
  if (washout_steps < 0) return "washout_steps must be >= 0";
  if (!(rho_plus >= 0) || !(rho_minus >= 0)) return "rho_plus and rho_minus must be >= 0";
  if (!(clearance >= 0)) return "clearance must be >= 0";
  if (!(u_max > 0)) return "u_max must be > 0";
  if (max_iterations < 1) return "max_iterations must be >= 1";
  if (!(max_wall_time_s > 0)) return "max_wall_time_s must be > 0";
  if (restarts < 1) return "restarts must be >= 1";
  return "";
}

std::vector<int> TrainingOptions::Layers() const { return layers.empty() ? std::vector<int>{nx} : layers; }

const char* ToString(TrainingStatus s) {
  switch (s) {
    case TrainingStatus::kConverged:
      return "converged";
    case TrainingStatus::kEarlyStopped:
      return "early_stopped";
    case TrainingStatus::kIterationLimit:
      return "iteration_limit";
    case TrainingStatus::kTimeLimit:
      return "time_limit";
    case TrainingStatus::kNonFiniteLoss:
      return "non_finite_loss";
    case TrainingStatus::kFailed:
      return "failed";
  }
  return "?";
}

Eigen::VectorXd FitPercentPerOutput(const Eigen::MatrixXd& ym, const Eigen::MatrixXd& y) {
  if (ym.rows() != y.rows() || ym.cols() != y.cols()) {
    throw std::invalid_argument("FitPercentPerOutput: measured " + std::to_string(ym.rows()) + " x " +
                                std::to_string(ym.cols()) + " and model " + std::to_string(y.rows()) + " x " +
                                std::to_string(y.cols()) + " outputs differ in shape");
  }
  Eigen::VectorXd fit(ym.cols());
  for (Eigen::Index j = 0; j < ym.cols(); ++j) {
    const double num = (ym.col(j) - y.col(j)).norm();
    const double den = (ym.col(j).array() - ym.col(j).mean()).matrix().norm();
    fit[j] = den > 0 ? 100.0 * (1.0 - num / den) : (num == 0 ? 100.0 : -INFINITY);
  }
  return fit;
}

double FitPercent(const Eigen::MatrixXd& ym, const Eigen::MatrixXd& y) { return FitPercentPerOutput(ym, y).mean(); }

struct TrainingProblem::Impl {
  TrainingOptions options;
  ModelShape shape;
  const PluginRegistry* registry = nullptr;
  int nu = 0, ny = 0;
  std::vector<Eigen::MatrixXd> u_train, y_train, u_val, y_val;  // normalised
  // One model copy with its sequence evaluator per experiment (scratch storage), so experiments run
  // in parallel without sharing and the sum over experiments is done in a fixed order: the result
  // does not depend on the thread count. Not for concurrent calls on one TrainingProblem, except
  // ExperimentResiduals for different experiments.
  struct Slot {
    std::unique_ptr<RecurrentModel> model;
    std::unique_ptr<ModelSequenceEvaluator> evaluator;
    Eigen::VectorXd theta;
  };
  mutable std::vector<Slot> train_slots, val_slots;
  mutable std::vector<Eigen::VectorXd> grads;
  mutable std::vector<double> values;
  // Fault injection (internal::testing::InjectNonFiniteLossFrom): evaluations counted, NaN from
  // fail_from on (0: never).
  mutable std::atomic<long long> evaluations{0};
  long long fail_from = 0;

  /// True when this evaluation must be NaN (counts it).
  bool NextEvaluationFails() const {
    const long long n = ++evaluations;
    return fail_from > 0 && n >= fail_from;
  }
  /// The slot's evaluator, its model holding `model`'s θ (a new copy for another class or shape).
  static ModelSequenceEvaluator& Bind(Slot* slot, const RecurrentModel& model);
  /// Mean training MSE and, if given, its gradient (overwritten).
  double TrainMse(const RecurrentModel& model, Eigen::VectorXd* gradient) const;
  /// The exact parts of the loss with this MSE and penalty.
  static LossParts Parts(double mse, double penalty, const Eigen::VectorXd& residuals);
};

ModelSequenceEvaluator& TrainingProblem::Impl::Bind(Slot* slot, const RecurrentModel& model) {
  const bool same = slot->model && typeid(*slot->model) == typeid(model) && slot->model->shape() == model.shape() &&
                    slot->model->num_params() == model.num_params();
  if (!same) {
    slot->model = model.Clone();
    slot->evaluator = slot->model->MakeSequenceEvaluator();
    slot->theta.resize(model.num_params());
    return *slot->evaluator;
  }
  model.GetParams(slot->theta);
  slot->model->SetParams(slot->theta);
  return *slot->evaluator;
}

TrainingProblem::LossParts TrainingProblem::Impl::Parts(double mse, double penalty, const Eigen::VectorXd& residuals) {
  LossParts p;
  p.mse = mse;
  p.penalty = penalty;
  p.residuals = residuals;
  p.r1 = residuals.size() > 0 ? residuals[0] : NAN;
  p.r2 = residuals.size() > 1 ? residuals[1] : NAN;
  return p;
}

namespace internal {
void TrainingProblemAccess::InjectNonFiniteLossFrom(TrainingProblem* problem, long long evaluation) {
  if (evaluation < 0)
    throw std::invalid_argument("InjectNonFiniteLossFrom: the evaluation number must be >= 0 (0 = never)");
  problem->impl_->fail_from = evaluation;
}
long long TrainingProblemAccess::LossEvaluations(const TrainingProblem& problem) {
  return problem.impl_->evaluations.load();
}
}  // namespace internal

TrainingProblem::TrainingProblem(const Dataset& ds, const TrainingOptions& options, const PluginRegistry& registry)
    : impl_(std::make_unique<Impl>()) {
  impl_->options = options;
  impl_->registry = &registry;
  const std::string err = options.Validate();
  if (!err.empty()) throw std::invalid_argument("training options: " + err);
  if (!registry.Has(PluginCategory::kModel, options.model_class)) {
    throw InputError("training: " + registry.UnknownPluginMessage(PluginCategory::kModel, options.model_class));
  }
  {
    const auto model = registry.CreateWithDefaults<RecurrentModel>(options.model_class);
    for (ModelCapability c :
         {ModelCapability::kSequenceEvaluator, ModelCapability::kCertificate, ModelCapability::kTrainingPenalty}) {
      const std::string lacks = model->Lacks(c, "training");
      if (!lacks.empty()) throw InputError("training: " + lacks);
    }
  }
  if (!ds.normalization.valid()) throw InputError("training: the data set has no valid normalisation");
  if (ds.train.empty() || ds.validation.empty()) throw InputError("training needs training and validation experiments");
  impl_->nu = ds.num_inputs();
  impl_->ny = ds.num_outputs();
  impl_->shape = ModelShape{impl_->nu, impl_->ny, options.Layers()};
  const std::string bad_shape = impl_->shape.Validate();
  if (!bad_shape.empty()) throw InputError("training: model shape: " + bad_shape);
  auto add = [&](const std::vector<Experiment>& exps, const char* split, std::vector<Eigen::MatrixXd>* u,
                 std::vector<Eigen::MatrixXd>* y) {
    for (std::size_t e = 0; e < exps.size(); ++e) {
      if (exps[e].num_samples() <= options.washout_steps + 1) {
        throw InputError(std::string("training: ") + split + " experiment " + std::to_string(e) + " has " +
                         std::to_string(exps[e].num_samples()) + " samples, not more than the washout (" +
                         std::to_string(options.washout_steps) + ")");
      }
      u->push_back(ds.normalization.NormalizeU(exps[e].u));
      y->push_back(ds.normalization.NormalizeY(exps[e].y));
    }
  };
  add(ds.train, "training", &impl_->u_train, &impl_->y_train);
  add(ds.validation, "validation", &impl_->u_val, &impl_->y_val);
  impl_->train_slots.resize(impl_->u_train.size());
  impl_->val_slots.resize(impl_->u_val.size());
  impl_->grads.resize(impl_->u_train.size());
  impl_->values.resize(std::max(impl_->u_train.size(), impl_->u_val.size()));
}

TrainingProblem::~TrainingProblem() = default;

const TrainingOptions& TrainingProblem::options() const { return impl_->options; }
const ModelShape& TrainingProblem::shape() const { return impl_->shape; }
int TrainingProblem::nu() const { return impl_->nu; }
int TrainingProblem::ny() const { return impl_->ny; }
int TrainingProblem::num_train() const { return static_cast<int>(impl_->u_train.size()); }
int TrainingProblem::num_validation() const { return static_cast<int>(impl_->u_val.size()); }

int TrainingProblem::num_residuals(int e) const {
  return (static_cast<int>(impl_->u_train[e].rows()) - impl_->options.washout_steps) * impl_->ny;
}
int TrainingProblem::total_residuals() const {
  int n = 0;
  for (int e = 0; e < num_train(); ++e) n += num_residuals(e);
  return n;
}

double TrainingProblem::Penalty(const RecurrentModel& model, Eigen::VectorXd* gradient,
                                Eigen::VectorXd* residuals) const {
  Eigen::VectorXd r;
  Eigen::MatrixXd g;
  model.StabilityResiduals(impl_->options.u_max, 0.0, &r, gradient ? &g : nullptr);
  if (residuals) *residuals = r;
  // docs/paper-notes.md#loss-sign: ρ⁺ max(ν + ε, 0) − ρ⁻ min(ν + ε, 0): steep while violated, a small
  // pull back when over-fulfilled, minimum at ν = −ε; a stack's is the mean over its layers.
  double p = 0;
  if (gradient) gradient->setZero(model.num_params());
  Eigen::VectorXd g_j;
  for (Eigen::Index j = 0; j < r.size(); ++j) {
    const double s = r[j] + impl_->options.clearance;
    const double slope = s > 0 ? impl_->options.rho_plus : -impl_->options.rho_minus;
    p += slope * s;
    if (gradient) {
      g_j = g.col(j);  // a vector of its own: the sum runs as for the paper's LSTM, bit for bit
      *gradient += slope * g_j;
    }
  }
  return PerLayer(model, p, gradient);
}

double TrainingProblem::SmoothedPenalty(const RecurrentModel& model, double smoothing, Eigen::VectorXd* gradient,
                                        Eigen::VectorXd* residuals) const {
  if (smoothing == 0) return Penalty(model, gradient, residuals);
  Eigen::VectorXd r;
  Eigen::MatrixXd g;
  model.StabilityResiduals(impl_->options.u_max, smoothing, &r, gradient ? &g : nullptr);
  if (residuals) *residuals = r;
  // docs/paper-notes.md#loss-sign written as (ρ⁺ + ρ⁻)·max(s, 0) − ρ⁻·s, s = ν + ε, with max(s, 0) replaced by its
  // smooth upper bound δ·softplus(s/δ) = δ·(max(s/δ, 0) + log(1 + exp(−|s|/δ))). Its minimum moves
  // from s = 0 to s = δ·log(ρ⁻/ρ⁺) < 0 (deeper inside the certified region).
  const double wsum = impl_->options.rho_plus + impl_->options.rho_minus;
  double p = 0;
  if (gradient) gradient->setZero(model.num_params());
  Eigen::VectorXd g_j;
  for (Eigen::Index j = 0; j < r.size(); ++j) {
    const double s = r[j] + impl_->options.clearance, x = s / smoothing;
    const double softplus = std::max(x, 0.0) + std::log1p(std::exp(-std::abs(x)));
    const double logistic = x >= 0 ? 1.0 / (1.0 + std::exp(-x)) : std::exp(x) / (1.0 + std::exp(x));
    p += wsum * smoothing * softplus - impl_->options.rho_minus * s;
    if (gradient) {
      g_j = g.col(j);
      *gradient += (wsum * logistic - impl_->options.rho_minus) * g_j;
    }
  }
  return PerLayer(model, p, gradient);
}

double TrainingProblem::PerLayer(const RecurrentModel& model, double penalty, Eigen::VectorXd* gradient) {
  // docs/models.md#deep-networks: a stack's penalty is the sum of its layers' penalties divided by L.
  const auto layers = static_cast<double>(model.shape().layers.size());
  if (layers == 1) return penalty;  // the paper's loss, without an operation more
  if (gradient) *gradient /= layers;
  return penalty / layers;
}

double TrainingProblem::SmoothedLoss(const RecurrentModel& model, double smoothing, Eigen::VectorXd* gradient,
                                     LossParts* parts) const {
  if (!(smoothing >= 0) || !std::isfinite(smoothing)) {
    throw std::invalid_argument("TrainingProblem::SmoothedLoss: smoothing must be finite and >= 0, got " +
                                std::to_string(smoothing));
  }
  if (smoothing == 0) return Loss(model, gradient, parts);
  const double mse = impl_->TrainMse(model, gradient);
  Eigen::VectorXd pg;
  const double pen = SmoothedPenalty(model, smoothing, gradient ? &pg : nullptr, nullptr);
  if (gradient) *gradient += pg;
  if (parts) {
    Eigen::VectorXd r;
    const double exact = Penalty(model, nullptr, &r);
    *parts = Impl::Parts(mse, exact, r);
  }
  return mse + pen;
}

double TrainingProblem::Impl::TrainMse(const RecurrentModel& model, Eigen::VectorXd* gradient) const {
  const int E = static_cast<int>(u_train.size());
  const int P = model.num_params();
  if (NextEvaluationFails()) {
    if (gradient) gradient->setConstant(P, NAN);
    return NAN;
  }
  const Eigen::VectorXd x0 = Eigen::VectorXd::Zero(model.state_dim());
  ParallelFor(E, options.jobs, [&](int e) {
    Eigen::VectorXd* g = nullptr;
    if (gradient) {
      grads[e].setZero(P);
      g = &grads[e];
    }
    values[e] = Bind(&train_slots[e], model).Mse(u_train[e], y_train[e], options.washout_steps, x0, g);
  });
  double mse = 0;
  for (int e = 0; e < E; ++e) mse += values[e];
  mse /= E;
  if (gradient) {
    gradient->setZero(P);
    for (int e = 0; e < E; ++e) *gradient += grads[e];
    *gradient /= E;
  }
  return mse;
}

double TrainingProblem::Loss(const RecurrentModel& model, Eigen::VectorXd* gradient, LossParts* parts) const {
  const double mse = impl_->TrainMse(model, gradient);  // gradient (if any) now holds ∂MSE/∂θ
  Eigen::VectorXd pg, r;
  const double pen = Penalty(model, gradient ? &pg : nullptr, &r);
  if (gradient) *gradient += pg;
  if (parts) *parts = Impl::Parts(mse, pen, r);
  return mse + pen;
}

double TrainingProblem::ExperimentLoss(const RecurrentModel& model, int e, Eigen::VectorXd* gradient,
                                       LossParts* parts) const {
  const Eigen::VectorXd x0 = Eigen::VectorXd::Zero(model.state_dim());
  Eigen::VectorXd pg, r;
  const double pen = Penalty(model, gradient ? &pg : nullptr, &r);
  if (gradient) gradient->setZero(model.num_params());
  double mse = Impl::Bind(&impl_->train_slots[e], model)
                   .Mse(impl_->u_train[e], impl_->y_train[e], impl_->options.washout_steps, x0, gradient);
  if (impl_->NextEvaluationFails()) {
    mse = NAN;
    if (gradient) gradient->setConstant(NAN);
  }
  if (gradient) *gradient += pg;
  if (parts) *parts = Impl::Parts(mse, pen, r);
  return mse + pen;
}

void TrainingProblem::ExperimentResiduals(const RecurrentModel& model, int e, double* residuals,
                                          double* jacobian) const {
  const Eigen::VectorXd x0 = Eigen::VectorXd::Zero(model.state_dim());
  Impl::Bind(&impl_->train_slots[e], model)
      .Residuals(impl_->u_train[e], impl_->y_train[e], impl_->options.washout_steps, x0, residuals, jacobian);
  if (impl_->NextEvaluationFails()) residuals[0] = NAN;
}

double TrainingProblem::ValidationMse(const RecurrentModel& model) const {
  const int E = num_validation();
  const Eigen::VectorXd x0 = Eigen::VectorXd::Zero(model.state_dim());
  ParallelFor(E, impl_->options.jobs, [&](int e) {
    impl_->values[e] = Impl::Bind(&impl_->val_slots[e], model)
                           .Mse(impl_->u_val[e], impl_->y_val[e], impl_->options.washout_steps, x0, nullptr);
  });
  double s = 0;
  for (int e = 0; e < E; ++e) s += impl_->values[e];
  return s / E;
}

double TrainingProblem::ValidationFit(const RecurrentModel& model) const {
  const Eigen::VectorXd x0 = Eigen::VectorXd::Zero(model.state_dim());
  double s = 0;
  const int w = impl_->options.washout_steps;
  for (int e = 0; e < num_validation(); ++e) {
    const Eigen::MatrixXd y = model.Simulate(impl_->u_val[e], x0);
    const int T = static_cast<int>(y.rows());
    s += FitPercent(impl_->y_val[e].bottomRows(T - w), y.bottomRows(T - w));
  }
  return s / num_validation();
}

std::unique_ptr<RecurrentModel> TrainingProblem::InitialModel(std::uint64_t seed) const {
  // Training starts inside the certified region (with the clearance) and the penalty keeps it there.
  std::unique_ptr<RecurrentModel> m = impl_->registry->CreateWithDefaults<RecurrentModel>(impl_->options.model_class);
  m->InitializeForTraining(impl_->shape, seed, impl_->options.u_max, impl_->options.clearance);
  return m;
}

// ---- monitor ----------------------------------------------------------------------------------------

struct TrainingMonitor::Impl {
  Impl(const TrainingProblem& p, const TrainingOptions& o, TrainingResult* r)
      : problem(p), options(o), result(r), start(std::chrono::steady_clock::now()) {}
  const TrainingProblem& problem;
  const TrainingOptions& options;
  TrainingResult* result;
  std::chrono::steady_clock::time_point start;
  int since_improvement = 0;
  double restart_best = std::numeric_limits<double>::infinity();
  bool has_best = false;
};

TrainingMonitor::TrainingMonitor(const TrainingProblem& problem, const TrainingOptions& options, TrainingResult* result)
    : impl_(std::make_unique<Impl>(problem, options, result)) {}
TrainingMonitor::~TrainingMonitor() = default;

double TrainingMonitor::elapsed_s() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - impl_->start).count();
}
bool TrainingMonitor::out_of_time() const { return elapsed_s() >= impl_->options.max_wall_time_s; }
int TrainingMonitor::iterations_since_improvement() const { return impl_->since_improvement; }
void TrainingMonitor::StartRestart() {
  impl_->since_improvement = 0;
  impl_->restart_best = std::numeric_limits<double>::infinity();
}

bool TrainingMonitor::Report(int restart, int iteration, const RecurrentModel& model, double loss,
                             const TrainingProblem::LossParts& parts) {
  TrainingIteration it;
  it.restart = restart;
  it.iteration = iteration;
  it.loss = loss;
  it.mse = parts.mse;
  it.r1 = parts.r1;
  it.r2 = parts.r2;
  it.residuals.assign(parts.residuals.data(), parts.residuals.data() + parts.residuals.size());
  it.wall_time_s = elapsed_s();
  const bool finite = std::isfinite(loss) && model.AllFinite();
  if (finite) {
    it.validation_mse = impl_->problem.ValidationMse(model);
    it.validation_fit_percent = impl_->problem.ValidationFit(model);
  } else {
    it.validation_mse = it.validation_fit_percent = NAN;
  }
  impl_->result->log.push_back(it);
  ++impl_->result->iterations;
  if (!finite) return false;
  // Selection on the validation split: a certified model (every residual negative: the LSTM's
  // r1, r2 < 0) always beats an uncertified one; among equals, the lower validation MSE wins.
  const bool certified = parts.residuals.size() > 0 && (parts.residuals.array() < 0).all();
  const double key = it.validation_mse + (certified ? 0.0 : 1e6);
  if (!impl_->has_best || key < impl_->result->best_validation_mse) {
    impl_->result->best_validation_mse = key;
    impl_->result->model = model.Clone();
    impl_->result->best_restart = restart;
    impl_->has_best = true;
  }
  if (it.validation_mse < impl_->restart_best - 1e-12) {
    impl_->restart_best = it.validation_mse;
    impl_->since_improvement = 0;
  } else {
    ++impl_->since_improvement;
  }
  if (ProgressLineWanted(impl_->options.progress)) {
    char line[160];
    char residuals[48];
    if (parts.residuals.size() == 2) {
      std::snprintf(residuals, sizeof residuals, "r1 %+.3f  r2 %+.3f", parts.r1, parts.r2);
    } else {
      std::snprintf(residuals, sizeof residuals, "max residual %+.3f",
                    parts.residuals.size() > 0 ? parts.residuals.maxCoeff() : NAN);
    }
    std::snprintf(line, sizeof line, "restart %d  it %4d  loss %.3e  mse %.3e  %s  val FIT %.2f %%  %.0f s ", restart,
                  iteration, loss, parts.mse, residuals, it.validation_fit_percent, it.wall_time_s);
    WriteProgressLine("train", line);
  }
  return !out_of_time();
}

// ---- trainer seam -----------------------------------------------------------------------------------

TrainingResult Trainer::Train(const TrainingProblem& problem) {
  const TrainingOptions& opt = problem.options();
  const std::string err = opt.Validate();
  if (!err.empty()) throw std::invalid_argument("training options: " + err);
  TrainingResult result;
  result.best_validation_mse = std::numeric_limits<double>::infinity();
  TrainingMonitor monitor(problem, opt, &result);
  std::ostringstream messages;
  TrainingStatus best_status = TrainingStatus::kFailed;
  for (int r = 0; r < opt.restarts; ++r) {
    if (r > 0 && monitor.out_of_time()) break;
    monitor.StartRestart();
    const std::unique_ptr<RecurrentModel> initial =
        problem.InitialModel(opt.seed + 7919ULL * static_cast<std::uint64_t>(r));
    std::string message;
    TrainingStatus s;
    try {
      s = DoTrain(problem, *initial, r, &monitor, &message);
    } catch (const InputError&) {
      throw;  // a plugin option the user wrote
    } catch (const std::logic_error&) {
      throw;  // API misuse (std::invalid_argument is one): not a failed restart
    } catch (const std::exception& e) {
      s = TrainingStatus::kFailed;
      message = e.what();
    }
    if (opt.restarts > 1) messages << "restart " << r << ": ";
    messages << ToString(s) << (message.empty() ? "" : " (" + message + ")") << (r + 1 < opt.restarts ? "; " : "");
    if (result.best_restart == r) best_status = s;
  }
  if (ProgressLineWanted(opt.progress)) ClearProgressLine();
  result.wall_time_s = monitor.elapsed_s();
  if (!result.model || result.model->state_dim() == 0 || !result.model->AllFinite()) {
    result.status = TrainingStatus::kFailed;
    result.message = "no finite model was produced: " + messages.str();
  } else {
    // The kept model's validation MSE without the certification offset used for ranking.
    result.best_validation_mse = problem.ValidationMse(*result.model);
    result.status = best_status == TrainingStatus::kFailed ? TrainingStatus::kNonFiniteLoss : best_status;
    result.message = messages.str();
  }
  return result;
}

}  // namespace issmpc

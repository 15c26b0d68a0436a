#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "issmpc/error.h"
#include "issmpc/parallel.h"
#include "issmpc/progress.h"
#include "issmpc/trainer.h"

namespace issmpc {

std::string TrainingOptions::Validate() const {
  if (nx < 1) return "nx must be >= 1";
  if (washout_steps < 0) return "washout_steps must be >= 0";
  if (!(rho_plus >= 0) || !(rho_minus >= 0)) return "rho_plus and rho_minus must be >= 0";
  if (!(clearance >= 0)) return "clearance must be >= 0";
  if (!(u_max > 0)) return "u_max must be > 0";
  if (max_iterations < 1) return "max_iterations must be >= 1";
  if (!(max_wall_time_s > 0)) return "max_wall_time_s must be > 0";
  if (restarts < 1) return "restarts must be >= 1";
  return "";
}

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

double FitPercent(const Eigen::MatrixXd& ym, const Eigen::MatrixXd& y) {
  const Eigen::RowVectorXd mean = ym.colwise().mean();
  const double num = (ym - y).norm();
  const double den = (ym.rowwise() - mean).norm();
  return den > 0 ? 100.0 * (1.0 - num / den) : (num == 0 ? 100.0 : -INFINITY);
}

struct TrainingProblem::Impl {
  // One evaluator per experiment (scratch storage), so experiments run in parallel without sharing
  // and the sum over experiments is done in a fixed order: the result does not depend on the thread
  // count. Not for concurrent calls on one TrainingProblem.
  mutable std::vector<LstmSequenceEvaluator> train_eval, val_eval;
  mutable std::vector<Eigen::VectorXd> grads;
  mutable std::vector<double> values;
  // Fault injection (InjectNonFiniteLossFrom): evaluations counted, NaN from fail_from on (0: never).
  mutable std::atomic<long long> evaluations{0};
  long long fail_from = 0;
};

void TrainingProblem::InjectNonFiniteLossFrom(long long evaluation) {
  if (evaluation < 0) throw InputError("InjectNonFiniteLossFrom: the evaluation number must be >= 0 (0 = never)");
  impl_->fail_from = evaluation;
}
long long TrainingProblem::loss_evaluations() const { return impl_->evaluations.load(); }
bool TrainingProblem::NextEvaluationFails() const {
  const long long n = ++impl_->evaluations;
  return impl_->fail_from > 0 && n >= impl_->fail_from;
}

TrainingProblem::TrainingProblem(const Dataset& ds, const TrainingOptions& options)
    : impl_(std::make_unique<Impl>()), options_(options) {
  const std::string err = options.Validate();
  if (!err.empty()) throw InputError("training options: " + err);
  if (!ds.normalization.valid()) throw InputError("training: the data set has no valid normalisation");
  if (ds.train.empty() || ds.validation.empty()) throw InputError("training needs training and validation experiments");
  nu_ = ds.num_inputs();
  ny_ = ds.num_outputs();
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
  add(ds.train, "training", &u_train_, &y_train_);
  add(ds.validation, "validation", &u_val_, &y_val_);
  impl_->train_eval.resize(u_train_.size());
  impl_->val_eval.resize(u_val_.size());
  impl_->grads.resize(u_train_.size());
  impl_->values.resize(std::max(u_train_.size(), u_val_.size()));
}

TrainingProblem::~TrainingProblem() = default;

int TrainingProblem::num_residuals(int e) const {
  return (static_cast<int>(u_train_[e].rows()) - options_.washout_steps) * ny_;
}
int TrainingProblem::total_residuals() const {
  int n = 0;
  for (int e = 0; e < num_train(); ++e) n += num_residuals(e);
  return n;
}

double TrainingProblem::Penalty(const LstmModel& model, Eigen::VectorXd* gradient, double* r1_out,
                                double* r2_out) const {
  double r[2];
  Eigen::VectorXd g[2];
  DeltaIssResidualGradients(model, options_.u_max, &r[0], &r[1], gradient ? &g[0] : nullptr,
                            gradient ? &g[1] : nullptr);
  if (r1_out) *r1_out = r[0];
  if (r2_out) *r2_out = r[1];
  // docs/paper-notes.md#loss-sign: ρ⁺ max(r + ε, 0) − ρ⁻ min(r + ε, 0): steep while violated, a small pull back
  // when over-fulfilled, minimum at r = −ε.
  double p = 0;
  if (gradient) gradient->setZero(model.num_params());
  for (int j = 0; j < 2; ++j) {
    const double s = r[j] + options_.clearance;
    const double slope = s > 0 ? options_.rho_plus : -options_.rho_minus;
    p += slope * s;
    if (gradient) *gradient += slope * g[j];
  }
  return p;
}

double TrainingProblem::SmoothedPenalty(const LstmModel& model, double smoothing, Eigen::VectorXd* gradient,
                                        double* r1_out, double* r2_out) const {
  if (smoothing == 0) return Penalty(model, gradient, r1_out, r2_out);
  double r[2];
  Eigen::VectorXd g[2];
  SmoothDeltaIssResidualGradients(model, options_.u_max, smoothing, &r[0], &r[1], gradient ? &g[0] : nullptr,
                                  gradient ? &g[1] : nullptr);
  if (r1_out) *r1_out = r[0];
  if (r2_out) *r2_out = r[1];
  // docs/paper-notes.md#loss-sign written as (ρ⁺ + ρ⁻)·max(s, 0) − ρ⁻·s, s = r + ε, with max(s, 0) replaced by its
  // smooth upper bound δ·softplus(s/δ) = δ·(max(s/δ, 0) + log(1 + exp(−|s|/δ))). Its minimum moves
  // from s = 0 to s = δ·log(ρ⁻/ρ⁺) < 0 (deeper inside the certified region).
  const double wsum = options_.rho_plus + options_.rho_minus;
  double p = 0;
  if (gradient) gradient->setZero(model.num_params());
  for (int j = 0; j < 2; ++j) {
    const double s = r[j] + options_.clearance, x = s / smoothing;
    const double softplus = std::max(x, 0.0) + std::log1p(std::exp(-std::abs(x)));
    const double logistic = x >= 0 ? 1.0 / (1.0 + std::exp(-x)) : std::exp(x) / (1.0 + std::exp(x));
    p += wsum * smoothing * softplus - options_.rho_minus * s;
    if (gradient) *gradient += (wsum * logistic - options_.rho_minus) * g[j];
  }
  return p;
}

double TrainingProblem::SmoothedLoss(const LstmModel& model, double smoothing, Eigen::VectorXd* gradient,
                                     LossParts* parts) const {
  if (!(smoothing >= 0) || !std::isfinite(smoothing)) {
    throw InputError("TrainingProblem::SmoothedLoss: smoothing must be finite and >= 0, got " +
                     std::to_string(smoothing));
  }
  if (smoothing == 0) return Loss(model, gradient, parts);
  const double mse = TrainMse(model, gradient);
  Eigen::VectorXd pg;
  const double pen = SmoothedPenalty(model, smoothing, gradient ? &pg : nullptr, nullptr, nullptr);
  if (gradient) *gradient += pg;
  if (parts) {
    double r1 = 0, r2 = 0;
    const double exact = Penalty(model, nullptr, &r1, &r2);
    *parts = {mse, exact, r1, r2};
  }
  return mse + pen;
}

double TrainingProblem::TrainMse(const LstmModel& model, Eigen::VectorXd* gradient) const {
  const int E = num_train();
  const int P = model.num_params();
  if (NextEvaluationFails()) {
    if (gradient) gradient->setConstant(P, NAN);
    return NAN;
  }
  const Eigen::VectorXd x0 = Eigen::VectorXd::Zero(model.nx());
  ParallelFor(E, options_.jobs, [&](int e) {
    Eigen::VectorXd* g = nullptr;
    if (gradient) {
      impl_->grads[e].setZero(P);
      g = &impl_->grads[e];
    }
    impl_->values[e] = impl_->train_eval[e].Mse(model, u_train_[e], y_train_[e], options_.washout_steps, x0, x0, g);
  });
  double mse = 0;
  for (int e = 0; e < E; ++e) mse += impl_->values[e];
  mse /= E;
  if (gradient) {
    gradient->setZero(P);
    for (int e = 0; e < E; ++e) *gradient += impl_->grads[e];
    *gradient /= E;
  }
  return mse;
}

double TrainingProblem::Loss(const LstmModel& model, Eigen::VectorXd* gradient, LossParts* parts) const {
  const double mse = TrainMse(model, gradient);  // gradient (if any) now holds ∂MSE/∂θ
  Eigen::VectorXd pg;
  double r1 = 0, r2 = 0;
  const double pen = Penalty(model, gradient ? &pg : nullptr, &r1, &r2);
  if (gradient) *gradient += pg;
  if (parts) *parts = {mse, pen, r1, r2};
  return mse + pen;
}

double TrainingProblem::ExperimentLoss(const LstmModel& model, int e, Eigen::VectorXd* gradient,
                                       LossParts* parts) const {
  const Eigen::VectorXd x0 = Eigen::VectorXd::Zero(model.nx());
  Eigen::VectorXd pg;
  double r1 = 0, r2 = 0;
  const double pen = Penalty(model, gradient ? &pg : nullptr, &r1, &r2);
  if (gradient) gradient->setZero(model.num_params());
  double mse = impl_->train_eval[e].Mse(model, u_train_[e], y_train_[e], options_.washout_steps, x0, x0, gradient);
  if (NextEvaluationFails()) {
    mse = NAN;
    if (gradient) gradient->setConstant(NAN);
  }
  if (gradient) *gradient += pg;
  if (parts) *parts = {mse, pen, r1, r2};
  return mse + pen;
}

void TrainingProblem::ExperimentResiduals(const LstmModel& model, int e, double* residuals, double* jacobian) const {
  const Eigen::VectorXd x0 = Eigen::VectorXd::Zero(model.nx());
  impl_->train_eval[e].Residuals(model, u_train_[e], y_train_[e], options_.washout_steps, x0, x0, residuals, jacobian);
  if (NextEvaluationFails()) residuals[0] = NAN;
}

double TrainingProblem::ValidationMse(const LstmModel& model) const {
  const int E = num_validation();
  const Eigen::VectorXd x0 = Eigen::VectorXd::Zero(model.nx());
  ParallelFor(E, options_.jobs, [&](int e) {
    impl_->values[e] = impl_->val_eval[e].Mse(model, u_val_[e], y_val_[e], options_.washout_steps, x0, x0, nullptr);
  });
  double s = 0;
  for (int e = 0; e < E; ++e) s += impl_->values[e];
  return s / E;
}

double TrainingProblem::ValidationFit(const LstmModel& model) const {
  const Eigen::VectorXd x0 = Eigen::VectorXd::Zero(model.nx());
  double s = 0;
  const int w = options_.washout_steps;
  for (int e = 0; e < num_validation(); ++e) {
    const Eigen::MatrixXd y = model.Simulate(u_val_[e], x0, x0);
    const int T = static_cast<int>(y.rows());
    s += FitPercent(y_val_[e].bottomRows(T - w), y.bottomRows(T - w));
  }
  return s / num_validation();
}

LstmModel TrainingProblem::InitialModel(std::uint64_t seed) const {
  // Random weights, then shrink until the network is δISS with the clearance: training starts
  // inside the certified region and the penalty keeps it there.
  LstmModel m = LstmModel::Random(options_.nx, nu_, ny_, seed, 0.5);
  for (int k = 0; k < 60; ++k) {
    const LstmCertificate c = Certify(m, options_.u_max);
    if (c.r1 < -options_.clearance && c.r2 < -options_.clearance) break;
    m.W *= 0.85;
    m.U *= 0.85;
    m.b *= 0.85;
  }
  return m;
}

// ---- monitor ----------------------------------------------------------------------------------------

TrainingMonitor::TrainingMonitor(const TrainingProblem& problem, const TrainingOptions& options, TrainingResult* result)
    : problem_(problem), options_(options), result_(result), start_(std::chrono::steady_clock::now()) {}

double TrainingMonitor::elapsed_s() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

bool TrainingMonitor::Report(int restart, int iteration, const LstmModel& model, double loss,
                             const TrainingProblem::LossParts& parts) {
  TrainingIteration it;
  it.restart = restart;
  it.iteration = iteration;
  it.loss = loss;
  it.mse = parts.mse;
  it.r1 = parts.r1;
  it.r2 = parts.r2;
  it.wall_time_s = elapsed_s();
  const bool finite = std::isfinite(loss) && model.AllFinite();
  if (finite) {
    it.validation_mse = problem_.ValidationMse(model);
    it.validation_fit_percent = problem_.ValidationFit(model);
  } else {
    it.validation_mse = it.validation_fit_percent = NAN;
  }
  result_->log.push_back(it);
  ++result_->iterations;
  if (!finite) return false;
  // Selection on the validation split: a δISS-certified model always beats an uncertified one;
  // among equals, the lower validation MSE wins.
  const bool certified = parts.r1 < 0 && parts.r2 < 0;
  const double key = it.validation_mse + (certified ? 0.0 : 1e6);
  if (!has_best_ || key < result_->best_validation_mse) {
    result_->best_validation_mse = key;
    result_->model = model;
    result_->best_restart = restart;
    has_best_ = true;
  }
  if (it.validation_mse < restart_best_ - 1e-12) {
    restart_best_ = it.validation_mse;
    since_improvement_ = 0;
  } else {
    ++since_improvement_;
  }
  if (ProgressLineWanted(options_.progress)) {
    char line[160];
    std::snprintf(line, sizeof line, "restart %d  it %4d  loss %.3e  mse %.3e  r1 %+.3f  r2 %+.3f  val FIT %.2f %%  %.0f s ",
                  restart, iteration, loss, parts.mse, parts.r1, parts.r2, it.validation_fit_percent, it.wall_time_s);
    WriteProgressLine("train", line);
  }
  return !out_of_time();
}

// ---- trainer seam -----------------------------------------------------------------------------------

TrainingResult Trainer::Train(const TrainingProblem& problem) {
  const TrainingOptions& opt = problem.options();
  const std::string err = opt.Validate();
  if (!err.empty()) throw InputError("training options: " + err);
  TrainingResult result;
  result.best_validation_mse = std::numeric_limits<double>::infinity();
  TrainingMonitor monitor(problem, opt, &result);
  std::ostringstream messages;
  TrainingStatus best_status = TrainingStatus::kFailed;
  for (int r = 0; r < opt.restarts; ++r) {
    if (r > 0 && monitor.out_of_time()) break;
    monitor.StartRestart();
    const LstmModel initial = problem.InitialModel(opt.seed + 7919ULL * static_cast<std::uint64_t>(r));
    std::string message;
    TrainingStatus s;
    try {
      s = DoTrain(problem, initial, r, &monitor, &message);
    } catch (const InputError&) {
      throw;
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
  if (result.model.nx() == 0 || !result.model.AllFinite()) {
    result.status = TrainingStatus::kFailed;
    result.message = "no finite model was produced: " + messages.str();
  } else {
    // The kept model's validation MSE without the certification offset used for ranking.
    result.best_validation_mse = problem.ValidationMse(result.model);
    result.status = best_status == TrainingStatus::kFailed ? TrainingStatus::kNonFiniteLoss : best_status;
    result.message = messages.str();
  }
  return result;
}

}  // namespace issmpc

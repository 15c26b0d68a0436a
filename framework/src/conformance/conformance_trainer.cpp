// The trainer conformance checks (docs/writing-a-plugin.md, "Conformance checks: plant, observer,
// trainer"): what issmpc/trainer.h promises and a trainer plugin must keep.
//
// The data: the certified pH LSTM (FixtureModel(), n_x = 7) as the teacher, forced by steps in its
// admissible input range; 3 training, 1 validation and 1 test experiment of 80 samples, noise-free,
// in physical units with the fixture's normalisation. The student is small (n_x = 2, washout 10),
// trained on one thread (the thread count must not change the numbers, but one thread keeps the
// checks cheap) with a budget of a few iterations: each check takes well under a second. The student
// is the paper's class (lstm); every_model_class trains a student of each model class of the registry
// (the trainer must work through the model seam, issmpc/model.h, not on one class).
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "check_util.h"
#include "checks.h"
#include "fixture.h"
#include "issmpc/dataset.h"
#include "issmpc/error.h"
#include "issmpc/text.h"
#include "issmpc/trainer.h"
#include "training_testing.h"  // framework-internal (framework/src/model): the non-finite loss hook

namespace issmpc::conformance {
namespace {

constexpr int kNx = 2;
constexpr int kSamples = 80;
constexpr int kWashout = 10;
constexpr int kShortIterations = 5;
/// The wall-clock budget of the budget check, s, and its iteration limit (not reached in the budget).
constexpr double kBudgetS = 0.3;
constexpr int kManyIterations = 1000000;
/// Overshoot allowed past the budget: the monitor is asked once per iteration, so a trainer may run
/// one more iteration (the allowance is twice the longest one logged) and then wind down (0.5 s).
constexpr double kOvershootFloorS = 0.5;

Experiment TeacherExperiment(const ModelFile& f, int e) {
  const int nu = f.model->nu();
  const Eigen::MatrixXd u_n =
      StepSequence(Eigen::VectorXd::Constant(nu, -1.0), Eigen::VectorXd::Constant(nu, 1.0), kSamples, 4, e);
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(f.model->state_dim());
  Experiment ex;
  ex.u = f.normalization.DenormalizeU(u_n);
  ex.y = f.normalization.DenormalizeY(f.model->Simulate(u_n, zero));
  ex.y_clean = ex.y;
  return ex;
}

const Dataset& TeacherData() {
  static const Dataset d = [] {
    const ModelFile& f = FixtureModel();
    Dataset ds;
    ds.sample_time_s = f.sample_time_s;
    ds.input_names = f.input_names;
    ds.output_names = f.output_names;
    for (int e = 0; e < 3; ++e) ds.train.push_back(TeacherExperiment(f, e));
    ds.validation.push_back(TeacherExperiment(f, 3));
    ds.test.push_back(TeacherExperiment(f, 4));
    ds.normalization = f.normalization;
    return ds;
  }();
  return d;
}

TrainingOptions ShortOptions() {
  TrainingOptions o;
  o.nx = kNx;
  o.washout_steps = kWashout;
  o.seed = 1;
  o.max_iterations = kShortIterations;
  o.max_wall_time_s = 60;
  o.restarts = 1;
  o.jobs = 1;
  o.progress = false;
  return o;
}

/// The registry of the model classes (CheckTarget::registry).
const PluginRegistry& Registry(const CheckTarget& t) {
  if (t.registry == nullptr) {
    throw std::logic_error("the trainer checks need CheckTarget::registry (the model classes to train)");
  }
  return *t.registry;
}

/// Train's message is "<status> (<the trainer's message>)" (training.cpp): the status alone means
/// the trainer said nothing.
bool TrainerSaidSomething(const TrainingResult& r) { return !r.message.empty() && r.message != ToString(r.status); }

std::string Summary(const TrainingResult& r) {
  return std::string(ToString(r.status)) + " after " + std::to_string(r.iterations) + " iterations in " +
         Num(r.wall_time_s, 3) + " s: " + r.message;
}

// ---- short_budget_returns_model ---------------------------------------------------------------------

void CheckShortBudget(const CheckTarget& t, CheckContext* ctx) {
  const TrainingOptions o = ShortOptions();
  const TrainingProblem problem(TeacherData(), o, Registry(t));
  const TrainingResult r = t.Make<Trainer>()->Train(problem);
  if (!ctx->Expect(r.status != TrainingStatus::kFailed && r.usable(), "no usable model: " + Summary(r))) return;
  ctx->Expect(TrainerSaidSomething(r), "the trainer's message is empty (Train says only '" + r.message + "')");
  const ModelShape& got = r.model->shape();
  ctx->Expect(got == problem.shape() && got.layers == std::vector<int>{kNx},
              "the model has layers of " + std::to_string(got.layers.size()) + " and n_u = " + std::to_string(got.nu) +
                  ", n_y = " + std::to_string(got.ny) + "; asked for one layer of n_x = " + std::to_string(kNx) + ", " +
                  std::to_string(problem.nu()) + ", " + std::to_string(problem.ny()));
  ctx->Expect(r.model->AllFinite() && std::isfinite(r.best_validation_mse),
              "the model or its validation MSE is not finite");
  ctx->Expect(r.iterations == static_cast<int>(r.log.size()),
              std::to_string(r.iterations) + " iterations but " + std::to_string(r.log.size()) + " log entries");
  // Iteration 0 (the initial network) may be reported too: at most max_iterations + 1 per restart.
  ctx->Expect(r.iterations >= 1 && r.iterations <= (o.max_iterations + 1) * o.restarts,
              std::to_string(r.iterations) + " iterations reported for max_iterations = " +
                  std::to_string(o.max_iterations) + " (1 to max_iterations + 1 expected)");
  ctx->Note(Summary(r));
}

// ---- same_seed_same_model ---------------------------------------------------------------------------

/// "" if the runs are bit-identical (weights and every logged loss), else what differs.
std::string Difference(const TrainingResult& a, const TrainingResult& b) {
  Eigen::VectorXd wa(a.model->num_params()), wb(b.model->num_params());
  a.model->GetParams(wa);
  if (wb.size() == wa.size()) b.model->GetParams(wb);
  if (wa.size() != wb.size() || !BitEqual(wa, wb)) return "the weights differ";
  if (a.log.size() != b.log.size())
    return std::to_string(a.log.size()) + " vs " + std::to_string(b.log.size()) + " iterations";
  for (std::size_t i = 0; i < a.log.size(); ++i) {
    const double x = a.log[i].loss, y = b.log[i].loss;
    if (!(x == y || (std::isnan(x) && std::isnan(y)))) return "the loss of iteration " + std::to_string(i) + " differs";
  }
  return "";
}

void CheckDeterministic(const CheckTarget& t, CheckContext* ctx) {
  const TrainingProblem problem(TeacherData(), ShortOptions(), Registry(t));
  const auto a = t.Make<Trainer>();
  const TrainingResult first = a->Train(problem);
  const TrainingResult fresh = t.Make<Trainer>()->Train(problem);
  const TrainingResult reused = a->Train(problem);
  if (!ctx->Expect(first.usable(), "no usable model: " + Summary(first))) return;
  const std::string d_fresh = Difference(first, fresh), d_reused = Difference(first, reused);
  ctx->Expect(d_fresh.empty(), "the same seed on a second trainer object gave another model: " + d_fresh);
  ctx->Expect(d_reused.empty(),
              "the same seed on the same trainer object, trained again, gave another model: " + d_reused);
  ctx->Note("3 runs of seed 1 bit-identical (" + std::to_string(first.iterations) + " iterations)");
}

// ---- wall_time_budget_respected ---------------------------------------------------------------------

void CheckBudget(const CheckTarget& t, CheckContext* ctx) {
  TrainingOptions o = ShortOptions();
  o.max_iterations = kManyIterations;
  o.max_wall_time_s = kBudgetS;
  const TrainingProblem problem(TeacherData(), o, Registry(t));
  const TrainingResult r = t.Make<Trainer>()->Train(problem);
  double longest = 0, previous = 0;
  for (const TrainingIteration& it : r.log) {
    longest = std::max(longest, it.wall_time_s - previous);
    previous = it.wall_time_s;
  }
  const double limit = kBudgetS + std::max(kOvershootFloorS, 2 * longest);
  ctx->Expect(r.wall_time_s <= limit, "the wall-clock budget of " + Num(kBudgetS) + " s was overrun: " + Summary(r) +
                                          " (allowed up to " + Num(limit, 3) +
                                          " s: the budget plus twice the longest "
                                          "iteration, " +
                                          Num(longest, 3) + " s, or " + Num(kOvershootFloorS) + " s)");
  if (r.wall_time_s >= kBudgetS && r.iterations < kManyIterations) {
    ctx->Expect(r.status == TrainingStatus::kTimeLimit,
                "the budget was used up but the status is not time_limit: " + Summary(r));
  }
  ctx->Expect(r.usable(), "no usable model: " + Summary(r));
  ctx->Note(Summary(r));
}

// ---- non_finite_loss_handled ------------------------------------------------------------------------

void CheckNonFiniteLoss(const CheckTarget& t, CheckContext* ctx) {
  TrainingOptions o = ShortOptions();
  o.max_iterations = 20;
  const TrainingProblem clean(TeacherData(), o, Registry(t));
  const TrainingResult reference = t.Make<Trainer>()->Train(clean);
  const long long evaluations = internal::testing::LossEvaluations(clean);
  if (evaluations < 4) {
    ctx->Skip("the trainer evaluated the training loss only " + std::to_string(evaluations) +
              " times in 20 iterations: no room to make it non-finite half-way");
    return;
  }
  // From half-way on every training loss, gradient and residual is NaN, as if the iterates diverged.
  TrainingProblem faulty(TeacherData(), o, Registry(t));
  internal::testing::InjectNonFiniteLossFrom(&faulty, evaluations / 2);
  const TrainingResult r = t.Make<Trainer>()->Train(faulty);
  ctx->Expect(r.status == TrainingStatus::kNonFiniteLoss || r.status == TrainingStatus::kFailed,
              "the loss turned NaN from evaluation " + std::to_string(evaluations / 2) +
                  " on, but the status is not non_finite_loss: " + Summary(r));
  ctx->Expect(TrainerSaidSomething(r), "the trainer's message is empty (Train says only '" + r.message + "')");
  ctx->Expect(!r.usable() || r.model->AllFinite(), "a usable result with a non-finite model");
  int non_finite = 0;
  for (const TrainingIteration& it : r.log) non_finite += std::isfinite(it.loss) ? 0 : 1;
  ctx->Expect(non_finite == 0 || (non_finite == 1 && !std::isfinite(r.log.back().loss)),
              "the trainer went on after the monitor answered false to a non-finite loss (" +
                  std::to_string(non_finite) + " non-finite iterations logged)");
  ctx->Note("fault from evaluation " + std::to_string(evaluations / 2) + " of " + std::to_string(evaluations) + ": " +
            Summary(r) + " (reference: " + std::to_string(reference.iterations) + " iterations)");
}

// ---- every_model_class ------------------------------------------------------------------------------

void CheckEveryModelClass(const CheckTarget& t, CheckContext* ctx) {
  std::string trained;
  for (const std::string& model_class : Registry(t).Names(PluginCategory::kModel)) {
    TrainingOptions o = ShortOptions();
    o.model_class = model_class;
    std::unique_ptr<TrainingProblem> problem;
    try {
      problem = std::make_unique<TrainingProblem>(TeacherData(), o, Registry(t));
      problem->InitialModel(o.seed);
    } catch (const InputError& e) {
      ctx->Note("class '" + model_class + "' not trained (it takes no one-layer shape of n_x = " + std::to_string(kNx) +
                "): " + e.what());
      continue;
    }
    const TrainingResult r = t.Make<Trainer>()->Train(*problem);
    const std::string where = "model class '" + model_class + "': ";
    if (!ctx->Expect(r.usable(), where + "no usable model: " + Summary(r))) continue;
    ctx->Expect(r.model->shape() == problem->shape(), where + "the model has another shape than the problem's");
    ctx->Expect(r.iterations == static_cast<int>(r.log.size()) && !r.log.empty() &&
                    r.log.back().residuals.size() == static_cast<std::size_t>(r.model->Certify().residuals.size()),
                where + "the log does not carry the class's stability residuals");
    trained += (trained.empty() ? "" : ", ") + model_class;
  }
  ctx->Note("trained: " + (trained.empty() ? std::string("no class") : trained));
}

}  // namespace

std::vector<ConformanceCheck> TrainerChecks() {
  return {
      {"short_budget_returns_model",
       "5 iterations on the fixture teacher's data give a usable, finite model of the asked size (n_x = 2), a "
       "message and at most max_iterations + 1 logged iterations",
       CheckShortBudget},
      {"same_seed_same_model",
       "the same seed gives bit-identical weights and losses, on a second object and on the same object again",
       CheckDeterministic},
      {"wall_time_budget_respected",
       "a 0.3 s wall-clock budget ends training within the budget plus one iteration (at least 0.5 s), with "
       "status time_limit if it was used up",
       CheckBudget},
      {"non_finite_loss_handled",
       "a training loss that turns NaN half-way ends with non_finite_loss (or failed), a message, no non-finite "
       "model, and nothing reported after the first non-finite loss",
       CheckNonFiniteLoss},
      {"every_model_class",
       "5 iterations give a usable model of the problem's shape for every model class of the registry that takes a "
       "one-layer shape (the lstm and gru of this build), with the class's stability residuals in the log",
       CheckEveryModelClass},
  };
}

}  // namespace issmpc::conformance

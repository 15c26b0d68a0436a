// The plant, observer and trainer conformance suites (issmpc/conformance.h, the code that
// `issmpc conformance` runs): every in-tree plugin of these categories passes every check, one test
// per check and plugin (ConformanceSuite/InTree.Passes/<category>_<plugin>_<check>); and each check
// fails for a deliberately wrong test-only plugin defined below, so every check can fail.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "issmpc/conformance.h"
#include "issmpc/model.h"
#include "issmpc/observer.h"
#include "issmpc/options.h"
#include "issmpc/plant.h"
#include "issmpc/plugin.h"
#include "issmpc/trainer.h"
#include "support/plugin_options.h"
#include "test_util.h"

namespace issmpc {
namespace {

// ---- the in-tree plugins ----------------------------------------------------------------------------

struct Case {
  PluginCategory category;
  std::string plugin, check;
};
void PrintTo(const Case& c, std::ostream* os) { *os << ToString(c.category) << " " << c.plugin << " " << c.check; }

const std::vector<PluginCategory> kCategories = {PluginCategory::kPlant, PluginCategory::kObserver,
                                                 PluginCategory::kTrainer, PluginCategory::kModel};

/// The options an in-tree plugin is checked with: its defaults, and what has no default.
Options InTreeOptions(PluginCategory category, const std::string& name) {
  if (category == PluginCategory::kPlant && name == "lstm") {
    return test::ParsePluginOptions(
        category, name, {{"model_file", test::SourceDir() + "/scenarios/models/ph_lstm_nx7.json"}}, "plant.options");
  }
  return Options::Defaults(test::BuildRegistry().Descriptor(category, name).options);
}

template <class Base>
std::function<std::unique_ptr<PluginObject>()> BuildMaker(const std::string& name, const Options& options) {
  return [name, options] {
    return std::unique_ptr<PluginObject>(test::BuildRegistry().Create<Base>(name, options).release());
  };
}

CheckTarget InTreeTarget(const Case& c) {
  CheckTarget t;
  t.registry = &test::BuildRegistry();
  t.descriptor = &test::BuildRegistry().Descriptor(c.category, c.plugin);
  t.registry = &test::BuildRegistry();
  const Options o = InTreeOptions(c.category, c.plugin);
  switch (c.category) {
    case PluginCategory::kPlant:
      t.make = BuildMaker<Plant>(c.plugin, o);
      break;
    case PluginCategory::kObserver:
      t.make = BuildMaker<Observer>(c.plugin, o);
      break;
    case PluginCategory::kTrainer:
      t.make = BuildMaker<Trainer>(c.plugin, o);
      break;
    case PluginCategory::kModel:
      t.make = BuildMaker<RecurrentModel>(c.plugin, o);
      break;
    case PluginCategory::kMpcSolver:
      break;
  }
  return t;
}

std::vector<Case> InTreeCases() {
  std::vector<Case> out;
  for (PluginCategory c : kCategories) {
    for (const std::string& name : test::BuildRegistry().Names(c)) {
      for (const ConformanceCheck& check : ConformanceChecks(c)) out.push_back({c, name, check.name});
    }
  }
  return out;
}

class InTree : public ::testing::TestWithParam<Case> {};

TEST_P(InTree, Passes) {
  const Case& c = GetParam();
  const ConformanceReport report = RunConformance(c.category, c.plugin, InTreeTarget(c), {c.check});
  std::printf("%s", FormatReport(report).c_str());
  ASSERT_EQ(report.checks.size(), 1u);
  EXPECT_EQ(report.checks[0].status, CheckStatus::kPassed) << report.checks[0].message;
}

INSTANTIATE_TEST_SUITE_P(ConformanceSuite, InTree, ::testing::ValuesIn(InTreeCases()), [](const auto& info) {
  return std::string(ToString(info.param.category)) + "_" + info.param.plugin + "_" + info.param.check;
});

TEST(ConformanceSuite, EveryCategoryHasNamedDescribedChecks) {
  for (PluginCategory c : kCategories) {
    SCOPED_TRACE(ToString(c));
    EXPECT_GE(ConformanceChecks(c).size(), 4u);
    for (const ConformanceCheck& check : ConformanceChecks(c)) {
      EXPECT_EQ(check.name.find_first_not_of("abcdefghijklmnopqrstuvwxyz0123456789_"), std::string::npos) << check.name;
      EXPECT_FALSE(check.description.empty()) << check.name;
    }
    EXPECT_FALSE(test::BuildRegistry().Names(c).empty()) << "no in-tree plugin to check";
  }
}

// ---- wrong plugins: shared ------------------------------------------------------------------------

template <class Base, class Impl, class Fault>
CheckTarget WrongTarget(Fault fault) {
  CheckTarget t;
  t.registry = &test::BuildRegistry();
  t.make = [fault] { return std::unique_ptr<PluginObject>(static_cast<Base*>(new Impl(fault))); };
  return t;
}

/// Runs all checks of `category` on `target`: `failing` must fail (its message containing `expect`),
/// every other check must not.
void ExpectOnlyFails(PluginCategory category, const CheckTarget& target, const std::string& failing,
                     const std::string& expect, const std::string& may_also_fail = "") {
  const ConformanceReport report = RunConformance(category, "wrong", target);
  std::printf("%s", FormatReport(report).c_str());
  bool found = false;
  for (const CheckResult& c : report.checks) {
    if (c.name == failing) {
      found = true;
      EXPECT_EQ(c.status, CheckStatus::kFailed) << c.name;
      EXPECT_NE(c.message.find(expect), std::string::npos) << c.message;
    } else if (c.name != may_also_fail) {
      EXPECT_NE(c.status, CheckStatus::kFailed) << c.name << ": " << c.message;
    }
  }
  EXPECT_TRUE(found) << "no check " << failing;
}

// ---- wrong plants ---------------------------------------------------------------------------------

enum class PlantFault { kNone, kUnitsMissing, kOffSteadyState, kThrowsOnNaN, kKeepsHistory };

/// dx/dt = (√u − x)/τ, y = x, τ = 20 s, u ∈ [1, 4] (exact zero-order-hold steps), with one fault.
class WrongPlant final : public Plant {
 public:
  explicit WrongPlant(PlantFault fault) : Plant(Info(fault)), fault_(fault) {}

 private:
  static PlantInfo Info(PlantFault fault) {
    PlantInfo i;
    i.input_names = {"u"};
    i.input_units = {"1"};
    if (fault == PlantFault::kUnitsMissing) i.input_units.clear();
    i.output_names = {"y"};
    i.output_units = {"1"};
    i.state_names = {"x"};
    i.input_min = Eigen::VectorXd::Constant(1, 1.0);
    i.input_max = Eigen::VectorXd::Constant(1, 4.0);
    return i;
  }
  /// √u; NaN below 0, which this plant answers with an exception (kThrowsOnNaN) or a status.
  bool Gain(double u, double* g, PlantResult* r) const {
    *g = std::sqrt(u);
    if (!std::isnan(*g)) return true;
    if (fault_ == PlantFault::kThrowsOnNaN) throw std::domain_error("sqrt of a negative input");
    r->status = PlantStatus::kInvalidInput;
    r->message = "u = " + std::to_string(u) + " < 0";
    return false;
  }
  PlantResult DoSteadyState(const Eigen::VectorXd& u, Eigen::VectorXd* state) const override {
    PlantResult r;
    double g = 0;
    if (!Gain(u[0], &g, &r)) return r;
    *state = Eigen::VectorXd::Constant(1, fault_ == PlantFault::kOffSteadyState ? 0.99 * g : g);
    return r;
  }
  PlantResult DoAdvance(const Eigen::VectorXd& u, double t0_s, double t1_s, Eigen::VectorXd* state) override {
    PlantResult r;
    r.time_s = t1_s;
    double g = 0;
    if (!Gain(u[0], &g, &r)) return r;
    (*state)[0] = g + ((*state)[0] - g) * std::exp(-(t1_s - t0_s) / 20.0);
    // kKeepsHistory: a "multistep" correction from the previous call's input that Reset does not drop.
    if (fault_ == PlantFault::kKeepsHistory && has_last_) (*state)[0] += 1e-3 * (u[0] - last_u_);
    has_last_ = true;
    last_u_ = u[0];
    return r;
  }
  void DoOutput(const Eigen::VectorXd& state, Eigen::VectorXd* y) const override { (*y)[0] = state[0]; }

  PlantFault fault_;
  bool has_last_ = false;
  double last_u_ = 0;
};

CheckTarget WrongPlantTarget(PlantFault fault) { return WrongTarget<Plant, WrongPlant>(fault); }

TEST(ConformanceWrongPlant, TheFaultFreeVersionPassesEveryCheck) {
  const ConformanceReport report =
      RunConformance(PluginCategory::kPlant, "linear", WrongPlantTarget(PlantFault::kNone));
  std::printf("%s", FormatReport(report).c_str());
  EXPECT_TRUE(report.passed());
}
TEST(ConformanceWrongPlant, UnitsMissingFailsInfoConsistent) {
  ExpectOnlyFails(PluginCategory::kPlant, WrongPlantTarget(PlantFault::kUnitsMissing), "info_consistent",
                  "input_units");
}
TEST(ConformanceWrongPlant, SteadyStateThatIsNoFixedPointFails) {
  ExpectOnlyFails(PluginCategory::kPlant, WrongPlantTarget(PlantFault::kOffSteadyState), "steady_state_is_fixed_point",
                  "not a fixed point");
}
TEST(ConformanceWrongPlant, ThrowingOnANaNFailsInvalidInput) {
  ExpectOnlyFails(PluginCategory::kPlant, WrongPlantTarget(PlantFault::kThrowsOnNaN), "invalid_input",
                  "the plant threw");
}
TEST(ConformanceWrongPlant, HistoryKeptAcrossResetFailsDeterministic) {
  ExpectOnlyFails(PluginCategory::kPlant, WrongPlantTarget(PlantFault::kKeepsHistory), "deterministic", "after Reset");
}

// ---- wrong observers --------------------------------------------------------------------------------

enum class ObserverFault { kNone, kSilentDesignFailure, kDiverges, kReturnsNaN, kThrowsOnOutlier, kCountsSinceBirth };

/// The open-loop predictor χ̂⁺ = f(χ̂, u) (eq. obsv:model with L = 0), with one fault.
class WrongObserver final : public Observer {
 public:
  explicit WrongObserver(ObserverFault fault) : fault_(fault) {}

 private:
  ObserverResult DoInitialize(const RecurrentModel& /*model*/, ObserverDesign* design) override {
    ObserverResult r;
    if (fault_ == ObserverFault::kSilentDesignFailure) r.status = ObserverStatus::kDesignFailed;  // and no message
    design->description = "open loop";
    updates_since_initialize_ = 0;
    return r;
  }
  ObserverResult DoUpdate(const Eigen::VectorXd& u, const Eigen::VectorXd& y_measured, const Eigen::VectorXd& y_hat,
                          Eigen::VectorXd* chi) override {
    if (fault_ == ObserverFault::kThrowsOnOutlier && y_measured.cwiseAbs().maxCoeff() > 5) {
      throw std::runtime_error("measurement out of range");
    }
    model().Step(*chi, u, *chi);
    // kDiverges: the output correction with the wrong sign and a large gain, on every state.
    if (fault_ == ObserverFault::kDiverges) chi->array() += 5.0 * (y_hat - y_measured).sum();
    if (fault_ == ObserverFault::kReturnsNaN && ++updates_since_initialize_ > 10) {
      (*chi)[0] = std::numeric_limits<double>::quiet_NaN();
    }
    // kCountsSinceBirth: a disturbance at the 5th update of the object's life, not of the run.
    if (fault_ == ObserverFault::kCountsSinceBirth && ++updates_since_birth_ == 5) (*chi)[0] += 1e-9;
    return {};
  }

  ObserverFault fault_;
  long updates_since_initialize_ = 0, updates_since_birth_ = 0;
};

CheckTarget WrongObserverTarget(ObserverFault fault) { return WrongTarget<Observer, WrongObserver>(fault); }

TEST(ConformanceWrongObserver, TheFaultFreeVersionPassesEveryCheck) {
  const ConformanceReport report =
      RunConformance(PluginCategory::kObserver, "open loop", WrongObserverTarget(ObserverFault::kNone));
  std::printf("%s", FormatReport(report).c_str());
  EXPECT_TRUE(report.passed());
}
TEST(ConformanceWrongObserver, DesignFailureWithoutAMessageFailsInitialize) {
  // Every check needs an initialised observer: all fail, initializes_on_fixture first.
  const ConformanceReport report =
      RunConformance(PluginCategory::kObserver, "wrong", WrongObserverTarget(ObserverFault::kSilentDesignFailure),
                     {"initializes_on_fixture"});
  ASSERT_EQ(report.checks.size(), 1u);
  EXPECT_EQ(report.checks[0].status, CheckStatus::kFailed);
  EXPECT_NE(report.checks[0].message.find("without a message"), std::string::npos) << report.checks[0].message;
}
TEST(ConformanceWrongObserver, DivergingEstimateFailsTracking) {
  // model_classes tracks too (on the other classes' models): a diverging estimate may fail it as well.
  ExpectOnlyFails(PluginCategory::kObserver, WrongObserverTarget(ObserverFault::kDiverges), "tracks_noise_free_model",
                  "Update", "model_classes");
}
TEST(ConformanceWrongObserver, NaNEstimateFailsTracking) {
  // The seam keeps the last finite estimate and reports numerical_failure: the run stops there.
  const ConformanceReport report = RunConformance(
      PluginCategory::kObserver, "wrong", WrongObserverTarget(ObserverFault::kReturnsNaN), {"tracks_noise_free_model"});
  ASSERT_EQ(report.checks.size(), 1u);
  EXPECT_EQ(report.checks[0].status, CheckStatus::kFailed);
  EXPECT_NE(report.checks[0].message.find("numerical_failure"), std::string::npos) << report.checks[0].message;
}
TEST(ConformanceWrongObserver, ThrowingOnAnOutlierFailsInvalidInput) {
  ExpectOnlyFails(PluginCategory::kObserver, WrongObserverTarget(ObserverFault::kThrowsOnOutlier), "invalid_input",
                  "observer update threw");
}
TEST(ConformanceWrongObserver, StateNotResetByInitializeFailsDeterministic) {
  ExpectOnlyFails(PluginCategory::kObserver, WrongObserverTarget(ObserverFault::kCountsSinceBirth), "deterministic",
                  "Initialized again");
}

// ---- wrong trainers ---------------------------------------------------------------------------------

enum class TrainerFault { kNone, kIgnoresIterationLimit, kSeedNotEnough, kIgnoresStop };

/// Plain gradient descent on L(θ) (step 1e-2), one report per iteration, with one fault.
class WrongTrainer final : public Trainer {
 public:
  explicit WrongTrainer(TrainerFault fault) : fault_(fault) {}

 private:
  TrainingStatus DoTrain(const TrainingProblem& problem, const RecurrentModel& initial, int restart,
                         TrainingMonitor* monitor, std::string* message) override {
    const std::unique_ptr<RecurrentModel> model = initial.Clone();
    RecurrentModel& m = *model;
    Eigen::VectorXd g, theta(m.num_params());
    // kSeedNotEnough: the initial weights also depend on how many trainings ran in this process.
    static int trainings = 0;
    if (fault_ == TrainerFault::kSeedNotEnough) {
      m.GetParams(theta);
      theta[0] += 1e-6 * ++trainings;
      m.SetParams(theta);
    }
    const int max_it = problem.options().max_iterations * (fault_ == TrainerFault::kIgnoresIterationLimit ? 3 : 1);
    const auto start = std::chrono::steady_clock::now();
    for (int it = 1; it <= max_it; ++it) {
      TrainingProblem::LossParts parts;
      const double loss = problem.Loss(m, &g, &parts);
      const bool go_on = monitor->Report(restart, it, m, loss, parts);
      // kIgnoresStop: goes on after the monitor said stop (budget or non-finite loss), for 1.5 s at most.
      const double elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      if (!go_on && (fault_ != TrainerFault::kIgnoresStop || elapsed_s > 1.5)) {
        *message = "stopped by the monitor at iteration " + std::to_string(it);
        return std::isfinite(loss) ? TrainingStatus::kTimeLimit : TrainingStatus::kNonFiniteLoss;
      }
      if (!std::isfinite(loss)) continue;
      m.GetParams(theta);
      theta -= 1e-2 * g;
      m.SetParams(theta);
    }
    *message = std::to_string(max_it) + " iterations of gradient descent";
    return TrainingStatus::kIterationLimit;
  }

  TrainerFault fault_;
};

CheckTarget WrongTrainerTarget(TrainerFault fault) { return WrongTarget<Trainer, WrongTrainer>(fault); }

TEST(ConformanceWrongTrainer, TheFaultFreeVersionPassesEveryCheck) {
  const ConformanceReport report =
      RunConformance(PluginCategory::kTrainer, "gradient descent", WrongTrainerTarget(TrainerFault::kNone));
  std::printf("%s", FormatReport(report).c_str());
  EXPECT_TRUE(report.passed());
}
TEST(ConformanceWrongTrainer, IgnoringTheIterationLimitFailsShortBudget) {
  ExpectOnlyFails(PluginCategory::kTrainer, WrongTrainerTarget(TrainerFault::kIgnoresIterationLimit),
                  "short_budget_returns_model", "iterations reported for max_iterations = 5");
}
TEST(ConformanceWrongTrainer, ProcessStateInTheInitialWeightsFailsSameSeed) {
  ExpectOnlyFails(PluginCategory::kTrainer, WrongTrainerTarget(TrainerFault::kSeedNotEnough), "same_seed_same_model",
                  "the weights differ");
}
TEST(ConformanceWrongTrainer, IgnoringTheMonitorFailsBudgetAndNonFiniteLoss) {
  const ConformanceReport report =
      RunConformance(PluginCategory::kTrainer, "wrong", WrongTrainerTarget(TrainerFault::kIgnoresStop),
                     {"wall_time_budget_respected", "non_finite_loss_handled"});
  std::printf("%s", FormatReport(report).c_str());
  ASSERT_EQ(report.checks.size(), 2u);
  EXPECT_EQ(report.checks[0].status, CheckStatus::kFailed);
  EXPECT_NE(report.checks[0].message.find("was overrun"), std::string::npos) << report.checks[0].message;
  EXPECT_EQ(report.checks[1].status, CheckStatus::kFailed);
  EXPECT_NE(report.checks[1].message.find("went on after the monitor"), std::string::npos) << report.checks[1].message;
}

}  // namespace
}  // namespace issmpc

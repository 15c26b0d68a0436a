// Diverging training: a trainer whose loss becomes non-finite stops with the status
// kNonFiniteLoss ("non_finite_loss") and a message naming the iteration (epoch), keeps the best
// finite iterate (the monitor's choice: certified first, then the lowest validation MSE), and never
// hands out or writes NaN weights. Both trainers: rmsprop diverges on its own with a large
// (momentum) step; the ceres trainer's line search / trust region never accepts a non-finite step, so
// its divergence is injected (internal::testing::InjectNonFiniteLossFrom). At run level the model.json
// written after a divergence is finite and is the best finite iterate of training_log.csv.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "issmpc/certificate.h"
#include "issmpc/dataset.h"
#include "issmpc/error.h"
#include "issmpc/files.h"
#include "issmpc/lstm.h"
#include "issmpc/lstm_io.h"
#include "issmpc/options.h"
#include "issmpc/rng.h"
#include "issmpc/runner.h"
#include "issmpc/scenario.h"
#include "issmpc/model_file.h"
#include "issmpc/trainer.h"
#include "support/teacher_lstm.h"
#include "support/trainer_fixture.h"
#include "test_util.h"
#include "training_testing.h"  // framework-internal (framework/src/model)

namespace issmpc {
namespace {
namespace fs = std::filesystem;
using test::KeyValues;

constexpr int kNx = 3;
constexpr int kSamples = 200;

// The teacher LSTM's data set (tests/support/teacher_lstm.h): noise-free, the teacher's output bias
// as drawn by LstmModel::Random, its own data seed.
const Dataset& SyntheticDataset() {
  static const Dataset ds = [] {
    test::TeacherRecipe recipe = test::TeacherRecipe::Of(kNx, kSamples);
    recipe.random_output_bias = false;
    recipe.data_seed = 2026;
    return test::TeacherDataset(recipe);
  }();
  return ds;
}

TrainingOptions Options(int iterations) {
  TrainingOptions o = test::TeacherTrainingOptions(kNx);
  o.max_iterations = iterations;
  return o;
}

using test::MakeTrainer;

/// Index in the log of the iterate the monitor must keep: finite, certified before uncertified, then
/// the lowest validation MSE (first of equals).
int BestFinite(const TrainingResult& r) {
  int best = -1;
  double best_key = INFINITY;
  for (std::size_t i = 0; i < r.log.size(); ++i) {
    const TrainingIteration& it = r.log[i];
    if (!std::isfinite(it.loss)) continue;
    const double key = it.validation_mse + (it.r1 < 0 && it.r2 < 0 ? 0.0 : 1e6);
    if (key < best_key) {
      best_key = key;
      best = static_cast<int>(i);
    }
  }
  return best;
}

/// What every divergence must give: the status, a message naming where, a finite usable model that
/// is the best finite iterate (its validation MSE is that iterate's, bit for bit).
void ExpectKeptBestFinite(const TrainingProblem& problem, const TrainingResult& r, const std::string& where) {
  EXPECT_EQ(r.status, TrainingStatus::kNonFiniteLoss) << r.message;
  EXPECT_STREQ(ToString(r.status), "non_finite_loss");
  EXPECT_NE(r.message.find("non-finite"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find(where), std::string::npos) << "message should name " << where << ": " << r.message;
  ASSERT_TRUE(r.usable()) << r.message;
  EXPECT_TRUE(r.model->AllFinite());
  const int best = BestFinite(r);
  ASSERT_GE(best, 0);
  EXPECT_EQ(problem.ValidationMse(*r.model), r.log[static_cast<std::size_t>(best)].validation_mse);
  EXPECT_EQ(r.best_validation_mse, r.log[static_cast<std::size_t>(best)].validation_mse);
  std::printf("  %s: %zu iterations logged, kept iteration %d (validation MSE %.6g); message: %s\n", ToString(r.status),
              r.log.size(), r.log[static_cast<std::size_t>(best)].iteration, r.best_validation_mse, r.message.c_str());
}

TEST(Divergence, RmspropMomentumStepDivergesAndTheBestFiniteEpochIsKept) {
  if (!test::BuildRegistry().Has(PluginCategory::kTrainer, "rmsprop")) GTEST_SKIP() << "needs trainer rmsprop";
  // lr = 1 with momentum 0.99: the scaled step builds up over the epochs until the loss overflows
  // (measured: epoch 16; lr = 1 without momentum, or with 0.9, stays finite for 100 epochs; lr ≥ 100
  // overflows in the first epoch, see below): a divergence after finite epochs.
  const TrainingProblem problem(SyntheticDataset(), Options(200), test::BuildRegistry());
  const TrainingResult r =
      MakeTrainer("rmsprop", {{"learning_rate", "1"}, {"momentum", "0.99"}, {"early_stopping_epochs", "0"}})
          ->Train(problem);
  ASSERT_FALSE(r.log.empty());
  EXPECT_FALSE(std::isfinite(r.log.back().loss));  // the failing epoch is logged, last
  ASSERT_GT(r.log.size(), 1u);
  ExpectKeptBestFinite(problem, r, "epoch " + std::to_string(r.log.back().iteration));
}

TEST(Divergence, RmspropThatNeverHadAFiniteEpochFailsWithoutAModel) {
  if (!test::BuildRegistry().Has(PluginCategory::kTrainer, "rmsprop")) GTEST_SKIP() << "needs trainer rmsprop";
  // lr = 1e300: the first epoch overflows; nothing finite was reported, so nothing can be kept (the
  // untrained initial network is not a trained model).
  const TrainingProblem problem(SyntheticDataset(), Options(50), test::BuildRegistry());
  const TrainingResult r =
      MakeTrainer("rmsprop", {{"learning_rate", "1e300"}, {"early_stopping_epochs", "0"}})->Train(problem);
  EXPECT_EQ(r.status, TrainingStatus::kFailed) << r.message;
  EXPECT_FALSE(r.usable());
  EXPECT_NE(r.message.find("no finite model was produced"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("epoch 1"), std::string::npos) << r.message;
}

struct Injected {
  std::string label, trainer;
  KeyValues options;
  long long fail_from;  // training-loss evaluation from which everything is NaN
  std::string where;    // how the message names the place
};
void PrintTo(const Injected& c, std::ostream* os) { *os << c.label; }

class InjectedDivergence : public ::testing::TestWithParam<Injected> {};

TEST_P(InjectedDivergence, StopsWithTheStatusAndKeepsTheBestFiniteIterate) {
  const Injected& c = GetParam();
  if (!test::BuildRegistry().Has(PluginCategory::kTrainer, c.trainer)) GTEST_SKIP() << "needs trainer " << c.trainer;
  TrainingProblem problem(SyntheticDataset(), Options(400), test::BuildRegistry());
  // A reference run without the fault: the injected run must follow it until the fault.
  const TrainingResult clean = MakeTrainer(c.trainer, c.options)->Train(problem);
  ASSERT_TRUE(clean.usable()) << clean.message;
  ASSERT_GT(internal::testing::LossEvaluations(problem), c.fail_from)
      << "the fault would come after the training ended";

  TrainingProblem faulty(SyntheticDataset(), Options(400), test::BuildRegistry());
  internal::testing::InjectNonFiniteLossFrom(&faulty, c.fail_from);
  const TrainingResult r = MakeTrainer(c.trainer, c.options)->Train(faulty);
  ASSERT_GT(r.log.size(), 1u) << "the fault came before a second finite iterate: " << r.message;
  ExpectKeptBestFinite(faulty, r, c.where);
  // Up to the fault the iterates are those of the clean run (the fault is the only difference).
  for (std::size_t i = 0; i + 1 < r.log.size() && i < clean.log.size(); ++i) {
    if (!std::isfinite(r.log[i].loss)) break;
    EXPECT_EQ(r.log[i].loss, clean.log[i].loss) << "iteration " << i;
  }
}

INSTANTIATE_TEST_SUITE_P(
    Trainers, InjectedDivergence,
    ::testing::Values(
        // rmsprop: 3 mini-batches per epoch plus the epoch's loss; evaluation 30 is in epoch 8.
        Injected{"rmsprop", "rmsprop", {{"learning_rate", "0.01"}, {"early_stopping_epochs", "0"}}, 30, "epoch 8"},
        Injected{"ceres_lbfgs", "ceres", {{"method", "lbfgs"}}, 40, "after iteration"},
        Injected{"ceres_lm", "ceres", {{"method", "lm"}, {"lbfgs_warm_start_iterations", "0"}}, 60, "after iteration"}),
    [](const auto& info) { return info.param.label; });

// ---- run level ------------------------------------------------------------------------------------

// A small generated pH data set, trained with a diverging RMSProp (lr = 3, momentum 0.9).
const char* kRun = R"(name: diverge
seed: 5
stages: [dataset, identification]
dataset:
  train_experiments: 3
  validation_experiments: 1
  test_experiments: 1
  samples_per_experiment: 200
  hold_min_samples: 10
  hold_max_samples: 30
  save: [mat]
identification:
  nx: 3
  washout_steps: 20
  max_iterations: 200
trainer:
  name: rmsprop
  options:
    learning_rate: 3
    momentum: 0.9
    early_stopping_epochs: 0
)";

TEST(Divergence, RunWritesOnlyTheBestFiniteModel) {
  PluginRegistry& reg = test::BuildRegistry();
  if (!reg.Has(PluginCategory::kTrainer, "rmsprop")) GTEST_SKIP() << "needs trainer rmsprop";
  const Scenario sc = LoadScenarioText(kRun, "diverge.yaml", {}, reg);
  RunOptions o;
  o.results_root = test::TempDir("divergence-run");
  o.quiet = true;
  o.jobs = 1;
  const RunOutcome out = RunScenario(sc, reg, o);
  ASSERT_EQ(out.status, RunStatus::kSucceeded) << out.message;
  const nlohmann::json s = nlohmann::json::parse(ReadFile(out.run_dir + "/summary.json"));
  const nlohmann::json& t = s["training"];
  EXPECT_EQ(t["status"], "non_finite_loss") << t.dump(2);
  EXPECT_NE(t["message"].get<std::string>().find("became non-finite"), std::string::npos) << t["message"];
  EXPECT_NE(t["message"].get<std::string>().find("epoch "), std::string::npos) << t["message"];
  EXPECT_NE(ReadFile(out.run_dir + "/run.log").find("training diverged"), std::string::npos);

  // model.json: loads (LoadModelFile refuses non-finite weights) and is the best finite iterate.
  const LstmModelFile mf = LoadModelFile(out.run_dir + "/model.json");
  EXPECT_TRUE(mf.model.AllFinite());
  const Dataset ds = LoadDataset(out.run_dir + "/dataset.mat");
  TrainingOptions topt = Options(200);
  topt.nx = 3;
  const TrainingProblem problem(ds, topt, test::BuildRegistry());
  const double val = problem.ValidationMse(*LoadAnyModelFile(out.run_dir + "/model.json", test::BuildRegistry()).model);
  EXPECT_EQ(val, t["best_validation_mse"].get<double>());
  // training_log.csv: the best finite epoch (certified first, then the lowest validation MSE; 10
  // significant digits) has that validation MSE.
  std::istringstream log(ReadFile(out.run_dir + "/training_log.csv"));
  std::string line;
  std::getline(log, line);  // header: restart,iteration,loss,mse,r1,r2,validation_mse,...
  double best = INFINITY, best_key = INFINITY;
  int rows = 0, non_finite = 0;
  while (std::getline(log, line)) {
    std::vector<double> v;
    std::stringstream ls(line);
    for (std::string f; std::getline(ls, f, ',');) v.push_back(std::strtod(f.c_str(), nullptr));
    ASSERT_GE(v.size(), 7u) << line;
    ++rows;
    if (!std::isfinite(v[2])) {
      ++non_finite;
      continue;
    }
    const double key = v[6] + (v[4] < 0 && v[5] < 0 ? 0.0 : 1e6);
    if (key < best_key) {
      best_key = key;
      best = v[6];
    }
  }
  EXPECT_EQ(non_finite, 1);  // the diverging epoch, logged last
  EXPECT_NEAR(val, best, 1e-9 * best);
  std::printf("run: %d epochs logged (1 non-finite), model.json validation MSE %.10g = best finite epoch's %.10g\n",
              rows, val, best);
}

TEST(Divergence, RunWithNoFiniteModelFailsAndWritesNoModel) {
  PluginRegistry& reg = test::BuildRegistry();
  if (!reg.Has(PluginCategory::kTrainer, "rmsprop")) GTEST_SKIP() << "needs trainer rmsprop";
  const Scenario sc = LoadScenarioText(kRun, "diverge.yaml",
                                       {"trainer.options.learning_rate=1e300", "trainer.options.momentum=0"}, reg);
  RunOptions o;
  o.results_root = test::TempDir("divergence-fail");
  o.quiet = true;
  o.jobs = 1;
  const RunOutcome out = RunScenario(sc, reg, o);
  EXPECT_EQ(out.status, RunStatus::kFailed);
  EXPECT_NE(out.message.find("no finite model was produced"), std::string::npos) << out.message;
  EXPECT_FALSE(fs::exists(out.run_dir + "/model.json"));
  EXPECT_FALSE(fs::exists(out.run_dir + "/summary.json"));
  ASSERT_TRUE(fs::exists(out.run_dir + "/failure.json"));
  EXPECT_NE(ReadFile(out.run_dir + "/failure.json").find("no finite model was produced"), std::string::npos);
}

}  // namespace
}  // namespace issmpc

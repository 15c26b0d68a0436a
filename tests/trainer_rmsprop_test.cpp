// Tests of the trainer/rmsprop plugin (plugins/trainer/rmsprop): the paper's RMSProp with one random
// training experiment per mini-batch and early stopping on the validation MSE (Section
// "Identification"). The "plant" is a known δISS LSTM with n_x = 3 (so an LSTM of the same size can
// fit it exactly), forced by piecewise-constant random inputs; everything is seeded.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "issmpc/certificate.h"
#include "issmpc/dataset.h"
#include "issmpc/error.h"
#include "issmpc/lstm.h"
#include "issmpc/options.h"
#include "issmpc/rng.h"
#include "issmpc/trainer.h"
#include "support/teacher_lstm.h"
#include "support/trainer_fixture.h"
#include "test_util.h"

namespace issmpc {
namespace {

constexpr int kNx = 3;
constexpr int kSamples = 300;

// The teacher LSTM's data set (tests/support/teacher_lstm.h), noise-free.
const Dataset& SyntheticDataset() {
  static const Dataset ds = test::TeacherDataset(test::TeacherRecipe::Of(kNx, kSamples));
  return ds;
}

TrainingOptions BaseOptions() { return test::TeacherTrainingOptions(kNx); }

const PluginDescriptor& Descriptor() { return test::BuildRegistry().Descriptor(PluginCategory::kTrainer, "rmsprop"); }

Options ParseKeys(const test::KeyValues& kv) { return test::ParseTrainerKeys("rmsprop", kv); }

TrainingResult RunTrainer(const TrainingOptions& topt, const test::KeyValues& kv) {
  return test::RunTrainer("rmsprop", SyntheticDataset(), topt, kv);
}

using test::ExpectConsistent;

TEST(TrainerRmsprop, IsRegisteredWithDocumentedOptions) {
  const PluginDescriptor& d = Descriptor();
  const std::map<std::string, const OptionSpec*> by_name = test::DocumentedOptions(d);
  for (const char* name : {"learning_rate", "decay", "epsilon", "momentum", "early_stopping_epochs",
                           "gradient_clip_norm", "batches_per_epoch"}) {
    EXPECT_TRUE(by_name.count(name)) << name;
  }
  const Options defaults = Options::Defaults(d.options);
  EXPECT_DOUBLE_EQ(defaults.GetDouble("decay"), 0.9);
  EXPECT_DOUBLE_EQ(defaults.GetDouble("momentum"), 0.0);
  EXPECT_EQ(defaults.GetInt("batches_per_epoch"), 0);
}

TEST(TrainerRmsprop, ReducesTheLossSubstantially) {
  TrainingOptions topt = BaseOptions();
  topt.max_iterations = 150;
  const TrainingProblem problem(SyntheticDataset(), topt, test::BuildRegistry());
  const std::unique_ptr<RecurrentModel> initial = problem.InitialModel(topt.seed);  // what restart 0 starts from
  TrainingProblem::LossParts p0;
  const double loss0 = problem.Loss(*initial, nullptr, &p0);
  const double val0 = problem.ValidationMse(*initial);

  const TrainingResult r = RunTrainer(topt, {{"learning_rate", "0.01"}, {"early_stopping_epochs", "0"}});
  ExpectConsistent(r);
  ASSERT_TRUE(r.usable()) << r.message;
  EXPECT_EQ(r.status, TrainingStatus::kIterationLimit) << r.message;
  ASSERT_EQ(r.log.size(), 150u);
  EXPECT_LT(r.log.back().loss, 0.1 * loss0) << "initial loss " << loss0;
  EXPECT_LT(r.best_validation_mse, 0.1 * val0) << "initial validation MSE " << val0;
  EXPECT_GT(problem.ValidationFit(*r.model), 70.0);
  // The penalty keeps the kept network δISS-certified (docs/paper-notes.md#loss-sign).
  const LstmCertificate c = Certify(test::LstmOf(*r.model), 1.0);
  EXPECT_TRUE(c.delta_iss) << "r1 = " << c.r1 << ", r2 = " << c.r2;
}

TEST(TrainerRmsprop, SameSeedGivesIdenticalWeightsOtherSeedDoesNot) {
  TrainingOptions topt = BaseOptions();
  topt.max_iterations = 15;
  const std::map<std::string, std::string> kv = {
      {"learning_rate", "0.01"}, {"early_stopping_epochs", "0"}, {"batches_per_epoch", "4"}};
  const TrainingResult a = RunTrainer(topt, kv);
  const TrainingResult b = RunTrainer(topt, kv);
  ASSERT_TRUE(a.usable() && b.usable());
  test::ExpectIdenticalRuns(a, b);  // bit-identical
  // Independent of the evaluation's thread count.
  TrainingOptions two_jobs = topt;
  two_jobs.jobs = 2;
  EXPECT_EQ(test::Params(*RunTrainer(two_jobs, kv).model), test::Params(*a.model));
  TrainingOptions other = topt;
  other.seed = 4;
  EXPECT_NE(test::Params(*RunTrainer(other, kv).model), test::Params(*a.model));
}

TEST(TrainerRmsprop, MomentumAndClippingRunAndChangeTheIterates) {
  TrainingOptions topt = BaseOptions();
  topt.max_iterations = 10;
  const TrainingResult plain = RunTrainer(topt, {{"learning_rate", "0.01"}, {"early_stopping_epochs", "0"}});
  const TrainingResult mom =
      RunTrainer(topt, {{"learning_rate", "0.01"}, {"early_stopping_epochs", "0"}, {"momentum", "0.5"}});
  const TrainingResult clip =
      RunTrainer(topt, {{"learning_rate", "0.01"}, {"early_stopping_epochs", "0"}, {"gradient_clip_norm", "1e-4"}});
  for (const TrainingResult* r : {&plain, &mom, &clip}) {
    ExpectConsistent(*r);
    ASSERT_TRUE(r->usable()) << r->message;
    EXPECT_EQ(r->status, TrainingStatus::kIterationLimit);
  }
  EXPECT_NE(plain.log.back().loss, mom.log.back().loss);
  // RMSProp is invariant to a constant gradient scale, but clipping changes the ratio g/√v across steps.
  EXPECT_NE(plain.log.back().loss, clip.log.back().loss);
}

TEST(TrainerRmsprop, EarlyStoppingTriggersWhenValidationStopsImproving) {
  TrainingOptions topt = BaseOptions();
  topt.max_iterations = 3000;
  const int patience = 2;
  // A large step: the iterates rattle around the minimum, so the validation MSE soon fails to improve.
  const TrainingResult r =
      RunTrainer(topt, {{"learning_rate", "0.05"}, {"early_stopping_epochs", std::to_string(patience)}});
  ExpectConsistent(r);
  ASSERT_TRUE(r.usable()) << r.message;
  EXPECT_EQ(r.status, TrainingStatus::kEarlyStopped) << r.message;
  EXPECT_LT(r.iterations, topt.max_iterations);
  EXPECT_NE(r.message.find("did not improve"), std::string::npos) << r.message;
  // The last `patience` iterations did not beat the best one before them.
  test::ExpectStoppedAfterNoImprovement(r, patience);
}

TEST(TrainerRmsprop, MaxIterationsGivesIterationLimit) {
  TrainingOptions topt = BaseOptions();
  topt.max_iterations = 5;
  topt.restarts = 2;
  const TrainingResult r = RunTrainer(topt, {{"early_stopping_epochs", "0"}});
  ExpectConsistent(r);
  ASSERT_TRUE(r.usable());
  EXPECT_EQ(r.status, TrainingStatus::kIterationLimit) << r.message;
  EXPECT_EQ(r.iterations, 10);  // 5 epochs per restart
  for (int i = 0; i < 10; ++i) {
    EXPECT_EQ(r.log[i].restart, i / 5);
    EXPECT_EQ(r.log[i].iteration, i % 5 + 1);  // epochs are numbered from 1
  }
}

TEST(TrainerRmsprop, WallClockBudgetGivesTimeLimit) {
  TrainingOptions topt = BaseOptions();
  topt.max_iterations = 1000000;
  topt.max_wall_time_s = 0.3;
  const TrainingResult r = RunTrainer(topt, {{"early_stopping_epochs", "0"}});
  test::ExpectStoppedByWallClock(r, 0.3, 3.0);
}

// Divergence. RMSProp's step is bounded (about lr/sqrt(1 - decay) per parameter), and the LSTM's
// activations are bounded, so the loss turns non-finite through the δISS penalty: once a gate's
// ∞-norm exceeds ~37, σ̄_g^f rounds to 1 and r1 = +inf. A huge step does that on the first update
// (nothing finite was reported: kFailed, unusable); momentum builds the step up over several epochs
// (lr = 1, μ = 0.9 diverges in epoch 7), so the best finite epoch is kept (kNonFiniteLoss, usable).
TEST(TrainerRmsprop, DivergenceNeverGivesANonFiniteUsableModel) {
  TrainingOptions topt = BaseOptions();
  topt.max_iterations = 200;
  int kept_after_divergence = 0;
  for (const auto& [lr, momentum] : std::vector<std::pair<std::string, std::string>>{
           {"3", "0"}, {"1e150", "0"}, {"1e300", "0"}, {"1", "0.9"}, {"0.5", "0.999"}, {"1e200", "0.99"}}) {
    SCOPED_TRACE("learning_rate " + lr + ", momentum " + momentum);
    const TrainingResult r =
        RunTrainer(topt, {{"learning_rate", lr}, {"momentum", momentum}, {"early_stopping_epochs", "0"}});
    ExpectConsistent(r);
    // A step that stays finite (bounded activations, and the certificate's 1 − σ̄_g^f is computed as
    // σ(−s), so a saturated gate no longer makes the penalty infinite) is not a divergence: the
    // result must then simply be finite and usable.
    if (r.status != TrainingStatus::kNonFiniteLoss && r.status != TrainingStatus::kFailed) {
      EXPECT_TRUE(r.usable()) << r.message;
      EXPECT_TRUE(r.model->AllFinite());
      continue;
    }
    EXPECT_NE(r.message.find("non-finite"), std::string::npos) << r.message;
    EXPECT_NE(r.message.find("epoch "), std::string::npos) << r.message;
    ASSERT_FALSE(r.log.empty());
    EXPECT_FALSE(std::isfinite(r.log.back().loss));  // the failing epoch is in the log, last
    if (r.status == TrainingStatus::kNonFiniteLoss) {
      ++kept_after_divergence;
      ASSERT_TRUE(r.usable());
      EXPECT_TRUE(r.model->AllFinite());
      EXPECT_GT(r.log.size(), 1u);
      EXPECT_NE(r.message.find("best finite model seen so far is kept"), std::string::npos) << r.message;
    } else {
      EXPECT_FALSE(r.usable());
      EXPECT_EQ(r.log.size(), 1u);
      EXPECT_NE(r.message.find("no finite model was produced"), std::string::npos) << r.message;
    }
  }
  EXPECT_GT(kept_after_divergence, 0) << "no case diverged after a finite epoch: the usable path was not exercised";
}

TEST(TrainerRmsprop, InvalidOptionsAreRejectedWithAMessage) {
  test::ExpectRejected("rmsprop", {
                                      {"learning_rate", "0", "learning_rate"},
                                      {"learning_rate", "-1e-3", "learning_rate"},
                                      {"learning_rate", "fast", "learning_rate"},
                                      {"decay", "1", "decay"},
                                      {"decay", "-0.1", "decay"},
                                      {"epsilon", "0", "epsilon"},
                                      {"momentum", "1", "momentum"},
                                      {"early_stopping_epochs", "-1", "early_stopping_epochs"},
                                      {"early_stopping_epochs", "2.5", "early_stopping_epochs"},
                                      {"gradient_clip_norm", "-1", "gradient_clip_norm"},
                                      {"batches_per_epoch", "-3", "batches_per_epoch"},
                                      {"lerning_rate", "0.1", "learning_rate"},
                                  });
  EXPECT_NO_THROW(ParseKeys({{"learning_rate", "0.002"},
                             {"decay", "0.99"},
                             {"epsilon", "1e-8"},
                             {"momentum", "0.9"},
                             {"early_stopping_epochs", "0"},
                             {"gradient_clip_norm", "1"},
                             {"batches_per_epoch", "30"}}));
}

// ---- measurement on the paper's data set (run by hand) ----------------------------------------------
// ISSMPC_RMSPROP_DATASET=/tmp/h6res/ph_dataset/<id>/dataset.mat ISSMPC_RMSPROP_BUDGET_S=600 \
//   ISSMPC_RMSPROP_LR=1e-3 [ISSMPC_RMSPROP_OPTIONS="decay=0.9 momentum=0 ..."] [ISSMPC_RMSPROP_SEED=1]
//   [ISSMPC_RMSPROP_LOG=/tmp/log.csv] build/tests/trainer_rmsprop_test \
//   --gtest_also_run_disabled_tests --gtest_filter='*PaperDataSet*'
// Prints epochs, wall time, validation/test FIT and r1, r2 of the kept model (n_x = 7, paper weights).
namespace {
std::string Env(const char* name, const std::string& def) {
  const char* v = std::getenv(name);
  return v && *v ? std::string(v) : def;
}
}  // namespace

TEST(TrainerRmsprop, DISABLED_PaperDataSetBudget) {
  const std::string path = Env("ISSMPC_RMSPROP_DATASET", "");
  if (path.empty()) GTEST_SKIP() << "set ISSMPC_RMSPROP_DATASET to a dataset.mat";
  const Dataset ds = LoadDataset(path);
  TrainingOptions topt;  // paper defaults: n_x = 7, ρ± = 4e-3 / 2e-5, clearance 0.05
  topt.max_wall_time_s = std::stod(Env("ISSMPC_RMSPROP_BUDGET_S", "600"));
  topt.max_iterations = 1000000000;
  topt.seed = std::stoull(Env("ISSMPC_RMSPROP_SEED", "1"));
  topt.jobs = std::stoi(Env("ISSMPC_RMSPROP_JOBS", "1"));
  std::map<std::string, std::string> kv = {{"learning_rate", Env("ISSMPC_RMSPROP_LR", "1e-3")}};
  {
    std::istringstream extra(Env("ISSMPC_RMSPROP_OPTIONS", ""));
    std::string item;
    while (extra >> item) {
      const auto eq = item.find('=');
      kv[item.substr(0, eq)] = item.substr(eq + 1);
    }
  }
  const TrainingProblem problem(ds, topt, test::BuildRegistry());
  std::unique_ptr<Trainer> trainer = test::BuildRegistry().Create<Trainer>("rmsprop", ParseKeys(kv));
  const TrainingResult r = trainer->Train(problem);
  ASSERT_TRUE(r.usable()) << r.message;

  const std::string log_path = Env("ISSMPC_RMSPROP_LOG", "");
  if (!log_path.empty()) {
    std::ofstream f(log_path);
    f << "restart,epoch,wall_time_s,loss,train_mse,validation_mse,validation_fit_percent,r1,r2\n";
    f.precision(8);
    for (const TrainingIteration& it : r.log) {
      f << it.restart << ',' << it.iteration << ',' << it.wall_time_s << ',' << it.loss << ',' << it.mse << ','
        << it.validation_mse << ',' << it.validation_fit_percent << ',' << it.r1 << ',' << it.r2 << '\n';
    }
  }
  double test_fit = 0;
  const LstmModel trained = test::LstmOf(*r.model);
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(trained.nx());
  for (const Experiment& ex : ds.test) {
    const Eigen::MatrixXd u = ds.normalization.NormalizeU(ex.u);
    const Eigen::MatrixXd y = ds.normalization.NormalizeY(ex.y);
    const Eigen::MatrixXd yhat = trained.Simulate(u, zero, zero);
    const int w = topt.washout_steps, T = static_cast<int>(y.rows());
    test_fit += FitPercent(y.bottomRows(T - w), yhat.bottomRows(T - w)) / ds.test.size();
  }
  const LstmCertificate c = Certify(trained, topt.u_max);
  int best_epoch = 0;
  for (const TrainingIteration& it : r.log)
    if (std::abs(it.validation_mse - r.best_validation_mse) < 1e-15) best_epoch = it.iteration;
  std::printf(
      "status %s (%s)\nepochs %d  wall %.1f s  best epoch %d\nval MSE %.4e  val FIT %.2f %%  test FIT %.2f %%"
      "  r1 %.4f  r2 %.4f  deltaISS %d\n",
      ToString(r.status), r.message.c_str(), r.iterations, r.wall_time_s, best_epoch, r.best_validation_mse,
      problem.ValidationFit(*r.model), test_fit, c.r1, c.r2, c.delta_iss ? 1 : 0);
}

}  // namespace
}  // namespace issmpc

// Tests of the trainer/rmsprop plugin (plugins/trainer/rmsprop): the paper's RMSProp with one random
// training experiment per mini-batch and early stopping on the validation MSE (Section
// "Identification"). The "plant" is a known δISS LSTM with n_x = 3 (so an LSTM of the same size can
// fit it exactly), forced by piecewise-constant random inputs; everything is seeded.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "issmpc/certificate.h"
#include "issmpc/dataset.h"
#include "issmpc/error.h"
#include "issmpc/lstm.h"
#include "issmpc/options.h"
#include "issmpc/rng.h"
#include "issmpc/trainer.h"
#include "test_util.h"

namespace issmpc {
namespace {

constexpr int kNx = 3;
constexpr int kSamples = 300;

// A random LSTM shrunk until it is δISS with margin: the identification target.
LstmModel PlantNetwork(std::uint64_t seed) {
  LstmModel m = LstmModel::Random(kNx, 1, 1, seed, 1.0);
  Rng rng(seed, 5);
  m.b_y(0) = rng.Uniform(-0.3, 0.3);
  for (int k = 0; k < 80; ++k) {
    const LstmCertificate c = Certify(m, 1.0);
    if (c.r1 < -0.1 && c.r2 < -0.1) break;
    m.W *= 0.9;
    m.U *= 0.9;
    m.b *= 0.9;
  }
  return m;
}

Experiment MakeExperiment(const LstmModel& plant, Rng& rng) {
  Experiment ex;
  ex.u.resize(kSamples, 1);
  for (int k = 0; k < kSamples;) {
    const int hold = static_cast<int>(rng.UniformInt(10, 30));
    const double level = rng.Uniform(-1.0, 1.0);
    for (int j = 0; j < hold && k < kSamples; ++j, ++k) ex.u(k, 0) = level;
  }
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(kNx);
  ex.y = plant.Simulate(ex.u, zero, zero);
  return ex;
}

// 3 training, 1 validation, 1 test experiment; u already in [−1, 1], y normalised on the training split.
const Dataset& SyntheticDataset() {
  static const Dataset ds = [] {
    Dataset d;
    d.sample_time_s = 1.0;
    const LstmModel plant = PlantNetwork(11);
    Rng rng(2024, 1);
    for (int e = 0; e < 3; ++e) d.train.push_back(MakeExperiment(plant, rng));
    d.validation.push_back(MakeExperiment(plant, rng));
    d.test.push_back(MakeExperiment(plant, rng));
    d.FitNormalization(Eigen::VectorXd::Constant(1, -1.0), Eigen::VectorXd::Constant(1, 1.0));
    return d;
  }();
  return ds;
}

TrainingOptions BaseOptions() {
  TrainingOptions o;
  o.nx = kNx;
  o.washout_steps = 20;
  o.seed = 3;
  o.max_iterations = 100;
  o.max_wall_time_s = 60;
  o.restarts = 1;
  o.jobs = 1;
  return o;
}

const PluginDescriptor& Descriptor() {
  return test::BuildRegistry().Descriptor(PluginCategory::kTrainer, "rmsprop");
}

Options ParseKeys(const std::map<std::string, std::string>& kv) {
  std::map<std::string, RawValue> raw;
  for (const auto& [k, v] : kv) {
    RawValue r;
    r.text = v;
    r.location = "test";
    raw[k] = r;
  }
  return ParseOptions(Descriptor().options, raw, "trainer.options");
}

TrainingResult RunTrainer(const TrainingOptions& topt, const std::map<std::string, std::string>& kv) {
  const TrainingProblem problem(SyntheticDataset(), topt);
  std::unique_ptr<Trainer> trainer = test::BuildRegistry().Create<Trainer>("rmsprop", ParseKeys(kv));
  return trainer->Train(problem);
}

void ExpectConsistent(const TrainingResult& r) {
  EXPECT_EQ(r.iterations, static_cast<int>(r.log.size()));
  if (r.usable()) {
    EXPECT_TRUE(r.model.AllFinite());
    EXPECT_TRUE(std::isfinite(r.best_validation_mse));
  }
}

TEST(TrainerRmsprop, IsRegisteredWithDocumentedOptions) {
  const PluginDescriptor& d = Descriptor();
  EXPECT_EQ(d.category, PluginCategory::kTrainer);
  EXPECT_FALSE(d.description.empty());
  std::map<std::string, const OptionSpec*> by_name;
  for (const OptionSpec& s : d.options) {
    by_name[s.name] = &s;
    EXPECT_FALSE(s.doc.empty()) << s.name;
  }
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
  const TrainingProblem problem(SyntheticDataset(), topt);
  const LstmModel initial = problem.InitialModel(topt.seed);  // what restart 0 starts from
  TrainingProblem::LossParts p0;
  const double loss0 = problem.Loss(initial, nullptr, &p0);
  const double val0 = problem.ValidationMse(initial);

  const TrainingResult r = RunTrainer(topt, {{"learning_rate", "0.01"}, {"early_stopping_epochs", "0"}});
  ExpectConsistent(r);
  ASSERT_TRUE(r.usable()) << r.message;
  EXPECT_EQ(r.status, TrainingStatus::kIterationLimit) << r.message;
  ASSERT_EQ(r.log.size(), 150u);
  EXPECT_LT(r.log.back().loss, 0.1 * loss0) << "initial loss " << loss0;
  EXPECT_LT(r.best_validation_mse, 0.1 * val0) << "initial validation MSE " << val0;
  EXPECT_GT(problem.ValidationFit(r.model), 70.0);
  // The penalty keeps the kept network δISS-certified (ERRATA.md item 9).
  const LstmCertificate c = Certify(r.model, 1.0);
  EXPECT_TRUE(c.delta_iss) << "r1 = " << c.r1 << ", r2 = " << c.r2;
}

TEST(TrainerRmsprop, SameSeedGivesIdenticalWeightsOtherSeedDoesNot) {
  TrainingOptions topt = BaseOptions();
  topt.max_iterations = 15;
  const std::map<std::string, std::string> kv = {{"learning_rate", "0.01"}, {"early_stopping_epochs", "0"},
                                                 {"batches_per_epoch", "4"}};
  const TrainingResult a = RunTrainer(topt, kv);
  const TrainingResult b = RunTrainer(topt, kv);
  ASSERT_TRUE(a.usable() && b.usable());
  EXPECT_EQ(a.model.params(), b.model.params());  // bit-identical
  ASSERT_EQ(a.log.size(), b.log.size());
  for (std::size_t i = 0; i < a.log.size(); ++i) EXPECT_EQ(a.log[i].loss, b.log[i].loss) << i;
  // Independent of the evaluation's thread count.
  TrainingOptions two_jobs = topt;
  two_jobs.jobs = 2;
  EXPECT_EQ(RunTrainer(two_jobs, kv).model.params(), a.model.params());
  TrainingOptions other = topt;
  other.seed = 4;
  EXPECT_NE(RunTrainer(other, kv).model.params(), a.model.params());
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
  // The last `patience` epochs did not beat the best epoch before them.
  ASSERT_GT(static_cast<int>(r.log.size()), patience);
  double best_before = INFINITY;
  for (std::size_t i = 0; i + patience < r.log.size(); ++i) best_before = std::min(best_before, r.log[i].validation_mse);
  for (std::size_t i = r.log.size() - patience; i < r.log.size(); ++i) EXPECT_GE(r.log[i].validation_mse, best_before - 1e-12);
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
  ExpectConsistent(r);
  ASSERT_TRUE(r.usable()) << r.message;
  EXPECT_EQ(r.status, TrainingStatus::kTimeLimit) << r.message;
  EXPECT_GE(r.wall_time_s, 0.3);
  EXPECT_LT(r.wall_time_s, 3.0);
  EXPECT_GT(r.iterations, 0);
  EXPECT_NE(r.message.find("wall-clock budget"), std::string::npos) << r.message;
}

TEST(TrainerRmsprop, HugeLearningRateNeverGivesANonFiniteUsableModel) {
  TrainingOptions topt = BaseOptions();
  topt.max_iterations = 200;
  for (const char* lr : {"1e150", "1e200", "1e300"}) {
    SCOPED_TRACE(lr);
    const TrainingResult r = RunTrainer(topt, {{"learning_rate", lr}, {"early_stopping_epochs", "0"}});
    ExpectConsistent(r);
    EXPECT_TRUE(r.status == TrainingStatus::kNonFiniteLoss || r.status == TrainingStatus::kFailed)
        << ToString(r.status) << ": " << r.message;
    EXPECT_NE(r.message.find("non-finite"), std::string::npos) << r.message;
    EXPECT_NE(r.message.find("best finite model"), std::string::npos) << r.message;
    ASSERT_FALSE(r.log.empty());
    EXPECT_FALSE(std::isfinite(r.log.back().loss));  // the failing epoch is in the log
    if (r.usable()) {
      EXPECT_EQ(r.status, TrainingStatus::kNonFiniteLoss);
      EXPECT_TRUE(r.model.AllFinite());
    } else {
      EXPECT_EQ(r.status, TrainingStatus::kFailed);
    }
  }
}

TEST(TrainerRmsprop, InvalidOptionsAreRejectedWithAMessage) {
  struct Case {
    std::string key, value, expect;
  };
  const std::vector<Case> cases = {
      {"learning_rate", "0", "learning_rate"},        {"learning_rate", "-1e-3", "learning_rate"},
      {"learning_rate", "fast", "learning_rate"},     {"decay", "1", "decay"},
      {"decay", "-0.1", "decay"},                     {"epsilon", "0", "epsilon"},
      {"momentum", "1", "momentum"},                  {"early_stopping_epochs", "-1", "early_stopping_epochs"},
      {"early_stopping_epochs", "2.5", "early_stopping_epochs"}, {"gradient_clip_norm", "-1", "gradient_clip_norm"},
      {"batches_per_epoch", "-3", "batches_per_epoch"}, {"lerning_rate", "0.1", "learning_rate"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.key + " = " + c.value);
    try {
      ParseKeys({{c.key, c.value}});
      ADD_FAILURE() << "accepted";
    } catch (const InputError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(c.expect), std::string::npos) << what;
      EXPECT_NE(what.find("trainer.options"), std::string::npos) << what;
    }
  }
  EXPECT_NO_THROW(ParseKeys({{"learning_rate", "0.002"}, {"decay", "0.99"}, {"epsilon", "1e-8"},
                             {"momentum", "0.9"}, {"early_stopping_epochs", "0"}, {"gradient_clip_norm", "1"},
                             {"batches_per_epoch", "30"}}));
}

}  // namespace
}  // namespace issmpc

// Training a model class other than the paper's LSTM through the model seam (issmpc/trainer.h,
// issmpc/model.h): the GRU of docs/models.md with its δISS penalty (docs/models.md#gru-penalty).
// The loss gradient of TrainingProblem (MSE + penalty, exact and smoothed) against central
// differences; both trainers train a certified GRU; `identification.model: gru` trains and writes an
// issmpc-model file that `issmpc certify` reads; bad model class / layers input is a located
// InputError before any work. The data: the teacher LSTM of tests/support/teacher_lstm.h.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "issmpc/dataset.h"
#include "issmpc/error.h"
#include "issmpc/files.h"
#include "issmpc/model.h"
#include "issmpc/model_file.h"
#include "issmpc/runner.h"
#include "issmpc/scenario.h"
#include "issmpc/trainer.h"
#include "support/teacher_lstm.h"
#include "support/trainer_fixture.h"
#include "test_util.h"

namespace issmpc {
namespace {
namespace fs = std::filesystem;

constexpr int kNx = 3;

const Dataset& Data() {
  static const Dataset ds = test::TeacherDataset(test::TeacherRecipe::Of(kNx, 200));
  return ds;
}

TrainingOptions GruOptions() {
  TrainingOptions o = test::TeacherTrainingOptions(kNx);
  o.model_class = "gru";
  return o;
}

bool HaveGru() { return test::BuildRegistry().Has(PluginCategory::kModel, "gru"); }

/// Largest |∂L/∂θ_k − central difference| / (1 + |∂L/∂θ_k|) over every θ_k (h = 1e-6).
double WorstGradientError(const TrainingProblem& p, const RecurrentModel& m, double smoothing) {
  Eigen::VectorXd g;
  p.SmoothedLoss(m, smoothing, &g);
  const Eigen::VectorXd theta = test::Params(m);
  const std::unique_ptr<RecurrentModel> mm = m.Clone();
  double worst = 0;
  for (Eigen::Index k = 0; k < theta.size(); ++k) {
    const double h = 1e-6;
    Eigen::VectorXd t = theta;
    t[k] += h;
    mm->SetParams(t);
    const double up = p.SmoothedLoss(*mm, smoothing, nullptr);
    t[k] -= 2 * h;
    mm->SetParams(t);
    const double down = p.SmoothedLoss(*mm, smoothing, nullptr);
    worst = std::max(worst, std::abs(g[k] - (up - down) / (2 * h)) / (1 + std::abs(g[k])));
  }
  return worst;
}

TEST(GruTraining, LossGradientMatchesCentralDifferences) {
  if (!HaveGru()) GTEST_SKIP() << "needs model plugin gru";
  const TrainingProblem problem(Data(), GruOptions(), test::BuildRegistry());
  const std::unique_ptr<RecurrentModel> certified = problem.InitialModel(3);
  // A network outside the certified region: the penalty's steep side ρ⁺ is active.
  const std::unique_ptr<RecurrentModel> violated = certified->Clone();
  violated->SetParams(3.0 * test::Params(*certified));
  for (const RecurrentModel* m : {certified.get(), violated.get()}) {
    TrainingProblem::LossParts parts;
    problem.Loss(*m, nullptr, &parts);
    ASSERT_EQ(parts.residuals.size(), 1);  // the GRU's ν_δISS
    EXPECT_EQ(parts.r1, parts.residuals[0]);
    EXPECT_TRUE(std::isnan(parts.r2));
    const bool inside = parts.residuals[0] < -GruOptions().clearance;
    EXPECT_EQ(inside, m == certified.get()) << "ν_δISS = " << parts.residuals[0];
    EXPECT_LT(WorstGradientError(problem, *m, 0.0), 1e-6) << (inside ? "certified" : "violated") << ", exact";
    for (double delta : {1e-2, 1e-3}) {
      EXPECT_LT(WorstGradientError(problem, *m, delta), 1e-6) << (inside ? "certified" : "violated") << ", δ " << delta;
      // The smoothed residual bounds the exact one from above (docs/models.md#gru-penalty), so a
      // negative smoothed residual certifies; on the steep side the smoothed loss is above the loss.
      Eigen::VectorXd smooth, exact;
      problem.SmoothedPenalty(*m, delta, nullptr, &smooth);
      problem.Penalty(*m, nullptr, &exact);
      EXPECT_GE(smooth[0], exact[0]) << "δ " << delta;
      if (!inside) EXPECT_GE(problem.SmoothedLoss(*m, delta, nullptr), problem.Loss(*m, nullptr));
    }
  }
}

TEST(GruTraining, InitialModelIsCertifiedWithClearance) {
  if (!HaveGru()) GTEST_SKIP() << "needs model plugin gru";
  const TrainingOptions o = GruOptions();
  const TrainingProblem problem(Data(), o, test::BuildRegistry());
  for (std::uint64_t seed : {1, 2, 3}) {
    const std::unique_ptr<RecurrentModel> m = problem.InitialModel(seed);
    EXPECT_TRUE(m->shape() == problem.shape());
    const ModelCertificate c = m->Certify();
    ASSERT_EQ(c.residual_names, std::vector<std::string>{"nu_delta_iss"});
    EXPECT_LT(c.residuals[0], -o.clearance) << "seed " << seed;
  }
  // Same seed, same weights.
  EXPECT_EQ(test::Params(*problem.InitialModel(5)), test::Params(*problem.InitialModel(5)));
}

struct TrainerCase {
  std::string label, trainer;
  test::KeyValues options;
  int iterations;
};

class GruTrainers : public ::testing::TestWithParam<TrainerCase> {};

TEST_P(GruTrainers, TrainACertifiedGru) {
  if (!HaveGru()) GTEST_SKIP() << "needs model plugin gru";
  const TrainerCase& c = GetParam();
  TrainingOptions o = GruOptions();
  o.max_iterations = c.iterations;
  const TrainingProblem problem(Data(), o, test::BuildRegistry());
  const double loss0 = problem.Loss(*problem.InitialModel(o.seed), nullptr);
  const TrainingResult r = test::RunTrainer(c.trainer, Data(), o, c.options);
  test::ExpectConsistent(r);
  ASSERT_TRUE(r.usable()) << r.message;
  EXPECT_TRUE(r.model->shape() == problem.shape());
  EXPECT_LT(r.log.back().loss, 0.5 * loss0) << r.message;
  EXPECT_GT(problem.ValidationFit(*r.model), 50.0) << r.message;
  EXPECT_TRUE(r.model->Certify().delta_iss) << "ν_δISS = " << r.model->Certify().residuals[0];
  ASSERT_FALSE(r.log.empty());
  EXPECT_EQ(r.log.back().residuals.size(), 1u);
  if (c.label == "ceres_lm_lifted") {
    EXPECT_NE(r.message.find("delta_iss = penalty"), std::string::npos) << r.message;
  }
}

INSTANTIATE_TEST_SUITE_P(
    Trainers, GruTrainers,
    ::testing::Values(
        TrainerCase{"ceres_lbfgs", "ceres", {}, 100},
        TrainerCase{"ceres_lbfgs_smoothed", "ceres", {{"smoothing", "0.001"}}, 100},
        TrainerCase{"ceres_lm_penalty",
                    "ceres",
                    {{"method", "lm"}, {"delta_iss", "penalty"}, {"lbfgs_warm_start_iterations", "20"}},
                    60},
        TrainerCase{"ceres_lm_lifted", "ceres", {{"method", "lm"}, {"lbfgs_warm_start_iterations", "20"}}, 40},
        TrainerCase{"rmsprop", "rmsprop", {{"learning_rate", "0.01"}, {"early_stopping_epochs", "0"}}, 150}),
    [](const auto& info) { return info.param.label; });

// ---- scenario level -------------------------------------------------------------------------------

// A small generated pH data set and a small GRU.
const char* kGruRun = R"(name: gru_small
seed: 3
stages: [dataset, identification]
dataset:
  train_experiments: 3
  validation_experiments: 1
  test_experiments: 1
  samples_per_experiment: 200
  hold_min_samples: 10
  hold_max_samples: 30
  save: []
identification:
  model: gru
  layers: [3]
  washout_steps: 20
  max_iterations: 40
trainer:
  name: ceres
)";

TEST(GruTraining, ScenarioTrainsAGruAndWritesAModelFileCertifyReads) {
  if (!HaveGru()) GTEST_SKIP() << "needs model plugin gru";
  PluginRegistry& reg = test::BuildRegistry();
  const Scenario sc = LoadScenarioText(kGruRun, "gru_small.yaml", {}, reg);
  RunOptions o;
  o.results_root = test::TempDir("gru-training-run");
  o.quiet = true;
  o.jobs = 1;
  const RunOutcome out = RunScenario(sc, reg, o);
  ASSERT_EQ(out.status, RunStatus::kSucceeded) << out.message;
  const std::string model = out.run_dir + "/model.json";
  const nlohmann::json j = nlohmann::json::parse(ReadFile(model));
  EXPECT_EQ(j.at("format"), "issmpc-model");
  EXPECT_EQ(j.at("class"), "gru");
  EXPECT_EQ(j.at("layers"), nlohmann::json::array({3}));
  const ModelFile mf = LoadAnyModelFile(model, reg);
  EXPECT_TRUE(mf.model->Certify().delta_iss);
  const nlohmann::json s = nlohmann::json::parse(ReadFile(out.run_dir + "/summary.json"));
  EXPECT_TRUE(s.at("certificate").at("delta_iss").get<bool>()) << s.at("certificate").dump();
  EXPECT_TRUE(s.at("certificate").contains("nu_delta_iss")) << s.at("certificate").dump();
  // The CLI's certify reads the file and names the GRU's residual.
  const std::string txt = out.run_dir + "/certify.txt";
  const int rc = std::system((test::CliPath() + " certify " + model + " > " + txt + " 2>&1").c_str());
  EXPECT_EQ(rc, 0) << ReadFile(txt);
  EXPECT_NE(ReadFile(txt).find("nu_delta_iss"), std::string::npos) << ReadFile(txt);
  // identification.model_file loads the GRU file back: the same data set (same seed), the same FIT.
  const Scenario again = LoadScenarioText(kGruRun, "gru_small.yaml", {"identification.model_file=" + model}, reg);
  const RunOutcome loaded = RunScenario(again, reg, o);
  ASSERT_EQ(loaded.status, RunStatus::kSucceeded) << loaded.message;
  const nlohmann::json s2 = nlohmann::json::parse(ReadFile(loaded.run_dir + "/summary.json"));
  EXPECT_EQ(s2.at("fit_test_percent").get<double>(), s.at("fit_test_percent").get<double>());
  EXPECT_EQ(s2.at("certificate").at("nu_delta_iss").get<double>(),
            s.at("certificate").at("nu_delta_iss").get<double>());
}

/// RunScenario of kGruRun with `sets` must throw an InputError at `location` naming `key` and `what`,
/// and write nothing.
void ExpectRefused(const std::vector<std::string>& sets, const std::string& key, const std::string& what) {
  SCOPED_TRACE(sets.front());
  PluginRegistry& reg = test::BuildRegistry();
  const std::string root = test::TempDir("gru-training-bad");
  try {
    const Scenario sc = LoadScenarioText(kGruRun, "gru_small.yaml", sets, reg);
    RunOptions o;
    o.results_root = root;
    o.quiet = true;
    RunScenario(sc, reg, o);
    ADD_FAILURE() << "accepted";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("--set " + sets.front()), std::string::npos) << m;  // located where it was written
    EXPECT_NE(m.find("'" + key), std::string::npos) << m;
    EXPECT_NE(m.find(what), std::string::npos) << m;
  }
  EXPECT_TRUE(fs::is_empty(root));
}

TEST(GruTraining, BadModelClassOrLayersIsALocatedInputError) {
  if (!HaveGru()) GTEST_SKIP() << "needs model plugin gru";
  ExpectRefused({"identification.model=gruu"}, "identification.model", "did you mean 'gru'");
  ExpectRefused({"identification.layers=[3, 0]"}, "identification.layers", ">= 1");
  ExpectRefused({"identification.layers=[2.5]"}, "identification.layers", "whole number");
  ExpectRefused({"identification.nx=4"}, "identification.nx", "identification.layers");
  ExpectRefused({"identification.layers=[3, 3]"}, "identification.layers", "one layer");
}

}  // namespace
}  // namespace issmpc

// Tests of the plant/lstm plugin: a model file used as the plant in physical units. The reference is
// LstmModel::Simulate on the normalised signals (lstm.h) with the file's normalisation (dataset.h),
// so "exact" here means bit for bit.
#include <Eigen/Core>
#include <cmath>
#include <cstddef>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <string>

#include "issmpc/error.h"
#include "issmpc/lstm_io.h"
#include "issmpc/options.h"
#include "issmpc/plant.h"
#include "issmpc/rng.h"
#include "issmpc/signals.h"
#include "issmpc/simulation.h"
#include "support/malloc_counter.h"
#include "support/plugin_options.h"
#include "test_util.h"

namespace issmpc {
namespace {

using issmpc::test::Contains;

std::string FixturePath() { return test::SourceDir() + "/tests/fixtures/ph_lstm_nx7.json"; }

Options PlantOptions(const test::KeyValues& kv) {
  return test::ParsePluginOptions(PluginCategory::kPlant, "lstm", kv, "plant.options");
}

std::unique_ptr<Plant> MakePlant(const std::string& model_file) {
  return test::BuildRegistry().Create<Plant>("lstm", PlantOptions({{"model_file", model_file}}));
}

/// The InputError text of creating the plant with `model_file`, or "" if it was created.
std::string CreateError(const std::string& model_file) {
  try {
    MakePlant(model_file);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(PlantLstm, InfoComesFromTheModelFile) {
  std::unique_ptr<Plant> p = MakePlant(FixturePath());
  const PlantInfo& info = p->info();
  ASSERT_EQ(info.input_names, std::vector<std::string>{"q3"});
  ASSERT_EQ(info.output_names, std::vector<std::string>{"pH"});
  ASSERT_EQ(p->num_states(), 14);
  EXPECT_EQ(info.state_names.front(), "x1");
  EXPECT_EQ(info.state_names[6], "x7");
  EXPECT_EQ(info.state_names[7], "xi1");
  EXPECT_EQ(info.state_names.back(), "xi7");
  // The range of docs/paper-notes.md#ph-input-range, stored as the file's input normalisation.
  EXPECT_EQ(info.input_min[0], 12.5);
  EXPECT_EQ(info.input_max[0], 17.0);
  // The fixture carries no units.
  EXPECT_EQ(info.input_units, std::vector<std::string>{""});
}

TEST(PlantLstm, UnitsFromOptionsOrMetadata) {
  std::unique_ptr<Plant> p = test::BuildRegistry().Create<Plant>(
      "lstm", PlantOptions({{"model_file", FixturePath()}, {"input_units", "mL/s"}, {"output_units", "pH"}}));
  EXPECT_EQ(p->info().input_units, std::vector<std::string>{"mL/s"});
  EXPECT_EQ(p->info().output_units, std::vector<std::string>{"pH"});
  LstmModelFile f = LoadModelFile(FixturePath());
  f.metadata["input_units"] = "mL/s";
  f.metadata["output_units"] = "pH";
  const std::string path = test::TempDir("plant-lstm-units") + "/model.json";
  SaveModelFile(f, path);
  std::unique_ptr<Plant> q = MakePlant(path);
  EXPECT_EQ(q->info().input_units, std::vector<std::string>{"mL/s"});
  EXPECT_EQ(q->info().output_units, std::vector<std::string>{"pH"});
  EXPECT_EQ(q->DescribeInput(Eigen::VectorXd::Constant(1, 15.6)), "q3 = 15.6 mL/s");
}

// SimulateSampled on the plant (physical q3 in mL/s → pH) equals LstmModel::Simulate on the
// normalised signals, denormalised: bit for bit.
TEST(PlantLstm, ReproducesSimulateExactlyInPhysicalUnits) {
  const LstmModelFile f = LoadModelFile(FixturePath());
  std::unique_ptr<Plant> p = MakePlant(FixturePath());
  MprsOptions mprs;
  mprs.level_min = Eigen::VectorXd::Constant(1, 12.5);
  mprs.level_max = Eigen::VectorXd::Constant(1, 17.0);
  Rng rng(7, 1);
  const Eigen::MatrixXd u = MakeMprs(mprs, 300, &rng);
  Eigen::VectorXd chi0(14);
  ASSERT_TRUE(p->SteadyState(Eigen::VectorXd::Constant(1, 15.6), &chi0).ok());
  ASSERT_TRUE(p->Reset(chi0).ok());
  const SampledRun run = SimulateSampled(*p, u, f.sample_time_s);
  ASSERT_TRUE(run.result.ok()) << run.result.message;
  ASSERT_EQ(run.samples_completed, 300);
  const Eigen::MatrixXd y_ref =
      f.normalization.DenormalizeY(f.model.Simulate(f.normalization.NormalizeU(u), chi0.head(7), chi0.tail(7)));
  EXPECT_EQ((run.y_clean - y_ref).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(p->time_s(), 299 * f.sample_time_s);  // SimulateSampled does not step past the last sample
  // The output moves (a real test of the input path): pH spans more than 1 over the run.
  EXPECT_GT(run.y_clean.maxCoeff() - run.y_clean.minCoeff(), 1.0);
}

TEST(PlantLstm, AdvanceOverSeveralSamplesEqualsSingleSteps) {
  std::unique_ptr<Plant> a = MakePlant(FixturePath()), b = MakePlant(FixturePath());
  const Eigen::VectorXd chi0 = Eigen::VectorXd::Zero(14), q3 = Eigen::VectorXd::Constant(1, 16.2);
  ASSERT_TRUE(a->Reset(chi0).ok());
  ASSERT_TRUE(b->Reset(chi0).ok());
  ASSERT_TRUE(a->Advance(q3, 30.0).ok());
  for (int k = 0; k < 3; ++k) ASSERT_TRUE(b->Advance(q3, 10.0).ok());
  EXPECT_EQ(a->state(), b->state());
  EXPECT_EQ(a->time_s(), 30.0);
}

TEST(PlantLstm, RefusesADurationThatIsNotAWholeNumberOfSamples) {
  std::unique_ptr<Plant> p = MakePlant(FixturePath());
  ASSERT_TRUE(p->Reset(Eigen::VectorXd::Zero(14)).ok());
  ASSERT_TRUE(p->Advance(Eigen::VectorXd::Constant(1, 15.0), 10.0).ok());
  const Eigen::VectorXd before = p->state();
  for (double d : {15.0, 5.0, 10.5}) {
    const PlantResult r = p->Advance(Eigen::VectorXd::Constant(1, 15.0), d);
    EXPECT_EQ(r.status, PlantStatus::kInvalidInput) << d;
    EXPECT_TRUE(Contains(r.message, "is not a whole number of the model's sample time 10 s")) << r.message;
    EXPECT_EQ(p->state(), before);
    EXPECT_EQ(p->time_s(), 10.0);
  }
  // Many sample times accumulated on the clock still count as whole (rounding of t0 + duration).
  for (int k = 0; k < 1000; ++k) ASSERT_TRUE(p->Advance(Eigen::VectorXd::Constant(1, 15.0), 10.0).ok());
  EXPECT_TRUE(p->Advance(Eigen::VectorXd::Constant(1, 15.0), 20.0).ok());
}

TEST(PlantLstm, SteadyStateIsAFixedPoint) {
  const LstmModelFile f = LoadModelFile(FixturePath());
  std::unique_ptr<Plant> p = MakePlant(FixturePath());
  for (double q3 : {12.5, 15.6, 17.0}) {
    Eigen::VectorXd chi;
    const PlantResult r = p->SteadyState(Eigen::VectorXd::Constant(1, q3), &chi);
    ASSERT_TRUE(r.ok()) << r.message;
    Eigen::VectorXd next(14);
    f.model.StepState(chi, f.normalization.NormalizeU(Eigen::MatrixXd::Constant(1, 1, q3)).transpose(), next);
    EXPECT_LT((next - chi).cwiseAbs().maxCoeff(), 1e-12) << q3;
  }
  // Monotone steady-state gain over the admissible range (the pH rises with the base flow q3,
  // docs/paper-notes.md#ph-input-range).
  Eigen::VectorXd lo, hi;
  ASSERT_TRUE(p->SteadyState(Eigen::VectorXd::Constant(1, 12.5), &lo).ok());
  ASSERT_TRUE(p->SteadyState(Eigen::VectorXd::Constant(1, 17.0), &hi).ok());
  EXPECT_LT(p->OutputAt(lo)[0], p->OutputAt(hi)[0]);
}

TEST(PlantLstm, RefusesABadModelFile) {
  EXPECT_TRUE(Contains(CreateError(""), "option model_file is empty"));
  const std::string missing = CreateError("/nonexistent/dir/model.json");
  EXPECT_TRUE(Contains(missing, "model_file '/nonexistent/dir/model.json' does not exist")) << missing;
  const std::string relative = CreateError("no_such_model.json");
  EXPECT_TRUE(Contains(relative, "relative paths are taken from the current directory")) << relative;
  const std::string dir = test::TempDir("plant-lstm-bad");
  { std::ofstream(dir + "/broken.json") << "{ \"format\": \"issmpc-lstm\", "; }
  const std::string broken = CreateError(dir + "/broken.json");
  EXPECT_TRUE(Contains(broken, "not a usable model file")) << broken;
  EXPECT_TRUE(Contains(broken, "broken.json")) << broken;
  // Required: the defaults alone do not make a plant.
  try {
    test::BuildRegistry().CreateWithDefaults<Plant>("lstm");
    ADD_FAILURE() << "created a plant/lstm without model_file";
  } catch (const InputError& e) {
    EXPECT_TRUE(Contains(e.what(), "model_file")) << e.what();
    EXPECT_TRUE(Contains(e.what(), "required")) << e.what();
  }
}

TEST(PlantLstm, RelativePathIsTakenFromTheCurrentDirectory) {
  const std::filesystem::path cwd = std::filesystem::current_path();
  std::filesystem::current_path(test::SourceDir() + "/tests");
  std::string error;
  try {
    MakePlant("fixtures/ph_lstm_nx7.json");
  } catch (const InputError& e) {
    error = e.what();
  }
  std::filesystem::current_path(cwd);
  EXPECT_EQ(error, "");
}

TEST(PlantLstm, AdvanceDoesNotAllocate) {
#ifndef ISSMPC_MALLOC_COUNTER
  GTEST_SKIP() << "malloc counting is off under sanitizers";
#else
  std::unique_ptr<Plant> p = MakePlant(FixturePath());
  ASSERT_TRUE(p->Reset(Eigen::VectorXd::Zero(14)).ok());
  const Eigen::VectorXd q3 = Eigen::VectorXd::Constant(1, 15.0);
  ASSERT_TRUE(p->Advance(q3, 10.0).ok());
  bool ok = true;
  const long allocations = test::CountAllocations([&] {
    for (int k = 0; k < 10; ++k) ok = p->Advance(q3, 20.0).ok() && ok;
  });
  EXPECT_TRUE(ok);
  EXPECT_EQ(allocations, 0);
#endif
}

TEST(PlantLstm, BadInputsAreRefused) {
  std::unique_ptr<Plant> p = MakePlant(FixturePath());
  const PlantResult before_reset = p->Advance(Eigen::VectorXd::Constant(1, 15.0), 10.0);
  EXPECT_EQ(before_reset.status, PlantStatus::kInvalidInput);
  EXPECT_EQ(p->Reset(Eigen::VectorXd::Zero(3)).status, PlantStatus::kInvalidInput);
  ASSERT_TRUE(p->Reset(Eigen::VectorXd::Zero(14)).ok());
  EXPECT_EQ(p->Advance(Eigen::VectorXd::Constant(1, std::numeric_limits<double>::quiet_NaN()), 10.0).status,
            PlantStatus::kInvalidInput);
  EXPECT_EQ(p->Advance(Eigen::VectorXd::Zero(2), 10.0).status, PlantStatus::kInvalidInput);
  EXPECT_EQ(p->state(), Eigen::VectorXd::Zero(14));
}

}  // namespace
}  // namespace issmpc

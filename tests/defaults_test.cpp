// One source of truth for every default: a scenario key that feeds a field of a library struct has
// the struct's default (scenario_schema.cpp takes it from there), so a library user and a scenario
// user get the same behaviour. A minimal scenario is loaded and every defaulted key compared with
// the field it feeds (stage_identification.cpp, stage_dataset.cpp, stage_mismatch.cpp,
// stage_control.cpp map the keys onto the structs).
#include <gtest/gtest.h>

#include <cstdint>
#include <string>
#include <vector>

#include "issmpc/closed_loop.h"
#include "issmpc/dataset.h"
#include "issmpc/lstm.h"
#include "issmpc/mpc.h"
#include "issmpc/scenario.h"
#include "issmpc/signals.h"
#include "issmpc/trainer.h"
#include "test_util.h"

namespace issmpc {
namespace {

const Scenario& Minimal() {
  static const Scenario sc = LoadScenarioText("name: defaults\n", "defaults.yaml", {}, test::BuildRegistry());
  return sc;
}

TEST(Defaults, TrainingKeysAreTrainingOptions) {
  const Options& v = Minimal().values();
  const TrainingOptions o;
  EXPECT_EQ(v.GetInt("identification.nx"), o.nx);
  EXPECT_EQ(v.GetInt("identification.washout_steps"), o.washout_steps);
  EXPECT_EQ(v.GetDouble("identification.rho_plus"), o.rho_plus);
  EXPECT_EQ(v.GetDouble("identification.rho_minus"), o.rho_minus);
  EXPECT_EQ(v.GetDouble("identification.clearance"), o.clearance);
  EXPECT_EQ(v.GetInt("identification.max_iterations"), o.max_iterations);
  EXPECT_EQ(v.GetDouble("identification.max_wall_time_s"), o.max_wall_time_s);
  EXPECT_EQ(v.GetInt("identification.restarts"), o.restarts);
  EXPECT_EQ(static_cast<std::uint64_t>(Minimal().seed()), o.seed);
}

TEST(Defaults, MpcKeysAreMpcSettingsAndMpcSolverBudget) {
  const Options& v = Minimal().values();
  const MpcSolverBudget budget;
  EXPECT_EQ(v.GetInt("mpc.max_iterations"), budget.max_iterations);
  EXPECT_EQ(v.GetDouble("mpc.max_solve_time_s"), budget.max_time_s);
  EXPECT_EQ(v.GetDouble("mpc.tolerance"), budget.tolerance);
  MpcSettings mpc;
  EXPECT_EQ(v.GetInt("mpc.horizon_steps"), mpc.horizon_steps);
  // Empty Q and R are completed to the same weights the scenario's diagonals default to.
  ASSERT_EQ(mpc.Complete(LstmModel::Random(2, 1, 1, 3, 1.0)), "");
  EXPECT_EQ(v.GetDoubleList("mpc.q_diagonal"), std::vector<double>{MpcSettings::kDefaultStateWeight});
  EXPECT_EQ(v.GetDoubleList("mpc.r_diagonal"), std::vector<double>{MpcSettings::kDefaultInputWeight});
  EXPECT_TRUE(mpc.Q.isApprox(MpcSettings::kDefaultStateWeight * Eigen::MatrixXd::Identity(4, 4), 0.0));
  EXPECT_TRUE(mpc.R.isApprox(MpcSettings::kDefaultInputWeight * Eigen::MatrixXd::Identity(1, 1), 0.0));
}

TEST(Defaults, ControlKeysAreClosedLoopSettings) {
  const Options& v = Minimal().values();
  const ClosedLoopSettings loop;
  EXPECT_EQ(v.GetDouble("plant.sample_time_s"), loop.sample_time_s);
  EXPECT_EQ(v.GetDouble("control.start_time_s"), loop.start_time_s);
  EXPECT_EQ(v.GetDouble("control.settling_band"), loop.settling_band);
  EXPECT_EQ(v.GetDouble("control.offset_window_s"), loop.offset_window_s);
  // Empty: the middle of the plant's input range (stage_control.cpp), as an empty initial_input.
  EXPECT_TRUE(v.GetDoubleList("control.initial_input").empty());
  EXPECT_EQ(loop.initial_input.size(), 0);
}

TEST(Defaults, DatasetAndMismatchKeysAreMprsOptionsAndDataset) {
  const Options& v = Minimal().values();
  const MprsOptions mprs;
  EXPECT_EQ(v.GetInt("dataset.hold_min_samples"), mprs.hold_min_samples);
  EXPECT_EQ(v.GetInt("dataset.hold_max_samples"), mprs.hold_max_samples);
  EXPECT_EQ(v.GetInt("mismatch.hold_min_samples"), mprs.hold_min_samples);
  EXPECT_EQ(v.GetInt("mismatch.hold_max_samples"), mprs.hold_max_samples);
  EXPECT_EQ(v.GetDouble("plant.sample_time_s"), Dataset{}.sample_time_s);
  EXPECT_EQ(v.GetDouble("plant.sample_time_s"), DatasetImportOptions{}.sample_time_s);
}

}  // namespace
}  // namespace issmpc

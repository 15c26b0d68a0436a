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
#include "issmpc/lstm_control.h"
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

// A scenario key and the struct field it feeds (numbers are compared exactly, integers as doubles).
struct Pair {
  template <typename T>  // an int or a double field, converted here (no narrowing in the braced lists)
  Pair(const char* key_name, T value) : key(key_name), field(static_cast<double>(value)) {}
  const char* key;
  double field;
};

void ExpectDefaults(const std::vector<Pair>& integers, const std::vector<Pair>& numbers) {
  const Options& v = Minimal().values();
  for (const Pair& p : integers) EXPECT_EQ(static_cast<double>(v.GetInt(p.key)), p.field) << p.key;
  for (const Pair& p : numbers) EXPECT_EQ(v.GetDouble(p.key), p.field) << p.key;
}

TEST(Defaults, TrainingKeysAreTrainingOptions) {
  const TrainingOptions o;
  ExpectDefaults({{"identification.nx", o.nx},
                  {"identification.washout_steps", o.washout_steps},
                  {"identification.max_iterations", o.max_iterations},
                  {"identification.restarts", o.restarts},
                  {"seed", static_cast<double>(o.seed)}},
                 {{"identification.rho_plus", o.rho_plus},
                  {"identification.rho_minus", o.rho_minus},
                  {"identification.clearance", o.clearance},
                  {"identification.max_wall_time_s", o.max_wall_time_s}});
  EXPECT_EQ(Minimal().values().GetString("identification.model"), o.model_class);
  EXPECT_TRUE(Minimal().values().GetDoubleList("identification.layers").empty());
  EXPECT_TRUE(o.layers.empty());
}

TEST(Defaults, MpcKeysAreMpcSettingsAndMpcSolverBudget) {
  const MpcSolverBudget budget;
  MpcSettings mpc;
  ExpectDefaults({{"mpc.horizon_steps", mpc.horizon_steps}, {"mpc.max_iterations", budget.max_iterations}},
                 {{"mpc.max_solve_time_s", budget.max_time_s}, {"mpc.tolerance", budget.tolerance}});
  // Empty Q and R are completed to the same weights the scenario's diagonals default to.
  const Options& v = Minimal().values();
  EXPECT_EQ(v.GetDoubleList("mpc.q_diagonal"), std::vector<double>{MpcSettings::kDefaultStateWeight});
  EXPECT_EQ(v.GetDoubleList("mpc.r_diagonal"), std::vector<double>{MpcSettings::kDefaultInputWeight});
  ASSERT_EQ(CompleteForLstm(mpc, LstmModel::Random(2, 1, 1, 3, 1.0)), "");
  EXPECT_TRUE(mpc.Q.isApprox(MpcSettings::kDefaultStateWeight * Eigen::MatrixXd::Identity(4, 4), 0.0));
  EXPECT_TRUE(mpc.R.isApprox(MpcSettings::kDefaultInputWeight * Eigen::MatrixXd::Identity(1, 1), 0.0));
}

TEST(Defaults, ControlKeysAreClosedLoopSettings) {
  const ClosedLoopSettings loop;
  ExpectDefaults({}, {{"plant.sample_time_s", loop.sample_time_s},
                      {"control.start_time_s", loop.start_time_s},
                      {"control.settling_band", loop.settling_band},
                      {"control.offset_window_s", loop.offset_window_s},
                      {"control.disturbance_filter_gain", loop.offset_free.filter_gain},
                      {"control.rejection_band", loop.rejection_band},
                      {"control.estimation_band", loop.estimation_band},
                      {"control.estimation_dwell_s", loop.estimation_dwell_s}});
  EXPECT_EQ(Minimal().values().GetBool("control.offset_free"), loop.offset_free.enabled);
  // Empty: the middle of the plant's input range (stage_control.cpp), as an empty initial_input.
  EXPECT_TRUE(Minimal().values().GetDoubleList("control.initial_input").empty());
  EXPECT_EQ(loop.initial_input.size(), 0);
}

TEST(Defaults, DatasetAndMismatchKeysAreMprsOptionsAndDataset) {
  const MprsOptions mprs;
  ExpectDefaults({{"dataset.hold_min_samples", mprs.hold_min_samples},
                  {"dataset.hold_max_samples", mprs.hold_max_samples},
                  {"mismatch.hold_min_samples", mprs.hold_min_samples},
                  {"mismatch.hold_max_samples", mprs.hold_max_samples}},
                 {{"plant.sample_time_s", Dataset{}.sample_time_s},
                  {"plant.sample_time_s", DatasetImportOptions{}.sample_time_s}});
}

}  // namespace
}  // namespace issmpc

// The pipeline on a plant of two inputs and two outputs (the quadruple tank, docs/plants.md), in
// process: FIT per output and their mean, ρ_w per output with the scenario count of two bounds
// (docs/paper-notes.md#scenario-count: K ≥ (2/ε)(ln(1/β) + 2) = 3164 for ε = 0.01, β = 1e-6), the
// .mat data set of two channels read back as the CSV one, and a closed loop with a column, a figure
// panel and a summary entry per channel, the reachable set-points drawn in the output plane.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "issmpc/dataset.h"
#include "issmpc/runner.h"
#include "issmpc/scenario.h"
#include "test_util.h"

namespace issmpc {
namespace {
namespace fs = std::filesystem;

const char* kScenario = R"(name: qt_small
seed: 2
stages: [dataset, identification, mismatch, control]
plant:
  name: quadruple_tank
  sample_time_s: 5
  input_noise_std: [0.01]
  output_noise_std: [0.01]
dataset:
  train_experiments: 1
  validation_experiments: 1
  test_experiments: 2
  samples_per_experiment: 300
  save: [mat, csv]
mismatch:
  horizon_steps: 40
  washout_steps: 10
control:
  pairs: [lstm_observer/projected_newton]
  start_time_s: 50
  setpoints: [7.0, 6.4, 6.2, 6.4]
  hold_time_s: [200]
  initial_input: [3.0, 3.0]
  offset_free: true
)";

TEST(QuadrupleTankPipeline, EveryStageReportsEachChannel) {
  PluginRegistry& reg = test::BuildRegistry();
  if (!reg.Has(PluginCategory::kPlant, "quadruple_tank") || !reg.Has(PluginCategory::kMpcSolver, "projected_newton") ||
      !reg.Has(PluginCategory::kObserver, "lstm_observer")) {
    GTEST_SKIP() << "needs the quadruple_tank, projected_newton and lstm_observer plugins";
  }
  const std::string model = test::SourceDir() + "/scenarios/models/quadruple_tank_lstm_nx7.json";
  const Scenario sc = LoadScenarioText(kScenario, "qt_small.yaml", {"identification.model_file=" + model}, reg);
  RunOptions o;
  o.results_root = test::TempDir("qt-pipeline");
  o.quiet = true;
  o.jobs = 2;
  const RunOutcome out = RunScenario(sc, reg, o);
  ASSERT_EQ(out.status, RunStatus::kSucceeded) << out.message;
  std::ifstream in(out.run_dir + "/summary.json");
  const nlohmann::json j = nlohmann::json::parse(in);

  // FIT per output, by name, and the headline figure their mean.
  const auto& fit = j["fit_test_percent_per_output"];
  ASSERT_TRUE(fit.contains("y1") && fit.contains("y2")) << fit.dump();
  EXPECT_NEAR(j["fit_test_percent"].get<double>(), 0.5 * (fit["y1"].get<double>() + fit["y2"].get<double>()), 1e-9);
  // ρ_w per output; the scalar is their largest; K for two bounds.
  const auto& rho = j["rho_w"];
  EXPECT_EQ(rho["scenarios_required"], 3164);
  EXPECT_EQ(rho["scenarios"], 3164);
  const auto per_output = rho["value_physical_per_output"].get<std::vector<double>>();
  ASSERT_EQ(per_output.size(), 2u);
  EXPECT_GT(per_output[0], 0.0);
  EXPECT_GT(per_output[1], 0.0);
  EXPECT_EQ(rho["value_physical"].get<double>(), std::max(per_output[0], per_output[1]));

  // The .mat data set holds both channels and reads back as the CSV one.
  DatasetImportOptions io;
  io.input_names = {"v1", "v2"};
  io.output_names = {"y1", "y2"};
  const Dataset mat = LoadDataset(out.run_dir + "/dataset.mat", io);
  const Dataset csv = LoadDataset(out.run_dir + "/dataset.csv");
  ASSERT_EQ(mat.num_inputs(), 2);
  ASSERT_EQ(mat.num_outputs(), 2);
  EXPECT_EQ(mat.input_names, csv.input_names);
  ASSERT_EQ(mat.test.size(), 2u);
  EXPECT_EQ(mat.test[1].u, csv.test[1].u);
  EXPECT_EQ(mat.test[1].y, csv.test[1].y);
  EXPECT_EQ(mat.train[0].y_clean, csv.train[0].y_clean);

  // The closed loop: per-output metrics by name, a segment's set-point of two values.
  const auto& pair = j["closed_loop"]["pairs"][0];
  ASSERT_TRUE(pair.contains("per_output")) << pair.dump();
  const double iae1 = pair["per_output"]["y1"]["iae"].get<double>();
  const double iae2 = pair["per_output"]["y2"]["iae"].get<double>();
  EXPECT_NEAR(pair["iae"].get<double>(), iae1 + iae2, 1e-9 * (iae1 + iae2));
  EXPECT_EQ(pair["segments"][0]["setpoint"], nlohmann::json::array({7.0, 6.4}));
  EXPECT_EQ(pair["segments"][0]["offset_per_output"].size(), 2u);
  EXPECT_EQ(pair["failures"], 0);
  EXPECT_EQ(j["closed_loop"]["equilibria"][0]["u_bar"].size(), 2u);
  std::ifstream csv_in(out.run_dir + "/closed_loop/lstm_observer+projected_newton.csv");
  std::string header;
  std::getline(csv_in, header);
  EXPECT_TRUE(test::Contains(header,
                             "time_s,setpoint_y1,setpoint_y2,v1,v2,y1,y2,y1_measured,y2_measured,y1_hat,"
                             "y2_hat,solve_time_s"));
  EXPECT_TRUE(test::Contains(header, ",d_hat_y1,d_hat_y2,target_clamped"));
  // A panel per input and per output (and per disturbance estimate): the figure's data has them all.
  EXPECT_TRUE(fs::exists(out.run_dir + "/figures/reachable_setpoints.png"));
  std::ifstream gp(out.run_dir + "/figures/closed_loop_lstm_observer+projected_newton.gp");
  const std::string script((std::istreambuf_iterator<char>(gp)), std::istreambuf_iterator<char>());
  for (const char* label : {"v1 [V]", "v2 [V]", "y1 [V]", "y2 [V]", "d_hat [y1]", "d_hat [y2]"})
    EXPECT_TRUE(test::Contains(script, label)) << label;
}

}  // namespace
}  // namespace issmpc

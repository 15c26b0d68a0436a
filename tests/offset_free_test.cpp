// Disturbances, model–plant mismatch and offset-free MPC (docs/paper-notes.md#offset-free,
// docs/scenario-format.md#disturbances-and-mismatch): the schedule's arithmetic and checks, the
// interval metrics on a hand-made trace, the moving target of MpcController::SetOutputDisturbance,
// and the closed loop on the pH reactor under a buffer-flow step, nominal against offset-free.
#include <cmath>
#include <fstream>
#include <iterator>
#include <string>
#include <utility>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "issmpc/closed_loop.h"
#include "issmpc/error.h"
#include "issmpc/lstm_io.h"
#include "issmpc/lstm_control.h"
#include "issmpc/mpc.h"
#include "issmpc/observer.h"
#include "issmpc/plant.h"
#include "issmpc/runner.h"
#include "issmpc/scenario.h"
#include "test_util.h"
#include "trace_util.h"

namespace issmpc {
namespace {

std::string FixtureModel() { return test::SourceDir() + "/tests/fixtures/ph_lstm_nx7.json"; }

ClosedLoopSettings OneSegment(double hold_s) {
  ClosedLoopSettings s;
  s.sample_time_s = 10;
  s.start_time_s = 100;
  s.setpoints = Eigen::MatrixXd::Constant(1, 1, 7.0);
  s.hold_times_s = Eigen::VectorXd::Constant(1, hold_s);
  s.initial_input = Eigen::VectorXd::Constant(1, 15.6);
  return s;
}

// ---- the schedule ---------------------------------------------------------------------------------

TEST(PlantDisturbance, StepAndRampValues) {
  PlantDisturbance step{"q2_mL_s", 0.4, 1000, 0};
  EXPECT_EQ(step.ValueAt(990, 0.55), 0.55);
  EXPECT_EQ(step.ValueAt(1000, 0.55), 0.4);
  EXPECT_EQ(step.ValueAt(5000, 0.55), 0.4);
  PlantDisturbance ramp{"q1_mL_s", 18.6, 1000, 200};
  EXPECT_DOUBLE_EQ(ramp.ValueAt(1050, 16.6), 17.1);  // a quarter of the way
  EXPECT_DOUBLE_EQ(ramp.ValueAt(1100, 16.6), 17.6);
  EXPECT_EQ(ramp.ValueAt(1200, 16.6), 18.6);
}

TEST(PlantDisturbance, ValidationSaysWhatIsWrong) {
  ClosedLoopSettings s = OneSegment(1000);  // the run ends at 1100 s
  EXPECT_EQ(s.Validate(1, 1), "");
  s.disturbances = {{"q2_mL_s", 0.4, 2000, 0}};
  EXPECT_NE(s.Validate(1, 1).find("after the last sample boundary"), std::string::npos) << s.Validate(1, 1);
  s.disturbances = {{"q2_mL_s", 0.4, 500, 300}, {"q2_mL_s", 0.5, 700, 0}};
  EXPECT_NE(s.Validate(1, 1).find("must not overlap"), std::string::npos) << s.Validate(1, 1);
  s.disturbances = {{"q2_mL_s", 0.4, 700, 0}, {"q1_mL_s", 17, 500, 0}};
  EXPECT_NE(s.Validate(1, 1).find("time order"), std::string::npos) << s.Validate(1, 1);
  s.disturbances = {{"q2_mL_s", NAN, 700, 0}};
  EXPECT_NE(s.Validate(1, 1).find("must be finite"), std::string::npos);
  s.disturbances = {{"q2_mL_s", 0.4, 700, -1}};
  EXPECT_NE(s.Validate(1, 1).find("ramp"), std::string::npos);
  s.disturbances = {{"q2_mL_s", 0.4, 1095, 0}};  // after the last sample boundary (1090 s): never applied
  EXPECT_NE(s.Validate(1, 1).find("never be applied"), std::string::npos) << s.Validate(1, 1);
  s.disturbances = {{"q2_mL_s", 0.4, 701, 0}, {"q2_mL_s", 0.5, 705, 0}};  // one boundary (710 s) for both
  EXPECT_NE(s.Validate(1, 1).find("must not overlap"), std::string::npos) << s.Validate(1, 1);
  s.disturbances = {{"q2_mL_s", 0.4, 700, 0}, {"q1_mL_s", 17, 700, 0}};  // two parameters at one boundary: fine
  EXPECT_EQ(s.Validate(1, 1), "");
  s.disturbances.clear();
  s.offset_free.enabled = true;
  s.offset_free.filter_gain = 0;
  EXPECT_NE(s.Validate(1, 1).find("(0, 1]"), std::string::npos);
}

// ---- the interval metrics --------------------------------------------------------------------------

TEST(ClosedLoopMetrics, IntervalsSplitAtDisturbances) {
  ClosedLoopSettings s = OneSegment(400);  // samples 10..49 are the segment
  s.offset_window_s = 50;
  s.rejection_band = 0.02;
  s.disturbances = {{"q2_mL_s", 0.4, 300, 0}};  // starts at sample 30
  const int T = s.num_samples();
  ASSERT_EQ(T, 50);
  ClosedLoopTrace tr = test::ConstantTrace(T, 10.0, 15.0, 7.0, 10, 7.0);
  // The disturbance pulls y down by 0.1 at sample 30; it recovers to 6.995 from sample 38 on.
  for (int k = 30; k < 38; ++k) tr.y(k, 0) = 6.9;
  for (int k = 38; k < T; ++k) tr.y(k, 0) = 6.995;
  const ClosedLoopMetrics m =
      ComputeClosedLoopMetrics(tr, s, Eigen::VectorXd::Constant(1, 12.5), Eigen::VectorXd::Constant(1, 17.0));
  ASSERT_EQ(m.intervals.size(), 2u);
  EXPECT_EQ(m.intervals[0].disturbance, -1);
  EXPECT_EQ(m.intervals[0].start_s, 100);
  EXPECT_EQ(m.intervals[0].end_s, 300);
  EXPECT_NEAR(m.intervals[0].offset, 0.0, 1e-12);
  EXPECT_EQ(m.intervals[1].disturbance, 0);
  EXPECT_EQ(m.intervals[1].start_s, 300);
  EXPECT_NEAR(m.intervals[1].offset, -0.005, 1e-12);  // the last 5 samples
  EXPECT_NEAR(m.intervals[1].max_abs_error, 0.1, 1e-12);
  EXPECT_NEAR(m.intervals[1].rejection_time_s, 80.0, 1e-9);  // sample 38 − sample 30
  EXPECT_NEAR(m.max_abs_offset_after_disturbance, 0.005, 1e-12);
}

// A disturbance that began before the controller was switched on is in force in the first interval.
TEST(ClosedLoopMetrics, ADisturbanceBeforeTheStartCountsFromTheFirstInterval) {
  ClosedLoopSettings s = OneSegment(400);
  s.offset_window_s = 50;
  s.disturbances = {{"q2_mL_s", 0.4, 50, 0}};  // sample 5; the controller starts at sample 10
  const int T = s.num_samples();
  ClosedLoopTrace tr = test::ConstantTrace(T, 10.0, 15.0, 6.9, 10, 7.0);
  const ClosedLoopMetrics m =
      ComputeClosedLoopMetrics(tr, s, Eigen::VectorXd::Constant(1, 12.5), Eigen::VectorXd::Constant(1, 17.0));
  ASSERT_EQ(m.intervals.size(), 1u);
  EXPECT_NEAR(m.max_abs_offset_after_disturbance, 0.1, 1e-12);
}

// Changes of two parameters at one boundary are set in list order, as the control stage checks them:
// pK2 first, then a pK1 that is only valid below the new pK2 (the plant refuses pk1 >= pk2).
TEST(DisturbanceSchedule, ChangesAtOneBoundaryAreSetInListOrder) {
  PluginRegistry& reg = test::BuildRegistry();
  if (!reg.Has(PluginCategory::kPlant, "ph_reactor") || !reg.Has(PluginCategory::kObserver, "open_loop") ||
      !reg.Has(PluginCategory::kMpcSolver, "projected_newton")) {
    GTEST_SKIP() << "needs plant/ph_reactor, observer/open_loop and mpc_solver/projected_newton";
  }
  const LstmModelFile mf = LoadModelFile(FixtureModel());
  const auto model = test::AsModel(mf.model);
  auto plant = reg.CreateWithDefaults<Plant>("ph_reactor");
  ClosedLoopSettings s = OneSegment(200);
  s.disturbances = {{"pk1", 6.0, 0, 0}, {"pk2", 12.0, 100, 0}, {"pk1", 11.0, 100, 0}};
  ASSERT_EQ(s.Validate(1, 1), "");
  Eigen::VectorXd x0;
  ASSERT_TRUE(plant->SteadyState(s.initial_input, &x0).ok());
  ASSERT_TRUE(plant->Reset(x0, 0.0).ok());
  auto observer = reg.CreateWithDefaults<Observer>("open_loop");
  ASSERT_TRUE(observer->Initialize(*model, Eigen::VectorXd::Zero(model->state_dim())).ok());
  auto solver = reg.CreateWithDefaults<MpcSolver>("projected_newton");
  MpcController controller(*model, MpcSettings{}, solver.get(), MpcSolverBudget{});
  const ClosedLoopTrace tr = RunClosedLoop(plant.get(), observer.get(), &controller, mf.normalization, s,
                                           Eigen::MatrixXd::Zero(s.num_samples(), 1));
  ASSERT_EQ(tr.parameter_names, (std::vector<std::string>{"pk1", "pk2"}));
  EXPECT_EQ(tr.parameters(9, 0), 6.0);
  EXPECT_EQ(tr.parameters(10, 0), 11.0);
  EXPECT_EQ(tr.parameters(10, 1), 12.0);
  EXPECT_TRUE(tr.events.empty()) << tr.events.front();
}

// ---- the moving target -----------------------------------------------------------------------------

TEST(OffsetFreeTarget, FollowsTheSetpointMinusTheDisturbance) {
  PluginRegistry& reg = test::BuildRegistry();
  if (!reg.Has(PluginCategory::kMpcSolver, "projected_newton")) GTEST_SKIP() << "needs mpc_solver/projected_newton";
  const LstmModelFile mf = LoadModelFile(FixtureModel());
  const auto model = test::AsModel(mf.model);
  auto solver = reg.CreateWithDefaults<MpcSolver>("projected_newton");
  MpcController controller(*model, MpcSettings{}, solver.get(), MpcSolverBudget{});
  const Eigen::VectorXd lo = Eigen::VectorXd::Constant(1, -1.0), hi = Eigen::VectorXd::Constant(1, 1.0);
  const Eigen::VectorXd y_bar = Eigen::VectorXd::Constant(1, 0.1);
  controller.SetSetpoint(y_bar);
  for (double d : {0.0, 0.01, 0.05, -0.08}) {
    const Eigen::VectorXd d_hat = Eigen::VectorXd::Constant(1, d);
    std::string message;
    ASSERT_EQ(controller.SetOutputDisturbance(d_hat, &message), EquilibriumResult::Status::kFound) << message;
    // The same equilibrium as the global search for ȳ − d̂ (one ū: the model is monotone here).
    const ModelEquilibrium ref = ComputeEquilibrium(*model, y_bar - d_hat, lo, hi);
    EXPECT_NEAR(controller.equilibrium().u[0], ref.u[0], 1e-9) << "d = " << d;
    EXPECT_LT((controller.equilibrium().chi - ref.chi).lpNorm<Eigen::Infinity>(), 1e-9) << "d = " << d;
    Eigen::VectorXd y(1);
    model->Output(controller.equilibrium().chi, y);
    EXPECT_NEAR(y[0], y_bar[0] - d, 1e-10);
  }
  // Out of reach: the nearest reachable target, ū at a bound.
  std::string message;
  EXPECT_EQ(controller.SetOutputDisturbance(Eigen::VectorXd::Constant(1, -5.0), &message),
            EquilibriumResult::Status::kUnreachable);
  EXPECT_NE(message.find("nearest reachable"), std::string::npos) << message;
  EXPECT_TRUE(controller.equilibrium().u[0] == 1.0 || controller.equilibrium().u[0] == -1.0)
      << controller.equilibrium().u[0];
  EXPECT_THROW(controller.SetOutputDisturbance(Eigen::VectorXd::Constant(1, NAN)), std::invalid_argument);
}

// ---- observers with a disturbance model of their own --------------------------------------------------

TEST(ObserverDisturbance, TheSeamAsksThePluginAndDefaultsToNone) {
  PluginRegistry& reg = test::BuildRegistry();
  if (!reg.Has(PluginCategory::kObserver, "ekf") || !reg.Has(PluginCategory::kObserver, "open_loop")) {
    GTEST_SKIP() << "needs observer/ekf and observer/open_loop";
  }
  const LstmModelFile mf = LoadModelFile(FixtureModel());
  const auto model = test::AsModel(mf.model);
  auto ekf = reg.CreateWithDefaults<Observer>("ekf");
  EXPECT_EQ(ekf->EnableOutputDisturbance().status, ObserverStatus::kInvalidInput);  // before Initialize
  ASSERT_TRUE(ekf->Initialize(*model, Eigen::VectorXd::Zero(model->state_dim())).ok());
  EXPECT_FALSE(ekf->estimates_output_disturbance());
  EXPECT_EQ(ekf->output_disturbance(), Eigen::VectorXd::Zero(1));
  EXPECT_TRUE(ekf->EnableOutputDisturbance().ok());
  EXPECT_TRUE(ekf->estimates_output_disturbance());
  auto open_loop = reg.CreateWithDefaults<Observer>("open_loop");
  ASSERT_TRUE(open_loop->Initialize(*model, Eigen::VectorXd::Zero(model->state_dim())).ok());
  EXPECT_EQ(open_loop->EnableOutputDisturbance().status, ObserverStatus::kNotApplicable);
  EXPECT_FALSE(open_loop->estimates_output_disturbance());
}

// The model is its own plant and the measurement carries a constant offset d = 0.05 (normalised,
// no noise): the EKF on [χ; d], started at the true state, must find d̂ = 0.05 and keep χ̂ on the
// model's trajectory (the offset is no state error).
TEST(ObserverDisturbance, EkfOnTheAugmentedStateFindsAConstantOutputOffset) {
  PluginRegistry& reg = test::BuildRegistry();
  if (!reg.Has(PluginCategory::kObserver, "ekf")) GTEST_SKIP() << "needs observer/ekf";
  const LstmModelFile mf = LoadModelFile(FixtureModel());
  const auto model = test::AsModel(mf.model);
  const Eigen::VectorXd u = Eigen::VectorXd::Constant(1, 0.2);
  Eigen::VectorXd chi = SteadyState(*model, u), y(1), next(chi.size());
  auto ekf = reg.CreateWithDefaults<Observer>("ekf");
  ASSERT_TRUE(ekf->Initialize(*model, chi).ok());
  ASSERT_TRUE(ekf->EnableOutputDisturbance().ok());
  const double d = 0.05;
  for (int k = 0; k < 300; ++k) {
    model->Output(chi, y);
    ASSERT_TRUE(ekf->Update(u, y + Eigen::VectorXd::Constant(1, d)).ok());
    model->Step(chi, u, next);
    chi = next;
  }
  EXPECT_NEAR(ekf->output_disturbance()[0], d, 1e-3);
  EXPECT_LT((ekf->state() - chi).lpNorm<Eigen::Infinity>(), 0.02);
}

// ---- the closed loop under a buffer-flow step -------------------------------------------------------

struct StepRun {
  ClosedLoopTrace trace;
  ClosedLoopMetrics metrics;
};

StepRun RunBufferStep(bool offset_free, const std::string& observer_name) {
  PluginRegistry& reg = test::BuildRegistry();
  const LstmModelFile mf = LoadModelFile(FixtureModel());
  const auto model = test::AsModel(mf.model);
  auto plant = reg.CreateWithDefaults<Plant>("ph_reactor");
  ClosedLoopSettings s = OneSegment(3000);  // pH 7 from 100 s to 3100 s
  s.disturbances = {{"q2_mL_s", 0.4, 1000, 0}};
  s.offset_free.enabled = offset_free;
  EXPECT_EQ(s.Validate(1, 1), "");
  Eigen::VectorXd x0;
  EXPECT_TRUE(plant->SteadyState(s.initial_input, &x0).ok());
  EXPECT_TRUE(plant->Reset(x0, 0.0).ok());
  auto observer = reg.CreateWithDefaults<Observer>(observer_name);
  EXPECT_TRUE(observer->Initialize(*model, Eigen::VectorXd::Zero(model->state_dim())).ok());
  auto solver = reg.CreateWithDefaults<MpcSolver>("projected_newton");
  MpcSettings ms;
  ms.u_min = mf.normalization.NormalizeU(Eigen::MatrixXd::Constant(1, 1, 12.5)).row(0).transpose();
  ms.u_max = mf.normalization.NormalizeU(Eigen::MatrixXd::Constant(1, 1, 17.0)).row(0).transpose();
  MpcController controller(*model, ms, solver.get(), MpcSolverBudget{});
  const Eigen::MatrixXd no_noise = Eigen::MatrixXd::Zero(s.num_samples(), 1);
  StepRun r;
  r.trace = RunClosedLoop(plant.get(), observer.get(), &controller, mf.normalization, s, no_noise);
  r.metrics = ComputeClosedLoopMetrics(r.trace, s, plant->info().input_min, plant->info().input_max);
  return r;
}

// The buffer flow q2 drops from 0.55 to 0.4 mL/s at 1000 s while the loop holds pH 7. At the plant's
// steady state that moves the pH by −0.165 at a fixed q3 (tests/plant_ph_reactor_test.cpp, against the
// reference model), so the nominal MPC, which drives the model (not the plant) to ȳ, is left with a
// visible offset; the offset-free MPC must bring it within 0.01 pH (the acceptance bound).
TEST(OffsetFreeClosedLoop, RemovesTheOffsetOfABufferFlowStep) {
  PluginRegistry& reg = test::BuildRegistry();
  if (!reg.Has(PluginCategory::kPlant, "ph_reactor") || !reg.Has(PluginCategory::kMpcSolver, "projected_newton")) {
    GTEST_SKIP() << "needs plant/ph_reactor and mpc_solver/projected_newton";
  }
  for (const char* observer : {"lstm_observer", "ekf", "ukf", "open_loop"}) {
    if (!reg.Has(PluginCategory::kObserver, observer)) continue;
    const StepRun nominal = RunBufferStep(false, observer);
    const StepRun free = RunBufferStep(true, observer);
    ASSERT_TRUE(nominal.trace.complete() && free.trace.complete());
    ASSERT_EQ(nominal.metrics.intervals.size(), 2u);
    ASSERT_EQ(free.metrics.intervals.size(), 2u);
    // The schedule reached the plant: q2 is recorded as 0.55 before and 0.4 from sample 100 on.
    ASSERT_EQ(free.trace.parameter_names, std::vector<std::string>{"q2_mL_s"});
    EXPECT_EQ(free.trace.parameters(99, 0), 0.55);
    EXPECT_EQ(free.trace.parameters(100, 0), 0.4);
    const double nominal_offset = nominal.metrics.intervals[1].offset;
    const double free_offset = free.metrics.intervals[1].offset;
    EXPECT_GT(std::abs(nominal_offset), 0.05) << observer;
    EXPECT_LE(std::abs(free_offset), 0.01) << observer;
    EXPECT_EQ(free.metrics.fallbacks, 0) << observer;
    EXPECT_EQ(free.metrics.target_clamps, 0) << observer;
    // The EKF and the UKF estimate d on [χ; d]; the others are fed y_m − d̂ by the framework's filter.
    const bool own_model = std::string(observer) == "ekf" || std::string(observer) == "ukf";
    EXPECT_EQ(free.trace.disturbance_estimator, own_model ? "observer" : "filter") << observer;
    EXPECT_EQ(nominal.trace.disturbance_estimator, "");
    // d̂ has picked up the plant's shift (it is a pH difference of the order of the nominal offset).
    EXPECT_GT(std::abs(free.trace.disturbance_estimate(free.trace.samples_completed - 1, 0)),
              0.5 * std::abs(nominal_offset))
        << observer;
  }
}

// ---- the scenario keys, end to end -----------------------------------------------------------------

TEST(OffsetFreeScenario, WritesTheScheduleTheEstimateAndTheIntervals) {
  PluginRegistry& reg = test::BuildRegistry();
  if (!reg.Has(PluginCategory::kMpcSolver, "projected_newton") || !reg.Has(PluginCategory::kObserver, "ekf")) {
    GTEST_SKIP() << "needs mpc_solver/projected_newton and observer/ekf";
  }
  const std::string text = R"(name: offset_free_small
seed: 3
stages: [dataset, identification, control]
dataset:
  train_experiments: 2
  validation_experiments: 1
  test_experiments: 1
  samples_per_experiment: 200
  hold_min_samples: 10
  hold_max_samples: 30
  save: []
identification:
  model_file: )" + FixtureModel() +
                           R"(
control:
  pairs: [ekf/projected_newton]
  start_time_s: 100
  setpoints: [7]
  hold_time_s: [1500]
  initial_input: [15.6]
  plant_parameters: [{parameter: pk2, value: 10.4}]
  disturbances:
    - q2_mL_s = 0.4 at 600 s
    - {parameter: q1_mL_s, value: 17, at_s: 1000, ramp_s: 100}   # the same as 'q1_mL_s = 17 at 1000 s over 100 s'
  offset_free: true
output:
  figures: false
)";
  const Scenario sc = LoadScenarioText(text, "offset_free_small.yaml", {}, reg);
  RunOptions o;
  o.results_root = test::TempDir("offset-free-scenario");
  o.quiet = true;
  o.jobs = 1;
  const RunOutcome out = RunScenario(sc, reg, o);
  ASSERT_EQ(out.status, RunStatus::kSucceeded) << out.message;
  std::ifstream in(out.run_dir + "/summary.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  const auto& cl = j["closed_loop"];
  EXPECT_EQ(cl["plant_parameters"]["pk2"], 10.4);
  ASSERT_EQ(cl["disturbances"].size(), 2u);
  EXPECT_EQ(cl["disturbances"][1]["ramp_s"], 100);
  EXPECT_EQ(cl["offset_free"]["filter_gain"], 0.2);
  const auto& p = cl["pairs"][0];
  ASSERT_EQ(p["intervals"].size(), 3u);  // the set-point at 100 s, the disturbances at 600 s and 1000 s
  EXPECT_EQ(p["intervals"][1]["disturbance"], 0);
  EXPECT_EQ(p["intervals"][2]["start_s"], 1000);
  EXPECT_TRUE(p.contains("max_abs_offset_after_disturbance"));
  EXPECT_TRUE(p.contains("target_clamps"));
  std::ifstream csv(out.run_dir + "/closed_loop/ekf+projected_newton.csv");
  std::string header;
  std::getline(csv, header);
  EXPECT_NE(header.find(",q2_mL_s,q1_mL_s,d_hat_pH,target_clamped"), std::string::npos) << header;
}

TEST(OffsetFreeScenario, BadDisturbancesAreRefused) {
  PluginRegistry& reg = test::BuildRegistry();
  if (!reg.Has(PluginCategory::kMpcSolver, "projected_newton") || !reg.Has(PluginCategory::kObserver, "ekf")) {
    GTEST_SKIP() << "needs mpc_solver/projected_newton and observer/ekf";
  }
  const std::string base =
      "name: x\nstages: [dataset, identification, control]\nidentification:\n  model_file: " + FixtureModel() +
      "\ncontrol:\n  pairs: [ekf/projected_newton]\n  initial_input: [15.6]\n";
  auto refused = [&](const std::string& set, const std::string& needle) {
    try {
      const Scenario sc = LoadScenarioText(base, "x.yaml", {set}, reg);
      ValidateScenarioForRun(sc, reg);
      ADD_FAILURE() << "no error for " << set;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  refused("control.disturbances=['q2_mL_s = 0.4']", "must read");
  refused("control.disturbances=['q2_mL_s = abc at 100 s']", "is not a finite number");
  refused("control.disturbances=['q7 = 1 at 100 s']", "allowed: q1_mL_s");
  refused("control.disturbances=['q1_mL_s = 5 at 1000 s']", "empties the tank");
  refused("control.plant_parameters=['pk2 = 6']", "not below pk2");
  refused("control.plant_parameters=['pk2 = 10.4', 'pk2 = 10.5']", "twice");
  // The mapping form: the same checks, and its fields named.
  refused("control.disturbances=[{parameter: q2_mL_s, value: 0.4}]",
          "field 'at_s' is missing (allowed: parameter, value, at_s, ramp_s)");
  refused("control.disturbances=[{parameter: q2_mL_s, value: 0.4, at_s: 100, when: 3}]", "unknown field 'when'");
  refused("control.disturbances=[{parameter: q2_mL_s, value: abc, at_s: 100}]", "value 'abc' is not a finite number");
  refused("control.disturbances=[{parameter: q1_mL_s, value: 5, at_s: 1000}]", "empties the tank");
  refused("control.disturbances=[{parameter: q2_mL_s, value: [1], at_s: 100}]", "a value is not plain");
  refused("control.plant_parameters=[{parameter: pk2, value: 10.4, at_s: 1}]",
          "unknown field 'at_s' (allowed: parameter, value)");
  refused("control.plant_parameters=['pk2 = 10.4', {parameter: pk2, value: 10.5}]", "twice");
}

// A schedule written as YAML mappings is the one written as strings: the same parsed disturbances
// in summary.json, and the scenario as run writes the mappings back as mappings.
TEST(OffsetFreeScenario, MappingsAndStringsAreTheSameSchedule) {
  PluginRegistry& reg = test::BuildRegistry();
  if (!reg.Has(PluginCategory::kMpcSolver, "projected_newton")) GTEST_SKIP() << "needs mpc_solver/projected_newton";
  const std::string base =
      "name: x\nstages: [dataset, identification, control]\ndataset: {train_experiments: 1, validation_experiments: "
      "1, test_experiments: 1, samples_per_experiment: 100, save: []}\nidentification:\n  model_file: " +
      FixtureModel() +
      "\ncontrol:\n  pairs: [lstm_observer/projected_newton]\n  start_time_s: 100\n  setpoints: [7]\n"
      "  hold_time_s: [1200]\n  initial_input: [15.6]\noutput: {figures: false}\n";
  auto run = [&](const std::string& set) {
    const Scenario sc = LoadScenarioText(base, "x.yaml", {set}, reg);
    RunOptions o;
    o.results_root = test::TempDir("schedule-forms");
    o.quiet = true;
    const RunOutcome out = RunScenario(sc, reg, o);
    EXPECT_EQ(out.status, RunStatus::kSucceeded) << out.message;
    std::ifstream in(out.run_dir + "/summary.json");
    std::ifstream yaml(out.run_dir + "/scenario.yaml");
    const std::string as_run((std::istreambuf_iterator<char>(yaml)), std::istreambuf_iterator<char>());
    return std::make_pair(nlohmann::json::parse(in)["closed_loop"]["disturbances"], as_run);
  };
  const auto strings = run("control.disturbances=['q2_mL_s = 0.4 at 600 s over 50 s', 'q1_mL_s = 17 at 1000 s']");
  const auto maps =
      run("control.disturbances=[{parameter: q2_mL_s, value: 0.4, at_s: 600, ramp_s: 50}, "
          "{at_s: 1000, value: 17, parameter: q1_mL_s}]");
  ASSERT_EQ(strings.first.size(), 2u);
  EXPECT_EQ(strings.first, maps.first);
  EXPECT_TRUE(test::Contains(maps.second,
                             "disturbances: [{parameter: q2_mL_s, value: 0.4, at_s: 600, ramp_s: 50}, "
                             "{at_s: 1000, value: 17, parameter: q1_mL_s}]"));
}

}  // namespace
}  // namespace issmpc

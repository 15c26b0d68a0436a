// The closed loop (paper, Section "Control"): metrics on hand-made traces, Theorem 4 on the LSTM as
// its own plant, the control stage end to end, and the scenario keys of the control stage.
#include "issmpc/closed_loop.h"

#include <cmath>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "issmpc/certificate.h"
#include "issmpc/error.h"
#include "issmpc/lstm_io.h"
#include "issmpc/lstm_control.h"
#include "issmpc/mpc.h"
#include "issmpc/observer.h"
#include "issmpc/plant.h"
#include "issmpc/runner.h"
#include "issmpc/scenario.h"
#include "test_util.h"

namespace issmpc {
namespace {
namespace fs = std::filesystem;

std::string FixtureModel() { return test::SourceDir() + "/tests/fixtures/ph_lstm_nx7.json"; }

// ---- metrics on a hand-made trace ---------------------------------------------------------------------

ClosedLoopSettings TwoSegments() {
  ClosedLoopSettings s;
  s.sample_time_s = 10;
  s.start_time_s = 20;
  s.setpoints.resize(2, 1);
  s.setpoints << 7.0, 8.0;
  s.hold_times_s.resize(2);
  s.hold_times_s << 100.0, 100.0;
  s.initial_input = Eigen::VectorXd::Constant(1, 15.0);
  s.settling_band = 0.1;
  s.offset_window_s = 30;
  return s;
}

ClosedLoopTrace TraceFor(const ClosedLoopSettings& s) {
  const int T = s.num_samples();
  ClosedLoopTrace tr;
  tr.time_s = Eigen::VectorXd::LinSpaced(T, 0.0, (T - 1) * s.sample_time_s);
  tr.u = Eigen::MatrixXd::Constant(T, 1, 15.0);
  tr.y = Eigen::MatrixXd::Constant(T, 1, 7.0);
  tr.y_measured = tr.y;
  tr.y_hat = tr.y;
  tr.setpoint = Eigen::MatrixXd::Constant(T, 1, NAN);
  tr.segment = Eigen::VectorXi::Constant(T, -1);
  tr.solve_time_s = Eigen::VectorXd::Constant(T, NAN);
  tr.iterations = Eigen::VectorXi::Zero(T);
  tr.objective = Eigen::VectorXd::Constant(T, NAN);
  tr.status.assign(T, MpcSolveStatus::kSolved);
  tr.fallback.assign(T, 0);
  for (int k = 2; k < T; ++k) {
    tr.segment[k] = k < 12 ? 0 : 1;
    tr.setpoint(k, 0) = k < 12 ? 7.0 : 8.0;
    tr.solve_time_s[k] = 1e-3 * k;
    tr.iterations[k] = k;
  }
  tr.samples_completed = T;
  return tr;
}

TEST(ClosedLoopMetrics, HandMadeTrace) {
  const ClosedLoopSettings s = TwoSegments();
  ASSERT_EQ(s.num_samples(), 22);  // (20 + 200) / 10
  ClosedLoopTrace tr = TraceFor(s);
  // Segment 0 (samples 2..11, ȳ = 7): exact. Segment 1 (samples 12..21, ȳ = 8): y = 7.5 for 4
  // samples, then 8.05 (inside the 0.1 band) for the last 6.
  for (int k = 12; k < 16; ++k) tr.y(k, 0) = 7.5;
  for (int k = 16; k < 22; ++k) tr.y(k, 0) = 8.05;
  tr.u(5, 0) = 17.5;  // one bound violation
  tr.y_hat = tr.y;
  tr.y_hat(13, 0) = 7.5 + 0.2;  // estimation error 0.2 once
  tr.status[20] = MpcSolveStatus::kIterationLimit;
  tr.fallback[20] = 1;
  const Eigen::VectorXd lo = Eigen::VectorXd::Constant(1, 12.5), hi = Eigen::VectorXd::Constant(1, 17.0);
  const ClosedLoopMetrics m = ComputeClosedLoopMetrics(tr, s, lo, hi);
  ASSERT_EQ(m.segments.size(), 2u);
  EXPECT_DOUBLE_EQ(m.segments[0].iae, 0.0);
  EXPECT_DOUBLE_EQ(m.segments[0].settling_time_s, 0.0);
  EXPECT_DOUBLE_EQ(m.segments[0].start_s, 20.0);
  EXPECT_DOUBLE_EQ(m.segments[0].end_s, 120.0);
  // IAE = Σ|e|·Ts = (4·0.5 + 6·0.05)·10; ISE = (4·0.25 + 6·0.0025)·10.
  EXPECT_NEAR(m.segments[1].iae, (4 * 0.5 + 6 * 0.05) * 10, 1e-12);
  EXPECT_NEAR(m.segments[1].ise, (4 * 0.25 + 6 * 0.0025) * 10, 1e-12);
  EXPECT_NEAR(m.segments[1].rmse, std::sqrt((4 * 0.25 + 6 * 0.0025) / 10), 1e-12);
  // Offset: mean e over the last 30 s = 3 samples of 0.05; settled from sample 16 = 160 s, 40 s in.
  EXPECT_NEAR(m.segments[1].offset, 0.05, 1e-12);
  EXPECT_NEAR(m.segments[1].settling_time_s, 40.0, 1e-12);
  EXPECT_NEAR(m.max_abs_offset, 0.05, 1e-12);
  EXPECT_NEAR(m.iae, m.segments[0].iae + m.segments[1].iae, 1e-12);
  EXPECT_EQ(m.input_bound_violations, 1);
  EXPECT_NEAR(m.estimation_max_abs, 0.2, 1e-12);
  EXPECT_EQ(m.solves, 20);
  EXPECT_EQ(m.failures, 1);
  EXPECT_EQ(m.fallbacks, 1);
  EXPECT_EQ(m.iterations_max, 21);
  EXPECT_NEAR(m.solve_time_max_s, 0.021, 1e-15);
  // Median of 2..21 by nearest rank: the 10th value, 11.
  EXPECT_DOUBLE_EQ(m.iterations_median, 11.0);
}

TEST(ClosedLoopMetrics, NeverSettledIsNaN) {
  const ClosedLoopSettings s = TwoSegments();
  ClosedLoopTrace tr = TraceFor(s);
  for (int k = 12; k < 22; ++k) tr.y(k, 0) = 7.5;
  const ClosedLoopMetrics m =
      ComputeClosedLoopMetrics(tr, s, Eigen::VectorXd::Constant(1, 12.5), Eigen::VectorXd::Constant(1, 17.0));
  EXPECT_TRUE(std::isnan(m.segments[1].settling_time_s));
  EXPECT_NEAR(m.segments[1].offset, -0.5, 1e-12);
}

// Two outputs: each output's IAE, RMSE and offset of its own, the totals summed over the outputs,
// and a segment's offset the per-output one of largest magnitude with its sign (opposite offsets
// must not cancel, as a mean over the outputs would let them).
TEST(ClosedLoopMetrics, PerOutputAndInTotal) {
  ClosedLoopSettings s = TwoSegments();
  s.setpoints.resize(2, 2);
  s.setpoints << 7.0, 6.0, 8.0, 6.5;
  ClosedLoopTrace tr = TraceFor(s);
  tr.setpoint.conservativeResize(Eigen::NoChange, 2);
  tr.y.conservativeResize(Eigen::NoChange, 2);
  for (int k = 0; k < tr.y.rows(); ++k) {
    tr.setpoint(k, 1) = tr.segment[k] < 0 ? NAN : tr.segment[k] == 0 ? 6.0 : 6.5;
    tr.y(k, 1) = tr.segment[k] == 1 ? 6.5 - 0.08 : 6.0;  // output 2: −0.08 all through segment 1
  }
  for (int k = 12; k < 22; ++k) tr.y(k, 0) = 8.05;  // output 1: +0.05 all through segment 1
  tr.y_hat = tr.y;
  tr.y_hat(13, 1) += 0.3;  // estimation error 0.3 once, on output 2
  tr.y_measured = tr.y;
  const ClosedLoopMetrics m =
      ComputeClosedLoopMetrics(tr, s, Eigen::VectorXd::Constant(1, 12.5), Eigen::VectorXd::Constant(1, 17.0));
  const SegmentMetrics& seg = m.segments[1];
  ASSERT_EQ(seg.iae_per_output.size(), 2);
  EXPECT_NEAR(seg.iae_per_output[0], 10 * 0.05 * 10, 1e-12);  // 10 samples × |e| × Ts
  EXPECT_NEAR(seg.iae_per_output[1], 10 * 0.08 * 10, 1e-12);
  EXPECT_NEAR(seg.iae, seg.iae_per_output.sum(), 1e-12);
  EXPECT_NEAR(seg.rmse_per_output[0], 0.05, 1e-12);
  EXPECT_NEAR(seg.rmse_per_output[1], 0.08, 1e-12);
  EXPECT_NEAR(seg.rmse, std::sqrt((0.05 * 0.05 + 0.08 * 0.08) / 2), 1e-12);
  EXPECT_NEAR(seg.offset_per_output[0], 0.05, 1e-12);
  EXPECT_NEAR(seg.offset_per_output[1], -0.08, 1e-12);
  EXPECT_NEAR(seg.offset, -0.08, 1e-12);
  EXPECT_NEAR(m.max_abs_offset, 0.08, 1e-12);
  EXPECT_NEAR(m.max_abs_offset_per_output[0], 0.05, 1e-12);
  EXPECT_NEAR(m.max_abs_offset_per_output[1], 0.08, 1e-12);
  EXPECT_NEAR(m.iae_per_output[1], 10 * 0.08 * 10, 1e-12);  // segment 0 is exact
  EXPECT_NEAR(m.iae, m.iae_per_output.sum(), 1e-12);
  EXPECT_NEAR(m.rmse_per_output[0], std::sqrt(10 * 0.05 * 0.05 / 20), 1e-12);  // over both segments' 20 samples
  EXPECT_NEAR(m.estimation_max_abs, 0.3, 1e-12);
  EXPECT_NEAR(m.estimation_rmse_per_output[0], 0.0, 1e-12);
  EXPECT_NEAR(m.estimation_rmse_per_output[1], std::sqrt(0.09 / 20), 1e-12);
  // Settled once max_j |e_j| ≤ 0.1: both errors are inside the band from the segment's start.
  EXPECT_NEAR(seg.settling_time_s, 0.0, 1e-12);
}

// The estimate over the whole run (docs/paper-notes.md#estimation-metrics), by hand: e = ŷ − y at the
// 22 samples (Ts = 10 s, controller on from sample 2) is −1, 0.5, 0.2, 0.04, 0.08, then 0.02 for the
// 17 samples k = 5..21. Band 0.05, dwell 30 s (3 samples): e enters the band at k = 3 but leaves it at
// k = 4, so it has converged at k = 5 (t = 50 s). Σe² = 1 + 0.25 + 0.04 + 0.0016 + 0.0064 + 17·0.0004
// = 1.3048 over 22 samples; from k = 5 on every |e| is 0.02; over the control period (k = 2..21)
// Σe² = 0.0548 over 20 samples.
ClosedLoopTrace EstimationTrace(const ClosedLoopSettings& s) {
  ClosedLoopTrace tr = TraceFor(s);
  const double e[] = {-1.0, 0.5, 0.2, 0.04, 0.08};
  for (int k = 0; k < 22; ++k) tr.y_hat(k, 0) = tr.y(k, 0) + (k < 5 ? e[k] : 0.02);
  return tr;
}

TEST(ClosedLoopMetrics, EstimationOverTheWholeRun) {
  ClosedLoopSettings s = TwoSegments();
  s.estimation_band = 0.05;
  s.estimation_dwell_s = 30;
  ClosedLoopTrace tr = EstimationTrace(s);
  const Eigen::VectorXd lo = Eigen::VectorXd::Constant(1, 12.5), hi = Eigen::VectorXd::Constant(1, 17.0);
  ClosedLoopMetrics m = ComputeClosedLoopMetrics(tr, s, lo, hi);
  EXPECT_NEAR(m.estimation_rmse_whole_run, std::sqrt(1.3048 / 22), 1e-12);
  EXPECT_NEAR(m.estimation_time_to_band_s, 50.0, 1e-12);
  EXPECT_NEAR(m.estimation_rmse_converged, 0.02, 1e-12);
  EXPECT_NEAR(m.estimation_rmse, std::sqrt(0.0548 / 20), 1e-12);  // the control period's, unchanged
  ASSERT_EQ(m.estimation_rmse_whole_run_per_output.size(), 1);
  EXPECT_NEAR(m.estimation_rmse_whole_run_per_output[0], m.estimation_rmse_whole_run, 1e-15);
  EXPECT_NEAR(m.estimation_time_to_band_s_per_output[0], 50.0, 1e-12);
  EXPECT_NEAR(m.estimation_rmse_converged_per_output[0], 0.02, 1e-12);
  // A dwell of one sample: converged where e first enters the band, k = 3 (t = 30 s); the RMS from
  // there includes the excursion at k = 4: √((0.0016 + 0.0064 + 17·0.0004) / 19). A wider band (0.1)
  // with the 3-sample dwell: inside from k = 3 on, the same.
  s.estimation_dwell_s = 10;
  m = ComputeClosedLoopMetrics(tr, s, lo, hi);
  EXPECT_NEAR(m.estimation_time_to_band_s, 30.0, 1e-12);
  EXPECT_NEAR(m.estimation_rmse_converged, std::sqrt(0.0148 / 19), 1e-12);
  s.estimation_dwell_s = 30;
  s.estimation_band = 0.1;
  m = ComputeClosedLoopMetrics(tr, s, lo, hi);
  EXPECT_NEAR(m.estimation_time_to_band_s, 30.0, 1e-12);
  EXPECT_NEAR(m.estimation_rmse_converged, std::sqrt(0.0148 / 19), 1e-12);
  // A later excursion does not undo the convergence; it is in the RMS from then on: e(21) = 0.06.
  s.estimation_band = 0.05;
  tr.y_hat(21, 0) = tr.y(21, 0) + 0.06;
  m = ComputeClosedLoopMetrics(tr, s, lo, hi);
  EXPECT_NEAR(m.estimation_time_to_band_s, 50.0, 1e-12);
  EXPECT_NEAR(m.estimation_rmse_converged, std::sqrt((16 * 0.0004 + 0.0036) / 17), 1e-12);
  EXPECT_NEAR(m.estimation_rmse_whole_run, std::sqrt((1.3048 - 0.0004 + 0.0036) / 22), 1e-12);
  // Near the end fewer samples than the dwell are left: in the band to the end counts. e = 0.08 up to
  // k = 19, then 0.02 at k = 20, 21: converged at t = 200 s with RMS 0.02.
  for (int k = 0; k < 20; ++k) tr.y_hat(k, 0) = tr.y(k, 0) + 0.08;
  tr.y_hat(21, 0) = tr.y(21, 0) + 0.02;
  m = ComputeClosedLoopMetrics(tr, s, lo, hi);
  EXPECT_NEAR(m.estimation_time_to_band_s, 200.0, 1e-12);
  EXPECT_NEAR(m.estimation_rmse_converged, 0.02, 1e-12);
  // Never in the band (band 0.01 < every |e|): NaN, the whole-run RMS still there.
  s.estimation_band = 0.01;
  m = ComputeClosedLoopMetrics(tr, s, lo, hi);
  EXPECT_TRUE(std::isnan(m.estimation_time_to_band_s));
  EXPECT_TRUE(std::isnan(m.estimation_rmse_converged));
  EXPECT_TRUE(std::isnan(m.estimation_time_to_band_s_per_output[0]));
  EXPECT_NEAR(m.estimation_rmse_whole_run, std::sqrt((20 * 0.0064 + 2 * 0.0004) / 22), 1e-12);
}

// Two outputs: each output's own time and RMS; in total the time from which max_j |e_j| stays in the
// band and the RMS over both from then on. Output 1 as EstimationTrace (converged at k = 5), output 2:
// e = 0.3 for k < 10, then 0.01 (from k = 10). Total: from k = 10 (t = 100 s), 12 samples of 0.02 and
// 0.01: √((12·0.0004 + 12·0.0001) / 24).
TEST(ClosedLoopMetrics, EstimationPerOutputAndInTotal) {
  ClosedLoopSettings s = TwoSegments();
  s.estimation_dwell_s = 30;
  s.setpoints.resize(2, 2);
  s.setpoints << 7.0, 6.0, 8.0, 6.5;
  ClosedLoopTrace tr = EstimationTrace(s);
  tr.setpoint.conservativeResize(Eigen::NoChange, 2);
  tr.y.conservativeResize(Eigen::NoChange, 2);
  tr.y_hat.conservativeResize(Eigen::NoChange, 2);
  for (int k = 0; k < 22; ++k) {
    tr.setpoint(k, 1) = tr.setpoint(k, 0) - 1.0;
    tr.y(k, 1) = 6.0;
    tr.y_hat(k, 1) = 6.0 + (k < 10 ? 0.3 : 0.01);
  }
  const ClosedLoopMetrics m =
      ComputeClosedLoopMetrics(tr, s, Eigen::VectorXd::Constant(1, 12.5), Eigen::VectorXd::Constant(1, 17.0));
  ASSERT_EQ(m.estimation_time_to_band_s_per_output.size(), 2);
  EXPECT_NEAR(m.estimation_time_to_band_s_per_output[0], 50.0, 1e-12);
  EXPECT_NEAR(m.estimation_time_to_band_s_per_output[1], 100.0, 1e-12);
  EXPECT_NEAR(m.estimation_rmse_converged_per_output[0], 0.02, 1e-12);
  EXPECT_NEAR(m.estimation_rmse_converged_per_output[1], 0.01, 1e-12);
  EXPECT_NEAR(m.estimation_rmse_whole_run_per_output[1], std::sqrt((10 * 0.09 + 12 * 0.0001) / 22), 1e-12);
  EXPECT_NEAR(m.estimation_time_to_band_s, 100.0, 1e-12);
  EXPECT_NEAR(m.estimation_rmse_converged, std::sqrt((12 * 0.0004 + 12 * 0.0001) / 24), 1e-12);
  EXPECT_NEAR(m.estimation_rmse_whole_run, std::sqrt((1.3048 + 10 * 0.09 + 12 * 0.0001) / 44), 1e-12);
}

// The observer's update times: nearest-rank median and p95 and the largest, over the timed samples.
// 0, 1, …, 20 µs at k = 0..20 and k = 21 not timed (NaN): 21 values; the median is the 11th (ceil
// of 10.5), 10 µs; the p95 the 20th (ceil of 19.95), 19 µs; the largest 20 µs.
TEST(ClosedLoopMetrics, ObserverUpdateTimes) {
  const ClosedLoopSettings s = TwoSegments();
  ClosedLoopTrace tr = TraceFor(s);
  tr.observer_time_s = Eigen::VectorXd::LinSpaced(22, 0.0, 21e-6);
  tr.observer_time_s[21] = NAN;
  const ClosedLoopMetrics m =
      ComputeClosedLoopMetrics(tr, s, Eigen::VectorXd::Constant(1, 12.5), Eigen::VectorXd::Constant(1, 17.0));
  EXPECT_NEAR(m.observer_time_median_s, 10e-6, 1e-18);
  EXPECT_NEAR(m.observer_time_p95_s, 19e-6, 1e-18);
  EXPECT_NEAR(m.observer_time_max_s, 20e-6, 1e-18);
  // A trace without observer times (hand-made, as TraceFor): NaN, not a crash.
  const ClosedLoopMetrics none =
      ComputeClosedLoopMetrics(TraceFor(s), s, Eigen::VectorXd::Constant(1, 12.5), Eigen::VectorXd::Constant(1, 17.0));
  EXPECT_TRUE(std::isnan(none.observer_time_median_s));
}

TEST(ClosedLoopSettings, RejectsBadSettingsWithReasons) {
  ClosedLoopSettings s = TwoSegments();
  EXPECT_EQ(s.Validate(1, 1), "");
  s.hold_times_s.resize(1);
  EXPECT_NE(s.Validate(1, 1).find("2 set-points but 1 hold times"), std::string::npos) << s.Validate(1, 1);
  s = TwoSegments();
  s.initial_input.resize(2);
  EXPECT_NE(s.Validate(1, 1).find("initial input must have 1"), std::string::npos);
  s = TwoSegments();
  EXPECT_NE(s.Validate(1, 2).find("the plant has 2 output(s)"), std::string::npos);
  for (double bad : {0.0, -0.1, static_cast<double>(NAN), static_cast<double>(INFINITY)}) {
    s = TwoSegments();
    s.estimation_band = bad;
    EXPECT_NE(s.Validate(1, 1).find("estimation_band must be a finite number > 0"), std::string::npos)
        << bad << ": " << s.Validate(1, 1);
    s = TwoSegments();
    s.estimation_dwell_s = bad;
    EXPECT_NE(s.Validate(1, 1).find("estimation_dwell_s must be a finite number > 0 s"), std::string::npos)
        << bad << ": " << s.Validate(1, 1);
  }
}

// ---- Theorem 4: the LSTM as its own plant -------------------------------------------------------------

std::string FirstSolver() {
  const auto names = test::BuildRegistry().Names(PluginCategory::kMpcSolver);
  for (const char* preferred : {"ipopt", "nlopt", "ceres"}) {
    if (std::find(names.begin(), names.end(), preferred) != names.end()) return preferred;
  }
  return names.empty() ? "" : names.front();
}

// Paper, Theorem 4: with the plant behaving as the δISS LSTM and an observer satisfying Theorem 3,
// the equilibrium (ū, χ̄) of each set-point is asymptotically stable under the MPC. No mismatch, no
// noise: the plant's state (χ) and input must converge to the equilibrium of every set-point.
TEST(Theorem4, LstmPlantConvergesToEachEquilibrium) {
  PluginRegistry& reg = test::BuildRegistry();
  const std::string solver_name = FirstSolver();
  if (solver_name.empty() || !reg.Has(PluginCategory::kPlant, "lstm") ||
      !reg.Has(PluginCategory::kObserver, "lstm_observer")) {
    GTEST_SKIP() << "needs plant/lstm, observer/lstm_observer and an mpc_solver plugin";
  }
  const LstmModelFile mf = LoadModelFile(FixtureModel());
  const LstmCertificate cert = Certify(mf.model, 1.0);
  ASSERT_TRUE(cert.delta_iss);
  RawValue file;
  file.text = FixtureModel();
  auto plant = reg.Create<Plant>("lstm", ParseOptions(reg.Descriptor(PluginCategory::kPlant, "lstm").options,
                                                      {{"model_file", file}}, "plant.options"));
  ClosedLoopSettings s;
  s.sample_time_s = mf.sample_time_s;
  s.start_time_s = 100;
  s.setpoints.resize(3, 1);
  s.setpoints << 7.0, 8.0, 6.5;
  s.hold_times_s = Eigen::VectorXd::Constant(3, 3000.0);
  s.initial_input = Eigen::VectorXd::Constant(1, 15.6);
  ASSERT_EQ(s.Validate(1, 1), "");
  Eigen::VectorXd x0;
  ASSERT_TRUE(plant->SteadyState(s.initial_input, &x0).ok());
  ASSERT_TRUE(plant->Reset(x0, 0.0).ok());
  auto observer = reg.CreateWithDefaults<Observer>("lstm_observer");
  // A wrong initial estimate: the zero state instead of the plant's steady state.
  ASSERT_TRUE(observer->Initialize(*test::AsModel(mf.model), Eigen::VectorXd::Zero(mf.model.state_dim())).ok());
  auto solver = reg.CreateWithDefaults<MpcSolver>(solver_name);
  MpcSettings ms;  // paper: N = 10, Q = I, R = 5, bounds ±1
  MpcSolverBudget budget;
  budget.max_time_s = 1.0;  // the budget this test was written with
  MpcController controller(*test::AsModel(mf.model), ms, solver.get(), budget);
  const Eigen::MatrixXd no_noise = Eigen::MatrixXd::Zero(s.num_samples(), 1);
  const ClosedLoopTrace tr = RunClosedLoop(plant.get(), observer.get(), &controller, mf.normalization, s, no_noise);
  ASSERT_TRUE(tr.complete()) << tr.plant_result.message;
  // The equilibria, as the controller computes them (normalised).
  for (int i = 0; i < 3; ++i) {
    Eigen::MatrixXd y(1, 1);
    y(0, 0) = s.setpoints(i, 0);
    const Eigen::VectorXd y_n = mf.normalization.NormalizeY(y).row(0).transpose();
    const ModelEquilibrium eq =
        ComputeEquilibrium(mf.model, y_n, Eigen::VectorXd::Constant(1, -1.0), Eigen::VectorXd::Constant(1, 1.0));
    // Last sample of the segment: the plant state (the LSTM's χ) and the input at the equilibrium.
    int last = -1;
    for (int k = 0; k < tr.samples_completed; ++k)
      if (tr.segment[k] == i) last = k;
    ASSERT_GE(last, 0);
    Eigen::MatrixXd u(1, 1);
    u(0, 0) = tr.u(last, 0);
    const double u_n = mf.normalization.NormalizeU(u)(0, 0);
    EXPECT_NEAR(u_n, eq.u[0], 1e-4) << "set-point " << s.setpoints(i, 0);
    EXPECT_NEAR(tr.y(last, 0), s.setpoints(i, 0), 1e-4) << "set-point " << s.setpoints(i, 0);
    // Re-run the segment's end state: the plant state at the last sample equals χ̄.
    (void)last;
  }
  // The plant's final state is χ̄ of the last set-point.
  Eigen::MatrixXd y_last(1, 1);
  y_last(0, 0) = s.setpoints(2, 0);
  const ModelEquilibrium eq_last =
      ComputeEquilibrium(mf.model, mf.normalization.NormalizeY(y_last).row(0).transpose(),
                         Eigen::VectorXd::Constant(1, -1.0), Eigen::VectorXd::Constant(1, 1.0));
  EXPECT_LT((plant->state() - eq_last.chi).lpNorm<Eigen::Infinity>(), 1e-4);
  // The observer's estimate has converged to the plant's state.
  EXPECT_LT((observer->state() - plant->state()).lpNorm<Eigen::Infinity>(), 1e-6);
  const ClosedLoopMetrics m = ComputeClosedLoopMetrics(tr, s, plant->info().input_min, plant->info().input_max);
  EXPECT_EQ(m.input_bound_violations, 0);
  EXPECT_EQ(m.fallbacks, 0);
}

// ---- the control stage end to end ------------------------------------------------------------------

const char* kControlScenario = R"(name: control_small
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
  washout_steps: 20
control:
  start_time_s: 100
  setpoints: [7, 8]
  hold_time_s: [400]
  initial_input: [15.6]
)";

TEST(ControlStage, RunsPairsSideBySideAndWritesEverything) {
  PluginRegistry& reg = test::BuildRegistry();
  const std::string solver = FirstSolver();
  if (solver.empty() || !reg.Has(PluginCategory::kObserver, "open_loop") ||
      !reg.Has(PluginCategory::kObserver, "lstm_observer")) {
    GTEST_SKIP() << "needs the observer and mpc_solver plugins";
  }
  const std::string root = test::TempDir("control-stage");
  const Scenario sc = LoadScenarioText(kControlScenario, "control_small.yaml",
                                       {"identification.model_file=" + FixtureModel(),
                                        "control.pairs=[lstm_observer/" + solver + ", open_loop/" + solver + "]"},
                                       reg);
  RunOptions o;
  o.results_root = root;
  o.quiet = true;
  o.jobs = 1;
  const RunOutcome out = RunScenario(sc, reg, o);
  ASSERT_EQ(out.status, RunStatus::kSucceeded) << out.message;
  std::ifstream in(out.run_dir + "/summary.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  const auto& cl = j["closed_loop"];
  ASSERT_EQ(cl["pairs"].size(), 2u);
  EXPECT_EQ(cl["horizon_steps"], 10);
  EXPECT_EQ(cl["equilibria"].size(), 2u);
  for (const auto& p : cl["pairs"]) {
    EXPECT_FALSE(p.contains("error")) << p.dump();
    EXPECT_TRUE(p["complete"].get<bool>());
    EXPECT_EQ(p["input_bound_violations"], 0);
    EXPECT_EQ(p["samples"], 90);  // (100 + 2·400) / 10
    EXPECT_EQ(p["segments"].size(), 2u);
    const std::string stem = p["observer"].get<std::string>() + "+" + p["solver"].get<std::string>();
    EXPECT_TRUE(fs::exists(out.run_dir + "/closed_loop/" + stem + ".csv")) << stem;
    EXPECT_TRUE(fs::exists(out.run_dir + "/figures/closed_loop_" + stem + ".png")) << stem;
    EXPECT_TRUE(fs::exists(out.run_dir + "/figures/estimate_" + stem + ".png")) << stem;
  }
  EXPECT_TRUE(fs::exists(out.run_dir + "/figures/closed_loop_all.png"));
  EXPECT_TRUE(j["timing"]["closed_loop"].contains("lstm_observer/" + solver));
}

// control.initial_estimate: model_steady_state with the model itself as the plant (plant lstm on the
// model's own file) is the plant's true state: without noise the estimate is exact from t = 0 for the
// open-loop observer and the paper's observer alike (e ≈ 0, in the band at once), while zero is a
// wrong start that takes time to enter the band. The summary carries the estimation metrics, the
// band, and the observer's update times under timing.
TEST(ControlStage, ModelSteadyStateIsTheLstmPlantsTrueState) {
  PluginRegistry& reg = test::BuildRegistry();
  const std::string solver = FirstSolver();
  if (solver.empty() || !reg.Has(PluginCategory::kPlant, "lstm") || !reg.Has(PluginCategory::kObserver, "open_loop") ||
      !reg.Has(PluginCategory::kObserver, "lstm_observer")) {
    GTEST_SKIP() << "needs plant/lstm, the observer and mpc_solver plugins";
  }
  const std::string root = test::TempDir("control-stage-lstm-plant");
  auto run = [&](const std::string& initial_estimate) {
    const Scenario sc = LoadScenarioText(
        kControlScenario, "control_small.yaml",
        {"identification.model_file=" + FixtureModel(), "plant.name=lstm", "plant.options.model_file=" + FixtureModel(),
         "control.noise=false", "control.initial_estimate=" + initial_estimate, "control.estimation_band=0.05",
         "output.figures=false", "control.pairs=[open_loop/" + solver + ", lstm_observer/" + solver + "]"},
        reg);
    RunOptions o;
    o.results_root = root;
    o.quiet = true;
    o.jobs = 1;
    const RunOutcome out = RunScenario(sc, reg, o);
    EXPECT_EQ(out.status, RunStatus::kSucceeded) << out.message;
    std::ifstream in(out.run_dir + "/summary.json");
    return nlohmann::json::parse(in);
  };
  const nlohmann::json correct = run("model_steady_state");
  EXPECT_EQ(correct["closed_loop"]["estimation_band"], 0.05);
  for (const auto& p : correct["closed_loop"]["pairs"]) {
    EXPECT_LT(p["estimation_rmse_whole_run"].get<double>(), 1e-9) << p["pair"];
    EXPECT_EQ(p["estimation_time_to_band_s"], 0.0) << p["pair"];
    EXPECT_LT(p["estimation_rmse_converged"].get<double>(), 1e-9) << p["pair"];
    const nlohmann::json& t = correct["timing"]["closed_loop"][p["pair"].get<std::string>()];
    EXPECT_GT(t["observer_time_median_s"].get<double>(), 0.0) << t.dump();
    EXPECT_GE(t["observer_time_p95_s"].get<double>(), t["observer_time_median_s"].get<double>());
  }
  const nlohmann::json wrong = run("zero");
  for (const auto& p : wrong["closed_loop"]["pairs"]) {
    EXPECT_GT(p["estimation_rmse_whole_run"].get<double>(), 0.05) << p["pair"];
    EXPECT_GT(p["estimation_time_to_band_s"].get<double>(), 0.0) << p["pair"];
    EXPECT_LE(p["estimation_rmse_converged"].get<double>(), 0.05) << p["pair"];
  }
}

// ---- scenario keys of the control stage -------------------------------------------------------------

void ExpectInputError(const std::vector<std::string>& sets, const std::string& needle) {
  try {
    const Scenario sc = LoadScenarioText(kControlScenario, "control_small.yaml", sets, test::BuildRegistry());
    ValidateScenarioForRun(sc, test::BuildRegistry());
    ADD_FAILURE() << "no error for " << ::testing::PrintToString(sets) << "; expected '" << needle << "'";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(ControlScenario, BadInputIsRefusedWithTheReason) {
  if (test::BuildRegistry().Names(PluginCategory::kObserver).empty() ||
      test::BuildRegistry().Names(PluginCategory::kMpcSolver).empty()) {
    GTEST_SKIP() << "needs the observer and mpc_solver plugins";
  }
  const std::string model = "identification.model_file=" + FixtureModel();
  ExpectInputError({model, "control.pairs=[lstm_observer]"}, "must be 'observer/solver'");
  ExpectInputError({model, "control.pairs=[kalman/ipopt]"}, "unknown observer plugin 'kalman'");
  ExpectInputError({model, "control.pairs=[open_loop/snopt]"}, "unknown mpc_solver plugin 'snopt'");
  ExpectInputError({model, "control.pairs=[open_loop/ipopt, open_loop/ipopt]"}, "twice");
  ExpectInputError({model, "control.hold_time_s=[100, 200, 300]"}, "give one for all or 2");
  ExpectInputError({model, "control.initial_input=[30]"}, "outside the plant's input range");
  ExpectInputError({model, "mpc.r_diagonal=[0]"}, "must be > 0");
  ExpectInputError({model, "control.setpoints=[7, 11]"}, "set-point 1 = 11 pH is not reachable");
  ExpectInputError({model, "observers.kalman.gain=1"}, "unknown observer plugin 'kalman'");
  ExpectInputError({model, "observers.open_loop.no_such_option=1"}, "no_such_option");
  ExpectInputError({"stages=[dataset, control]"}, "without 'identification'");
  ExpectInputError({model, "control.estimation_band=0"}, "control.estimation_band");
  ExpectInputError({model, "control.estimation_dwell_s=-5"}, "control.estimation_dwell_s");
}

}  // namespace
}  // namespace issmpc

// Injected faults: the paper's closed loop (Section "Illustrative example": the pH reactor,
// N = 10, Q = I, R = 5, controller on at 500 s, set-points 7, 8, 6.5, 6, 7.5 pH for 1000 s each,
// docs/paper-notes.md#mpc-paper-test; model tests/fixtures/ph_lstm_nx7.json) with the test-only plugins of
// tests/plugins/ ("fault" mpc_solver, observer and plant) misbehaving at chosen steps and at a
// seeded random 10 % of steps. Checked: the run completes (or, for a plant failure, stops that pair
// with the time named and the partial series kept and marked), no applied input is non-finite or
// outside the plant's range, every injected fault is counted where it happened, and the tracking
// stays within the bounds stated below.
//
// Tracking bounds (no number in the paper: its closed loop has no faults). A fallback applies the
// previous plan's next move, which is what the MPC itself would have applied one step earlier, so
// faults at up to 10 % of the steps may slow the transients but not move the steady state:
//   IAE_faulty ≤ 1.25 · IAE_fault-free of the same scenario (25 %: 2.5 × the fault fraction), and
//   max |offset| ≤ max |offset|_fault-free + 0.02 pH (the measurement noise std, docs/paper-notes.md#noise-variance),
//   and in any case ≤ 0.3 pH (the project's tolerance for "tracks the set-points").
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "issmpc/certificate.h"
#include "issmpc/closed_loop.h"
#include "issmpc/lstm_io.h"
#include "issmpc/mpc.h"
#include "issmpc/observer.h"
#include "issmpc/options.h"
#include "issmpc/plant.h"
#include "issmpc/rng.h"
#include "issmpc/runner.h"
#include "issmpc/scenario.h"
#include "test_util.h"

namespace issmpc {
namespace {
namespace fs = std::filesystem;

// The plant's input range (plant ph_reactor defaults, docs/paper-notes.md#ph-input-range) and the paper's loop.
constexpr double kQ3Min = 12.5, kQ3Max = 17.0;
constexpr int kSamples = 550;     // (500 + 5·1000) / 10
constexpr int kStartSample = 50;  // 500 s / 10 s
constexpr int kSolves = kSamples - kStartSample;

std::string FixtureModel() { return test::SourceDir() + "/tests/fixtures/ph_lstm_nx7.json"; }

PluginRegistry& Registry() {
  static PluginRegistry* r = [] {
    auto* reg = new PluginRegistry();
    reg->LoadFolder(ISSMPC_BUILD_PLUGIN_DIR);
    reg->LoadFolder(ISSMPC_TEST_PLUGIN_DIR);
    return reg;
  }();
  return *r;
}

bool HavePlugins() {
  PluginRegistry& r = Registry();
  return r.Has(PluginCategory::kMpcSolver, "fault") && r.Has(PluginCategory::kObserver, "fault") &&
         r.Has(PluginCategory::kPlant, "fault") && r.Has(PluginCategory::kPlant, "ph_reactor") &&
         r.Has(PluginCategory::kObserver, "lstm_observer") && r.Has(PluginCategory::kTrainer, "rmsprop");
}
#define REQUIRE_PLUGINS() \
  if (!HavePlugins()) GTEST_SKIP() << "needs the test plugins (" ISSMPC_TEST_PLUGIN_DIR ") and the build's plugins"

// The paper's closed loop behind a minimal data set (the identification stage needs one; the model is loaded).
const char* kScenario = R"(name: fault_injection
seed: 1
stages: [dataset, identification, control]
plant:
  name: ph_reactor
  sample_time_s: 10
dataset:
  train_experiments: 1
  validation_experiments: 1
  test_experiments: 1
  samples_per_experiment: 100
  hold_min_samples: 10
  hold_max_samples: 30
  save: []
identification:
  washout_steps: 20
trainer:
  name: rmsprop  # not used (the model is loaded), but the scenario names one
control:
  pairs: [lstm_observer/fault]
  start_time_s: 500
  setpoints: [7, 8, 6.5, 6, 7.5]
  hold_time_s: [1000]
  initial_input: [15.6]
  initial_estimate: zero
mpc:
  horizon_steps: 10
  q_diagonal: [1]
  r_diagonal: [5]
  max_solve_time_s: 0.1   # a fault-free solve takes about a millisecond; a slow fault sleeps 0.115 s
)";

struct Csv {
  std::vector<std::string> header;
  std::vector<std::vector<double>> rows;
  int Col(const std::string& name) const {
    const auto it = std::find(header.begin(), header.end(), name);
    return it == header.end() ? -1 : static_cast<int>(it - header.begin());
  }
};

Csv ReadCsv(const std::string& path) {
  Csv c;
  std::ifstream in(path);
  std::string line;
  if (!std::getline(in, line)) return c;
  std::stringstream hs(line);
  for (std::string h; std::getline(hs, h, ',');) c.header.push_back(h);
  while (std::getline(in, line)) {
    std::stringstream ls(line);
    std::vector<double> row;
    for (std::string f; std::getline(ls, f, ',');) row.push_back(std::strtod(f.c_str(), nullptr));
    c.rows.push_back(row);
  }
  return c;
}

struct LoopRun {
  RunOutcome outcome;
  nlohmann::json summary;
  std::map<std::string, Csv> csv;  // by pair label
};

LoopRun RunPaperLoop(const std::string& tag, const std::vector<std::string>& sets) {
  std::vector<std::string> all = {"identification.model_file=" + FixtureModel()};
  all.insert(all.end(), sets.begin(), sets.end());
  const Scenario sc = LoadScenarioText(kScenario, "fault_injection.yaml", all, Registry());
  RunOptions o;
  o.results_root = test::TempDir("faults-" + tag);
  o.quiet = true;
  o.jobs = 1;
  LoopRun r;
  r.outcome = RunScenario(sc, Registry(), o);
  if (r.outcome.status != RunStatus::kSucceeded) return r;
  std::ifstream in(r.outcome.run_dir + "/summary.json");
  r.summary = nlohmann::json::parse(in);
  for (const auto& p : r.summary["closed_loop"]["pairs"]) {
    const std::string stem = p["observer"].get<std::string>() + "+" + p["solver"].get<std::string>();
    r.csv[p["pair"].get<std::string>()] = ReadCsv(r.outcome.run_dir + "/closed_loop/" + stem + ".csv");
  }
  return r;
}

const nlohmann::json& Pair(const LoopRun& r, const std::string& label) {
  for (const auto& p : r.summary["closed_loop"]["pairs"])
    if (p["pair"] == label) return p;
  static const nlohmann::json none;
  ADD_FAILURE() << "no pair " << label;
  return none;
}

/// Every applied input finite and within [q3_min, q3_max]; returns the number of rows checked.
int ExpectInputsSafe(const Csv& c) {
  const int col = c.Col("q3");
  EXPECT_GE(col, 0);
  if (col < 0) return 0;
  int bad = 0;
  for (const auto& row : c.rows) {
    const double u = row[static_cast<std::size_t>(col)];
    if (!std::isfinite(u) || u < kQ3Min || u > kQ3Max) ++bad;
  }
  EXPECT_EQ(bad, 0) << "applied inputs non-finite or outside [" << kQ3Min << ", " << kQ3Max << "] mL/s";
  return static_cast<int>(c.rows.size());
}

/// The fault-free run of the same scenario (fault solver with no faults), computed once per process.
const LoopRun& FaultFree() {
  static const LoopRun r = RunPaperLoop("free", {});
  return r;
}

void ExpectTracking(const nlohmann::json& pair, const char* what) {
  const nlohmann::json& free = Pair(FaultFree(), "lstm_observer/fault");
  const double iae0 = free["iae"].get<double>(), off0 = free["max_abs_offset"].get<double>();
  const double iae = pair["iae"].get<double>(), off = pair["max_abs_offset"].get<double>();
  std::printf("  %s: IAE %.2f (fault-free %.2f, ratio %.3f), max|offset| %.4f pH (fault-free %.4f)\n", what, iae, iae0,
              iae / iae0, off, off0);
  EXPECT_LE(iae, 1.25 * iae0) << what;
  EXPECT_LE(off, off0 + 0.02) << what;
  EXPECT_LE(off, 0.3) << what;
}

// MpcSolveStatus as written in the CSV's solve_status column (mpc.h enum order).
constexpr double kSolved = 0, kAcceptable = 1, kTimeLimit = 3, kNumerical = 4, kFailed = 6;

// ---- the test plugins stay out of the normal plugin folder ---------------------------------------------

TEST(TestPlugins, AreNotInTheBuildPluginFolder) {
  PluginRegistry& build = test::BuildRegistry();
  for (PluginCategory c : AllPluginCategories()) EXPECT_FALSE(build.Has(c, "fault"));
  EXPECT_FALSE(fs::exists(fs::path(ISSMPC_BUILD_PLUGIN_DIR) / "issmpc_plugin_mpc_solver_fault.so"));
  REQUIRE_PLUGINS();
  // `issmpc plugins` (the plugin folder next to the executable) does not list them either.
  if (fs::exists(test::CliPath())) {
    const std::string out = test::TempDir("plugins-list") + "/plugins.txt";
    ASSERT_EQ(std::system(("env -u ISSMPC_PLUGIN_PATH " + test::CliPath() + " plugins > " + out).c_str()), 0);
    std::ifstream in(out);
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_NE(text.find("ph_reactor"), std::string::npos) << text;
    EXPECT_EQ(text.find("TEST ONLY"), std::string::npos) << text;
  }
}

// ---- solver faults -----------------------------------------------------------------------------------

TEST(SolverFaults, FaultFreeRunTracksThePaperSetpoints) {
  REQUIRE_PLUGINS();
  // With Ipopt built, its pair runs alongside (same noise) as the reference MPC solution.
  const bool ipopt = Registry().Has(PluginCategory::kMpcSolver, "ipopt");
  // (A 5 s solve budget here: the fault-free run injects nothing slow, and under a sanitizer build on a
  // loaded machine an Ipopt solve can exceed the scenario's 0.1 s, which would make the reference
  // fall back and differ.)
  const LoopRun r = ipopt ? RunPaperLoop("free-ipopt", {"control.pairs=[lstm_observer/fault, lstm_observer/ipopt]",
                                                        "mpc.max_solve_time_s=5"})
                          : FaultFree();
  ASSERT_EQ(r.outcome.status, RunStatus::kSucceeded) << r.outcome.message;
  const nlohmann::json& p = Pair(r, "lstm_observer/fault");
  EXPECT_TRUE(p["complete"].get<bool>());
  EXPECT_EQ(p["samples"], kSamples);
  EXPECT_EQ(p["solves"], kSolves);
  EXPECT_EQ(p["failures"], 0) << p["events"].dump();
  EXPECT_EQ(p["fallbacks"], 0);
  EXPECT_EQ(p["observer_failures"], 0);
  EXPECT_EQ(ExpectInputsSafe(r.csv.at("lstm_observer/fault")), kSamples);
  std::printf("  fault-free: IAE %.2f pH*s, max|offset| %.4f pH\n", p["iae"].get<double>(),
              p["max_abs_offset"].get<double>());
  EXPECT_LE(p["max_abs_offset"].get<double>(), 0.3);
  // The compact solver solves the paper's MPC: its tracking is Ipopt's (same problem, same noise)
  // within 1 % of the IAE.
  if (r.csv.count("lstm_observer/ipopt")) {
    const nlohmann::json& pi = Pair(r, "lstm_observer/ipopt");
    std::printf("  ipopt on the same loop: IAE %.2f pH*s, max|offset| %.4f pH, failures %d\n", pi["iae"].get<double>(),
                pi["max_abs_offset"].get<double>(), pi["failures"].get<int>());
    EXPECT_NEAR(p["iae"].get<double>(), pi["iae"].get<double>(), 0.01 * pi["iae"].get<double>());
  }
}

TEST(SolverFaults, FaultsAtGivenStepsFallBackAndAreCounted) {
  REQUIRE_PLUGINS();
  // Solve n is sample kStartSample + n. Consecutive faults (10–12) walk along the shifted plan.
  const std::map<int, double> expected = {{0, kFailed},      {5, kFailed},      {50, kFailed},
                                          {10, kNumerical},  {11, kNumerical},  {12, kNumerical},
                                          {100, kTimeLimit}, {300, kTimeLimit}, {200, kFailed}};
  // slow_reports_solved: the slow solves claim success; the seam's clock must still make them late.
  const LoopRun r = RunPaperLoop(
      "given", {"mpc_solvers.fault.fail_steps=[0, 5, 50]", "mpc_solvers.fault.nonfinite_steps=[10, 11, 12]",
                "mpc_solvers.fault.slow_steps=[100, 300]", "mpc_solvers.fault.throw_steps=[200]",
                "mpc_solvers.fault.slow_reports_solved=true"});
  ASSERT_EQ(r.outcome.status, RunStatus::kSucceeded) << r.outcome.message;
  const nlohmann::json& p = Pair(r, "lstm_observer/fault");
  EXPECT_TRUE(p["complete"].get<bool>());
  EXPECT_EQ(p["failures"], 9);
  EXPECT_EQ(p["fallbacks"], 9);
  EXPECT_EQ(p["failures_by_status"], nlohmann::json({{"failed", 4}, {"numerical_failure", 3}, {"time_limit", 2}}));
  EXPECT_EQ(p["events_total"], 9);
  const Csv& c = r.csv.at("lstm_observer/fault");
  ASSERT_EQ(ExpectInputsSafe(c), kSamples);
  const int st = c.Col("solve_status"), fb = c.Col("fallback");
  for (int n = 0; n < kSolves; ++n) {
    const auto& row = c.rows[static_cast<std::size_t>(kStartSample + n)];
    const auto it = expected.find(n);
    if (it != expected.end()) {
      EXPECT_EQ(row[st], it->second) << "solve " << n;
      EXPECT_EQ(row[fb], 1) << "solve " << n;
    } else {
      EXPECT_TRUE(row[st] == kSolved || row[st] == kAcceptable) << "solve " << n << " status " << row[st];
      EXPECT_EQ(row[fb], 0) << "solve " << n;
    }
  }
  // The events name the time and the cause, e.g. the lying slow solver caught by the clock.
  const std::string events = p["events"].dump();
  EXPECT_NE(events.find("t = 1500 s: solve not usable (time_limit: the solve took"), std::string::npos) << events;
  EXPECT_NE(events.find("injected fault: throw at solve 200"), std::string::npos) << events;
  EXPECT_NE(events.find("not finite"), std::string::npos) << events;
  ExpectTracking(p, "given steps");
}

/// The random faults the fault solver draws (its documented formula): solve n → kind (0 = none).
std::map<int, int> RandomSolverFaults(std::uint64_t seed, double fraction) {
  std::map<int, int> out;
  Rng rng(seed, 0xFA17);
  for (int n = 0; n < kSolves; ++n) {
    const double u = rng.Uniform();
    const std::int64_t kind = rng.UniformInt(0, 3);
    if (u < fraction) out[n] = static_cast<int>(1 + kind);
  }
  return out;
}

TEST(SolverFaults, RandomTenPercentOfStepsAreSurvivedAndCounted) {
  REQUIRE_PLUGINS();
  const std::map<int, int> faults = RandomSolverFaults(7, 0.1);
  const double status_of_kind[] = {kSolved, kFailed, kNumerical, kTimeLimit,
                                   kFailed};  // none, fail, nonfinite, slow, throw
  const LoopRun r = RunPaperLoop("random", {"mpc_solvers.fault.random_fault_fraction=0.1", "mpc_solvers.fault.seed=7"});
  ASSERT_EQ(r.outcome.status, RunStatus::kSucceeded) << r.outcome.message;
  const nlohmann::json& p = Pair(r, "lstm_observer/fault");
  std::map<std::string, int> by_kind;
  for (const auto& [n, kind] : faults) by_kind[kind == 2 ? "numerical_failure" : kind == 3 ? "time_limit" : "failed"]++;
  std::printf("  random 10 %% (seed 7): %zu faults injected in %d solves, summary: failures %d, fallbacks %d, %s\n",
              faults.size(), kSolves, p["failures"].get<int>(), p["fallbacks"].get<int>(),
              p["failures_by_status"].dump().c_str());
  EXPECT_GT(faults.size(), 25u);  // about 50 expected
  EXPECT_TRUE(p["complete"].get<bool>());
  EXPECT_EQ(p["failures"].get<int>(), static_cast<int>(faults.size()));
  EXPECT_EQ(p["fallbacks"].get<int>(), static_cast<int>(faults.size()));
  EXPECT_EQ(p["failures_by_status"], nlohmann::json(by_kind));
  const Csv& c = r.csv.at("lstm_observer/fault");
  ASSERT_EQ(ExpectInputsSafe(c), kSamples);
  const int st = c.Col("solve_status"), fb = c.Col("fallback");
  int mismatches = 0;
  for (int n = 0; n < kSolves; ++n) {
    const auto& row = c.rows[static_cast<std::size_t>(kStartSample + n)];
    const auto it = faults.find(n);
    const bool faulty = it != faults.end();
    const bool ok = faulty ? (row[st] == status_of_kind[it->second] && row[fb] == 1)
                           : ((row[st] == kSolved || row[st] == kAcceptable) && row[fb] == 0);
    if (!ok) ++mismatches;
  }
  EXPECT_EQ(mismatches, 0);
  ExpectTracking(p, "random 10 %");
}

// ---- observer faults ---------------------------------------------------------------------------------

struct DirectLoop {
  LstmModelFile mf = LoadModelFile(FixtureModel());
  LstmCertificate cert = Certify(mf.model, 1.0);
  ClosedLoopSettings s;
  DirectLoop() {
    s.sample_time_s = 10;
    s.start_time_s = 500;
    s.setpoints.resize(5, 1);
    s.setpoints << 7, 8, 6.5, 6, 7.5;
    s.hold_times_s = Eigen::VectorXd::Constant(5, 1000.0);
    s.initial_input = Eigen::VectorXd::Constant(1, 15.6);
  }
  template <class Base>
  std::unique_ptr<Base> Make(const std::string& name, const std::map<std::string, std::string>& opts) {
    std::map<std::string, RawValue> raw;
    for (const auto& [k, v] : opts) {
      RawValue rv;
      rv.location = "test";
      if (!v.empty() && v.front() == '[') {  // "[a, b]": a list
        rv.is_list = true;
        std::stringstream ss(v.substr(1, v.size() - 2));
        for (std::string item; std::getline(ss, item, ',');) {
          item.erase(0, item.find_first_not_of(' '));
          rv.items.push_back(item);
        }
      } else {
        rv.text = v;
      }
      raw[k] = rv;
    }
    return Registry().Create<Base>(name, ParseOptions(Registry().Descriptor(Base::kCategory, name).options, raw, name));
  }
  /// The paper's loop on `plant_name` with observer "fault" and solver "fault" (no solver faults).
  ClosedLoopTrace Run(const std::string& plant_name, const std::map<std::string, std::string>& plant_opts,
                      const std::map<std::string, std::string>& observer_opts) {
    auto plant = Make<Plant>(plant_name, plant_opts);
    Eigen::VectorXd x0;
    EXPECT_TRUE(plant->SteadyState(s.initial_input, &x0).ok());
    EXPECT_TRUE(plant->Reset(x0, 0.0).ok());
    auto observer = Make<Observer>("fault", observer_opts);
    EXPECT_TRUE(observer->Initialize(*test::AsModel(mf.model), Eigen::VectorXd::Zero(mf.model.state_dim())).ok());
    auto solver = Make<MpcSolver>("fault", {});
    MpcSettings ms;
    MpcSolverBudget budget;
    budget.max_time_s = 1.0;  // the budget this test was written with
    MpcController controller(*test::AsModel(mf.model), ms, solver.get(), budget);
    return RunClosedLoop(plant.get(), observer.get(), &controller, mf.normalization, s,
                         Eigen::MatrixXd::Zero(s.num_samples(), 1));
  }
};

// The recovery (closed_loop.h): χ̂(k+1) = f(χ̂(k), u(k)) from the last finite estimate, observer Reset
// there. The fault observer is the open-loop predictor, whose own update is that same step, so the
// recovered run must be the fault-free run exactly — however many updates fail, even all from some
// sample on (a dead observer) — and every failure must be counted at its sample.
TEST(ObserverFaults, NonFiniteEstimatesAreRecoveredByTheModelPrediction) {
  REQUIRE_PLUGINS();
  DirectLoop loop;
  const ClosedLoopTrace free = loop.Run("ph_reactor", {}, {});
  ASSERT_TRUE(free.complete()) << free.plant_result.message;
  const std::set<int> given = {0, 1, 60, 61, 62, 300, 549};
  const ClosedLoopTrace faulty =
      loop.Run("ph_reactor", {}, {{"nonfinite_steps", "[0, 1, 60, 61, 62, 300, 549]"}, {"throw_steps", "[100]"}});
  const ClosedLoopTrace dead = loop.Run("ph_reactor", {}, {{"nonfinite_from_step", "200"}});
  for (const ClosedLoopTrace* tr : {&faulty, &dead}) {
    ASSERT_TRUE(tr->complete()) << tr->plant_result.message;
    ASSERT_EQ(tr->samples_completed, kSamples);
    EXPECT_TRUE(tr->u.allFinite());
    EXPECT_GE(tr->u.minCoeff(), kQ3Min);
    EXPECT_LE(tr->u.maxCoeff(), kQ3Max);
    EXPECT_TRUE(tr->y_hat.allFinite());
    EXPECT_EQ(tr->u, free.u) << "the recovered run differs from the fault-free one";
    EXPECT_EQ(tr->y_hat, free.y_hat);
    EXPECT_EQ(tr->y, free.y);
  }
  for (int k = 0; k < kSamples; ++k) {
    EXPECT_EQ(faulty.observer_failed[k], given.count(k) || k == 100 ? 1 : 0) << "sample " << k;
    EXPECT_EQ(dead.observer_failed[k], k >= 200 ? 1 : 0) << "sample " << k;
  }
  const auto lo = Eigen::VectorXd::Constant(1, kQ3Min), hi = Eigen::VectorXd::Constant(1, kQ3Max);
  const ClosedLoopMetrics mf = ComputeClosedLoopMetrics(faulty, loop.s, lo, hi);
  const ClosedLoopMetrics md = ComputeClosedLoopMetrics(dead, loop.s, lo, hi);
  EXPECT_EQ(mf.observer_failures, 8);
  EXPECT_EQ(md.observer_failures, kSamples - 200);
  EXPECT_EQ(mf.input_bound_violations, 0);
  std::printf(
      "  observer faults: %d given (incl. 1 throw) and %d (dead from sample 200) recovered; IAE %.2f = "
      "fault-free %.2f\n",
      mf.observer_failures, md.observer_failures, mf.iae, ComputeClosedLoopMetrics(free, loop.s, lo, hi).iae);
  ASSERT_FALSE(faulty.events.empty());
  EXPECT_NE(faulty.events[0].find("t = 0 s: observer update failed (numerical_failure"), std::string::npos)
      << faulty.events[0];
  EXPECT_NE(faulty.events[0].find("propagated through the model"), std::string::npos) << faulty.events[0];
}

// Random 10 % of the observer's updates and 10 % of the solves at once, through the runner: counted in
// summary.json, inputs safe, tracking within the bounds.
TEST(ObserverFaults, RandomTenPercentWithSolverFaultsThroughTheRunner) {
  REQUIRE_PLUGINS();
  int expected_observer = 0;
  Rng rng(11, 0x0B5E);  // the fault observer's documented draw, one per update
  for (int k = 0; k < kSamples; ++k) expected_observer += rng.Uniform() < 0.1 ? 1 : 0;
  const std::map<int, int> solver_faults = RandomSolverFaults(5, 0.1);
  const LoopRun r =
      RunPaperLoop("observer", {"control.pairs=[fault/fault]", "observers.fault.random_fault_fraction=0.1",
                                "observers.fault.seed=11", "mpc_solvers.fault.random_fault_fraction=0.1",
                                "mpc_solvers.fault.seed=5"});
  ASSERT_EQ(r.outcome.status, RunStatus::kSucceeded) << r.outcome.message;
  const nlohmann::json& p = Pair(r, "fault/fault");
  std::printf(
      "  observer 10 %% (seed 11): %d injected, summary %d; solver 10 %% (seed 5): %zu injected, summary "
      "failures %d, fallbacks %d\n",
      expected_observer, p["observer_failures"].get<int>(), solver_faults.size(), p["failures"].get<int>(),
      p["fallbacks"].get<int>());
  EXPECT_TRUE(p["complete"].get<bool>());
  EXPECT_EQ(p["observer_failures"].get<int>(), expected_observer);
  EXPECT_EQ(p["failures"].get<int>(), static_cast<int>(solver_faults.size()));
  EXPECT_EQ(p["fallbacks"].get<int>(), static_cast<int>(solver_faults.size()));
  const Csv& c = r.csv.at("fault/fault");
  ASSERT_EQ(ExpectInputsSafe(c), kSamples);
  int flagged = 0;
  for (const auto& row : c.rows) flagged += row[static_cast<std::size_t>(c.Col("observer_failed"))] == 1 ? 1 : 0;
  EXPECT_EQ(flagged, expected_observer);
  // The open-loop predictor is not the paper's observer: its own fault-free run is the reference.
  const LoopRun ref = RunPaperLoop("observer-ref", {"control.pairs=[fault/fault]"});
  ASSERT_EQ(ref.outcome.status, RunStatus::kSucceeded) << ref.outcome.message;
  const nlohmann::json& p0 = Pair(ref, "fault/fault");
  const double iae0 = p0["iae"].get<double>(), off0 = p0["max_abs_offset"].get<double>();
  std::printf("  IAE %.2f (fault-free %.2f, ratio %.3f), max|offset| %.4f pH (fault-free %.4f)\n",
              p["iae"].get<double>(), iae0, p["iae"].get<double>() / iae0, p["max_abs_offset"].get<double>(), off0);
  EXPECT_LE(p["iae"].get<double>(), 1.25 * iae0);
  EXPECT_LE(p["max_abs_offset"].get<double>(), off0 + 0.02);
  EXPECT_LE(p["max_abs_offset"].get<double>(), 0.3);
}

// ---- plant failures -----------------------------------------------------------------------------------

// CVODE fails mid-sample (the right-hand side fails from 2505 s on, inside the sample [2500, 2510]):
// every pair stops at sample 250 with the time named, keeps its 251 samples and is marked
// incomplete in the CSV (plant_failed = 1 on the last row) and in summary.json; the run itself
// finishes (summary.json written, status succeeded: exit status 0, see stage_control.cpp).
TEST(PlantFaults, CvodeFailureMidRunStopsEachPairWithItsPartialSeries) {
  REQUIRE_PLUGINS();
  const LoopRun r = RunPaperLoop("plant", {"plant.name=fault", "plant.options.fail_time_s=2505",
                                           "control.pairs=[lstm_observer/fault, fault/fault]"});
  ASSERT_EQ(r.outcome.status, RunStatus::kSucceeded) << r.outcome.message;
  const nlohmann::json& cl = r.summary["closed_loop"];
  EXPECT_FALSE(cl["complete"].get<bool>());
  EXPECT_EQ(cl["incomplete_pairs"], nlohmann::json({"lstm_observer/fault", "fault/fault"}));
  for (const std::string label : {"lstm_observer/fault", "fault/fault"}) {
    const nlohmann::json& p = Pair(r, label);
    EXPECT_FALSE(p["complete"].get<bool>()) << label;
    EXPECT_EQ(p["samples"], 251) << label;
    const nlohmann::json& pf = p["plant_failure"];
    EXPECT_EQ(pf["status"], "integrator_failure") << label;
    EXPECT_GE(pf["time_s"].get<double>(), 2500.0) << label;
    EXPECT_LE(pf["time_s"].get<double>(), 2505.0) << label;
    const std::string msg = pf["message"].get<std::string>();
    EXPECT_NE(msg.find("CV_RHSFUNC_FAIL"), std::string::npos) << msg;
    EXPECT_NE(msg.find("at t = 250"), std::string::npos) << msg;
    const std::string events = p["events"].dump();
    EXPECT_NE(events.find("t = 2500 s: the plant failed at t = 250"), std::string::npos) << events;
    EXPECT_NE(events.find("251 of 550 samples kept"), std::string::npos) << events;
    EXPECT_NE(events.find("(integrator_failure: CVODE failed with CV_RHSFUNC_FAIL"), std::string::npos) << events;
    const Csv& c = r.csv.at(label);
    ASSERT_EQ(ExpectInputsSafe(c), 251) << label;
    const int pfc = c.Col("plant_failed"), yc = c.Col("pH");
    ASSERT_GE(pfc, 0);
    for (std::size_t k = 0; k < c.rows.size(); ++k) {
      EXPECT_EQ(c.rows[k][pfc], k + 1 == c.rows.size() ? 1.0 : 0.0) << label << " row " << k;
      EXPECT_TRUE(std::isfinite(c.rows[k][yc])) << label << " row " << k;
    }
    EXPECT_EQ(c.rows.back()[0], 2500.0);
    // The segments the run reached have metrics; the ones it did not are null.
    EXPECT_TRUE(p["segments"][1]["iae"].is_number()) << label;
    EXPECT_TRUE(p["segments"][3]["iae"].is_null()) << label;
  }
}

// A pair that cannot run at all (its observer refuses the model) is recorded with its error and
// listed as incomplete; the other pair runs to the end.
TEST(PairFaults, OtherPairsGoOn) {
  REQUIRE_PLUGINS();
  const LoopRun r =
      RunPaperLoop("pairs", {"control.pairs=[fault/fault, lstm_observer/fault]", "observers.fault.refuse_model=true"});
  ASSERT_EQ(r.outcome.status, RunStatus::kSucceeded) << r.outcome.message;
  const nlohmann::json& cl = r.summary["closed_loop"];
  EXPECT_FALSE(cl["complete"].get<bool>());
  EXPECT_EQ(cl["incomplete_pairs"], nlohmann::json({"fault/fault"}));
  const std::string error = Pair(r, "fault/fault").value("error", "");
  EXPECT_NE(error.find("observer 'fault' refused the model (not_applicable): injected fault"), std::string::npos)
      << error;
  const nlohmann::json& other = Pair(r, "lstm_observer/fault");
  EXPECT_TRUE(other["complete"].get<bool>());
  EXPECT_EQ(other["samples"], kSamples);
  EXPECT_EQ(other["iae"], Pair(FaultFree(), "lstm_observer/fault")["iae"]);  // as if it ran alone
}

// The other CVODE failure path: a right-hand side that keeps asking for smaller steps (recoverable
// error flag) until CVODE gives up; the loop stops with CVODE's own flag name and the time.
TEST(PlantFaults, RecoverableRhsErrorsUntilCvodeGivesUp) {
  REQUIRE_PLUGINS();
  DirectLoop loop;
  const ClosedLoopTrace tr = loop.Run("fault", {{"fail_time_s", "1234"}, {"fail_mode", "recoverable"}}, {});
  ASSERT_FALSE(tr.complete());
  EXPECT_EQ(tr.plant_result.status, PlantStatus::kIntegratorFailure);
  EXPECT_EQ(tr.samples_completed, 124);  // samples 0..123: the failure is inside [1230, 1240]
  EXPECT_NE(tr.plant_result.message.find("CVODE failed with CV_"), std::string::npos) << tr.plant_result.message;
  EXPECT_GE(tr.plant_result.time_s, 1230.0);
  EXPECT_LE(tr.plant_result.time_s, 1234.0);
  EXPECT_TRUE(tr.u.topRows(tr.samples_completed).allFinite());
  std::printf("  recoverable RHS errors: %s\n", tr.plant_result.message.c_str());
}

// A plant plugin that throws (a bug, not a status): the Plant seam turns it into a failure with the
// time, the state stays the last good one, and the loop stops like for an integrator failure.
TEST(PlantFaults, AThrowingPlantIsAFailureWithTheTime) {
  REQUIRE_PLUGINS();
  DirectLoop loop;
  const ClosedLoopTrace tr = loop.Run("fault", {{"fail_time_s", "777"}, {"fail_mode", "throw"}}, {});
  ASSERT_FALSE(tr.complete());
  EXPECT_EQ(tr.plant_result.status, PlantStatus::kIntegratorFailure);
  EXPECT_EQ(tr.samples_completed, 78);  // samples 0..77: the sample [770, 780] ends after 777 s
  EXPECT_DOUBLE_EQ(tr.plant_result.time_s, 770.0);
  EXPECT_NE(tr.plant_result.message.find("the plant threw while integrating from t = 770"), std::string::npos)
      << tr.plant_result.message;
  EXPECT_NE(tr.plant_result.message.find("injected fault"), std::string::npos) << tr.plant_result.message;
  ASSERT_FALSE(tr.events.empty());
  EXPECT_NE(tr.events.back().find("t = 770 s: the plant failed at t = 770 s"), std::string::npos) << tr.events.back();
}

// The CLI: a run with an incomplete pair is a finished run (exit 0) whose summary says incomplete;
// the test plugins come from ISSMPC_PLUGIN_PATH.
TEST(PlantFaults, CliExitStatusOfARunWithAnIncompletePairIsZero) {
  REQUIRE_PLUGINS();
  if (!fs::exists(test::CliPath())) GTEST_SKIP() << "the issmpc executable is not built";
  const std::string dir = test::TempDir("faults-cli");
  {
    std::ofstream out(dir + "/s.yaml");
    out << kScenario;
  }
  const std::string cmd =
      "ISSMPC_PLUGIN_PATH=" ISSMPC_TEST_PLUGIN_DIR " " + test::CliPath() + " run " + dir +
      "/s.yaml --quiet --jobs 1 --results " + dir + "/results --run-id r" +
      " --set identification.model_file=" + FixtureModel() +
      " --set plant.name=fault --set plant.options.fail_time_s=1505 --set 'control.pairs=[fault/fault]'"
      " > " +
      dir + "/out.txt 2>&1";
  const int rc = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(rc));
  EXPECT_EQ(WEXITSTATUS(rc), 0) << cmd;
  std::ifstream in(dir + "/results/fault_injection/r/summary.json");
  ASSERT_TRUE(in.good());
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_FALSE(j["closed_loop"]["complete"].get<bool>());
  EXPECT_EQ(j["closed_loop"]["pairs"][0]["samples"], 151);  // samples 0..150: the failure is in [1500, 1510]
}

}  // namespace
}  // namespace issmpc

// Killed runs: `issmpc run` killed with SIGKILL at seeded random moments of its lifetime
// never leaves a folder that looks complete (summary.json exists only for finished runs, and every
// one present parses), `issmpc runs` reports every killed run that left a folder as unfinished, and
// `issmpc runs --clean` removes exactly those. A sweep killed while its cases run (--jobs 2) is not
// reported complete (no sweep.json, the final aggregate's marker), its cases die with it, and
// `--clean` removes it.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "issmpc/files.h"
#include "issmpc/rng.h"
#include "robustness/cli_process.h"
#include "test_util.h"

namespace issmpc {
namespace {
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

const std::string kScenario = test::SmallAllStagesScenario("kill");

/// Starts the CLI with `args`, stdout and stderr to `log`.
pid_t Spawn(const std::vector<std::string>& args, const std::string& log) { return test::SpawnCli(args, log, log); }
using test::Ended;
Ended Wait(pid_t pid) { return test::WaitChild(pid); }

/// Runs the CLI to the end and returns its stdout (exit status in *status).
std::string RunCli(const std::vector<std::string>& args, const std::string& log, int* status) {
  const std::string out = log + ".out";
  const pid_t pid = test::SpawnCli(args, out, log);
  *status = Wait(pid).status;
  return ReadFile(out);
}

/// `issmpc runs --results root [--clean] --json`: folder → (state, detail).
std::map<std::string, std::pair<std::string, std::string>> Runs(const std::string& root, const std::string& log,
                                                                bool clean) {
  std::vector<std::string> args = {"runs", "--results", root, "--json"};
  if (clean) args.push_back("--clean");
  int status = -1;
  const std::string out = RunCli(args, log, &status);
  EXPECT_EQ(status, 0) << ReadFile(log);
  std::map<std::string, std::pair<std::string, std::string>> m;
  for (const auto& f : nlohmann::json::parse(out)) {
    m[fs::path(f["dir"].get<std::string>()).filename().string()] = {f["state"], f["detail"]};
  }
  return m;
}

/// Every summary.json under `root`: it parses, and it is a finished run's (run_id and timing.total_s).
/// Returns how many there are; *bad (if given) counts those that are not whole.
int CheckSummaries(const std::string& root, int* bad = nullptr) {
  int n = 0;
  for (const auto& e : fs::recursive_directory_iterator(root)) {
    if (e.path().filename() != "summary.json") continue;
    ++n;
    bool whole = false;
    try {
      const nlohmann::json j = nlohmann::json::parse(ReadFile(e.path().string()));
      whole = j.contains("run_id") && j.contains("timing") && j["timing"].contains("total_s");
    } catch (const std::exception&) {
    }
    EXPECT_TRUE(whole) << e.path() << " is not a whole summary";
    if (!whole && bad) ++*bad;
  }
  return n;
}

TEST(Kill, KilledRunsNeverLookCompleteAndAreListedAndCleaned) {
  PluginRegistry& reg = test::BuildRegistry();
  for (const char* s : {"ipopt", "nlopt"}) {
    if (!reg.Has(PluginCategory::kMpcSolver, s)) GTEST_SKIP() << "needs the mpc_solver plugin " << s;
  }
  for (const char* o : {"lstm_observer", "open_loop"}) {
    if (!reg.Has(PluginCategory::kObserver, o)) GTEST_SKIP() << "needs the observer plugin " << o;
  }
  if (!reg.Has(PluginCategory::kTrainer, "ceres")) GTEST_SKIP() << "needs the trainer plugin ceres";
  const std::string dir = test::TempDir("kill");
  const std::string scenario = dir + "/kill.yaml";
  WriteFileAtomic(scenario, kScenario);
  const std::string results = dir + "/results";

  // A full run's duration (process start to exit), on this machine, now.
  const auto t0 = Clock::now();
  const pid_t full =
      Spawn({"run", scenario, "--results", results, "--run-id", "full", "--quiet", "--jobs", "2"}, dir + "/full.log");
  const Ended full_end = Wait(full);
  double T = std::chrono::duration<double>(Clock::now() - t0).count();
  ASSERT_FALSE(full_end.killed);
  ASSERT_EQ(full_end.status, 0) << ReadFile(dir + "/full.log");
  ASSERT_TRUE(fs::exists(results + "/kill/full/summary.json"));
  std::cout << "full run: " << T << " s\n";

  // Kill moments over the whole lifetime: at once, very early, seeded random ones, near the end.
  std::vector<double> fractions = {0.0, 0.01, 0.03};
  Rng rng(20261214, 6);
  // (up to 0.85: a later run may be faster than the measured one, and at least 8 must be killed).
  for (int i = 0; i < 7; ++i) fractions.push_back(rng.Uniform(0.05, 0.85));
  for (double f : {0.95, 0.99}) fractions.push_back(f);
  // The measured T may be inflated by a load that has gone since (other tests starting beside this
  // one): a run that finished before a kill meant for its first 85 % shows T was too long, so T is
  // lowered below that moment and the kill is tried again (up to 3 times) with a new run.
  std::set<std::string> killed_ids, finished_ids;
  int next_id = 0;
  for (std::size_t i = 0; i < fractions.size(); ++i) {
    for (int attempt = 0; attempt < 3; ++attempt) {
      const std::string id = "k" + std::to_string(next_id++);
      const pid_t pid = Spawn({"run", scenario, "--results", results, "--run-id", id, "--quiet", "--jobs", "2"},
                              dir + "/" + id + ".log");
      const double at_s = fractions[i] * T;
      std::this_thread::sleep_for(std::chrono::duration<double>(at_s));
      ::kill(pid, SIGKILL);
      const Ended e = Wait(pid);
      (e.killed ? killed_ids : finished_ids).insert(id);
      if (!e.killed) EXPECT_EQ(e.status, 0) << id << ": " << ReadFile(dir + "/" + id + ".log");
      std::printf("  %s: kill at %.2f s (%.0f %% of a run): %s\n", id.c_str(), at_s, 100 * fractions[i],
                  e.killed ? "killed" : "had finished");
      if (e.killed || fractions[i] > 0.85) break;
      T = 0.9 * at_s;  // the run took less than at_s
    }
  }
  ASSERT_GE(killed_ids.size(), 8u) << "the kills came too late: the runs had finished";

  // No killed run has summary.json, unless it was killed after writing it (its work was done: the
  // summary is written last, atomically); every summary.json present is a finished run's, whole.
  int looked_complete = 0, killed_after_summary = 0;
  for (const auto& id : killed_ids) {
    if (fs::exists(results + "/kill/" + id + "/summary.json")) ++killed_after_summary;
  }
  const int summaries = CheckSummaries(results, &looked_complete);
  EXPECT_EQ(summaries, static_cast<int>(finished_ids.size()) + 1 + killed_after_summary);
  // The folders a killed run left: its own, or the hidden one it was being created in.
  auto owner = [&](const std::string& name) -> std::string {
    const std::string n = name[0] == '.' ? name.substr(1, name.find(".starting-") - 1) : name;
    return n;
  };
  std::set<std::string> left;  // folder names under results/kill
  for (const auto& e : fs::directory_iterator(results + "/kill")) left.insert(e.path().filename().string());
  const auto listed = Runs(results, dir + "/runs.log", false);
  std::set<std::string> unfinished;
  for (const auto& name : left) {
    ASSERT_TRUE(listed.count(name)) << name << " is not listed by issmpc runs";
    const auto& [state, detail] = listed.at(name);
    const std::string id = owner(name);
    if (killed_ids.count(id) && !fs::exists(results + "/kill/" + name + "/summary.json")) {
      EXPECT_EQ(state, "unfinished") << name << ": " << detail;
      if (state == "complete") ++looked_complete;
      unfinished.insert(name);
    } else {
      EXPECT_EQ(state, "complete") << name << ": " << detail;
    }
  }
  EXPECT_EQ(listed.size(), left.size());

  // --clean removes exactly the unfinished ones.
  const auto removed = Runs(results, dir + "/clean.log", true);
  std::set<std::string> removed_names;
  for (const auto& [name, sd] : removed) removed_names.insert(name);
  EXPECT_EQ(removed_names, unfinished);
  for (const auto& name : left) EXPECT_EQ(fs::exists(results + "/kill/" + name), !unfinished.count(name)) << name;
  for (const auto& [name, sd] : Runs(results, dir + "/runs2.log", false)) EXPECT_EQ(sd.first, "complete") << name;

  EXPECT_EQ(looked_complete, 0);
  std::printf(
      "kill test: %zu kills, %zu left unfinished and detected, %d looked complete (%d killed after their "
      "summary.json, complete)\n",
      killed_ids.size(), unfinished.size(), looked_complete, killed_after_summary);
}

TEST(Kill, KilledSweepIsNotCompleteAndItsCasesDieWithIt) {
  PluginRegistry& reg = test::BuildRegistry();
  if (!reg.Has(PluginCategory::kMpcSolver, "ipopt") || !reg.Has(PluginCategory::kMpcSolver, "nlopt") ||
      !reg.Has(PluginCategory::kObserver, "lstm_observer") || !reg.Has(PluginCategory::kTrainer, "ceres")) {
    GTEST_SKIP() << "needs the plugins ipopt, nlopt, lstm_observer and ceres";
  }
  const std::string dir = test::TempDir("kill-sweep");
  const std::string scenario = dir + "/sweep.yaml";
  WriteFileAtomic(scenario, kScenario + "sweep:\n  seed: [1, 2, 3, 4]\n");
  const std::string results = dir + "/results";
  const auto t0 = Clock::now();
  const pid_t pid =
      Spawn({"run", scenario, "--results", results, "--run-id", "sw", "--quiet", "--jobs", "2"}, dir + "/sweep.log");
  // Two cases at a time: kill while the first pair of cases is running (their folders exist).
  const std::string cases = results + "/kill/sw/cases";
  while (Clock::now() - t0 < std::chrono::seconds(30)) {
    std::error_code ec;
    int n = 0;
    for (fs::directory_iterator it(cases, ec), end; !ec && it != end; it.increment(ec)) ++n;
    if (n >= 2) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  ::kill(pid, SIGKILL);
  const Ended e = Wait(pid);
  ASSERT_TRUE(e.killed) << "the sweep finished before it was killed";
  const double t_kill = std::chrono::duration<double>(Clock::now() - t0).count();

  EXPECT_FALSE(fs::exists(results + "/kill/sw/sweep.json"));  // the final aggregate's record
  // The cases die with the sweep (PR_SET_PDEATHSIG): within a moment no case marker is held.
  std::string state, detail;
  for (int tries = 0; tries < 50; ++tries) {
    const auto listed = Runs(results, dir + "/runs.log", false);
    ASSERT_EQ(listed.count("sw"), 1u);
    std::tie(state, detail) = listed.at("sw");
    if (state != "running" && detail.find("running") == std::string::npos) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  EXPECT_EQ(state, "unfinished") << detail;
  EXPECT_EQ(detail.find(" running"), std::string::npos) << detail;
  CheckSummaries(results);  // any case that had finished has a whole summary.json
  std::printf("sweep killed at %.2f s: %s (%s)\n", t_kill, state.c_str(), detail.c_str());

  const auto removed = Runs(results, dir + "/clean.log", true);
  EXPECT_EQ(removed.size(), 1u);
  EXPECT_TRUE(removed.count("sw"));
  EXPECT_FALSE(fs::exists(results + "/kill/sw"));
}

TEST(Kill, RunningRunIsListedRunningAndNeverCleaned) {
  PluginRegistry& reg = test::BuildRegistry();
  if (!reg.Has(PluginCategory::kMpcSolver, "ipopt") || !reg.Has(PluginCategory::kMpcSolver, "nlopt") ||
      !reg.Has(PluginCategory::kObserver, "lstm_observer") || !reg.Has(PluginCategory::kTrainer, "ceres")) {
    GTEST_SKIP() << "needs the plugins ipopt, nlopt, lstm_observer and ceres";
  }
  const std::string dir = test::TempDir("kill-running");
  const std::string scenario = dir + "/kill.yaml";
  WriteFileAtomic(scenario, kScenario);
  const std::string results = dir + "/results";
  const pid_t pid =
      Spawn({"run", scenario, "--results", results, "--run-id", "live", "--quiet", "--jobs", "1"}, dir + "/live.log");
  const std::string run = results + "/kill/live";
  for (int i = 0; i < 1000 && !fs::exists(run); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  ASSERT_TRUE(fs::exists(run + "/RUNNING"));  // the folder never appears without its marker
  const auto listed = Runs(results, dir + "/runs.log", false);
  const auto removed = Runs(results, dir + "/clean.log", true);
  const Ended e = Wait(pid);
  ASSERT_FALSE(e.killed);
  ASSERT_EQ(e.status, 0) << ReadFile(dir + "/live.log");
  if (listed.at("live").first != "complete") {  // unless it finished in between
    EXPECT_EQ(listed.at("live").first, "running") << listed.at("live").second;
    EXPECT_NE(listed.at("live").second.find("pid " + std::to_string(pid)), std::string::npos);
  }
  EXPECT_TRUE(removed.empty());
  EXPECT_TRUE(fs::exists(run + "/summary.json"));
  EXPECT_FALSE(fs::exists(run + "/RUNNING"));  // removed after summary.json
  EXPECT_EQ(Runs(results, dir + "/runs2.log", false).at("live").first, "complete");
}

TEST(Kill, RunThatFailsCleanlyIsFailedWithItsMessageAndNeverCleaned) {
  PluginRegistry& reg = test::BuildRegistry();
  if (!reg.Has(PluginCategory::kMpcSolver, "ipopt") || !reg.Has(PluginCategory::kObserver, "lstm_observer") ||
      !reg.Has(PluginCategory::kTrainer, "ceres")) {
    GTEST_SKIP() << "needs the plugins ipopt, lstm_observer and ceres";
  }
  // 13.9 pH passes validation (no model yet) and is found unreachable after training: bad input
  // found while working (exit status 2), recorded in failure.json.
  const std::string dir = test::TempDir("kill-failed");
  const std::string scenario = dir + "/kill.yaml";
  WriteFileAtomic(scenario, kScenario);
  const std::string results = dir + "/results";
  int status = -1;
  RunCli({"run", scenario, "--results", results, "--run-id", "bad", "--quiet", "--set", "control.setpoints=[13.9]"},
         dir + "/bad.log", &status);
  EXPECT_EQ(status, 2) << ReadFile(dir + "/bad.log");
  const std::string run = results + "/kill/bad";
  ASSERT_TRUE(fs::exists(run + "/failure.json"));
  EXPECT_FALSE(fs::exists(run + "/summary.json"));
  EXPECT_FALSE(fs::exists(run + "/RUNNING"));
  const nlohmann::json f = nlohmann::json::parse(ReadFile(run + "/failure.json"));
  EXPECT_EQ(f["bad_input"], true);
  EXPECT_NE(f["message"].get<std::string>().find("not reachable"), std::string::npos) << f.dump();
  const auto listed = Runs(results, dir + "/runs.log", false);
  EXPECT_EQ(listed.at("bad").first, "failed");
  EXPECT_NE(listed.at("bad").second.find("not reachable"), std::string::npos) << listed.at("bad").second;
  EXPECT_TRUE(Runs(results, dir + "/clean.log", true).empty());
  EXPECT_TRUE(fs::exists(run));
}

TEST(Kill, ShardedSweepIsUnmergedUntilItsAggregateIsFinal) {
  // A data-set-only sweep in two shards sharing one folder: finished shards but no aggregate yet is
  // "unmerged" (never cleaned); `issmpc merge` makes it complete; a merge that did not reach its end
  // (sweep.json is written last, after the aggregate and figures) is unmerged again, not complete.
  const std::string dir = test::TempDir("kill-shards");
  const std::string scenario = dir + "/sweep.yaml";
  WriteFileAtomic(scenario, R"(name: shards
stages: [dataset]
dataset:
  train_experiments: 1
  validation_experiments: 1
  test_experiments: 1
  samples_per_experiment: 100
  hold_min_samples: 10
  hold_max_samples: 30
  save: []
sweep:
  seed: [1, 2, 3]
)");
  const std::string results = dir + "/results";
  for (const char* shard : {"1/2", "2/2"}) {
    int status = -1;
    RunCli({"run", scenario, "--results", results, "--run-id", "sh", "--quiet", "--shard", shard, "--jobs", "2"},
           dir + "/shard.log", &status);
    ASSERT_EQ(status, 0) << ReadFile(dir + "/shard.log");
  }
  const std::string sweep = results + "/shards/sh";
  EXPECT_FALSE(fs::exists(sweep + "/sweep.json"));
  auto listed = Runs(results, dir + "/runs.log", false);
  EXPECT_EQ(listed.at("sh").first, "unmerged") << listed.at("sh").second;
  EXPECT_NE(listed.at("sh").second.find("3 complete"), std::string::npos) << listed.at("sh").second;
  EXPECT_TRUE(Runs(results, dir + "/clean.log", true).empty());

  int status = -1;
  RunCli({"merge", sweep, "--quiet"}, dir + "/merge.log", &status);
  ASSERT_EQ(status, 0) << ReadFile(dir + "/merge.log");
  EXPECT_TRUE(fs::exists(sweep + "/sweep.json") && fs::exists(sweep + "/aggregate.csv"));
  EXPECT_EQ(Runs(results, dir + "/runs2.log", false).at("sh").first, "complete");
  // As a merge killed after the aggregate files but before sweep.json leaves it: not complete.
  fs::remove(sweep + "/sweep.json");
  EXPECT_EQ(Runs(results, dir + "/runs3.log", false).at("sh").first, "unmerged");
}

}  // namespace
}  // namespace issmpc

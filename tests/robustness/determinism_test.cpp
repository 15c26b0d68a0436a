// Determinism: the same scenario and seed give the same numbers run after run and for any
// thread count. One small scenario with every stage — dataset (7 generated experiments), identification
// (30 L-BFGS iterations of the ceres trainer, experiments evaluated in parallel), mismatch (8 scenarios
// in parallel: ρ_w) and control (two (observer, solver) pairs) — runs three times through the CLI:
// --jobs 1, --jobs 1, --jobs 2. Compared:
//   summary.json   recursively, every key but the wall-clock ones (listed in kExcludedKeys, with why);
//   byte for byte  model.json, dataset.csv, scenario.yaml, every figures/*.dat, *.gp and *.png;
//   dataset.mat    byte for byte after its 116-byte text header (the MAT-5 header holds the creation time);
//   CSV columns    closed_loop/*.csv without solve_time_s and observer_time_s, training_log.csv without
//                  wall_time_s (clocks).
// run.log is not compared (clock times and durations on every line).
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "issmpc/files.h"
#include "robustness/cli_process.h"
#include "test_util.h"

namespace issmpc {
namespace {
namespace fs = std::filesystem;

/// Keys of summary.json that are wall-clock measurements or names, at any depth, and why.
const std::map<std::string, std::string> kExcludedKeys = {
    {"timing", "wall-clock seconds (top-level section, and training.timing inside identification)"},
    {"run_id", "the run folder's name (--run-id), different by construction"},
};

/// Paths (a.b[2].c) at which a and b differ, excluded keys skipped.
void Diff(const nlohmann::json& a, const nlohmann::json& b, const std::string& path, std::vector<std::string>* out) {
  if (a.type() != b.type()) {
    out->push_back(path + ": " + a.dump() + " vs " + b.dump());
    return;
  }
  if (a.is_object()) {
    std::set<std::string> keys;
    for (auto it = a.begin(); it != a.end(); ++it) keys.insert(it.key());
    for (auto it = b.begin(); it != b.end(); ++it) keys.insert(it.key());
    for (const auto& k : keys) {
      if (kExcludedKeys.count(k)) continue;
      const std::string p = path.empty() ? k : path + "." + k;
      if (!a.contains(k) || !b.contains(k)) {
        out->push_back(p + ": only in one");
        continue;
      }
      Diff(a[k], b[k], p, out);
    }
  } else if (a.is_array()) {
    if (a.size() != b.size()) {
      out->push_back(path + ": " + std::to_string(a.size()) + " vs " + std::to_string(b.size()) + " elements");
      return;
    }
    for (std::size_t i = 0; i < a.size(); ++i) Diff(a[i], b[i], path + "[" + std::to_string(i) + "]", out);
  } else if (a != b) {  // numbers compared exactly: bit for bit after the JSON round trip
    out->push_back(path + ": " + a.dump() + " vs " + b.dump());
  }
}

/// Number of leaves compared (excluded keys skipped).
int Leaves(const nlohmann::json& j) {
  if (j.is_object()) {
    int n = 0;
    for (auto it = j.begin(); it != j.end(); ++it) {
      if (!kExcludedKeys.count(it.key())) n += Leaves(it.value());
    }
    return n;
  }
  if (j.is_array()) {
    int n = 0;
    for (const auto& e : j) n += Leaves(e);
    return n;
  }
  return 1;
}

/// A CSV without the named column (header row names it).
std::string WithoutColumn(const std::string& text, const std::string& column) {
  std::istringstream in(text);
  std::string line, out;
  int drop = -1;
  for (bool header = true; std::getline(in, line); header = false) {
    std::vector<std::string> fields;
    std::stringstream ls(line);
    for (std::string f; std::getline(ls, f, ',');) fields.push_back(f);
    if (header) {
      for (std::size_t i = 0; i < fields.size(); ++i) {
        if (fields[i] == column) drop = static_cast<int>(i);
      }
      EXPECT_GE(drop, 0) << "no column " << column;
    }
    for (std::size_t i = 0; i < fields.size(); ++i) {
      if (static_cast<int>(i) == drop) continue;
      out += fields[i] + ",";
    }
    out += "\n";
  }
  return out;
}

int RunCli(const std::vector<std::string>& args, const std::string& log) {
  const test::Ended e = test::WaitChild(test::SpawnCli(args, log, log));
  return e.killed ? -1 : e.status;
}

TEST(Determinism, SameScenarioSameNumbersForAnyRunAndThreadCount) {
  PluginRegistry& reg = test::BuildRegistry();
  for (const char* s : {"ipopt", "nlopt"}) {
    if (!reg.Has(PluginCategory::kMpcSolver, s)) GTEST_SKIP() << "needs the mpc_solver plugin " << s;
  }
  for (const char* o : {"lstm_observer", "open_loop"}) {
    if (!reg.Has(PluginCategory::kObserver, o)) GTEST_SKIP() << "needs the observer plugin " << o;
  }
  if (!reg.Has(PluginCategory::kTrainer, "ceres")) GTEST_SKIP() << "needs the trainer plugin ceres";
  const std::string dir = test::TempDir("determinism");
  WriteFileAtomic(dir + "/det.yaml", test::SmallAllStagesScenario("det"));
  const std::vector<std::pair<std::string, int>> runs = {{"a_jobs1", 1}, {"b_jobs1", 1}, {"c_jobs2", 2}};
  for (const auto& [id, jobs] : runs) {
    ASSERT_EQ(RunCli({"run", dir + "/det.yaml", "--results", dir + "/results", "--run-id", id, "--quiet", "--jobs",
                      std::to_string(jobs)},
                     dir + "/" + id + ".log"),
              0)
        << ReadFile(dir + "/" + id + ".log");
  }
  auto folder = [&](const std::string& id) { return dir + "/results/det/" + id; };
  const nlohmann::json ref = nlohmann::json::parse(ReadFile(folder("a_jobs1") + "/summary.json"));
  // Every stage reported its numbers (so the comparison covers them).
  for (const char* k :
       {"dataset", "identification", "training", "certificate", "fit_test_percent", "rho_w", "closed_loop"}) {
    EXPECT_TRUE(ref.contains(k)) << k;
  }
  EXPECT_EQ(ref["training"]["status"], "iteration_limit") << "a wall-clock budget was hit: not reproducible";

  std::vector<std::string> exact_files = {"model.json", "dataset.csv", "scenario.yaml"};
  for (const auto& e : fs::directory_iterator(folder("a_jobs1") + "/figures")) {
    exact_files.push_back("figures/" + e.path().filename().string());
  }
  std::sort(exact_files.begin(), exact_files.end());
  std::vector<std::string> pair_csvs;
  for (const auto& e : fs::directory_iterator(folder("a_jobs1") + "/closed_loop")) {
    pair_csvs.push_back("closed_loop/" + e.path().filename().string());
  }
  EXPECT_EQ(pair_csvs.size(), 2u);

  int compared_files = 0;
  for (const std::string other : {"b_jobs1", "c_jobs2"}) {
    SCOPED_TRACE("a_jobs1 vs " + other);
    std::vector<std::string> diffs;
    Diff(ref, nlohmann::json::parse(ReadFile(folder(other) + "/summary.json")), "", &diffs);
    EXPECT_TRUE(diffs.empty()) << diffs.size() << " differences, first: " << diffs.front();
    for (const auto& f : exact_files) {
      EXPECT_EQ(ReadFile(folder(other) + "/" + f), ReadFile(folder("a_jobs1") + "/" + f)) << f;
      ++compared_files;
    }
    const std::string mat_a = ReadFile(folder("a_jobs1") + "/dataset.mat");
    const std::string mat_b = ReadFile(folder(other) + "/dataset.mat");
    ASSERT_GT(mat_a.size(), 128u);
    EXPECT_EQ(mat_a.substr(116), mat_b.substr(116)) << "dataset.mat after its header";
    for (const auto& f : pair_csvs) {
      auto without_clocks = [](const std::string& text) {
        return WithoutColumn(WithoutColumn(text, "solve_time_s"), "observer_time_s");
      };
      EXPECT_EQ(without_clocks(ReadFile(folder(other) + "/" + f)),
                without_clocks(ReadFile(folder("a_jobs1") + "/" + f)))
          << f;
    }
    EXPECT_EQ(WithoutColumn(ReadFile(folder(other) + "/training_log.csv"), "wall_time_s"),
              WithoutColumn(ReadFile(folder("a_jobs1") + "/training_log.csv"), "wall_time_s"));
    compared_files += 2 + static_cast<int>(pair_csvs.size()) + 1;  // summary, mat, pair CSVs, training log
  }
  std::string excluded;
  for (const auto& [k, why] : kExcludedKeys) excluded += " '" + k + "' (" + why + ");";
  std::printf(
      "determinism: 3 runs (jobs 1, 1, 2): summary.json %d numbers and values identical (excluded:%s), %d file "
      "comparisons identical; rho_w = %.17g, test FIT = %.17g %%, IAE %s = %.17g\n",
      Leaves(ref), excluded.c_str(), compared_files, ref["rho_w"]["value"].get<double>(),
      ref["fit_test_percent"].get<double>(), ref["closed_loop"]["pairs"][0]["pair"].get<std::string>().c_str(),
      ref["closed_loop"]["pairs"][0]["iae"].get<double>());
}

}  // namespace
}  // namespace issmpc

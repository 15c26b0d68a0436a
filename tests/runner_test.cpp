// The scenario runner: result folder layout, determinism, no overwrite, nothing written on bad input.
#include "issmpc/runner.h"

#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "issmpc/dataset.h"
#include "issmpc/error.h"
#include "test_util.h"

namespace issmpc {
namespace {
namespace fs = std::filesystem;

// A small version of the paper's data set scenario (same physics, fewer and shorter experiments).
const char* kSmall = R"(name: small
seed: 42
stages: [dataset]
dataset:
  train_experiments: 3
  validation_experiments: 2
  test_experiments: 1
  samples_per_experiment: 150
  hold_min_samples: 10
  hold_max_samples: 30
)";

nlohmann::json ReadJson(const std::string& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

nlohmann::json WithoutTimings(nlohmann::json j) {
  j.erase("timing");
  j.erase("run_id");
  return j;
}

RunOutcome RunSmall(const std::string& root, int jobs, const std::string& run_id = "",
                    const std::vector<std::string>& sets = {}) {
  const Scenario sc = LoadScenarioText(kSmall, "small.yaml", sets, test::BuildRegistry());
  RunOptions o;
  o.results_root = root;
  o.jobs = jobs;
  o.run_id = run_id;
  o.quiet = true;
  return RunScenario(sc, test::BuildRegistry(), o);
}

TEST(Runner, WritesCompleteRunFolder) {
  const std::string root = test::TempDir("runner-layout");
  const RunOutcome o = RunSmall(root, 2);
  ASSERT_EQ(o.status, RunStatus::kSucceeded) << o.message;
  for (const char* f : {"scenario.yaml", "summary.json", "run.log", "dataset.mat", "dataset.csv",
                        "figures/dataset_test_0.png", "figures/dataset_test_0.gp", "figures/dataset_test_0.dat"}) {
    EXPECT_TRUE(fs::exists(fs::path(o.run_dir) / f)) << f;
  }
  const nlohmann::json s = ReadJson(o.run_dir + "/summary.json");
  EXPECT_EQ(s["dataset"]["splits"]["train"]["experiments"], 3);
  EXPECT_EQ(s["dataset"]["splits"]["train"]["samples"], 450);
  EXPECT_EQ(s["dataset"]["splits"]["validation"]["samples"], 300);
  EXPECT_EQ(s["dataset"]["splits"]["test"]["samples"], 150);
  EXPECT_TRUE(s["timing"].contains("dataset_generate_s"));
  // No temporary files are left behind.
  for (const auto& e : fs::recursive_directory_iterator(o.run_dir)) {
    EXPECT_EQ(e.path().filename().string().find(".tmp-"), std::string::npos) << e.path();
  }
  // The data set written is the data set described: reload and compare the statistics.
  const Dataset ds = LoadDataset(o.run_dir + "/dataset.mat");
  EXPECT_EQ(ds.train.size(), 3u);
  EXPECT_DOUBLE_EQ(Summarize(ds.train).y_max[0], s["dataset"]["splits"]["train"]["y_max"][0].get<double>());
}

TEST(Runner, SameSeedSameNumbersAnyThreadCount) {
  const std::string root = test::TempDir("runner-determinism");
  const RunOutcome a = RunSmall(root, 1), b = RunSmall(root, 2), c = RunSmall(root, 2);
  ASSERT_EQ(a.status, RunStatus::kSucceeded);
  ASSERT_EQ(b.status, RunStatus::kSucceeded);
  ASSERT_EQ(c.status, RunStatus::kSucceeded);
  EXPECT_NE(a.run_dir, b.run_dir);
  EXPECT_NE(b.run_dir, c.run_dir);
  const auto ja = WithoutTimings(ReadJson(a.run_dir + "/summary.json"));
  EXPECT_EQ(ja, WithoutTimings(ReadJson(b.run_dir + "/summary.json")));
  EXPECT_EQ(ja, WithoutTimings(ReadJson(c.run_dir + "/summary.json")));
  // And the data themselves, bit for bit.
  std::stringstream fa, fb;
  fa << std::ifstream(a.run_dir + "/dataset.csv").rdbuf();
  fb << std::ifstream(b.run_dir + "/dataset.csv").rdbuf();
  EXPECT_EQ(fa.str(), fb.str());
}

TEST(Runner, OtherSeedOtherData) {
  const std::string root = test::TempDir("runner-seed");
  const RunOutcome a = RunSmall(root, 2), b = RunSmall(root, 2, "", {"seed=43"});
  EXPECT_NE(WithoutTimings(ReadJson(a.run_dir + "/summary.json")),
            WithoutTimings(ReadJson(b.run_dir + "/summary.json")));
}

TEST(Runner, NeverOverwritesARun) {
  const std::string root = test::TempDir("runner-nooverwrite");
  const RunOutcome a = RunSmall(root, 2, "fixed"), b = RunSmall(root, 2, "fixed");
  EXPECT_EQ(fs::path(a.run_dir).filename(), "fixed");
  EXPECT_EQ(fs::path(b.run_dir).filename(), "fixed-2");
  EXPECT_TRUE(fs::exists(a.run_dir + "/summary.json"));
}

TEST(Runner, BadInputWritesNothing) {
  const std::string root = test::TempDir("runner-bad");
  const char* bad = "name: bad\ndataset:\n  hold_min_samples: 50\n  hold_max_samples: 20\n";
  const Scenario sc = LoadScenarioText(bad, "bad.yaml", {}, test::BuildRegistry());
  RunOptions o;
  o.results_root = root;
  o.quiet = true;
  try {
    RunScenario(sc, test::BuildRegistry(), o);
    FAIL() << "expected an InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.yaml:4:"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("'dataset.hold_max_samples'"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(fs::is_empty(root));
}

TEST(Runner, InputThatEmptiesTheTankIsRejectedBeforeWork) {
  const std::string root = test::TempDir("runner-tank");
  const Scenario sc =
      LoadScenarioText("name: tank\ndataset:\n  input_min: [2]\n", "tank.yaml", {}, test::BuildRegistry());
  RunOptions o;
  o.results_root = root;
  o.quiet = true;
  try {
    RunScenario(sc, test::BuildRegistry(), o);
    FAIL() << "expected an InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("'dataset.input_min'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("empties the tank"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(fs::is_empty(root));
}

TEST(Runner, LoadsDataSetArtifactInsteadOfRecomputing) {
  const std::string root = test::TempDir("runner-reload");
  const RunOutcome a = RunSmall(root, 2);
  ASSERT_EQ(a.status, RunStatus::kSucceeded);
  const RunOutcome b = RunSmall(root, 2, "", {"dataset.source=file", "dataset.file=" + a.run_dir + "/dataset.mat"});
  ASSERT_EQ(b.status, RunStatus::kSucceeded) << b.message;
  const auto ja = ReadJson(a.run_dir + "/summary.json"), jb = ReadJson(b.run_dir + "/summary.json");
  EXPECT_EQ(jb["dataset"]["source"], "file");
  EXPECT_EQ(ja["dataset"]["splits"], jb["dataset"]["splits"]);
  EXPECT_EQ(ja["dataset"]["normalization"], jb["dataset"]["normalization"]);
}

}  // namespace
}  // namespace issmpc

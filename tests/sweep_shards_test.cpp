// Running a sweep's shards (sweep.h: RunSweep, ParseShard; framework/src/run/sweep_shards.cpp): shard
// I of N runs the cases with index mod N = I − 1, each in a process of its own, into the shared sweep
// folder; it writes its record and leaves the aggregate to the merge; bad shard options and a shard
// that runs already are refused before anything is written.
#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <filesystem>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "issmpc/error.h"
#include "issmpc/files.h"
#include "issmpc/scenario.h"
#include "issmpc/sweep.h"
#include "test_util.h"

namespace issmpc {
namespace {
namespace fs = std::filesystem;

bool Contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

// Four cheap cases (the data set stage only, 100 samples per experiment).
const char* kShards = R"(name: shards
stages: [dataset]
dataset:
  train_experiments: 1
  validation_experiments: 1
  test_experiments: 1
  samples_per_experiment: 100
  save: []
sweep:
  seed: [1, 2, 3, 4]
)";

std::string ErrorOf(const SweepOptions& o) {
  try {
    RunSweep(LoadScenarioText(kShards, "shards.yaml", {}, test::BuildRegistry()), test::BuildRegistry(), o);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(SweepShards, ParsesIOfN) {
  int i = 0, n = 0;
  ParseShard("3/3", &i, &n);
  EXPECT_EQ(i, 3);
  EXPECT_EQ(n, 3);
  ParseShard("1/100000", &i, &n);
  EXPECT_EQ(n, 100000);
  for (const std::string s : {"", "/", "1/", "/3", "0/3", "4/3", "1/100001", "-1/3", "1/3/3", "1.5/3"}) {
    try {
      ParseShard(s, &i, &n);
      ADD_FAILURE() << "'" << s << "' was taken";
    } catch (const InputError& e) {
      EXPECT_EQ(std::string(e.what()), "--shard '" + s + "': expected I/N with 1 <= I <= N (e.g. --shard 2/3)");
    }
  }
}

TEST(SweepShards, EachShardRunsItsCasesAndRecordsThem) {
  PluginRegistry& reg = test::BuildRegistry();
  const Scenario sc = LoadScenarioText(kShards, "shards.yaml", {}, reg);
  SweepOptions o;
  o.results_root = test::TempDir("sweep-shards");
  o.sweep_id = "s";
  o.shard_count = 2;
  o.jobs = 2;
  o.quiet = true;
  o.shard_index = 2;
  const SweepOutcome two = RunSweep(sc, reg, o);
  const std::string dir = o.results_root + "/shards/s";
  EXPECT_EQ(two.sweep_dir, dir);
  EXPECT_EQ(two.cases_total, 4);
  EXPECT_EQ(two.cases_run, 2);
  EXPECT_EQ(two.cases_failed, 0);
  EXPECT_EQ(two.message, "shard 2/2: 2 of 4 cases run, 0 failed, in " + dir +
                             " (aggregate the shards with: issmpc "
                             "merge " +
                             dir + ")");
  // Shard 2 of 2 ran cases 1 and 3 (seeds 2 and 4); its record lists all four.
  const nlohmann::json rec = nlohmann::json::parse(ReadFile(dir + "/shards/shard-2-of-2.json"));
  ASSERT_EQ(rec["cases"].size(), 4u);
  for (int c = 0; c < 4; ++c) {
    EXPECT_EQ(rec["cases"][c]["status"], c % 2 == 1 ? "succeeded" : "not_run") << c;
    EXPECT_EQ(fs::exists(dir + "/cases/" + rec["cases"][c]["id"].get<std::string>() + "/summary.json"), c % 2 == 1);
  }
  EXPECT_EQ(rec["cases"][3]["dir"], "cases/c003-seed_4");
  EXPECT_FALSE(fs::exists(dir + "/RUNNING.shard-2-of-2"));  // removed when the shard is done
  EXPECT_FALSE(fs::exists(dir + "/aggregate.csv"));         // the merge's work
  EXPECT_TRUE(Contains(ReadFile(dir + "/sweep.yaml"), "sweep:\n  seed: [1, 2, 3, 4]\n"));
  // Shard 1 while a live process holds its marker (here: this one) is refused, and runs nothing.
  const std::string marker = dir + "/RUNNING.shard-1-of-2";
  WriteFileAtomic(marker, "{}\n");
  const int fd = ::open(marker.c_str(), O_RDONLY);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(::flock(fd, LOCK_EX), 0);
  o.shard_index = 1;
  EXPECT_TRUE(Contains(ErrorOf(o), "shard 1/2 of sweep " + dir + " is running already"));
  ::close(fd);
  EXPECT_FALSE(fs::exists(dir + "/cases/c000-seed_1"));
  fs::remove(marker);
  const SweepOutcome one = RunSweep(sc, reg, o);
  EXPECT_EQ(one.cases_run, 2);
  EXPECT_EQ(MergeSweeps({dir}, "").cases_run, 4);
}

TEST(SweepShards, BadOptionsAreRefusedBeforeAnythingIsWritten) {
  SweepOptions o;
  o.results_root = test::TempDir("sweep-shards-bad");
  o.quiet = true;
  o.shard_index = 3;
  o.shard_count = 2;
  EXPECT_EQ(ErrorOf(o), "--shard 3/2: expected I/N with 1 <= I <= N");
  o.shard_index = 1;
  EXPECT_TRUE(Contains(ErrorOf(o), "--shard 1/2 needs --run-id <sweep id>"));
  for (const std::string id : {"../up", ".hidden", "a/b"}) {
    o.sweep_id = id;
    EXPECT_EQ(ErrorOf(o), "--run-id '" + id + "' must be a plain folder name");
  }
  EXPECT_TRUE(fs::is_empty(o.results_root));
}

}  // namespace
}  // namespace issmpc

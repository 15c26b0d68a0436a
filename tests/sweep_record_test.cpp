// The shard record (framework/src/run/sweep_record.h): what a shard writes is what the merge reads
// back — every case, its overrides, the status of the cases that shard ran and their folders — and
// records of another sweep, or files that are no record, are refused with the file and the reason.
#include "sweep_record.h"

#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "issmpc/error.h"
#include "issmpc/files.h"
#include "test_util.h"

namespace issmpc::internal {
namespace {
namespace fs = std::filesystem;

bool Contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

const char* kSweep = "name: rec\nstages: [dataset]\nsweep:\n  seed: [1, 2]\n  mpc.horizon_steps: [3, 5]\n";

/// The four cases of kSweep with the statuses of the shard `index` of 2 (cases index mod 2 = index − 1).
std::vector<CaseRecord> ShardCases(const Scenario& sc, int index) {
  std::vector<CaseRecord> records;
  for (const SweepCase& c : ExpandSweep(sc)) {
    CaseRecord r;
    r.sweep_case = c;
    if (c.index % 2 == index - 1) {
      r.status = c.index == 3 ? SweepCaseStatus::kFailed : SweepCaseStatus::kSucceeded;
      r.message = c.index == 3 ? "made to fail" : "";
    }
    records.push_back(r);
  }
  return records;
}

void WriteShard(const Scenario& sc, const std::string& dir, int index) {
  MakeDirectories(dir + "/shards");
  WriteFileAtomic(ShardRecordPath(dir, index, 2), ShardRecordJson(sc, index, 2, ShardCases(sc, index)).dump(2));
}

std::string ErrorOf(const std::vector<std::string>& dirs) {
  try {
    nlohmann::json first;
    ReadShardRecords(dirs, &first);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(SweepRecord, TheMergeReadsBackWhatTheShardsWrote) {
  const Scenario sc = LoadScenarioText(kSweep, "rec.yaml", {}, test::BuildRegistry());
  const std::string root = test::TempDir("sweep-record");
  WriteShard(sc, root + "/one", 1);
  WriteShard(sc, root + "/two", 2);
  EXPECT_EQ(ShardRecordPath(root + "/one", 1, 2), root + "/one/shards/shard-1-of-2.json");
  nlohmann::json first;
  const std::vector<CaseRecord> r = ReadShardRecords({root + "/one", root + "/two"}, &first);
  EXPECT_EQ(first["format"], "issmpc-sweep-shard");
  EXPECT_EQ(first["shard"], (nlohmann::json{{"index", 1}, {"count", 2}}));
  EXPECT_EQ(first["axes"][1], (nlohmann::json{{"key", "mpc.horizon_steps"}, {"values", {"3", "5"}}}));
  ASSERT_EQ(r.size(), 4u);
  const std::vector<SweepCase> cases = ExpandSweep(sc);
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(r[i].sweep_case.id, cases[i].id);
    EXPECT_EQ(r[i].sweep_case.overrides, cases[i].overrides);
  }
  // Cases 0 and 2 ran in shard 1, 1 and 3 in shard 2 (3 failed); each folder is its shard's.
  EXPECT_EQ(r[0].status, SweepCaseStatus::kSucceeded);
  EXPECT_EQ(r[0].dir, root + "/one/cases/" + cases[0].id);
  EXPECT_EQ(r[1].dir, root + "/two/cases/" + cases[1].id);
  EXPECT_EQ(r[3].status, SweepCaseStatus::kFailed);
  EXPECT_EQ(r[3].message, "made to fail");
  // Only shard 1: the others were not run, and have no folder.
  nlohmann::json first_only;
  const std::vector<CaseRecord> part = ReadShardRecords({root + "/one"}, &first_only);
  EXPECT_EQ(part[1].status, SweepCaseStatus::kNotRun);
  EXPECT_TRUE(part[1].dir.empty());
  EXPECT_FALSE(CaseJson(part[1], "x").contains("dir"));
  EXPECT_EQ(CaseJson(part[0], "cases/x")["dir"], "cases/x");
  EXPECT_STREQ(ToString(SweepCaseStatus::kNotRun), "not_run");
}

TEST(SweepRecord, ACaseFoundTwiceCountsAsSucceededWhenOneRunDid) {
  const Scenario sc = LoadScenarioText(kSweep, "rec.yaml", {}, test::BuildRegistry());
  const std::string root = test::TempDir("sweep-record-twice");
  WriteShard(sc, root + "/a", 2);  // case 3 failed here
  std::vector<CaseRecord> again = ShardCases(sc, 2);
  again[3].status = SweepCaseStatus::kSucceeded;  // and succeeded in a later run elsewhere
  MakeDirectories(root + "/b/shards");
  WriteFileAtomic(ShardRecordPath(root + "/b", 2, 2), ShardRecordJson(sc, 2, 2, again).dump());
  for (const auto& order : {std::vector<std::string>{root + "/a", root + "/b"}, {root + "/b", root + "/a"}}) {
    nlohmann::json first;
    const std::vector<CaseRecord> r = ReadShardRecords(order, &first);
    EXPECT_EQ(r[3].status, SweepCaseStatus::kSucceeded);
    EXPECT_EQ(r[3].dir, root + "/b/cases/" + r[3].sweep_case.id);
  }
}

TEST(SweepRecord, RecordsOfAnotherSweepAreRefused) {
  PluginRegistry& reg = test::BuildRegistry();
  const Scenario sc = LoadScenarioText(kSweep, "rec.yaml", {}, reg);
  const std::string root = test::TempDir("sweep-record-bad");
  WriteShard(sc, root + "/ok", 1);
  // Other axes (a third seed), another scenario name.
  WriteShard(LoadScenarioText(kSweep, "rec.yaml", {"sweep.seed=[1, 2, 3]"}, reg), root + "/axes", 2);
  WriteShard(LoadScenarioText(kSweep, "rec.yaml", {"name=other"}, reg), root + "/name", 2);
  for (const std::string other : {"axes", "name"}) {
    const std::string e = ErrorOf({root + "/ok", root + "/" + other});
    EXPECT_TRUE(Contains(e, "merge: " + root + "/" + other +
                                "/shards/shard-2-of-2.json belongs to another sweep than " + root +
                                "/ok/shards/shard-1-of-2.json"))
        << e;
  }
  // A case at another position than in the first record.
  nlohmann::json moved = ShardRecordJson(sc, 2, 2, ShardCases(sc, 2));
  std::swap(moved["cases"][0]["id"], moved["cases"][1]["id"]);
  MakeDirectories(root + "/moved/shards");
  WriteFileAtomic(root + "/moved/shards/shard-2-of-2.json", moved.dump());
  EXPECT_TRUE(Contains(ErrorOf({root + "/ok", root + "/moved"}), "does not have at that position"));
  // Not a sweep folder, not a record, not JSON.
  EXPECT_TRUE(Contains(ErrorOf({root + "/none"}), "merge: " + root + "/none is not a sweep folder (no shards/*.json"));
  MakeDirectories(root + "/plain/shards");
  WriteFileAtomic(root + "/plain/shards/x.json", R"({"format": "issmpc-sweep"})");
  EXPECT_TRUE(Contains(ErrorOf({root + "/plain"}), root + "/plain/shards/x.json: not a sweep shard record"));
  MakeDirectories(root + "/broken/shards");
  WriteFileAtomic(root + "/broken/shards/x.json", "{\"format\": ");
  EXPECT_TRUE(Contains(ErrorOf({root + "/broken"}), root + "/broken/shards/x.json: not valid JSON"));
  EXPECT_TRUE(ErrorOf({root + "/ok"}).empty());
}

}  // namespace
}  // namespace issmpc::internal

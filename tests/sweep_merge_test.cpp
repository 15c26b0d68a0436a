// Merging a sweep (sweep.h: MergeSweeps, framework/src/run/sweep_merge.cpp) on sweep folders made by
// hand: which summary numbers go to the deterministic aggregate and which to the timing one, how the
// cases group (over the seeds, by the other swept keys and the pair), that the closed-loop CSVs feed
// the figures only (and are not read when the figures are off), and that folders of different sweeps are refused.
#include <filesystem>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "closed_loop_csv.h"
#include "issmpc/error.h"
#include "issmpc/files.h"
#include "issmpc/sweep.h"
#include "sweep_record.h"
#include "test_util.h"

namespace issmpc {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;

bool Contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

const char* kSweep =
    "name: merge\nstages: [dataset]\noutput:\n  figures: false\nsweep:\n  seed: [1, 2]\n"
    "  mpc.horizon_steps: [3]\n";

/// Case `seed` (1 or 2) of kSweep: its summary (numbers chosen so the statistics are exact in binary)
/// and the closed-loop CSVs of the pairs that ran (3 samples, the first without a solve).
void WriteCase(const std::string& dir, int seed) {
  const bool one = seed == 1;
  json pairs = json::array();
  pairs.push_back({{"pair", "ekf/ipopt"},
                   {"observer", "ekf"},
                   {"solver", "ipopt"},
                   {"iae", one ? 10 : 14},
                   {"segments", json::array({{{"iae", 99}}})},  // arrays: details, not metrics
                   {"observer_design", {{"description", "EKF"}, {"design_time_s", 0.5}}}});
  if (one) {
    pairs.push_back(
        {{"pair", "open_loop/ipopt"}, {"observer", "open_loop"}, {"solver", "ipopt"}, {"error", "refused"}});
  } else {
    pairs.push_back({{"pair", "open_loop/ipopt"}, {"observer", "open_loop"}, {"solver", "ipopt"}, {"iae", 20}});
  }
  const json summary = {
      {"seed", seed},
      {"fit_test_percent", one ? 90 : 92},
      {"certificate", {{"delta_iss", one}, {"r1", one ? -0.25 : -0.75}, {"model", "lstm"}}},
      {"identification", {{"timing", {{"train_s", one ? 1.5 : 2.5}}}}},
      {"closed_loop", {{"horizon_steps", 3}, {"estimation_band", 0.05}, {"pairs", pairs}}},
      {"timing", {{"total_s", 4.0}, {"closed_loop", {{"ekf/ipopt", {{"solve_time_median_s", 0.01}}}}}}}};
  MakeDirectories(dir + "/closed_loop");
  WriteFileAtomic(dir + "/summary.json", summary.dump(2));
  ClosedLoopTrace tr;
  tr.samples_completed = 3;
  tr.time_s = Eigen::Vector3d(0, 10, 20);
  tr.setpoint = tr.u = tr.y = tr.y_measured = Eigen::MatrixXd::Constant(3, 1, 7.0);
  tr.y_hat = tr.y + Eigen::Vector3d(one ? -0.5 : 0.7, 0.25, 0.0);  // the estimate's error, a case's own
  tr.solve_time_s = Eigen::Vector3d(std::nan(""), 0.01, 0.02);
  tr.iterations = Eigen::Vector3i(0, 5, 6);
  tr.status.assign(3, MpcSolveStatus::kSolved);
  tr.fallback = tr.observer_failed = {0, 0, 0};
  internal::WriteClosedLoopCsv(dir + "/" + internal::ClosedLoopCsvName("ekf", "ipopt"), tr, {"u"}, {"y"}, false);
  if (!one) {
    internal::WriteClosedLoopCsv(dir + "/" + internal::ClosedLoopCsvName("open_loop", "ipopt"), tr, {"u"}, {"y"},
                                 false);
  }
}

/// A sweep folder of kSweep (with `sets`) whose one shard ran both cases.
std::string MakeSweepFolder(const std::string& dir, const std::vector<std::string>& sets = {}) {
  const Scenario sc = LoadScenarioText(kSweep, "merge.yaml", sets, test::BuildRegistry());
  std::vector<internal::CaseRecord> records;
  for (const SweepCase& c : ExpandSweep(sc)) {
    records.push_back({c, SweepCaseStatus::kSucceeded, "", ""});
    WriteCase(dir + "/cases/" + c.id, c.index + 1);
  }
  MakeDirectories(dir + "/shards");
  WriteFileAtomic(internal::ShardRecordPath(dir, 1, 1), internal::ShardRecordJson(sc, 1, 1, records).dump(2));
  return dir;
}

TEST(SweepMerge, AggregatesOverTheSeedsByGroupAndPair) {
  const std::string dir = MakeSweepFolder(test::TempDir("sweep-merge") + "/s");
  const SweepOutcome out = MergeSweeps({dir}, "");
  EXPECT_EQ(out.cases_total, 2);
  EXPECT_EQ(out.cases_run, 2);
  EXPECT_EQ(out.cases_failed, 0);
  EXPECT_EQ(out.message, "2 of 2 cases, 0 failed: aggregate in " + dir + "/aggregate.md");
  // The seed is what the statistics run over, so the one grouping key is the horizon. Booleans count
  // 0/1 (delta_iss: the fraction certified); std is the sample one: √(Σ(x − mean)² / (n − 1)), e.g.
  // r1 ∈ {−0.25, −0.75}: √0.125; strings, arrays and the wall clock (timing, *_time_s, *.timing.*)
  // stay out. open_loop/ipopt did not run in case 1: one failed case for that pair.
  EXPECT_EQ(ReadFile(dir + "/aggregate.csv"),
            "mpc.horizon_steps,pair,metric,cases,cases_failed,count,mean,std,min,max\n"
            "3,,certificate.delta_iss,2,0,2,0.5,0.70710678118654757,0,1\n"
            "3,,certificate.r1,2,0,2,-0.5,0.35355339059327379,-0.75,-0.25\n"
            "3,,closed_loop.estimation_band,2,0,2,0.050000000000000003,0,0.050000000000000003,0.050000000000000003\n"
            "3,,closed_loop.horizon_steps,2,0,2,3,0,3,3\n"
            "3,,fit_test_percent,2,0,2,91,1.4142135623730951,90,92\n"
            "3,ekf/ipopt,iae,2,0,2,12,2.8284271247461903,10,14\n"
            "3,open_loop/ipopt,iae,2,1,1,20,0,20,20\n");
  const std::string timing = ReadFile(dir + "/aggregate_timing.csv");
  EXPECT_TRUE(Contains(timing, "\n3,,identification.timing.train_s,2,0,2,2,0.70710678118654757,1.5,2.5\n")) << timing;
  EXPECT_TRUE(Contains(timing, "\n3,,timing.total_s,2,0,2,4,0,4,4\n")) << timing;
  EXPECT_TRUE(Contains(timing, "\n3,ekf/ipopt,observer_design.design_time_s,2,0,2,0.5,0,0.5,0.5\n")) << timing;
  EXPECT_TRUE(Contains(timing, "\n3,ekf/ipopt,timing.closed_loop.solve_time_median_s,2,0,2,")) << timing;
  EXPECT_TRUE(Contains(ReadFile(dir + "/aggregate.md"), "2 cases: 2 run, 0 failed, 0 missing."));
  EXPECT_FALSE(fs::exists(dir + "/figures"));  // output.figures: false in the base scenario
  const json sj = json::parse(ReadFile(dir + "/sweep.json"));
  EXPECT_EQ(sj["group_keys"], json::array({"mpc.horizon_steps"}));
  EXPECT_EQ(sj["cases"][1]["dir"], "cases/c001-seed_2-mpc.horizon_steps_3");  // relative to the merge's folder
  // Into another folder: the same aggregate, the case folders relative to it.
  const std::string elsewhere = fs::path(dir).parent_path().string() + "/merged";
  MergeSweeps({dir}, elsewhere);
  EXPECT_EQ(ReadFile(elsewhere + "/aggregate.csv"), ReadFile(dir + "/aggregate.csv"));
  EXPECT_EQ(json::parse(ReadFile(elsewhere + "/sweep.json"))["cases"][0]["dir"],
            "../s/cases/c000-seed_1-mpc.horizon_steps_3");
}

TEST(SweepMerge, ClosedLoopCsvsFeedTheFiguresOnly) {
  const std::string dir = MakeSweepFolder(test::TempDir("sweep-merge-csv") + "/s", {"output.figures=true"});
  EXPECT_EQ(MergeSweeps({dir}, "").message, "2 of 2 cases, 0 failed: aggregate in " + dir + "/aggregate.md");
  const std::string csv = ReadFile(dir + "/aggregate.csv"), md = ReadFile(dir + "/aggregate.md");
  // The estimate's error over time: |ŷ − y| of the group's first case (seed 1) per pair, with its band.
  const std::string dat = ReadFile(dir + "/figures/estimation_error.dat");
  EXPECT_TRUE(Contains(dat, "# ekf/ipopt\n0 0.5\n10 0.25\n20 1e-06\n")) << dat;
  EXPECT_TRUE(Contains(dat, "# open_loop/ipopt\n0 0.7\n")) << dat;  // it ran in case 2 only
  EXPECT_TRUE(Contains(dat, "# estimation band\n0 0.05\n")) << dat;
  // A CSV lost and one that is not a closed-loop CSV: the same aggregate, and the message says so.
  fs::remove(dir + "/cases/c000-seed_1-mpc.horizon_steps_3/closed_loop/ekf+ipopt.csv");
  WriteFileAtomic(dir + "/cases/c001-seed_2-mpc.horizon_steps_3/closed_loop/ekf+ipopt.csv", "time_s,cost\n0,1\n");
  const SweepOutcome out = MergeSweeps({dir}, "");
  EXPECT_EQ(ReadFile(dir + "/aggregate.csv"), csv);
  EXPECT_EQ(ReadFile(dir + "/aggregate.md"), md);
  EXPECT_TRUE(fs::exists(dir + "/figures/iae.png"));
  EXPECT_TRUE(Contains(
      out.message,
      " (2 closed-loop CSV(s) left out of the solve-time and estimation-error figures; the first: cannot read "))
      << out.message;
}

TEST(SweepMerge, RefusesFoldersOfDifferentSweeps) {
  const std::string root = test::TempDir("sweep-merge-other");
  const std::string a = MakeSweepFolder(root + "/a");
  const std::string b = MakeSweepFolder(root + "/b", {"sweep.mpc.horizon_steps=[5]"});
  try {
    MergeSweeps({a, b}, root + "/ab");
    ADD_FAILURE() << "shards of two sweeps were merged";
  } catch (const InputError& e) {
    EXPECT_TRUE(Contains(e.what(), "belongs to another sweep than")) << e.what();
  }
  EXPECT_FALSE(fs::exists(root + "/ab"));  // refused before anything is written
  EXPECT_THROW(MergeSweeps({}, ""), InputError);
  // A succeeded case whose summary.json is gone counts as failed, with the reason.
  fs::remove(a + "/cases/c000-seed_1-mpc.horizon_steps_3/summary.json");
  const SweepOutcome out = MergeSweeps({a}, "");
  EXPECT_EQ(out.cases_failed, 1);
  EXPECT_TRUE(Contains(json::parse(ReadFile(a + "/sweep.json"))["cases"][0]["message"].get<std::string>(),
                       "has no summary.json"));
}

}  // namespace
}  // namespace issmpc

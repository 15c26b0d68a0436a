// Sweeps: the `sweep:` section, its expansion into cases, validation of every case before
// anything runs, and the aggregate — byte-identical whether the sweep ran in one process, on two
// threads, or as three shards merged afterwards.
#include "issmpc/sweep.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "issmpc/error.h"
#include "issmpc/files.h"
#include "issmpc/runner.h"
#include "issmpc/scenario.h"
#include "test_util.h"

namespace issmpc {
namespace {
namespace fs = std::filesystem;

std::string FixtureModel() { return test::SourceDir() + "/tests/fixtures/ph_lstm_nx7.json"; }

bool Contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

std::string ErrorOf(const std::string& text, const std::vector<std::string>& sets, bool validate_cases) {
  try {
    const Scenario sc = LoadScenarioText(text, "sweep.yaml", sets, test::BuildRegistry());
    if (validate_cases) ValidateSweep(sc, ExpandSweep(sc), test::BuildRegistry());
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

const char* kDatasetOnly = R"(name: sweep_expand
stages: [dataset]
sweep:
  seed: [1, 2]
  mpc:
    horizon_steps: [5, 10]
  control.pairs: [[lstm_observer/ipopt], [ekf/ipopt, open_loop/ipopt]]
)";

TEST(SweepScenario, ExpandsTheProductInFileOrderWithDeterministicIds) {
  const Scenario sc = LoadScenarioText(kDatasetOnly, "sweep.yaml", {}, test::BuildRegistry());
  ASSERT_EQ(sc.sweep().size(), 3u);
  EXPECT_EQ(sc.sweep()[1].key, "mpc.horizon_steps");  // a nested mapping is a dotted key
  EXPECT_EQ(sc.sweep()[2].values[1], "[ekf/ipopt, open_loop/ipopt]");
  EXPECT_FALSE(Contains(sc.AsRunYaml(), "\nsweep:"));
  const std::vector<SweepCase> cases = ExpandSweep(sc);
  ASSERT_EQ(cases.size(), 8u);  // 2 × 2 × 2
  // The last axis varies fastest.
  EXPECT_EQ(cases[0].id, "c000-seed_1-mpc.horizon_steps_5-control.pairs_lstm_observer_ipopt");
  EXPECT_EQ(cases[1].id, "c001-seed_1-mpc.horizon_steps_5-control.pairs_ekf_ipopt_open_loop_ipopt");
  EXPECT_EQ(cases[2].id, "c002-seed_1-mpc.horizon_steps_10-control.pairs_lstm_observer_ipopt");
  EXPECT_EQ(cases[7].id, "c007-seed_2-mpc.horizon_steps_10-control.pairs_ekf_ipopt_open_loop_ipopt");
  // A case is the base with its overrides, a plain scenario without the sweep.
  const Scenario c = LoadSweepCase(sc, cases[5].SetStrings(), test::BuildRegistry());
  EXPECT_EQ(c.seed(), 2);
  EXPECT_EQ(c.values().GetInt("mpc.horizon_steps"), 5);
  EXPECT_EQ(c.values().GetStringList("control.pairs"), (std::vector<std::string>{"ekf/ipopt", "open_loop/ipopt"}));
  EXPECT_FALSE(c.has_sweep());
  EXPECT_FALSE(Contains(c.AsRunYaml(), "\nsweep:"));
  EXPECT_EQ(c.Location("seed"), "--set seed=2");
  // --set sweep.<key> replaces an axis in place.
  const Scenario sc2 = LoadScenarioText(kDatasetOnly, "sweep.yaml", {"sweep.seed=[7, 8, 9]"}, test::BuildRegistry());
  EXPECT_EQ(ExpandSweep(sc2).size(), 12u);
  EXPECT_EQ(ExpandSweep(sc2)[0].id, "c000-seed_7-mpc.horizon_steps_5-control.pairs_lstm_observer_ipopt");
}

// Linked values: an axis whose values are mappings sets their keys together (e.g. a model class with
// its layer sizes), the other keys of the section keep the file's values, and --set may still change
// a key of the section that the axis does not set.
TEST(SweepScenario, MappingValuesSetSeveralKeysTogether) {
  const char* text = R"(name: sweep_linked
stages: [dataset]
dataset:
  train_experiments: 3
  validation_experiments: 2
sweep:
  dataset: [{train_experiments: 2, samples_per_experiment: 300}, {train_experiments: 4}]
  seed: [1, 2]
)";
  const Scenario sc = LoadScenarioText(text, "sweep.yaml", {"dataset.validation_experiments=1"}, test::BuildRegistry());
  ASSERT_EQ(sc.sweep().size(), 2u);
  EXPECT_EQ(sc.sweep()[0].key, "dataset");
  const std::vector<SweepCase> cases = ExpandSweep(sc);
  ASSERT_EQ(cases.size(), 4u);
  EXPECT_EQ(cases[0].id, "c000-dataset_train_experiments_2_samples_per_experime-seed_1");  // a value: 40 characters
  const Scenario first = LoadSweepCase(sc, cases[0].SetStrings(), test::BuildRegistry());
  EXPECT_EQ(first.values().GetInt("dataset.train_experiments"), 2);
  EXPECT_EQ(first.values().GetInt("dataset.samples_per_experiment"), 300);
  EXPECT_EQ(first.values().GetInt("dataset.validation_experiments"), 1);  // the user's --set
  const Scenario last = LoadSweepCase(sc, cases[3].SetStrings(), test::BuildRegistry());
  EXPECT_EQ(last.values().GetInt("dataset.train_experiments"), 4);
  EXPECT_EQ(last.values().GetInt("dataset.samples_per_experiment"),
            LoadScenarioText("name: d\nstages: [dataset]\n", "d.yaml", {}, test::BuildRegistry())
                .values()
                .GetInt("dataset.samples_per_experiment"));  // not set by this value: the default
  EXPECT_EQ(last.seed(), 2);
  // A key the axis sets cannot also be --set; a bad key inside a value names its case.
  EXPECT_TRUE(Contains(ErrorOf(text, {"dataset.train_experiments=5"}, false), "'dataset.train_experiments' is swept"));
  const std::string bad = std::string(text) + "  plant: [{sample_tim_s: 5}]\n";
  EXPECT_TRUE(Contains(ErrorOf(bad, {}, true), "unknown key 'plant.sample_tim_s'"));
  EXPECT_TRUE(Contains(ErrorOf(text, {"plant={}"}, false), "an empty mapping sets nothing"));
}

TEST(SweepScenario, BadSweepsAreRefusedWithTheReason) {
  const std::string head = "name: s\nstages: [dataset]\n";
  struct Bad {
    std::string text;
    std::vector<std::string> sets;
    std::vector<std::string> needles;
  };
  const std::vector<Bad> bad = {
      // The section's own refusals are scenario_sweep_test's. Every case is validated: a bad value names its case, an
      // unknown key is found before anything runs.
      {head + "sweep:\n  seed: [1, 2]\n  dataset.train_experiments: [2, 0]\n",
       {},
       {"sweep case c001-seed_1-dataset.train_experiments_0 (seed=1, dataset.train_experiments=0)",
        "'dataset.train_experiments'"}},
      {head + "sweep:\n  mpc.horizon: [5]\n",
       {},
       {"sweep case c000", "unknown key 'mpc.horizon'", "mpc.horizon_steps"}},
  };
  for (const auto& b : bad) {
    const std::string e = ErrorOf(b.text, b.sets, true);
    ASSERT_FALSE(e.empty()) << "no error for:\n" << b.text;
    for (const auto& n : b.needles) EXPECT_TRUE(Contains(e, n)) << "'" << n << "' not in: " << e;
  }
  // --shard without a sweep id, and malformed shards.
  int i = 0, n = 0;
  ParseShard("2/3", &i, &n);
  EXPECT_EQ(i, 2);
  EXPECT_EQ(n, 3);
  for (const std::string s : {"0/3", "4/3", "1/0", "a/b", "3", "1/3x"}) {
    EXPECT_THROW(ParseShard(s, &i, &n), InputError) << s;
  }
  const Scenario sc = LoadScenarioText(head + "sweep:\n  seed: [1, 2]\n", "s.yaml", {}, test::BuildRegistry());
  SweepOptions o;
  o.shard_index = 1;
  o.shard_count = 2;
  o.results_root = test::TempDir("sweep-noid");
  try {
    RunSweep(sc, test::BuildRegistry(), o);
    ADD_FAILURE() << "a shard without --run-id ran";
  } catch (const InputError& e) {
    EXPECT_TRUE(Contains(e.what(), "needs --run-id")) << e.what();
  }
  EXPECT_TRUE(fs::is_empty(o.results_root));  // nothing written
}

// A tiny closed loop: a small data set for the FIT, the fixture model, 2 pairs, 27 samples.
const char* kSmallSweep = R"(name: sweep_small
stages: [dataset, identification, control]
dataset:
  train_experiments: 1
  validation_experiments: 1
  test_experiments: 1
  samples_per_experiment: 150
  hold_min_samples: 10
  hold_max_samples: 30
  save: []
identification:
  washout_steps: 20
control:
  pairs: [lstm_observer/ipopt, lstm_observer/nlopt]
  start_time_s: 50
  setpoints: [7, 8]
  hold_time_s: [110]
  initial_input: [15.6]
sweep:
  seed: [1, 2]
  mpc.horizon_steps: [3, 5]
)";

std::string Read(const std::string& p) { return fs::exists(p) ? ReadFile(p) : std::string("(missing " + p + ")"); }

TEST(Sweep, SameAggregateInOneProcessInParallelAndInShards) {
  PluginRegistry& reg = test::BuildRegistry();
  for (const char* s : {"ipopt", "nlopt"}) {
    if (!reg.Has(PluginCategory::kMpcSolver, s)) GTEST_SKIP() << "needs the mpc_solver plugin " << s;
  }
  if (!reg.Has(PluginCategory::kObserver, "lstm_observer")) GTEST_SKIP() << "needs the lstm_observer plugin";
  const std::string root = test::TempDir("sweep-run");
  const Scenario sc =
      LoadScenarioText(kSmallSweep, "sweep_small.yaml", {"identification.model_file=" + FixtureModel()}, reg);

  auto run = [&](const std::string& sub, const std::string& id, int jobs, int shard, int shards) {
    SweepOptions o;
    o.results_root = root + "/" + sub;
    o.sweep_id = id;
    o.jobs = jobs;
    o.shard_index = shard;
    o.shard_count = shards;
    o.quiet = true;
    return RunSweep(sc, reg, o);
  };
  // The whole sweep in one call, two cases at a time.
  const SweepOutcome one = run("one", "", 2, 1, 1);
  EXPECT_EQ(one.cases_total, 4);
  EXPECT_EQ(one.cases_run, 4);
  EXPECT_EQ(one.cases_failed, 0) << Read(one.sweep_dir + "/sweep.json");
  EXPECT_FALSE(Contains(one.message, "figures not drawn")) << one.message;
  // Three shards: 1 and 2 share a folder (a cluster's shared file system), 3 writes elsewhere;
  // shard 1 runs its two cases (0 and 3) one after the other. Merged, the aggregate is the same bytes.
  const SweepOutcome s1 = run("shared", "sh", 1, 1, 3);
  const SweepOutcome s2 = run("shared", "sh", 1, 2, 3);
  const SweepOutcome s3 = run("other", "sh", 1, 3, 3);
  EXPECT_EQ(s1.cases_run, 2);
  EXPECT_EQ(s2.cases_run + s3.cases_run, 2);
  EXPECT_FALSE(fs::exists(s1.sweep_dir + "/aggregate.csv"));  // a shard leaves the aggregate to merge
  // The same shard again resumes: its two complete cases are kept untouched and nothing runs.
  const SweepOutcome again = run("shared", "sh", 1, 1, 3);
  EXPECT_EQ(again.cases_run, 0);
  EXPECT_EQ(again.cases_kept, 2);
  const std::string merged = root + "/merged";
  const SweepOutcome m = MergeSweeps({s1.sweep_dir, s3.sweep_dir}, merged);
  EXPECT_EQ(m.cases_run, 4);
  EXPECT_EQ(m.cases_missing, 0);

  const std::string csv = Read(one.sweep_dir + "/aggregate.csv");
  for (const std::string f : {"aggregate.csv", "aggregate.md"}) {
    EXPECT_EQ(Read(merged + "/" + f), Read(one.sweep_dir + "/" + f)) << f << ": merged shards differ";
  }
  std::cout << Read(one.sweep_dir + "/aggregate.md").substr(0, 2500) << "\n";

  // Layout: one run folder per case, the scenario as run without the sweep, the records, the figures.
  const std::string case0 = one.sweep_dir + "/cases/c000-seed_1-mpc.horizon_steps_3";
  EXPECT_TRUE(fs::exists(case0 + "/summary.json"));
  EXPECT_FALSE(Contains(Read(case0 + "/scenario.yaml"), "\nsweep:"));
  EXPECT_TRUE(Contains(Read(one.sweep_dir + "/sweep.yaml"), "mpc.horizon_steps: [3, 5]"));
  for (const std::string f :
       {"sweep.json", "aggregate_timing.csv", "aggregate_timing.md", "figures/solve_time_cdf.png", "figures/iae.png"}) {
    EXPECT_TRUE(fs::exists(one.sweep_dir + "/" + f)) << f;
  }
  const nlohmann::json sj = nlohmann::json::parse(Read(merged + "/sweep.json"));
  ASSERT_EQ(sj["cases"].size(), 4u);
  for (const auto& c : sj["cases"]) EXPECT_EQ(c["status"], "succeeded") << c.dump();
  EXPECT_EQ(sj["group_keys"], nlohmann::json::array({"mpc.horizon_steps"}));

  // The aggregate: the groups are N = 3 and N = 5; each statistic is over the 2 seeds; the mean is
  // the mean of the two cases' summaries (checked against them for one metric).
  EXPECT_TRUE(Contains(csv, "mpc.horizon_steps,pair,metric,cases,cases_failed,count,mean,std,min,max\n"));
  EXPECT_TRUE(Contains(csv, "\n3,lstm_observer/ipopt,iae,2,0,2,")) << csv.substr(0, 2000);
  EXPECT_TRUE(Contains(csv, "\n5,lstm_observer/nlopt,iterations_median,2,0,2,"));
  EXPECT_TRUE(Contains(csv, "\n3,,fit_test_percent,2,0,2,"));
  EXPECT_TRUE(Contains(csv, "\n5,,certificate.r1,2,0,2,"));
  EXPECT_FALSE(Contains(csv, "timing"));         // wall-clock numbers only in aggregate_timing.*
  EXPECT_FALSE(Contains(csv, "design_time_s"));  // the observer design time in the summary is one too
  EXPECT_TRUE(Contains(Read(one.sweep_dir + "/aggregate_timing.csv"), "timing.closed_loop.solve_time_median_s"));
  double iae[2];
  for (int s = 0; s < 2; ++s) {
    const nlohmann::json j =
        nlohmann::json::parse(Read(one.sweep_dir + "/cases/c00" + std::to_string(2 * s) + "-seed_" +
                                   std::to_string(s + 1) + "-mpc.horizon_steps_3/summary.json"));
    iae[s] = j["closed_loop"]["pairs"][0]["iae"].get<double>();
  }
  std::istringstream lines(csv);
  bool found = false;
  for (std::string line; std::getline(lines, line);) {
    if (line.rfind("3,lstm_observer/ipopt,iae,", 0) != 0) continue;
    found = true;
    double mean = 0, min = 0, max = 0, sd = 0;
    int cases = 0, failed = 0, count = 0;
    ASSERT_EQ(
        std::sscanf(line.c_str() + 26, "%d,%d,%d,%lf,%lf,%lf,%lf", &cases, &failed, &count, &mean, &sd, &min, &max), 7)
        << line;
    EXPECT_DOUBLE_EQ(mean, 0.5 * (iae[0] + iae[1]));
    EXPECT_DOUBLE_EQ(min, std::min(iae[0], iae[1]));
    EXPECT_DOUBLE_EQ(max, std::max(iae[0], iae[1]));
    EXPECT_NEAR(sd, std::abs(iae[0] - iae[1]) / std::sqrt(2.0), 1e-12 * (1 + sd));  // sample std of two values
    std::cout << "N = 3, lstm_observer/ipopt: IAE " << iae[0] << ", " << iae[1] << " -> mean " << mean << ", std " << sd
              << "\n";
  }
  EXPECT_TRUE(found);

  // A shard that never ran: the merge says which cases are missing; a case whose folder lost its
  // summary.json is counted as failed, with the reason, and the others are still aggregated.
  const std::string partial = root + "/partial";
  const SweepOutcome pm = MergeSweeps({s1.sweep_dir}, partial);
  EXPECT_EQ(pm.cases_missing, 1);  // shards 1 and 2 ran in that folder; shard 3 (case 2) elsewhere
  EXPECT_TRUE(Contains(Read(partial + "/aggregate.md"), "4 cases: 3 run, 0 failed, 1 missing"));
  fs::remove(s3.sweep_dir + "/cases/c002-seed_2-mpc.horizon_steps_3/summary.json");
  const SweepOutcome fm = MergeSweeps({s1.sweep_dir, s3.sweep_dir}, root + "/failed");
  EXPECT_EQ(fm.cases_failed, 1);
  EXPECT_EQ(fm.cases_run, 4);
  const std::string fcsv = Read(root + "/failed/aggregate.csv");
  EXPECT_TRUE(Contains(fcsv, "\n3,lstm_observer/ipopt,iae,2,1,1,")) << fcsv.substr(0, 1500);
  const nlohmann::json fj = nlohmann::json::parse(Read(root + "/failed/sweep.json"));
  EXPECT_EQ(fj["cases"][2]["status"], "failed");
  EXPECT_TRUE(Contains(fj["cases"][2]["message"].get<std::string>(), "no summary.json"));
  EXPECT_THROW(MergeSweeps({root + "/nothing"}, ""), InputError);
}

// A sweep run again with its id resumes (sweep.h, SweepOptions::sweep_id): complete cases are kept
// untouched, unfinished, failed and missing ones are run, and the aggregate is the same bytes as an
// uninterrupted run's. A case a live process still works in is refused.
TEST(Sweep, ResumeKeepsCompleteCasesAndRunsTheRest) {
  PluginRegistry& reg = test::BuildRegistry();
  const char* text = R"(name: sweep_resume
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
  const Scenario sc = LoadScenarioText(text, "sweep_resume.yaml", {}, reg);
  SweepOptions o;
  o.results_root = test::TempDir("sweep-resume");
  o.sweep_id = "r";
  o.jobs = 2;
  o.quiet = true;
  const SweepOutcome first = RunSweep(sc, reg, o);
  ASSERT_EQ(first.cases_run, 4);
  const std::string agg_md = Read(first.sweep_dir + "/aggregate.md"),
                    agg_csv = Read(first.sweep_dir + "/aggregate.csv");
  const std::string cases = first.sweep_dir + "/cases/";
  const std::string c0 = cases + "c000-seed_1", c1 = cases + "c001-seed_2", c2 = cases + "c002-seed_3",
                    c3 = cases + "c003-seed_4";
  const std::string kept_summary = Read(c0 + "/summary.json");
  const auto kept_time = fs::last_write_time(c0 + "/summary.json");
  fs::remove(c1 + "/summary.json");  // unfinished: killed before its summary
  fs::remove(c2 + "/summary.json");  // failed cleanly
  WriteFileAtomic(c2 + "/failure.json", "{\"message\": \"made to fail\"}\n");
  fs::remove_all(c3);  // missing: never started
  fs::remove(first.sweep_dir + "/sweep.json");

  const SweepOutcome resumed = RunSweep(sc, reg, o);
  EXPECT_EQ(resumed.cases_run, 3);
  EXPECT_EQ(resumed.cases_kept, 1);
  EXPECT_EQ(resumed.cases_failed, 0);
  EXPECT_TRUE(Contains(resumed.message, "1 complete from an earlier run kept")) << resumed.message;
  EXPECT_EQ(Read(c0 + "/summary.json"), kept_summary);
  EXPECT_EQ(fs::last_write_time(c0 + "/summary.json"), kept_time);  // not rewritten
  EXPECT_FALSE(fs::exists(c2 + "/failure.json"));                   // the failed case ran again
  for (const std::string& c : {c1, c2, c3}) EXPECT_TRUE(fs::exists(c + "/summary.json")) << c;
  EXPECT_EQ(Read(first.sweep_dir + "/aggregate.md"), agg_md);
  EXPECT_EQ(Read(first.sweep_dir + "/aggregate.csv"), agg_csv);

  // A case whose RUNNING marker a live process holds (here: this one) is not touched.
  fs::remove(c1 + "/summary.json");
  const std::string marker = c1 + "/RUNNING";
  WriteFileAtomic(marker, "{}\n");
  const int fd = ::open(marker.c_str(), O_RDONLY);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(::flock(fd, LOCK_EX), 0);
  try {
    RunSweep(sc, reg, o);
    ADD_FAILURE() << "a running case was not refused";
  } catch (const InputError& e) {
    EXPECT_TRUE(Contains(e.what(), "still running")) << e.what();
  }
  ::close(fd);
  EXPECT_TRUE(fs::exists(c1));
}

// A sweep killed half-way (SIGKILL: its case processes die with it) and resumed gives the aggregate of
// an uninterrupted run.
TEST(Sweep, KilledHalfWayAndResumedGivesTheSameAggregate) {
  PluginRegistry& reg = test::BuildRegistry();
  if (!reg.Has(PluginCategory::kMpcSolver, "ipopt") || !reg.Has(PluginCategory::kObserver, "lstm_observer")) {
    GTEST_SKIP() << "needs the ipopt and lstm_observer plugins";
  }
  const Scenario sc = LoadScenarioText(kSmallSweep, "sweep_small.yaml",
                                       {"identification.model_file=" + FixtureModel(), "sweep.seed=[1, 2, 3]"}, reg);
  const std::string root = test::TempDir("sweep-kill");
  SweepOptions o;
  o.results_root = root + "/whole";
  o.jobs = 1;
  o.quiet = true;
  const SweepOutcome whole = RunSweep(sc, reg, o);
  ASSERT_EQ(whole.cases_failed, 0);

  o.results_root = root + "/killed";
  o.sweep_id = "k";
  const std::string dir = o.results_root + "/sweep_small/k";
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    RunSweep(sc, reg, o);
    ::_exit(0);
  }
  // Kill it once the first case is complete (and, with one case at a time, before the last one is).
  bool some = false;
  for (int i = 0; i < 6000 && !some; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    if (fs::exists(dir + "/cases")) {
      for (const auto& e : fs::directory_iterator(dir + "/cases")) some = some || fs::exists(e.path() / "summary.json");
    }
  }
  ::kill(pid, SIGKILL);
  int st = 0;
  ::waitpid(pid, &st, 0);
  ASSERT_TRUE(some) << "no case completed within 30 s";
  int complete = 0;
  for (const auto& e : fs::directory_iterator(dir + "/cases")) complete += fs::exists(e.path() / "summary.json");
  EXPECT_FALSE(fs::exists(dir + "/sweep.json"));
  std::cout << "killed with " << complete << " of 6 cases complete\n";

  const SweepOutcome resumed = RunSweep(sc, reg, o);
  EXPECT_EQ(resumed.cases_kept + resumed.cases_run, 6);
  EXPECT_EQ(resumed.cases_kept, complete);
  for (const std::string f : {"aggregate.csv", "aggregate.md"}) {
    EXPECT_EQ(Read(dir + "/" + f), Read(whole.sweep_dir + "/" + f)) << f << ": the resumed sweep differs";
  }
}

// A case that fails while running — here a set-point the freshly trained model cannot reach, which
// only shows after training — is recorded with its message; the other case runs and is aggregated.
TEST(Sweep, FailedCaseIsRecordedAndTheSweepGoesOn) {
  PluginRegistry& reg = test::BuildRegistry();
  if (!reg.Has(PluginCategory::kMpcSolver, "ipopt") || !reg.Has(PluginCategory::kObserver, "lstm_observer") ||
      !reg.Has(PluginCategory::kTrainer, "ceres")) {
    GTEST_SKIP() << "needs the ipopt, lstm_observer and ceres plugins";
  }
  // Two training iterations (seed 1): the model's steady-state output spans about [7.22, 7.31] pH.
  const char* text = R"(name: sweep_fail
stages: [dataset, identification, control]
dataset:
  train_experiments: 1
  validation_experiments: 1
  test_experiments: 1
  samples_per_experiment: 150
  hold_min_samples: 10
  hold_max_samples: 30
  save: []
identification:
  nx: 2
  washout_steps: 20
  max_iterations: 2
control:
  pairs: [lstm_observer/ipopt]
  start_time_s: 50
  hold_time_s: [110]
  initial_input: [15.6]
sweep:
  control.setpoints: [[7.25], [13.9]]
)";
  const Scenario sc = LoadScenarioText(text, "sweep_fail.yaml", {}, reg);
  SweepOptions o;
  o.results_root = test::TempDir("sweep-fail");
  o.quiet = true;
  const SweepOutcome out = RunSweep(sc, reg, o);  // validation passes: the model does not exist yet
  EXPECT_EQ(out.cases_run, 2);
  EXPECT_EQ(out.cases_failed, 1);
  const nlohmann::json j = nlohmann::json::parse(Read(out.sweep_dir + "/sweep.json"));
  EXPECT_EQ(j["cases_failed"], 1);
  EXPECT_EQ(j["cases"][0]["status"], "succeeded") << j["cases"][0].dump();
  EXPECT_EQ(j["cases"][1]["status"], "failed");
  EXPECT_TRUE(Contains(j["cases"][1]["message"].get<std::string>(), "set-point 0 = 13.9 pH is not reachable"))
      << j["cases"][1]["message"];
  const std::string csv = Read(out.sweep_dir + "/aggregate.csv");
  EXPECT_TRUE(Contains(csv, "\n[7.25],lstm_observer/ipopt,iae,1,0,1,")) << csv.substr(0, 800);
  EXPECT_TRUE(Contains(Read(out.sweep_dir + "/aggregate.md"), "| [13.9] | 1 | 1 |"));
  EXPECT_FALSE(fs::exists(out.sweep_dir + "/cases/c001-control.setpoints_13.9/summary.json"));
}

// With two grouping keys the figures show the first along x and give the second its own panels (IAE),
// and a panel per group (solve times), titled with the values' short labels; a pair keeps its colour
// and appears once in the key; nothing joins the categories.
TEST(Sweep, FiguresHaveAPanelPerGroupAndShortLabels) {
  PluginRegistry& reg = test::BuildRegistry();
  if (!reg.Has(PluginCategory::kMpcSolver, "ipopt") || !reg.Has(PluginCategory::kMpcSolver, "nlopt") ||
      !reg.Has(PluginCategory::kObserver, "lstm_observer")) {
    GTEST_SKIP() << "needs the ipopt, nlopt and lstm_observer plugins";
  }
  std::string text = kSmallSweep;
  text = text.substr(0, text.find("sweep:\n")) +
         "sweep:\n  mpc: [{horizon_steps: 3, r_diagonal: [5]}, {horizon_steps: 5, r_diagonal: [5]}]\n"
         "  control.setpoints: [[7, 8], [7, 7.5]]\n";
  const Scenario sc = LoadScenarioText(text, "sweep_panels.yaml", {"identification.model_file=" + FixtureModel()}, reg);
  SweepOptions o;
  o.results_root = test::TempDir("sweep-panels");
  o.quiet = true;
  const SweepOutcome out = RunSweep(sc, reg, o);
  ASSERT_EQ(out.cases_failed, 0) << out.message;
  ASSERT_EQ(out.cases_run, 4);
  auto count = [](const std::string& where, const std::string& part) {
    int n = 0;
    for (std::size_t at = where.find(part); at != std::string::npos; at = where.find(part, at + 1)) ++n;
    return n;
  };
  const std::string iae = Read(out.sweep_dir + "/figures/iae.gp");
  EXPECT_TRUE(Contains(iae, "set multiplot layout 2,1")) << iae;
  EXPECT_TRUE(Contains(iae, "set title \"control.setpoints = [7, 8]\"")) << iae;
  EXPECT_TRUE(Contains(iae, "set title \"control.setpoints = [7, 7.5]\"")) << iae;
  EXPECT_TRUE(Contains(iae, "set xtics rotate by -30 (\"3\" 0, \"5\" 1)")) << iae;  // r_diagonal is the same
  EXPECT_FALSE(Contains(iae, "linespoints"));
  EXPECT_EQ(count(iae, "title \"lstm_observer/nlopt mean\""), 1) << iae;
  const std::string cdf = Read(out.sweep_dir + "/figures/solve_time_cdf.gp");
  EXPECT_TRUE(Contains(cdf, "set multiplot layout 4,1")) << cdf;
  for (const char* group : {"mpc = 3; control.setpoints = [7, 8]", "mpc = 3; control.setpoints = [7, 7.5]",
                            "mpc = 5; control.setpoints = [7, 8]", "mpc = 5; control.setpoints = [7, 7.5]"}) {
    EXPECT_TRUE(Contains(cdf, "set title \"" + std::string(group) + "\"")) << group << "\n" << cdf;
  }
  EXPECT_EQ(count(cdf, "title \"lstm_observer/ipopt\""), 1) << cdf;
  EXPECT_EQ(count(cdf, "lc rgb \"#d62728\""), 4);   // the first pair's colour in every panel
  EXPECT_EQ(count(cdf, "set xrange ["), 1) << cdf;  // one x range for every panel
}

}  // namespace
}  // namespace issmpc

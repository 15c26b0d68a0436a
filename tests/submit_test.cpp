// `issmpc submit --slurm` without a cluster: its refusals, and the job scripts it writes with
// --dry-run (what they run, with which shard, run id and overrides). The whole path against a real
// Slurm is tests/slurm/slurm_test.sh.
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "issmpc/files.h"
#include "test_util.h"

namespace {
namespace fs = std::filesystem;

using Result = issmpc::test::ShellResult;  // stdout and stderr

// The CLI from `dir`, with PATH set to `path` (so that sbatch can be made absent).
Result Cli(const std::string& dir, const std::string& args, const std::string& path = "/usr/bin:/bin") {
  return issmpc::test::RunShell("cd '" + dir + "' && PATH='" + path + "' " + issmpc::test::CliPath() + " " + args +
                                " 2>&1");
}

bool Has(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

const char* kSweep = R"(name: submit_sweep
stages: [dataset]
dataset:
  train_experiments: 1
  validation_experiments: 1
  test_experiments: 1
  samples_per_experiment: 100
  save: []
sweep:
  seed: [1, 2, 3, 4, 5]
)";

TEST(Submit, DryRunWritesTheJobScripts) {
  const std::string dir = issmpc::test::TempDir("submit-dry");
  issmpc::WriteFileAtomic(dir + "/s.yaml", kSweep);
  const Result r = Cli(dir,
                       "submit s.yaml --slurm --shards 2 --cpus-per-task 3 --time 00:10:00 --partition short "
                       "--run-id d1 --results res --set \"dataset.hold_min_samples=12\" --dry-run");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_TRUE(Has(r.output, "nothing submitted")) << r.output;
  const std::string sweep = fs::canonical(dir).string() + "/res/submit_sweep/d1";
  const std::string array = issmpc::ReadFile(sweep + "/slurm/array.sh");
  const std::string here = fs::canonical(dir).string();
  for (const std::string& part :
       std::vector<std::string>{"#SBATCH --array=1-2", "#SBATCH --cpus-per-task=3", "#SBATCH --time=00:10:00",
                                "#SBATCH --partition=short", "#SBATCH --chdir=" + here, " run '" + here + "/s.yaml'",
                                "--set 'dataset.hold_min_samples=12'", "--run-id 'd1'", "--shard \"$i/2\"", "--jobs 3",
                                "--results '" + here + "/res'", "shards/shard-'\"$i\"'-of-2.failed'"}) {
    EXPECT_TRUE(Has(array, part)) << "array.sh lacks: " << part << "\n" << array;
  }
  const std::string merge = issmpc::ReadFile(sweep + "/slurm/merge.sh");
  EXPECT_TRUE(Has(merge, " merge '" + sweep + "'")) << merge;
  // The script runs as written: outside Slurm it says it needs an array task id.
  const Result outside = Cli(dir, "--version && bash " + sweep + "/slurm/array.sh");
  EXPECT_NE(outside.status, 0);
  EXPECT_TRUE(Has(outside.output, "runs as a task of a Slurm job array")) << outside.output;
}

TEST(Submit, RefusalsSayWhatIsWrong) {
  const std::string dir = issmpc::test::TempDir("submit-bad");
  issmpc::WriteFileAtomic(dir + "/s.yaml", kSweep);
  issmpc::WriteFileAtomic(dir + "/single.yaml", "name: single\nstages: [dataset]\n");
  struct Case {
    std::string args, says;
  };
  const Case cases[] = {
      {"submit s.yaml", "--slurm"},
      {"submit single.yaml --slurm", "has no 'sweep' section"},
      {"submit s.yaml --slurm --shards 6", "the sweep has 5 cases"},
      {"submit s.yaml --slurm --set sweep.seed=3", "sweep"},
      {"submit s.yaml --slurm --set dataset.bogus=1", "dataset.bogus"},
      {"submit s.yaml --slurm --run-id x", "sbatch not found"},  // PATH without Slurm
  };
  for (const Case& c : cases) {
    const Result r = Cli(dir, c.args, "/nonexistent");
    EXPECT_EQ(r.status, 2) << c.args << "\n" << r.output;
    EXPECT_TRUE(Has(r.output, c.says)) << c.args << " should say '" << c.says << "':\n" << r.output;
  }
  EXPECT_FALSE(fs::exists(dir + "/results/submit_sweep/x")) << "a refused submission wrote its sweep folder";
}

}  // namespace

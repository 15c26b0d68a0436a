// `issmpc submit --slurm`: a sweep as a Slurm job array, one shard per task, and a merge job that
// runs once every task has succeeded (docs/cluster.md). Nothing here links Slurm: the job scripts
// are written into the sweep folder and handed to the cluster's own `sbatch`.
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "commands.h"
#include "issmpc/error.h"
#include "issmpc/files.h"
#include "issmpc/scenario.h"
#include "issmpc/sweep.h"

namespace issmpc_cli {
using issmpc::InputError;
namespace fs = std::filesystem;

namespace {

struct SubmitArgs {
  std::string scenario_path;
  std::vector<std::string> sets, sbatch_args;
  bool slurm = false, dry_run = false;
  int shards = 0;  // 0: one per case, at most kDefaultMaxShards
  int cpus_per_task = 1;
  std::string partition, time_limit, run_id, results_root = "results";
};

constexpr int kDefaultMaxShards = 100;

/// 'text' for a POSIX shell, whatever it holds.
std::string ShellQuote(const std::string& text) {
  std::string out = "'";
  for (char c : text) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

std::string UtcStamp() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y%m%dT%H%M%SZ", &tm);
  return buf;
}

/// What the job scripts need, resolved at submission (absolute paths: tasks run elsewhere).
struct Plan {
  std::string name, sweep_id, sweep_dir, exe, scenario, results_root, workdir;
  int cases = 0, shards = 0;
  bool resume = false;
};

std::string SbatchHeader(const SubmitArgs& a, const Plan& p, const std::string& job, const std::string& log) {
  std::string h =
      "#!/bin/bash\n#SBATCH --job-name=" + job + "\n#SBATCH --output=" + log + "\n#SBATCH --chdir=" + p.workdir + "\n";
  if (!a.partition.empty()) h += "#SBATCH --partition=" + a.partition + "\n";
  if (!a.time_limit.empty()) h += "#SBATCH --time=" + a.time_limit + "\n";
  return h;
}

/// The array task: one shard; a task whose `issmpc run` fails leaves shards/shard-I-of-N.failed.
std::string ArrayScript(const SubmitArgs& a, const Plan& p) {
  const std::string n = std::to_string(p.shards);
  std::string s = SbatchHeader(a, p, "issmpc-" + p.name, p.sweep_dir + "/slurm/shard-%a-of-" + n + ".log");
  s += "#SBATCH --array=1-" + n + "\n#SBATCH --cpus-per-task=" + std::to_string(a.cpus_per_task) + "\n";
  s += "# issmpc submit --slurm: task I runs shard I/" + n + " of the sweep (docs/cluster.md).\nset -u\n";
  s += "i=${SLURM_ARRAY_TASK_ID:?this script runs as a task of a Slurm job array}\nrc=0\n";
  s += ShellQuote(p.exe) + " run " + ShellQuote(p.scenario);
  for (const auto& kv : a.sets) s += " --set " + ShellQuote(kv);
  s += " --results " + ShellQuote(p.results_root) + " --run-id " + ShellQuote(p.sweep_id) + " --shard \"$i/" + n +
       "\" --jobs " + std::to_string(a.cpus_per_task) + " --quiet || rc=$?\n";
  s += "if [ \"$rc\" -ne 0 ]; then\n  printf '{\"shard\": \"%s/" + n +
       "\", \"exit_status\": %d, \"job\": \"%s\", \"host\": \"%s\"}\\n' \"$i\" \"$rc\" "
       "\"${SLURM_ARRAY_JOB_ID:-}_$i\" \"$(hostname)\" > " +
       ShellQuote(p.sweep_dir + "/shards/shard-") + "\"$i\"" + ShellQuote("-of-" + n + ".failed") +
       "\nfi\nexit \"$rc\"\n";
  return s;
}

std::string MergeScript(const SubmitArgs& a, const Plan& p) {
  std::string s = SbatchHeader(a, p, "issmpc-" + p.name + "-merge", p.sweep_dir + "/slurm/merge.log");
  s += "# issmpc submit --slurm: the aggregate, once every shard task has succeeded (docs/cluster.md).\n";
  return s + "exec " + ShellQuote(p.exe) + " merge " + ShellQuote(p.sweep_dir) + "\n";
}

/// Runs `sbatch --parsable ARGS SCRIPT` and returns the job id; InputError with sbatch's words otherwise.
std::string Sbatch(const std::vector<std::string>& args, const std::string& script) {
  std::string cmd = "sbatch --parsable";
  for (const auto& x : args) cmd += " " + ShellQuote(x);
  cmd += " " + ShellQuote(script) + " 2>&1";
  std::unique_ptr<FILE, int (*)(FILE*)> pipe(popen(cmd.c_str(), "r"), pclose);
  if (!pipe) throw std::runtime_error("cannot run sbatch");
  std::string out;
  std::array<char, 512> buf{};
  while (fgets(buf.data(), buf.size(), pipe.get())) out += buf.data();
  const int st = pclose(pipe.release());
  while (!out.empty() && (out.back() == '\n' || out.back() == '\r')) out.pop_back();
  if (st != 0) throw InputError("sbatch refused " + script + ": " + out);  // (found on PATH: CmdSubmit)
  const std::string id = out.substr(out.rfind('\n') == std::string::npos ? 0 : out.rfind('\n') + 1);
  return id.substr(0, id.find(';'));  // "<id>;<cluster>" on a multi-cluster setup
}

Plan MakePlan(const SubmitArgs& a) {
  if (!a.slurm) throw InputError("issmpc submit: name the scheduler with --slurm (the one supported today)");
  const issmpc::Scenario sc = issmpc::LoadScenario(a.scenario_path, a.sets, Registry());
  if (!sc.has_sweep()) {
    throw InputError(a.scenario_path +
                     " has no 'sweep' section: issmpc submit runs sweeps (one shard per array "
                     "task); for one run, call `issmpc run` from your own job script");
  }
  const auto cases = issmpc::ExpandSweep(sc);
  issmpc::ValidateSweep(sc, cases, Registry());  // every case checked before anything is submitted
  Plan p;
  p.name = sc.name();
  p.cases = static_cast<int>(cases.size());
  p.shards = a.shards > 0 ? a.shards : std::min(p.cases, kDefaultMaxShards);
  if (p.shards > p.cases) {
    throw InputError("--shards " + std::to_string(p.shards) + ": the sweep has " + std::to_string(p.cases) +
                     " cases; at most one shard per case");
  }
  p.exe = fs::canonical("/proc/self/exe").string();
  p.scenario = fs::absolute(a.scenario_path).lexically_normal().string();
  p.results_root = fs::absolute(a.results_root).lexically_normal().string();
  p.workdir = fs::current_path().string();
  p.sweep_id = a.run_id.empty() ? UtcStamp() + "-slurm" : a.run_id;
  p.sweep_dir = (fs::path(p.results_root) / p.name / p.sweep_id).string();
  p.resume = fs::exists(p.sweep_dir);
  if (p.resume && a.run_id.empty()) throw InputError(p.sweep_dir + " exists: give --run-id to resume it");
  return p;
}

/// Whether `name` is an executable in a folder of $PATH.
bool OnPath(const std::string& name) {
  const char* path = std::getenv("PATH");
  std::string folders = path ? path : "";
  for (std::size_t start = 0; start <= folders.size();) {
    const std::size_t end = std::min(folders.find(':', start), folders.size());
    const std::string dir = folders.substr(start, end - start);
    if (!dir.empty() && access((dir + "/" + name).c_str(), X_OK) == 0) return true;
    start = end + 1;
  }
  return false;
}

int CmdSubmit(const SubmitArgs& a) {
  const Plan p = MakePlan(a);
  if (!a.dry_run && !OnPath("sbatch")) {  // before anything is written
    throw InputError(
        "sbatch not found on PATH: issmpc submit --slurm runs where the Slurm client commands (sbatch, "
        "squeue) work; --dry-run writes the job scripts anyway");
  }
  issmpc::MakeDirectories(p.sweep_dir + "/slurm");
  issmpc::MakeDirectories(p.sweep_dir + "/shards");
  const std::string array_sh = p.sweep_dir + "/slurm/array.sh", merge_sh = p.sweep_dir + "/slurm/merge.sh";
  issmpc::WriteFileAtomic(array_sh, ArrayScript(a, p));
  issmpc::WriteFileAtomic(merge_sh, MergeScript(a, p));
  fs::permissions(array_sh, fs::perms::owner_exec, fs::perm_options::add);
  fs::permissions(merge_sh, fs::perms::owner_exec, fs::perm_options::add);
  if (a.dry_run) {
    std::cout << "dry run: job scripts written, nothing submitted:\n  " << array_sh << "\n  " << merge_sh << "\n";
    return kExitOk;
  }
  const std::string array_id = Sbatch(a.sbatch_args, array_sh);
  std::vector<std::string> merge_args = a.sbatch_args;
  merge_args.push_back("--dependency=afterok:" + array_id);
  const std::string merge_id = Sbatch(merge_args, merge_sh);
  nlohmann::json jobs = {{"array_job", array_id}, {"merge_job", merge_id}, {"shards", p.shards},
                         {"cases", p.cases},      {"resume", p.resume},    {"submitted_utc", UtcStamp()}};
  issmpc::WriteFileAtomic(p.sweep_dir + "/slurm/jobs-" + array_id + ".json", jobs.dump(2) + "\n");
  std::cout << "submitted sweep " << p.name << " (" << p.cases << " cases) as job array " << array_id << " ("
            << p.shards << " tasks, one shard each" << (p.resume ? "; resuming: complete cases are kept" : "")
            << ") and merge job " << merge_id << " (after every task succeeded)\n"
            << "  sweep folder: " << p.sweep_dir << "\n"
            << "  aggregate:    " << p.sweep_dir << "/aggregate.md, once job " << merge_id << " has run\n"
            << "  watch:        squeue -j " << array_id << "," << merge_id << "; issmpc runs --results "
            << p.results_root << "\n"
            << "  resume:       issmpc submit " << a.scenario_path << " --slurm --run-id " << p.sweep_id << "\n";
  return kExitOk;
}

}  // namespace

Subcommand AddSubmit(CLI::App& app) {
  auto a = std::make_shared<SubmitArgs>();
  auto* sub = app.add_subcommand(
      "submit",
      "Submit a sweep to a cluster: a Slurm job array (one shard per task) and a merge job after it (docs/cluster.md)");
  sub->add_option("scenario", a->scenario_path, "Scenario YAML file with a 'sweep' section")->required();
  sub->add_flag("--slurm", a->slurm, "Submit with Slurm's sbatch (the supported scheduler)");
  sub->add_option("--shards", a->shards, "Array tasks, each a shard (default: one per case, at most 100)")
      ->check(CLI::PositiveNumber);
  sub->add_option("--partition", a->partition, "Slurm partition (sbatch --partition)");
  sub->add_option("--time", a->time_limit, "Time limit of each task and of the merge (sbatch --time), e.g. 02:00:00");
  sub->add_option("--cpus-per-task", a->cpus_per_task, "CPUs of each task; its cases run this many at a time")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  sub->add_option("--sbatch-arg", a->sbatch_args,
                  "An extra sbatch argument for both jobs (repeatable), e.g. "
                  "--sbatch-arg=--account=abc");
  sub->add_option("--set", a->sets, "Override a scenario key: key.path=value (repeatable)");
  sub->add_option("--results", a->results_root, "Results root folder (on a file system the nodes share)")
      ->capture_default_str();
  sub->add_option("--run-id", a->run_id,
                  "Sweep folder name (default: UTC time + '-slurm'); an existing one is resumed");
  sub->add_flag("--dry-run", a->dry_run, "Write the job scripts into the sweep folder, submit nothing");
  return {sub, [a] { return CmdSubmit(*a); }};
}

}  // namespace issmpc_cli

// The subcommands of scenarios, sweeps and their result folders: run, runs, merge, validate.
#include <cstdio>
#include <iostream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "commands.h"
#include "issmpc/error.h"
#include "issmpc/report.h"
#include "issmpc/runner.h"
#include "issmpc/scenario.h"
#include "issmpc/sweep.h"

namespace issmpc_cli {
using issmpc::InputError;
namespace {

/// `issmpc runs`: the run and sweep folders under a results root with their state; --clean removes
/// the unfinished ones (killed or crashed), never complete, failed, running or unmerged ones.
int CmdRuns(const std::string& root, bool clean, bool dry_run, bool json) {
  if (dry_run && !clean) throw InputError("--dry-run goes with --clean (it shows what --clean would remove)");
  const std::vector<issmpc::RunFolder> list = clean ? issmpc::CleanRuns(root, dry_run) : issmpc::ListRuns(root);
  if (json) {
    nlohmann::json j = nlohmann::json::array();
    for (const auto& f : list) {
      j.push_back({{"dir", f.dir}, {"kind", f.kind}, {"state", issmpc::ToString(f.state)}, {"detail", f.detail}});
    }
    std::cout << j.dump(2) << "\n";
    return kExitOk;
  }
  if (clean) {
    for (const auto& f : list) {
      std::cout << (dry_run ? "would remove " : "removed ") << f.kind << " " << f.dir << "  (" << f.detail << ")\n";
    }
    std::cerr << "issmpc: runs: " << list.size() << " unfinished folder(s) " << (dry_run ? "would be " : "")
              << "removed under " << root << "\n";
    return kExitOk;
  }
  std::map<std::string, int> counts;
  for (const auto& f : list) {
    ++counts[issmpc::ToString(f.state)];
    std::printf("%-10s  %-5s  %s%s%s\n", issmpc::ToString(f.state), f.kind.c_str(), f.dir.c_str(),
                f.detail.empty() ? "" : "  ", f.detail.c_str());
  }
  std::string line;
  for (const auto& [state, n] : counts) line += (line.empty() ? "" : ", ") + std::to_string(n) + " " + state;
  std::cerr << "issmpc: runs: " << list.size() << " folder(s) under " << root << (line.empty() ? "" : ": " + line)
            << "\n";
  return kExitOk;
}

int CmdValidate(const std::string& scenario_path, const std::vector<std::string>& sets) {
  const issmpc::Scenario sc = issmpc::LoadScenario(scenario_path, sets, Registry());
  if (sc.has_sweep()) {
    const auto cases = issmpc::ExpandSweep(sc);
    issmpc::ValidateSweep(sc, cases, Registry());
    std::cout << sc.AsRunYaml() << "# sweep: " << cases.size() << " cases, every one valid\n";
    for (const auto& c : cases) std::cout << "#   " << c.id << "\n";
    return kExitOk;
  }
  issmpc::ValidateScenarioForRun(sc, Registry());
  std::cout << sc.AsRunYaml();
  return kExitOk;
}

int CmdMerge(const std::vector<std::string>& dirs, const std::string& out, bool quiet) {
  const issmpc::SweepOutcome o = issmpc::MergeSweeps(dirs, out);
  if (!quiet) std::cerr << "issmpc: merge: " << o.message << "\n";
  std::cout << o.sweep_dir << "\n";
  // Missing cases (a shard that did not run) leave an incomplete aggregate: say so in the status.
  return o.cases_missing > 0 || (o.cases_run > 0 && o.cases_failed == o.cases_run) ? kExitFailed : kExitOk;
}

int CmdSweep(const issmpc::Scenario& sc, const issmpc::RunOptions& run_opts, const std::string& shard) {
  issmpc::SweepOptions so;
  so.results_root = run_opts.results_root;
  so.sweep_id = run_opts.run_id;
  so.jobs = run_opts.jobs;
  so.quiet = run_opts.quiet;
  so.command = run_opts.command;
  if (!shard.empty()) issmpc::ParseShard(shard, &so.shard_index, &so.shard_count);
  const issmpc::SweepOutcome o = issmpc::RunSweep(sc, Registry(), so);
  if (!run_opts.quiet) std::cerr << "issmpc: sweep: " << o.message << "\n";
  std::cout << o.sweep_dir << "\n";
  // Failed cases are results (recorded, aggregated); only a sweep in which nothing ran is a failure.
  return o.cases_run > 0 && o.cases_failed == o.cases_run ? kExitFailed : kExitOk;
}

int CmdRun(const std::string& scenario_path, const std::vector<std::string>& sets, const issmpc::RunOptions& run_opts,
           const std::string& shard) {
  const issmpc::Scenario sc = issmpc::LoadScenario(scenario_path, sets, Registry());
  if (sc.has_sweep()) return CmdSweep(sc, run_opts, shard);
  if (!shard.empty()) throw InputError("--shard " + shard + ": the scenario has no 'sweep' section to split");
  const issmpc::RunOutcome o = issmpc::RunScenario(sc, Registry(), run_opts);
  if (o.status != issmpc::RunStatus::kSucceeded) {
    std::cerr << "issmpc: run failed: " << o.message << "\n  (log: " << o.run_dir << "/run.log)\n";
    return kExitFailed;
  }
  std::cout << o.run_dir << "\n";
  return kExitOk;
}

}  // namespace

Subcommand AddRun(CLI::App& app, const std::string& command) {
  struct Args {
    std::string scenario_path, shard;
    std::vector<std::string> sets;
    issmpc::RunOptions run_opts;
  };
  auto a = std::make_shared<Args>();
  a->run_opts.command = command;
  auto* run = app.add_subcommand(
      "run",
      "Run a scenario; results go to <results>/<scenario name>/<run id>/. summary.json is written last and marks a "
      "complete run; failure.json a run that failed; while it works the folder holds RUNNING (see `issmpc runs`)");
  run->add_option("scenario", a->scenario_path, "Scenario YAML file")->required();
  run->add_option("--set", a->sets, "Override a scenario key: key.path=value (repeatable)");
  run->add_option("--results", a->run_opts.results_root, "Results root folder")->capture_default_str();
  run->add_option("--run-id", a->run_opts.run_id, "Name of the run folder (default: UTC time and seed)");
  run->add_option("--jobs", a->run_opts.jobs, "Threads for independent work (0 = all cores)")
      ->capture_default_str()
      ->check(CLI::Validator(
          [](std::string& v) {
            return v.find('-') == std::string::npos ? std::string()
                                                    : "'" + v + "' must be >= 0 (0 = all cores, n = n threads)";
          },
          "INT >= 0"));
  run->add_flag("--quiet", a->run_opts.quiet, "No progress or log on the terminal");
  run->add_option("--shard", a->shard,
                  "Sweeps: run only part I of N (the cases with index mod N = I-1), e.g. 2/3; needs --run-id, the "
                  "same for all shards; aggregate with `issmpc merge`");
  return {run, [a] { return CmdRun(a->scenario_path, a->sets, a->run_opts, a->shard); }};
}

Subcommand AddRuns(CLI::App& app) {
  struct Args {
    std::string root = "results";
    bool clean = false, dry_run = false, json = false;
  };
  auto a = std::make_shared<Args>();
  auto* runs = app.add_subcommand(
      "runs",
      "List the run and sweep folders under a results root with their state, or remove the unfinished ones.\n"
      "States: complete (summary.json; a sweep: sweep.json, its final aggregate), failed (failure.json: the run "
      "failed cleanly, with its message; a sweep: the Slurm task of a shard failed), running (its RUNNING marker is "
      "locked by a live process), unfinished "
      "(none of these: the process was killed or crashed), unmerged (a sharded sweep whose shards all finished; "
      "run `issmpc merge`), unknown (a marker of another host on a file system without locks)");
  runs->add_option("--results", a->root, "Results root folder (or one scenario's folder in it)")->capture_default_str();
  runs->add_flag("--clean", a->clean,
                 "Remove the unfinished folders (never complete, failed, running, unmerged or unknown ones)");
  runs->add_flag("--dry-run", a->dry_run, "With --clean: only list what would be removed");
  runs->add_flag("--json", a->json, "Machine-readable output");
  return {runs, [a] { return CmdRuns(a->root, a->clean, a->dry_run, a->json); }};
}

Subcommand AddMerge(CLI::App& app) {
  struct Args {
    std::vector<std::string> dirs;
    std::string out;
    bool quiet = false;
  };
  auto a = std::make_shared<Args>();
  auto* merge = app.add_subcommand("merge", "Aggregate the cases of one or more sweep (shard) folders of one sweep");
  merge->add_option("dirs", a->dirs, "Sweep folders (results/<name>/<sweep id>), e.g. one per shard")->required();
  merge->add_option("--out", a->out, "Folder for sweep.json, aggregate*.csv/.md, figures/ (default: the first DIR)");
  merge->add_flag("--quiet", a->quiet, "No summary line on the terminal");
  return {merge, [a] { return CmdMerge(a->dirs, a->out, a->quiet); }};
}

Subcommand AddValidate(CLI::App& app) {
  struct Args {
    std::string scenario_path;
    std::vector<std::string> sets;
  };
  auto a = std::make_shared<Args>();
  auto* validate = app.add_subcommand("validate", "Check a scenario and print it as it would run, defaults filled");
  validate->add_option("scenario", a->scenario_path, "Scenario YAML file")->required();
  validate->add_option("--set", a->sets, "Override a scenario key: key.path=value (repeatable)");
  return {validate, [a] { return CmdValidate(a->scenario_path, a->sets); }};
}

Subcommand AddReport(CLI::App& app) {
  auto folder = std::make_shared<std::string>();
  auto* report = app.add_subcommand(
      "report",
      "Write report.html of a run or a sweep folder: its tables, figures (SVG), scenario and plugins in one "
      "self-contained page");
  report->add_option("folder", *folder, "A complete run folder (results/<name>/<run id>) or a merged sweep folder")
      ->required();
  return {report, [folder] {
            const issmpc::ReportResult r = issmpc::WriteReport(*folder);
            if (!r.notes.empty()) std::cerr << "issmpc: report: left out: " << r.notes << "\n";
            std::cout << r.path << "\n";
            return kExitOk;
          }};
}

}  // namespace issmpc_cli

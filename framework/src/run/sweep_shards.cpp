// Running a sweep: this shard's cases (index mod N), each in a child process of its own through the
// process pool (process_pool.h), in a sweep folder that the shards share and that a later run with the
// same id resumes (sweep.h: RunSweep, SweepOptions; docs/cluster.md#resume).
#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <iterator>
#include <set>

#include "issmpc/error.h"
#include "issmpc/report.h"
#include "issmpc/files.h"
#include "issmpc/parallel.h"
#include "issmpc/progress.h"
#include "issmpc/runner.h"
#include "issmpc/sweep.h"
#include "process_pool.h"
#include "run_marker.h"
#include "sweep_record.h"

namespace issmpc {
namespace fs = std::filesystem;
using internal::CaseRecord;

void ParseShard(const std::string& text, int* index, int* count) {
  const auto slash = text.find('/');
  bool ok = slash != std::string::npos && slash > 0 && slash + 1 < text.size();
  long i = 0, n = 0;
  if (ok) {
    char* end = nullptr;
    const std::string a = text.substr(0, slash), b = text.substr(slash + 1);
    i = std::strtol(a.c_str(), &end, 10);
    ok = *end == '\0';
    n = std::strtol(b.c_str(), &end, 10);
    ok = ok && *end == '\0' && n >= 1 && n <= 100000 && i >= 1 && i <= n;
  }
  if (!ok) throw InputError("--shard '" + text + "': expected I/N with 1 <= I <= N (e.g. --shard 2/3)");
  *index = static_cast<int>(i);
  *count = static_cast<int>(n);
}

namespace {

bool IsPlainName(const std::string& s) {
  return !s.empty() && s[0] != '.' && s.find('/') == std::string::npos && s.find('\\') == std::string::npos;
}

void CheckSweepOptions(const SweepOptions& options) {
  if (options.shard_count < 1 || options.shard_index < 1 || options.shard_index > options.shard_count) {
    throw InputError("--shard " + std::to_string(options.shard_index) + "/" + std::to_string(options.shard_count) +
                     ": expected I/N with 1 <= I <= N");
  }
  if (options.shard_count > 1 && options.sweep_id.empty()) {
    throw InputError("--shard " + std::to_string(options.shard_index) + "/" + std::to_string(options.shard_count) +
                     " needs --run-id <sweep id>, the same for every shard, so that the shards write into one sweep "
                     "folder");
  }
  if (!options.sweep_id.empty() && !IsPlainName(options.sweep_id)) {
    throw InputError("--run-id '" + options.sweep_id + "' must be a plain folder name");
  }
}

std::string ShardText(const SweepOptions& options) {
  return internal::ShardText(options.shard_index, options.shard_count);
}

/// What an existing case folder holds when a sweep is run again with its id (resume).
enum class CaseFolder { kAbsent, kComplete, kRedo };

/// A case folder found by a resumed sweep: complete (summary.json, no live process) is kept; failed or
/// unfinished is removed to be run again; one that a live process still works in is an InputError.
CaseFolder InspectCaseFolder(const fs::path& cd) {
  if (!fs::exists(cd)) return CaseFolder::kAbsent;
  if (!fs::is_directory(cd)) {
    throw InputError("sweep case folder " + cd.string() + " is not a folder: remove it to run the case");
  }
  const fs::path marker = cd / "RUNNING";
  if (internal::ProbeMarker(marker.string()) != internal::MarkerLock::kFree) {  // kFree when there is none
    throw InputError("sweep case " + cd.string() +
                     " is still running (its RUNNING marker is held by a live "
                     "process, or by another host): wait for it, or stop it, before resuming the sweep");
  }
  if (fs::exists(cd / "summary.json") && !fs::exists(marker)) return CaseFolder::kComplete;
  return CaseFolder::kRedo;
}

/// The sweep folder: a fresh one when no id is given; with an id it is shared by the shards and may
/// exist: then the sweep resumes (docs/cluster.md#resume): this shard's complete cases are kept
/// (returned in *kept), its failed and unfinished ones removed and run again. Each shard holds its
/// marker RUNNING.shard-I-of-N there while it works (runner.h: killed or running).
std::string CreateSweepFolder(const Scenario& scenario, const SweepOptions& options,
                              const std::vector<SweepCase>& cases, const std::vector<std::size_t>& mine,
                              internal::RunMarker* marker, std::vector<std::size_t>* kept) {
  const fs::path parent = fs::path(options.results_root) / scenario.name();
  MakeDirectories(parent.string());
  const std::string marker_name = "RUNNING.shard-" + ShardText(options);
  std::string sweep_dir;
  if (options.sweep_id.empty()) {
    const std::string id = internal::UtcTime(internal::kFolderTimeFormat) + "-sweep";
    for (int n = 1; n < 10000 && sweep_dir.empty(); ++n) {
      const std::string candidate = (parent / (n == 1 ? id : id + "-" + std::to_string(n))).string();
      if (internal::CreateMarkedDir(candidate, marker_name, options.command, marker)) sweep_dir = candidate;
    }
    if (sweep_dir.empty()) throw std::runtime_error("cannot find a free sweep folder name under " + parent.string());
  } else {
    sweep_dir = (parent / options.sweep_id).string();
    const fs::path own_marker = fs::path(sweep_dir) / marker_name;
    if (internal::ProbeMarker(own_marker.string()) != internal::MarkerLock::kFree) {
      throw InputError("shard " + std::to_string(options.shard_index) + "/" + std::to_string(options.shard_count) +
                       " of sweep " + sweep_dir + " is running already (" + own_marker.string() +
                       " is held by a live process): one process per shard");
    }
    std::vector<fs::path> redo;
    for (std::size_t i : mine) {
      const fs::path cd = fs::path(sweep_dir) / "cases" / cases[i].id;
      const CaseFolder state = InspectCaseFolder(cd);
      if (state == CaseFolder::kComplete) kept->push_back(i);
      if (state == CaseFolder::kRedo) redo.push_back(cd);
    }
    MakeDirectories(sweep_dir);
    marker->Create(sweep_dir, marker_name, options.command);
    for (const fs::path& cd : redo) fs::remove_all(cd);  // only after this shard holds its marker
    // A failed task's note (issmpc submit's job script, docs/cluster.md) is void once the shard runs again.
    fs::remove(fs::path(sweep_dir) / "shards" / ("shard-" + ShardText(options) + ".failed"));
  }
  MakeDirectories((fs::path(sweep_dir) / "cases").string());
  MakeDirectories((fs::path(sweep_dir) / "shards").string());
  return sweep_dir;
}

/// sweep.yaml: the scenario as run (defaults filled) with its sweep: re-running this file repeats the sweep.
void WriteSweepYaml(const Scenario& scenario, const std::string& sweep_dir) {
  std::string yaml = scenario.AsRunYaml() + "sweep:\n";
  for (const auto& a : scenario.sweep()) {
    yaml += "  " + a.key + ": [";
    for (std::size_t i = 0; i < a.values.size(); ++i) yaml += (i ? ", " : "") + a.values[i];
    yaml += "]\n";
  }
  WriteFileAtomic((fs::path(sweep_dir) / "sweep.yaml").string(), yaml);
}

/// One case in its child process: "S" or "F<message>" for the parent.
std::string RunCaseReport(const Scenario& scenario, const PluginRegistry& registry, const std::string& dir) {
  try {
    RunOptions ro;
    ro.jobs = 1;  // the cases are the parallel work; one thread each keeps them independent
    ro.quiet = true;
    ro.run_dir = dir;
    const RunOutcome o = RunScenario(scenario, registry, ro);
    return o.status == RunStatus::kSucceeded ? std::string("S") : "F" + o.message;
  } catch (const std::exception& e) {  // an InputError found while running (e.g. after training) too
    return std::string("F") + e.what();
  } catch (...) {
    return "Fan unknown exception";
  }
}

/// The case's status from how its process ended.
void RecordChild(const internal::ChildOutcome& c, CaseRecord* r) {
  if (c.signaled) {
    r->status = SweepCaseStatus::kFailed;
    r->message = "the case's process died of signal " + std::to_string(c.signal) + " (" + strsignal(c.signal) + ")";
  } else if (c.report.empty()) {
    r->status = SweepCaseStatus::kFailed;
    r->message = "the case's process exited with status " + std::to_string(c.exit_status) + " without a report";
  } else {
    r->status = c.report[0] == 'S' ? SweepCaseStatus::kSucceeded : SweepCaseStatus::kFailed;
    r->message = c.report.substr(1);
  }
}

/// Runs this shard's cases; returns how many failed. Each case runs in a child process of its own,
/// at most `jobs` at a time. Processes, not threads: the solvers' libraries are not all thread-safe
/// (Debian's sequential MUMPS under Ipopt aborts when two solves run at once in one process), and a
/// case that crashes is then a failed case with its signal, not the end of the sweep.
int RunCases(const std::vector<Scenario>& scenarios, const PluginRegistry& registry, const SweepOptions& options,
             const std::vector<std::size_t>& mine, internal::RunMarker& marker, std::vector<CaseRecord>* records) {
  int done = 0, failed = 0;
  Progress progress("sweep", static_cast<int>(mine.size()), !options.quiet);
  progress.Tick(0, " cases, 0 failed");
  const int jobs = std::max(1, std::min(ResolveJobs(options.jobs), static_cast<int>(mine.size())));
  internal::RunInChildProcesses(
      mine, jobs, [&] { marker.CloseDescriptor(); },  // the sweep's lock stays with the sweep's process
      [&](std::size_t i) { return RunCaseReport(scenarios[i], registry, (*records)[i].dir); },
      [&](std::size_t i, const internal::ChildOutcome& c) {
        RecordChild(c, &(*records)[i]);
        if ((*records)[i].status == SweepCaseStatus::kFailed) ++failed;
        progress.Tick(++done, " cases, " + std::to_string(failed) + " failed");
      });
  progress.Finish();
  return failed;
}

/// shards/shard-I-of-N.json: every case of the sweep with this shard's statuses.
void WriteShardRecord(const Scenario& scenario, const SweepOptions& options, const std::string& sweep_dir,
                      const std::vector<CaseRecord>& records) {
  const nlohmann::json record = internal::ShardRecordJson(scenario, options.shard_index, options.shard_count, records);
  WriteFileAtomic(internal::ShardRecordPath(sweep_dir, options.shard_index, options.shard_count),
                  record.dump(2) + "\n");
}

}  // namespace

SweepOutcome RunSweep(const Scenario& scenario, const PluginRegistry& registry, const SweepOptions& options) {
  CheckSweepOptions(options);
  const std::vector<SweepCase> cases = ExpandSweep(scenario);
  // Every case is checked before anything is written: a bad value is found in seconds, not hours in.
  std::vector<Scenario> scenarios = ValidateSweep(scenario, cases, registry);
  std::vector<std::size_t> mine;
  for (const auto& c : cases) {
    if (c.index % options.shard_count == options.shard_index - 1) mine.push_back(static_cast<std::size_t>(c.index));
  }
  internal::RunMarker marker;
  std::vector<std::size_t> kept;  // complete cases of an earlier run of this sweep id (resume)
  const std::string sweep_dir = CreateSweepFolder(scenario, options, cases, mine, &marker, &kept);
  WriteSweepYaml(scenario, sweep_dir);

  std::vector<CaseRecord> records(cases.size());
  for (std::size_t i = 0; i < cases.size(); ++i) records[i].sweep_case = cases[i];
  for (std::size_t i : mine) records[i].dir = (fs::path(sweep_dir) / "cases" / cases[i].id).string();
  for (std::size_t i : kept) records[i].status = SweepCaseStatus::kSucceeded;  // as recorded when it ran
  std::vector<std::size_t> todo;
  std::set_difference(mine.begin(), mine.end(), kept.begin(), kept.end(), std::back_inserter(todo));
  const int failed = RunCases(scenarios, registry, options, todo, marker, &records);
  WriteShardRecord(scenario, options, sweep_dir, records);

  SweepOutcome out;
  out.sweep_dir = sweep_dir;
  out.cases_total = static_cast<int>(cases.size());
  out.cases_run = static_cast<int>(todo.size());
  out.cases_kept = static_cast<int>(kept.size());
  out.cases_failed = failed;
  const std::string kept_text =
      kept.empty() ? "" : " (" + std::to_string(kept.size()) + " complete from an earlier run kept)";
  if (options.shard_count == 1) {
    const SweepOutcome merged = MergeSweeps({sweep_dir}, sweep_dir);
    out.message = merged.message + kept_text;
    marker.Remove();
    if (scenario.values().GetBool("output.report")) {
      try {
        out.message += "; report " + WriteReport(sweep_dir).path;
      } catch (const std::exception& e) {
        out.message += std::string("; report not written: ") + e.what();
      }
    }
  } else {
    marker.Remove();
    out.message = "shard " + std::to_string(options.shard_index) + "/" + std::to_string(options.shard_count) + ": " +
                  std::to_string(out.cases_run) + " of " + std::to_string(out.cases_total) + " cases run" + kept_text +
                  ", " + std::to_string(out.cases_failed) + " failed, in " + sweep_dir +
                  " (aggregate the shards with: issmpc merge " + sweep_dir + ")";
  }
  return out;
}

}  // namespace issmpc

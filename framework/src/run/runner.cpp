#include "issmpc/runner.h"

#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "issmpc/error.h"
#include "issmpc/files.h"
#include "issmpc/parallel.h"
#include "issmpc/report.h"
#include "run_context.h"
#include "run_marker.h"

namespace issmpc {
namespace fs = std::filesystem;
using internal::RunContext;

namespace {
std::string DefaultRunId(std::int64_t seed) {
  return internal::UtcTime(internal::kFolderTimeFormat) + "-s" + std::to_string(seed);
}

/// Creates results/<name>/<id> (with a suffix when taken) with its RUNNING marker already inside: a
/// run never reuses a folder, and no reader sees the folder without its marker.
std::string CreateRunDir(const std::string& root, const std::string& name, const std::string& id,
                         const std::string& command, internal::RunMarker* marker) {
  const fs::path parent = fs::path(root) / name;
  MakeDirectories(parent.string());
  for (int n = 1; n < 10000; ++n) {
    std::string candidate = (parent / (n == 1 ? id : id + "-" + std::to_string(n))).string();
    if (internal::CreateMarkedDir(candidate, "RUNNING", command, marker)) return candidate;
  }
  throw std::runtime_error("cannot find a free run folder name under " + parent.string());
}

/// failure.json: the record of a run that failed cleanly (written atomically, before the marker goes).
void WriteFailure(RunContext& ctx, const std::string& message, bool bad_input) {
  try {
    const nlohmann::json j = {{"format", "issmpc-run-failure"},
                              {"run_id", fs::path(ctx.dir).filename().string()},
                              {"scenario", ctx.scenario.name()},
                              {"bad_input", bad_input},
                              {"message", message},
                              {"timing", ctx.timing}};
    WriteFileAtomic(ctx.Path("failure.json"), j.dump(2) + "\n");
  } catch (const std::exception& e) {
    ctx.Log(std::string("cannot write failure.json: ") + e.what());
  }
}
}  // namespace

namespace {
/// What validation loads once for the run: a data file (dataset.source 'file'), a model file
/// (identification.model_file).
struct Loaded {
  std::optional<Dataset> dataset;
  std::optional<ModelFile> model;
};

/// The pipeline's stages in the order they run (the values of the scenario's 'stages' key): each is
/// validated before the run folder exists and run inside it.
struct StageEntry {
  const char* name;
  void (*validate)(const Scenario&, const PluginRegistry&, Loaded*);
  void (*run)(RunContext&);
};
const StageEntry kStages[] = {
    {"dataset",
     [](const Scenario& sc, const PluginRegistry& r, Loaded* l) { internal::ValidateDatasetStage(sc, r, &l->dataset); },
     internal::RunDatasetStage},
    {"identification",
     [](const Scenario& sc, const PluginRegistry& r, Loaded* l) {
       internal::ValidateIdentificationStage(sc, r, &l->model);
     },
     internal::RunIdentificationStage},
    {"mismatch",
     [](const Scenario& sc, const PluginRegistry& r, Loaded* l) { internal::ValidateMismatchStage(sc, r, l->model); },
     internal::RunMismatchStage},
    {"control",
     [](const Scenario& sc, const PluginRegistry& r, Loaded* l) { internal::ValidateControlStage(sc, r, l->model); },
     internal::RunControlStage},
};

Loaded Validate(const Scenario& scenario, const PluginRegistry& registry) {
  // The plant must be constructible from its options (plugins check cross-option constraints).
  try {
    registry.Create<Plant>(scenario.plugin_name("plant"), scenario.plugin_options("plant"));
  } catch (const InputError& e) {
    throw InputError(scenario.Location("plant.name") + ": 'plant.options': " + e.what());
  }
  Loaded loaded;
  for (const StageEntry& stage : kStages) {
    if (scenario.HasStage(stage.name)) stage.validate(scenario, registry, &loaded);
  }
  return loaded;
}

/// Objects created so far per plugin, to tell which plugins a run used.
using CreatedCounts = std::map<std::pair<PluginCategory, std::string>, std::size_t>;
CreatedCounts CountCreated(const PluginRegistry& registry) {
  CreatedCounts counts;
  for (const PluginDescriptor& d : registry.List()) {
    counts[{d.category, d.name}] = registry.CreatedCount(d.category, d.name);
  }
  return counts;
}

/// summary.json `plugins`: every plugin the run made objects of (validation included), by category
/// and name, with its module and the framework version the module was built against.
nlohmann::json UsedPlugins(const PluginRegistry& registry, const CreatedCounts& before) {
  nlohmann::json j = nlohmann::json::object();
  for (const PluginDescriptor& d : registry.List()) {
    const auto it = before.find({d.category, d.name});
    if (registry.CreatedCount(d.category, d.name) == (it == before.end() ? 0 : it->second)) continue;
    const PluginModuleRecord* m = registry.Module(d.module_path);
    j[ToString(d.category)][d.name] = {
        {"module", d.module_path},
        {"framework_version", m && !m->framework_version.empty() ? m->framework_version : ISSMPC_VERSION_STRING}};
  }
  return j;
}

/// report.html of the finished run (output.report): a failure to write it is logged, never a failed
/// run (summary.json is already there).
void WriteRunReport(internal::RunContext& ctx, const Scenario& scenario) {
  if (!scenario.values().GetBool("output.report")) return;
  try {
    const ReportResult r = WriteReport(ctx.dir);
    ctx.Log("report: " + r.path + (r.notes.empty() ? "" : " (left out: " + r.notes + ")"));
  } catch (const std::exception& e) {
    ctx.Log(std::string("report: not written: ") + e.what());
  }
}
}  // namespace

void ValidateScenarioForRun(const Scenario& scenario, const PluginRegistry& registry) { Validate(scenario, registry); }

RunOutcome RunScenario(const Scenario& scenario, const PluginRegistry& registry, const RunOptions& options) {
  const CreatedCounts created_before = CountCreated(registry);
  Loaded loaded = Validate(scenario, registry);
  RunOutcome outcome;
  if (!options.run_id.empty() && (options.run_id.find('/') != std::string::npos || options.run_id[0] == '.')) {
    throw InputError("--run-id '" + options.run_id + "' must be a plain folder name");
  }
  const std::string id = options.run_id.empty() ? DefaultRunId(scenario.seed()) : options.run_id;
  internal::RunMarker marker;
  if (!options.run_dir.empty()) {
    MakeDirectories(fs::path(options.run_dir).parent_path().string());
    if (!internal::CreateMarkedDir(options.run_dir, "RUNNING", options.command, &marker)) {
      throw std::runtime_error("cannot create run folder " + options.run_dir + ": it exists");
    }
    outcome.run_dir = options.run_dir;
  } else {
    outcome.run_dir = CreateRunDir(options.results_root, scenario.name(), id, options.command, &marker);
  }
  RunContext ctx(scenario, registry, options, outcome.run_dir);
  ctx.dataset = std::move(loaded.dataset);
  ctx.model = std::move(loaded.model);
  const auto t0 = std::chrono::steady_clock::now();
  try {
    WriteFileAtomic(ctx.Path("scenario.yaml"), scenario.AsRunYaml());
    ctx.Log("issmpc " ISSMPC_VERSION_STRING ": running '" + scenario.name() + "' from " + scenario.path() + " into " +
            outcome.run_dir);
    ctx.summary["scenario"] = scenario.name();
    ctx.summary["description"] = scenario.values().GetString("description");
    ctx.summary["seed"] = scenario.seed();
    ctx.summary["issmpc_version"] = ISSMPC_VERSION_STRING;
    ctx.summary["stages"] = scenario.values().GetStringList("stages");
    for (const StageEntry& stage : kStages) {
      if (scenario.HasStage(stage.name)) stage.run(ctx);
    }

    ctx.timing["total_s"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    nlohmann::json summary = ctx.summary;
    summary["run_id"] = fs::path(outcome.run_dir).filename().string();
    summary["plugins"] = UsedPlugins(registry, created_before);
    summary["timing"] = ctx.timing;
    // summary.json is written last: its presence marks a complete run; then the marker goes.
    WriteFileAtomic(ctx.Path("summary.json"), summary.dump(2) + "\n");
    marker.Remove();
    WriteRunReport(ctx, scenario);
    ctx.Log("done in " + internal::Num(ctx.timing["total_s"].get<double>(), 3) + " s: " + outcome.run_dir +
            "/summary.json");
    outcome.status = RunStatus::kSucceeded;
    outcome.message = "results in " + outcome.run_dir;
  } catch (const InputError& e) {
    // Bad input found while working (e.g. a set-point the trained model cannot reach): recorded in
    // the folder, then reported as bad input (exit status 2).
    ctx.Log(std::string("run failed on bad input: ") + e.what());
    WriteFailure(ctx, e.what(), true);
    marker.Remove();
    throw;
  } catch (const std::exception& e) {
    ctx.Log(std::string("run failed: ") + e.what());
    WriteFailure(ctx, e.what(), false);
    marker.Remove();
    outcome.status = RunStatus::kFailed;
    outcome.message = e.what();
  }
  return outcome;
}

// ---- listing and cleaning runs -------------------------------------------------------------------

const char* ToString(FolderState state) {
  switch (state) {
    case FolderState::kComplete:
      return "complete";
    case FolderState::kFailed:
      return "failed";
    case FolderState::kRunning:
      return "running";
    case FolderState::kUnfinished:
      return "unfinished";
    case FolderState::kUnmerged:
      return "unmerged";
    case FolderState::kUnknown:
      return "unknown";
  }
  return "unknown";
}

namespace {

bool Exists(const fs::path& p) {
  std::error_code ec;
  return fs::exists(p, ec);
}

/// Marker files of a folder: RUNNING (a run) and RUNNING.shard-I-of-N (sweep shards).
std::vector<fs::path> Markers(const fs::path& dir) {
  std::vector<fs::path> out;
  std::error_code ec;
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string n = it->path().filename().string();
    if (n == "RUNNING" || n.rfind("RUNNING.", 0) == 0) out.push_back(it->path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

bool IsSweepFolder(const fs::path& dir) {
  if (Exists(dir / "sweep.yaml") || Exists(dir / "shards")) return true;
  for (const auto& m : Markers(dir)) {
    if (m.filename().string().rfind("RUNNING.shard-", 0) == 0) return true;
  }
  return false;
}

bool LooksLikeResultFolder(const fs::path& dir) {
  for (const char* f :
       {"summary.json", "failure.json", "scenario.yaml", "run.log", "RUNNING", "sweep.yaml", "shards", "sweep.json"}) {
    if (Exists(dir / f)) return true;
  }
  return IsSweepFolder(dir);
}

/// "pid 123 on host h, started 2026-…Z: issmpc run …" from a marker's record.
std::string MarkerText(const fs::path& marker) {
  try {
    const nlohmann::json j = nlohmann::json::parse(ReadFile(marker.string()));
    std::string s = "pid " + std::to_string(j.value("pid", 0LL)) + " on " + j.value("host", std::string("?")) +
                    ", started " + j.value("start_time_utc", std::string("?"));
    const std::string cmd = j.value("command", std::string());
    if (!cmd.empty()) s += ": " + cmd;
    return s;
  } catch (...) {
    return "unreadable marker " + marker.filename().string();
  }
}

std::string FirstLine(std::string s, std::size_t max_chars = 240) {
  const auto nl = s.find('\n');
  if (nl != std::string::npos) s.resize(nl);
  if (s.size() > max_chars) s = s.substr(0, max_chars) + "...";
  return s;
}

/// A run folder's state from its files and its marker's lock.
RunFolder ClassifyRun(const fs::path& dir) {
  RunFolder f;
  f.dir = dir.string();
  f.kind = "run";
  if (Exists(dir / "summary.json")) {
    f.state = FolderState::kComplete;
    return f;
  }
  if (Exists(dir / "failure.json")) {
    f.state = FolderState::kFailed;
    try {
      f.detail = FirstLine(nlohmann::json::parse(ReadFile((dir / "failure.json").string())).value("message", ""));
    } catch (...) {
      f.detail = "failure.json is unreadable";
    }
    return f;
  }
  const fs::path marker = dir / "RUNNING";
  if (!Exists(marker)) {
    // A visible folder that is empty and new may be a sweep's folder between its mkdir and its
    // marker (run folders get their name with the marker inside; hidden .starting ones never wait).
    std::error_code ec;
    const auto age = fs::file_time_type::clock::now() - fs::last_write_time(dir, ec);
    const bool hidden = dir.filename().string().rfind('.', 0) == 0;
    if (!hidden && !ec && fs::is_empty(dir, ec) && age < std::chrono::seconds(10)) {
      f.state = FolderState::kRunning;
      f.detail = "empty and created less than 10 s ago: starting";
      return f;
    }
    f.state = FolderState::kUnfinished;
    f.detail = "no summary.json, failure.json or RUNNING marker (killed while starting, or an older issmpc's run)";
    return f;
  }
  const std::string who = MarkerText(marker);
  switch (internal::ProbeMarker(marker.string())) {
    case internal::MarkerLock::kHeld:
      f.state = FolderState::kRunning;
      f.detail = who;
      break;
    case internal::MarkerLock::kUnknown:
      f.state = FolderState::kUnknown;
      f.detail = "marker of another host on a file system without locks: " + who;
      break;
    case internal::MarkerLock::kFree:
      // The process may have written summary.json and removed its marker since the first look.
      if (Exists(dir / "summary.json") || Exists(dir / "failure.json")) return ClassifyRun(dir);
      f.state = FolderState::kUnfinished;
      f.detail = "no summary.json; its process is gone (" + who + ")";
      break;
  }
  return f;
}

/// The shard records of a sweep folder (shards/shard-I-of-N.json) and the notes of failed shard
/// tasks (shards/shard-I-of-N.failed, written by issmpc submit's job script).
struct ShardState {
  int records = 0;
  std::string missing;  // "; no record of shard(s) 2, 5 of 6" when the records name N and some are absent
  std::string failed;   // "the task of shard 2/3 failed (exit status 2, job 17_2 on node1)", or ""
};
ShardState ReadShardState(const fs::path& dir) {
  ShardState st;
  std::set<int> seen;
  int count = 0;
  std::error_code ec;
  for (fs::directory_iterator it(dir / "shards", ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    int i = 0, n = 0;
    if (std::sscanf(name.c_str(), "shard-%d-of-%d", &i, &n) != 2) continue;
    if (it->path().extension() == ".json") {
      ++st.records;
      seen.insert(i);
      count = n;
    } else if (it->path().extension() == ".failed") {
      std::string what = "exit status unknown";
      try {
        const nlohmann::json j = nlohmann::json::parse(ReadFile(it->path().string()));
        what = "exit status " + std::to_string(j.value("exit_status", -1)) + ", job " + j.value("job", std::string()) +
               " on " + j.value("host", std::string());
      } catch (...) {
      }
      st.failed += (st.failed.empty() ? "" : "; ") +
                   ("the task of shard " + std::to_string(i) + "/" + std::to_string(n) + " failed (" + what + ")");
    }
  }
  std::string absent;
  for (int i = 1; i <= count; ++i) {
    if (!seen.count(i)) absent += (absent.empty() ? "" : ", ") + std::to_string(i);
  }
  if (!absent.empty()) st.missing = "; no record of shard(s) " + absent + " of " + std::to_string(count);
  return st;
}

RunFolder ClassifySweep(const fs::path& dir) {
  RunFolder f;
  f.dir = dir.string();
  f.kind = "sweep";
  bool held = false, unknown = false, stale = false;
  std::string who;
  for (const auto& m : Markers(dir)) {
    switch (internal::ProbeMarker(m.string())) {
      case internal::MarkerLock::kHeld:
        held = true;
        who = MarkerText(m);
        break;
      case internal::MarkerLock::kUnknown:
        unknown = true;
        who = MarkerText(m);
        break;
      case internal::MarkerLock::kFree:
        stale = stale || Exists(m);
        if (who.empty()) who = MarkerText(m);
        break;
    }
  }
  // Cases by state (each an ordinary run folder).
  int complete = 0, failed = 0, unfinished = 0, running = 0;
  std::error_code ec;
  for (fs::directory_iterator it(dir / "cases", ec), end; !ec && it != end; it.increment(ec)) {
    if (!it->is_directory()) continue;
    switch (ClassifyRun(it->path()).state) {
      case FolderState::kComplete:
        ++complete;
        break;
      case FolderState::kFailed:
        ++failed;
        break;
      case FolderState::kRunning:
        ++running;
        break;
      default:
        ++unfinished;
        break;
    }
  }
  const std::string cases = "cases: " + std::to_string(complete) + " complete, " + std::to_string(failed) +
                            " failed, " + std::to_string(unfinished) + " unfinished" +
                            (running ? ", " + std::to_string(running) + " running" : std::string());
  const ShardState shards = ReadShardState(dir);
  if (held) {
    f.state = FolderState::kRunning;
    f.detail = who + "; " + cases;
  } else if (unknown) {
    f.state = FolderState::kUnknown;
    f.detail = "marker of another host on a file system without locks: " + who + "; " + cases;
  } else if (Exists(dir / "sweep.json")) {
    f.state = FolderState::kComplete;  // sweep.json is written after the aggregate and figures
    f.detail = cases;
  } else if (!shards.failed.empty()) {
    f.state = FolderState::kFailed;
    f.detail = shards.failed + "; resume the sweep with the same --run-id; " + cases;
  } else if (shards.records > 0 && !stale) {
    // Shards may run into folders of their own (no shared file system): a shard without a record here
    // is not evidence of a killed one, and a folder with records is never "unfinished" (never cleaned).
    f.state = FolderState::kUnmerged;
    f.detail = "every shard that ran here finished" +
               (shards.missing.empty() ? std::string() : shards.missing + " here (elsewhere, or not run)") +
               "; aggregate with: issmpc merge " + dir.string() + "; " + cases;
  } else {
    f.state = FolderState::kUnfinished;
    f.detail = "no sweep.json (no final aggregate)" + shards.missing +
               (who.empty() ? std::string() : "; its process is gone (" + who + ")") + "; " + cases;
  }
  return f;
}

RunFolder Classify(const fs::path& dir) { return IsSweepFolder(dir) ? ClassifySweep(dir) : ClassifyRun(dir); }

}  // namespace

std::vector<RunFolder> ListRuns(const std::string& results_root) {
  std::error_code ec;
  if (!fs::is_directory(results_root, ec)) {
    throw InputError("--results " + results_root + ": no such folder (the results root of `issmpc run --results`)");
  }
  std::vector<fs::path> folders;
  // A hidden ".<id>.starting-<pid>-<n>" folder is a run killed while it was being created.
  auto is_starting = [](const fs::path& p) {
    const std::string n = p.filename().string();
    return n.size() > 1 && n[0] == '.' && n.find(".starting-") != std::string::npos;
  };
  auto visible = [](const fs::path& p) { return !p.filename().string().empty() && p.filename().string()[0] != '.'; };
  for (fs::directory_iterator a(results_root, ec), end; !ec && a != end; a.increment(ec)) {
    if (!a->is_directory()) continue;
    const fs::path p = a->path();
    if (is_starting(p) || (visible(p) && LooksLikeResultFolder(p))) {
      folders.push_back(p);  // --results pointed at a scenario's folder
      continue;
    }
    if (!visible(p)) continue;
    std::error_code ec2;
    for (fs::directory_iterator b(p, ec2); !ec2 && b != end; b.increment(ec2)) {
      if (!b->is_directory()) continue;
      if (visible(b->path()) || is_starting(b->path())) folders.push_back(b->path());
    }
  }
  std::sort(folders.begin(), folders.end());
  std::vector<RunFolder> out;
  out.reserve(folders.size());
  for (const auto& f : folders) out.push_back(Classify(f));
  return out;
}

std::vector<RunFolder> CleanRuns(const std::string& results_root, bool dry_run) {
  std::vector<RunFolder> removed;
  for (const auto& f : ListRuns(results_root)) {
    if (f.state != FolderState::kUnfinished) continue;
    const RunFolder again = Classify(f.dir);  // checked again just before removal
    if (again.state != FolderState::kUnfinished) continue;
    if (!dry_run) {
      std::error_code ec;
      fs::remove_all(f.dir, ec);
      if (ec) throw std::runtime_error("cannot remove " + f.dir + ": " + ec.message());
    }
    removed.push_back(again);
  }
  return removed;
}

}  // namespace issmpc

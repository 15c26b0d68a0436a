#pragma once
// The scenario runner: validates stage requirements, creates results/<name>/<run id>/ and runs the
// scenario's stages in pipeline order. A run folder is complete when it holds summary.json, which is
// written last (atomically); a failed or killed run has none.
//
// While it works, the run holds <run>/RUNNING (pid, host, UTC start time, command line) with an
// exclusive flock(2) that dies with the process, SIGKILL included; the folder appears under its name
// with the marker already inside. The marker is removed after summary.json (success) or after
// failure.json (a run that failed cleanly: its message and whether it was bad input). So a folder
// with neither summary.json nor failure.json whose marker is not held by a live process is an
// unfinished (killed or crashed) run: ListRuns / CleanRuns, `issmpc runs [--clean]`.
#include <string>
#include <vector>

#include "issmpc/plugin.h"
#include "issmpc/run_options.h"
#include "issmpc/scenario.h"

namespace issmpc {

enum class RunStatus { kSucceeded, kFailed };

struct RunOutcome {
  RunStatus status = RunStatus::kFailed;
  std::string run_dir;  ///< the run's folder ("" if none was created)
  std::string message;  ///< what failed, or a one-line summary
};

/// Checks everything that can be checked before any work (files exist, plugin objects can be built
/// from their options, cross-key constraints). Throws InputError with the key's location.
void ValidateScenarioForRun(const Scenario& scenario, const PluginRegistry& registry);

/// Validates (as above), then runs. InputErrors propagate (exit status 2); stage failures are
/// returned as kFailed with a message, the run folder then has no summary.json.
RunOutcome RunScenario(const Scenario& scenario, const PluginRegistry& registry, const RunOptions& options);

/// State of a results folder (a run, or a sweep).
enum class FolderState {
  kComplete,  ///< run: summary.json; sweep: sweep.json (the final aggregate), nothing running
  kFailed,    ///< run: failure.json (it failed cleanly, with a message); sweep: a shard's task failed (shards/*.failed)
  kRunning,   ///< a marker held by a live process (on a file system with locks: any host)
  kUnfinished,  ///< none of the above and no live process: killed or crashed; `runs --clean` removes it
  kUnmerged,    ///< sweep: every shard finished (shards/*.json), not merged yet (`issmpc merge`)
  kUnknown,     ///< a marker of another host on a file system without locks: cannot tell (never cleaned)
};
const char* ToString(FolderState state);

struct RunFolder {
  std::string dir;   ///< the folder
  std::string kind;  ///< "run" or "sweep"
  FolderState state = FolderState::kUnfinished;
  std::string detail;  ///< one line: the failure message, the marker's pid/host/start/command, case counts
};

/// The run and sweep folders under `results_root` (<root>/<scenario name>/<run id>, also the hidden
/// folders of runs killed while starting), sorted by path. Throws InputError if the root is not a folder.
std::vector<RunFolder> ListRuns(const std::string& results_root);

/// Removes the unfinished folders of ListRuns (never complete, failed, running, unmerged or unknown
/// ones; each state is checked again just before removal) and returns them; `dry_run`: only returns them.
std::vector<RunFolder> CleanRuns(const std::string& results_root, bool dry_run);

}  // namespace issmpc

#pragma once
// The scenario runner: validates stage requirements, creates results/<name>/<run id>/ and runs the
// scenario's stages in pipeline order. A run folder is complete when it holds summary.json, which is
// written last (atomically); a failed or killed run has none.
#include <string>

#include "issmpc/plugin.h"
#include "issmpc/scenario.h"

namespace issmpc {

struct RunOptions {
  std::string results_root = "results";  ///< parent of <scenario name>/<run id>/
  std::string run_id;                    ///< empty: "<UTC date>T<time>-s<seed>" (a suffix keeps it unique)
  int jobs = 0;                          ///< threads for independent work (0 = all cores)
  bool quiet = false;                    ///< no progress and no log echo on the terminal
  /// Non-empty: the run goes into exactly this folder (created with mkdir; it must not exist, its
  /// parent is created) instead of <results_root>/<name>/<run id>. Sweeps use it for their cases.
  std::string run_dir;
};

enum class RunStatus { kSucceeded, kFailed };

struct RunOutcome {
  RunStatus status = RunStatus::kFailed;
  std::string run_dir;   ///< the run's folder ("" if none was created)
  std::string message;   ///< what failed, or a one-line summary
};

/// Checks everything that can be checked before any work (files exist, plugin objects can be built
/// from their options, cross-key constraints). Throws InputError with the key's location.
void ValidateScenarioForRun(const Scenario& scenario, const PluginRegistry& registry);

/// Validates (as above), then runs. InputErrors propagate (exit status 2); stage failures are
/// returned as kFailed with a message, the run folder then has no summary.json.
RunOutcome RunScenario(const Scenario& scenario, const PluginRegistry& registry, const RunOptions& options);

}  // namespace issmpc

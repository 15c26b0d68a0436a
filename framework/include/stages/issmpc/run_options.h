#pragma once
// How one run of a scenario's stages is carried out: where its folder goes, how many threads, how
// much it prints. Used by the stages (run_context.h) and by the runner (runner.h).
#include <string>

namespace issmpc {

struct RunOptions {
  std::string results_root = "results";  ///< parent of <scenario name>/<run id>/
  std::string run_id;                    ///< empty: "<UTC date>T<time>-s<seed>" (a suffix keeps it unique)
  int jobs = 0;                          ///< threads for independent work (0 = all cores)
  bool quiet = false;                    ///< no progress and no log echo on the terminal
  /// Non-empty: the run goes into exactly this folder (created with mkdir; it must not exist, its
  /// parent is created) instead of <results_root>/<name>/<run id>. Sweeps use it for their cases.
  std::string run_dir;
  /// The command line, recorded in the RUNNING marker (informational).
  std::string command;
};

}  // namespace issmpc

#pragma once
// Sweeps: many runs of one scenario. A scenario's `sweep:` section lists keys and the values each
// takes; the runner expands the Cartesian product into cases (each case = the scenario with
// `--set key=value` overrides), validates every case before anything runs, runs the cases in
// parallel (each in a child process of its own, single-threaded), and aggregates the cases' summary.json numbers over
// the seeds, grouped by the other swept keys and by the closed loop's (observer, solver) pair.
//
// Layout of a sweep folder, results/<name>/<sweep id>/:
//   sweep.yaml                 the scenario file as given (with the sweep) and the command-line overrides
//   cases/<case id>/           one ordinary run folder per case (summary.json when it succeeded)
//   shards/shard-<I>-of-<N>.json  what one process (shard) ran: every case, its overrides, status, message
//   RUNNING.shard-<I>-of-<N>   while shard I of N (1-of-1: the whole sweep) works: pid, host, start,
//                              command, flock-ed by that process (see runner.h); removed when it is done
//   aggregate.csv / .md        deterministic numbers: mean, std, min, max, count per group and metric
//   aggregate_timing.csv / .md the wall-clock numbers (summary "timing"), same layout, not reproducible
//   figures/                   solve-time CDF per group and pair, tracking IAE per group, the estimate's
//                              error over time per group and pair (the group's first case)
//   sweep.json                 the merged record of all cases (status, message, folder); written LAST
//                              (after the aggregate and figures): its presence marks a final aggregate
//
// The deterministic aggregate depends only on the cases' summaries, so it is byte-identical whether
// the sweep ran in one process, in parallel, or as shards merged with MergeSweeps (tests/sweep_test.cpp).
#include <string>
#include <utility>
#include <vector>

#include "issmpc/plugin.h"
#include "issmpc/scenario.h"

namespace issmpc {

/// One case of a sweep.
struct SweepCase {
  int index = 0;   ///< 0-based position in the expansion order
  std::string id;  ///< folder name: "c<index, 3+ digits>-<key>_<value>-...", e.g. "c003-seed_2-mpc.horizon_steps_10"
  /// (key, YAML value text) per axis, in axis order; applied as `--set key=value`.
  std::vector<std::pair<std::string, std::string>> overrides;
  std::vector<std::string> SetStrings() const;  ///< "key=value" for LoadSweepCase
};

/// The Cartesian product of `scenario.sweep()`. Order: axes in file order, the first axis varies
/// slowest and the last fastest (nested loops), so `sweep: {seed: [1, 2], mpc.horizon_steps: [5, 10]}`
/// gives (1, 5), (1, 10), (2, 5), (2, 10). Throws InputError when the scenario has no sweep.
std::vector<SweepCase> ExpandSweep(const Scenario& scenario);

/// Loads and validates every case (LoadSweepCase + ValidateScenarioForRun) before anything runs;
/// the first bad case throws InputError "sweep case <id> (key=value, ...): <problem>".
std::vector<Scenario> ValidateSweep(const Scenario& scenario, const std::vector<SweepCase>& cases,
                                    const PluginRegistry& registry);

struct SweepOptions {
  std::string results_root = "results";  ///< parent of <scenario name>/<sweep id>/
  /// Sweep folder name. Empty: "<UTC date>T<time>-sweep" (a suffix keeps it unique). Required with
  /// shard_count > 1 so that every shard writes into the same folder. A folder of that name that
  /// exists is resumed: this shard's complete cases (summary.json) are kept untouched, its failed and
  /// unfinished ones removed and run again, the missing ones run (a case or shard a live process still
  /// works in is an InputError).
  std::string sweep_id;
  /// Cases run at the same time (0 = all cores), each in its own process (fork) with 1 thread: the
  /// solver libraries are not all thread-safe (sequential MUMPS), and a crashing case is then a failed case.
  int jobs = 0;
  int shard_index = 1;  ///< this process runs the cases with (index mod shard_count) == shard_index - 1
  int shard_count = 1;  ///< 1: the whole sweep, then the aggregate; > 1: only this shard's cases
  bool quiet = false;   ///< no progress line (it is also off when stderr is not a terminal)
  std::string command;  ///< the command line, recorded in the RUNNING marker (informational)
};

enum class SweepCaseStatus { kSucceeded, kFailed, kNotRun };
const char* ToString(SweepCaseStatus status);

struct SweepOutcome {
  std::string sweep_dir;  ///< results/<name>/<sweep id>
  int cases_total = 0;    ///< cases of the whole sweep
  int cases_run = 0;      ///< cases this process ran (run) or found (merge)
  int cases_kept = 0;     ///< run: complete cases of an earlier run of the same sweep id, kept (resume)
  int cases_failed = 0;   ///< of those, failed
  int cases_missing = 0;  ///< merge only: cases no shard ran
  std::string message;    ///< one line for the terminal
};

/// Parses "I/N" (1 ≤ I ≤ N) into *index and *count; throws InputError naming the allowed form.
void ParseShard(const std::string& text, int* index, int* count);

/// Expands, validates every case (InputError before anything is written), runs this shard's cases,
/// writes shards/shard-I-of-N.json and, for an unsharded sweep, the aggregate (MergeSweeps on the
/// sweep folder). A failing case is recorded with its message and the sweep goes on.
SweepOutcome RunSweep(const Scenario& scenario, const PluginRegistry& registry, const SweepOptions& options);

/// Aggregates the case folders of one or more sweep (shard) folders of the same sweep into `out_dir`
/// (empty: the first of `dirs`): aggregate*.csv/.md, figures/, then sweep.json (an old sweep.json
/// there is removed first, so a merge killed half-way never leaves a final-looking aggregate). Throws InputError when a
/// folder holds no shard record or the folders belong to different sweeps.
SweepOutcome MergeSweeps(const std::vector<std::string>& dirs, const std::string& out_dir);

}  // namespace issmpc

#pragma once
// Internal to the run layer: a pool of child processes (fork, a pipe per child, waitpid) for work
// that must not share a process, e.g. the cases of a sweep (sweep_shards.cpp, RunCases, says why).
#include <cstddef>
#include <functional>
#include <string>
#include <vector>

namespace issmpc::internal {

/// How one child process ended.
struct ChildOutcome {
  bool signaled = false;  ///< killed by a signal (a crash, SIGKILL): `signal` says which
  int signal = 0;
  int exit_status = 0;  ///< when not signaled
  std::string report;   ///< what the child wrote on its pipe (empty: nothing)
};

/// Runs `work(task)` for every task in a child process of its own (fork), at most `jobs` at a time,
/// and calls `done(task, outcome)` in the parent as each child ends (in the order they end). The
/// child first runs `in_child` (e.g. to close descriptors that must stay the parent's), then `work`,
/// writes the returned report (at most 16000 bytes, well below a pipe's buffer) and _exits with 0.
/// A child dies with the parent (PR_SET_PDEATHSIG). Forks from the calling thread, which must be the
/// process's only one; work must not throw (catch in `work`). Throws std::runtime_error when a pipe,
/// fork or waitpid fails.
void RunInChildProcesses(const std::vector<std::size_t>& tasks, int jobs, const std::function<void()>& in_child,
                         const std::function<std::string(std::size_t)>& work,
                         const std::function<void(std::size_t, const ChildOutcome&)>& done);

}  // namespace issmpc::internal

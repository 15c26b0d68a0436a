#pragma once
// Helpers shared by the robustness tests that drive the issmpc CLI as a separate process
// (kill_test, determinism_test): a small scenario with every stage, and fork/exec/wait.
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <string>
#include <vector>

#include "test_util.h"

namespace issmpc::test {

/// Every stage in a few seconds: data set, a short training (an iteration budget, not a wall-clock
/// one, so runs are reproducible), a few mismatch scenarios, two closed-loop pairs (ipopt and nlopt).
/// Wall-clock budgets (identification.max_wall_time_s, default 600 s; mpc.max_solve_time_s, 30 s
/// here) are far from reach.
inline std::string SmallAllStagesScenario(const std::string& name) {
  return "name: " + name + R"(
seed: 7
stages: [dataset, identification, mismatch, control]
dataset:
  train_experiments: 4
  validation_experiments: 2
  test_experiments: 1
  samples_per_experiment: 200
  hold_min_samples: 10
  hold_max_samples: 30
  save: [mat, csv]
identification:
  nx: 4
  washout_steps: 20
  max_iterations: 30
trainer:
  name: ceres
mismatch:
  scenarios: 8
  horizon_steps: 80
  washout_steps: 20
  hold_min_samples: 10
  hold_max_samples: 30
control:
  pairs: [lstm_observer/ipopt, open_loop/nlopt]
  start_time_s: 50
  setpoints: [7, 7.5]
  hold_time_s: [150]
  initial_input: [15.6]
mpc:
  horizon_steps: 5
  max_solve_time_s: 30
)";
}

/// Starts the CLI with `args`, its stdout to `stdout_path` and stderr to `stderr_path` (may be the same).
inline pid_t SpawnCli(const std::vector<std::string>& args, const std::string& stdout_path,
                      const std::string& stderr_path) {
  std::vector<std::string> all = {CliPath()};
  all.insert(all.end(), args.begin(), args.end());
  std::fflush(nullptr);
  const pid_t pid = ::fork();
  if (pid == 0) {
    FILE* o = std::fopen(stdout_path.c_str(), "w");
    FILE* e = stderr_path == stdout_path ? o : std::fopen(stderr_path.c_str(), "w");
    if (o) ::dup2(fileno(o), 1);
    if (e) ::dup2(fileno(e), 2);
    std::vector<char*> argv;
    for (auto& a : all) argv.push_back(a.data());
    argv.push_back(nullptr);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  return pid;
}

struct Ended {
  bool killed = false;  ///< died of a signal
  int status = -1;      ///< exit status otherwise
};
inline Ended WaitChild(pid_t pid) {
  int w = 0;
  while (::waitpid(pid, &w, 0) < 0 && errno == EINTR) {
  }
  Ended e;
  e.killed = WIFSIGNALED(w);
  if (WIFEXITED(w)) e.status = WEXITSTATUS(w);
  return e;
}

}  // namespace issmpc::test

// issmpc._issmpc.run_scenario: a scenario or sweep run as `issmpc run` does it, in a child process
// so that Ctrl-C in Python stops it cleanly (the child is terminated, its folder is left
// unfinished without summary.json, as after a killed `issmpc run`; `issmpc runs --clean` removes it).
#include <poll.h>
#include <pybind11/stl.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstring>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "bindings.h"
#include "issmpc/error.h"
#include "issmpc/runner.h"
#include "issmpc/scenario.h"
#include "issmpc/sweep.h"

namespace py = pybind11;

namespace issmpc_python {
namespace {

struct RunRequest {
  std::string path;
  std::vector<std::string> sets;
  issmpc::RunOptions options;
};

/// The child's work: the run or the sweep, its outcome as one JSON object.
nlohmann::json RunInChild(const issmpc::Scenario& sc, const RunRequest& req) {
  if (sc.has_sweep()) {
    issmpc::SweepOptions so;
    so.results_root = req.options.results_root;
    so.sweep_id = req.options.run_id;
    so.jobs = req.options.jobs;
    so.quiet = req.options.quiet;
    so.command = req.options.command;
    const issmpc::SweepOutcome o = issmpc::RunSweep(sc, Registry(), so);
    const bool ok = !(o.cases_run > 0 && o.cases_failed == o.cases_run);
    return {{"kind", "sweep"},
            {"ok", ok},
            {"dir", o.sweep_dir},
            {"message", o.message},
            {"cases_total", o.cases_total},
            {"cases_run", o.cases_run},
            {"cases_failed", o.cases_failed}};
  }
  const issmpc::RunOutcome o = issmpc::RunScenario(sc, Registry(), req.options);
  return {
      {"kind", "run"}, {"ok", o.status == issmpc::RunStatus::kSucceeded}, {"dir", o.run_dir}, {"message", o.message}};
}

[[noreturn]] void ChildMain(const issmpc::Scenario& sc, const RunRequest& req, int fd, pid_t parent) {
  signal(SIGINT, SIG_DFL);  // Python's handler only sets a flag nobody reads here
  signal(SIGTERM, SIG_DFL);
  // The run dies with its Python process (a killed kernel, a ctest timeout), as sweep cases die with
  // their sweep; and if the parent is already gone, it does not start.
  prctl(PR_SET_PDEATHSIG, SIGTERM);
  if (getppid() != parent) _exit(1);
  nlohmann::json out;
  try {
    out = RunInChild(sc, req);
  } catch (const issmpc::InputError& e) {
    out = {{"kind", "error"}, {"ok", false}, {"input_error", true}, {"dir", ""}, {"message", e.what()}};
  } catch (const std::exception& e) {
    out = {{"kind", "error"}, {"ok", false}, {"input_error", false}, {"dir", ""}, {"message", e.what()}};
  }
  std::cout.flush();
  std::cerr.flush();
  const std::string text = out.dump();
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = write(fd, text.data() + done, text.size() - done);
    if (n <= 0 && errno != EINTR) break;
    if (n > 0) done += static_cast<std::size_t>(n);
  }
  _exit(0);
}

/// Waits for the child, checking for Ctrl-C every 100 ms; returns what it wrote.
std::string WaitForChild(pid_t pid, int fd) {
  std::string text;
  char buf[4096];
  while (true) {
    int ready = 0;
    {
      py::gil_scoped_release release;
      pollfd p{fd, POLLIN, 0};
      ready = poll(&p, 1, 100);
    }
    if (ready > 0) {
      const ssize_t n = read(fd, buf, sizeof(buf));
      if (n > 0) {
        text.append(buf, static_cast<std::size_t>(n));
        continue;
      }
      if (n == 0) break;  // EOF: the child is done
      if (errno != EINTR) break;
    }
    if (PyErr_CheckSignals() != 0) {  // Ctrl-C (or another signal handler raised)
      kill(pid, SIGTERM);
      int st = 0;
      while (waitpid(pid, &st, 0) < 0 && errno == EINTR) {
      }
      close(fd);
      throw py::error_already_set();
    }
  }
  close(fd);
  int st = 0;
  while (waitpid(pid, &st, 0) < 0 && errno == EINTR) {
  }
  if (text.empty()) {
    const std::string how = WIFSIGNALED(st) ? "killed by signal " + std::to_string(WTERMSIG(st))
                                            : "exit status " + std::to_string(WEXITSTATUS(st));
    throw std::runtime_error("the run's process ended without an outcome (" + how + ")");
  }
  return text;
}

py::dict RunScenarioForked(const RunRequest& req) {
  // Everything that can be checked is checked here, in this process: bad input raises InputError
  // before anything is forked or written.
  const issmpc::Scenario sc = issmpc::LoadScenario(req.path, req.sets, Registry());
  if (sc.has_sweep()) {
    issmpc::ValidateSweep(sc, issmpc::ExpandSweep(sc), Registry());
  } else {
    issmpc::ValidateScenarioForRun(sc, Registry());
  }
  int fds[2];
  if (pipe(fds) != 0) throw std::runtime_error(std::string("pipe: ") + std::strerror(errno));
  std::cout.flush();
  std::cerr.flush();
  const pid_t parent = getpid();
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error(std::string("fork: ") + std::strerror(errno));
  if (pid == 0) {
    close(fds[0]);
    ChildMain(sc, req, fds[1], parent);
  }
  close(fds[1]);
  const nlohmann::json out = nlohmann::json::parse(WaitForChild(pid, fds[0]));
  if (out.value("input_error", false)) throw issmpc::InputError(out["message"].get<std::string>());
  py::dict d;
  for (const auto& [k, v] : out.items()) {
    if (v.is_boolean())
      d[py::str(k)] = v.get<bool>();
    else if (v.is_number_integer())
      d[py::str(k)] = v.get<long long>();
    else
      d[py::str(k)] = v.get<std::string>();
  }
  return d;
}

}  // namespace

void BindRun(py::module_& m) {
  m.def(
      "run_scenario",
      [](const std::string& path, const std::vector<std::string>& sets, const std::string& results_root,
         const std::string& run_id, int jobs, bool quiet) {
        RunRequest req;
        req.path = path;
        req.sets = sets;
        req.options.results_root = results_root;
        req.options.run_id = run_id;
        req.options.jobs = jobs;
        req.options.quiet = quiet;
        req.options.command = "python: issmpc.run('" + path + "')";
        return RunScenarioForked(req);
      },
      py::arg("path"), py::arg("sets") = std::vector<std::string>{}, py::arg("results_root") = "results",
      py::arg("run_id") = "", py::arg("jobs") = 0, py::arg("quiet") = false,
      "Runs a scenario (or its sweep) as `issmpc run` would, with --set overrides 'key.path=value'; a dict kind, ok, "
      "dir, message (and case counts for a sweep). InputError before anything runs for bad input.");
}

}  // namespace issmpc_python

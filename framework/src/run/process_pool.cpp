#include "process_pool.h"

#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <map>
#include <stdexcept>
#include <utility>

namespace issmpc::internal {
namespace {

[[noreturn]] void Fail(const char* what) {
  throw std::runtime_error(std::string("sweep: ") + what + " failed: " + std::strerror(errno));
}

/// The child's side: run, report on the pipe, _exit (no destructors, no atexit of the parent's state).
[[noreturn]] void RunChild(int write_fd, pid_t parent_pid, const std::function<void()>& in_child,
                           const std::function<std::string(std::size_t)>& work, std::size_t task) {
  // A child outlives no parent: when the parent dies (SIGKILL too), so does the child.
  ::prctl(PR_SET_PDEATHSIG, SIGKILL);
  if (::getppid() != parent_pid) ::_exit(1);
  in_child();
  std::string report = work(task);
  if (report.size() > 16000) report.resize(16000);  // well below a pipe's buffer
  const char* p = report.data();
  std::size_t left = report.size();
  while (left > 0) {
    const ssize_t w = ::write(write_fd, p, left);
    if (w <= 0) break;
    p += w;
    left -= static_cast<std::size_t>(w);
  }
  ::close(write_fd);
  std::fflush(nullptr);
  ::_exit(0);
}

std::string ReadAll(int fd) {
  std::string out;
  char buf[4096];
  for (ssize_t n; (n = ::read(fd, buf, sizeof(buf))) > 0;) out.append(buf, static_cast<std::size_t>(n));
  ::close(fd);
  return out;
}

}  // namespace

void RunInChildProcesses(const std::vector<std::size_t>& tasks, int jobs, const std::function<void()>& in_child,
                         const std::function<std::string(std::size_t)>& work,
                         const std::function<void(std::size_t, const ChildOutcome&)>& done) {
  std::map<pid_t, std::pair<std::size_t, int>> running;  // pid → (task, read end of its pipe)
  std::size_t next = 0;
  const pid_t parent_pid = ::getpid();
  std::fflush(nullptr);
  while (next < tasks.size() || !running.empty()) {
    while (next < tasks.size() && static_cast<int>(running.size()) < jobs) {
      const std::size_t task = tasks[next++];
      int fds[2];
      if (::pipe(fds) != 0) Fail("pipe");
      const pid_t pid = ::fork();
      if (pid < 0) Fail("fork");
      if (pid == 0) {
        ::close(fds[0]);
        RunChild(fds[1], parent_pid, in_child, work, task);
      }
      ::close(fds[1]);
      running[pid] = {task, fds[0]};
    }
    int wstatus = 0;
    const pid_t pid = ::waitpid(-1, &wstatus, 0);
    if (pid < 0) {
      if (errno == EINTR) continue;
      Fail("waitpid");
    }
    const auto it = running.find(pid);
    if (it == running.end()) continue;  // not one of ours
    const auto [task, fd] = it->second;
    running.erase(it);
    ChildOutcome outcome;
    outcome.report = ReadAll(fd);
    outcome.signaled = WIFSIGNALED(wstatus);
    if (outcome.signaled)
      outcome.signal = WTERMSIG(wstatus);
    else
      outcome.exit_status = WEXITSTATUS(wstatus);
    done(task, outcome);
  }
}

}  // namespace issmpc::internal

#pragma once
// Internal to the framework: the RUNNING marker of a run or sweep folder (runner.cpp, sweep_shards.cpp).
//
// A process that works in a results folder holds a marker file in it for as long as it works:
// <folder>/RUNNING for a run, <sweep>/RUNNING.shard-<I>-of-<N> for a sweep (shard). The marker is a
// small JSON record (pid, host, UTC start time, command line) on which the process holds an
// exclusive flock(2) from before the file appears under its name until the process ends, so a
// reader can tell "a live process works here" from "the process died" without trusting the pid
// (which may be reused): the kernel drops the lock when the process dies, SIGKILL included. The
// marker is unlinked after the folder's final record (summary.json, failure.json, sweep.json or a
// shard record) is in place; a folder with a marker whose lock is free was abandoned.
#include <string>

namespace issmpc::internal {

/// The marker held by this process. Not copyable; the destructor releases the lock and leaves the
/// file (a process that did not reach Remove() did not finish).
class RunMarker {
 public:
  RunMarker() = default;
  RunMarker(const RunMarker&) = delete;
  RunMarker& operator=(const RunMarker&) = delete;
  ~RunMarker();

  /// Writes <folder>/<name> (locked before it appears under its name). Throws std::runtime_error.
  void Create(const std::string& folder, const std::string& name, const std::string& command);
  /// Unlinks the marker, then releases the lock. Call after the folder's final record is written.
  void Remove();
  /// Releases the lock without unlinking (a forked child closes its inherited copy with this).
  void CloseDescriptor();
  const std::string& path() const { return path_; }

 private:
  friend bool CreateMarkedDir(const std::string&, const std::string&, const std::string&, RunMarker*);
  std::string path_;
  int fd_ = -1;
};

/// Creates `final_dir` with a locked marker `marker_name` already inside it: the folder is built under a
/// hidden name next to it (.<name>.starting-<pid>-<n>), the marker written and locked, and the folder
/// renamed to `final_dir` with RENAME_NOREPLACE. So no process ever sees the run folder without its
/// marker. Returns false if `final_dir` exists (nothing is left behind); throws std::runtime_error
/// on other errors.
bool CreateMarkedDir(const std::string& final_dir, const std::string& marker_name, const std::string& command,
                     RunMarker* marker);

/// State of a marker file: held by a live process (kHeld), abandoned (kFree), or not decidable
/// (kUnknown: the file system has no locks and the recorded host is another one).
enum class MarkerLock { kHeld, kFree, kUnknown };
MarkerLock ProbeMarker(const std::string& path);

/// This machine's host name.
std::string HostName();

/// The strftime format of the UTC time that starts a default run or sweep folder name ("20261225T021611Z").
inline constexpr char kFolderTimeFormat[] = "%Y%m%dT%H%M%SZ";
/// The current UTC time in strftime `format` (a result of at most 63 characters; "" if longer).
std::string UtcTime(const char* format);

}  // namespace issmpc::internal

#include "run_marker.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "issmpc/files.h"

namespace issmpc::internal {
namespace fs = std::filesystem;

std::string HostName() {
  char buf[256] = {0};
  if (::gethostname(buf, sizeof(buf) - 1) != 0) return "unknown";
  return buf;
}

std::string UtcTime(const char* format) {
  const std::time_t now = std::time(nullptr);
  char buf[64];
  if (std::strftime(buf, sizeof(buf), format, std::gmtime(&now)) == 0) return "";
  return buf;
}

RunMarker::~RunMarker() { CloseDescriptor(); }

void RunMarker::CloseDescriptor() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

void RunMarker::Create(const std::string& folder, const std::string& name, const std::string& command) {
  CloseDescriptor();
  const std::string final_path = (fs::path(folder) / name).string();
  const std::string tmp = TempPathFor(final_path);
  const int fd = ::open(tmp.c_str(), O_CREAT | O_EXCL | O_WRONLY | O_CLOEXEC, 0644);
  if (fd < 0) throw std::runtime_error("cannot create the marker " + final_path + ": " + std::strerror(errno));
  // Locked before it has its name: a reader never finds the marker unlocked while we live. A file
  // system without locks (ENOLCK, EOPNOTSUPP) leaves readers with the pid and host: its result is
  // not needed.
  ::flock(fd, LOCK_EX | LOCK_NB);
  const nlohmann::json j = {{"format", "issmpc-running"},
                            {"pid", static_cast<long long>(::getpid())},
                            {"host", HostName()},
                            {"start_time_utc", UtcTime("%Y-%m-%dT%H:%M:%SZ")},
                            {"command", command}};
  const std::string text = j.dump(2) + "\n";
  const char* p = text.data();
  std::size_t left = text.size();
  while (left > 0) {
    const ssize_t w = ::write(fd, p, left);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) {
      const std::string reason = std::strerror(errno);
      ::close(fd);
      ::unlink(tmp.c_str());
      throw std::runtime_error("cannot write the marker " + final_path + ": " + reason);
    }
    p += w;
    left -= static_cast<std::size_t>(w);
  }
  if (::rename(tmp.c_str(), final_path.c_str()) != 0) {
    const std::string reason = std::strerror(errno);
    ::close(fd);
    ::unlink(tmp.c_str());
    throw std::runtime_error("cannot create the marker " + final_path + ": " + reason);
  }
  fd_ = fd;
  path_ = final_path;
}

void RunMarker::Remove() {
  if (!path_.empty()) ::unlink(path_.c_str());  // unlinked while still locked, then released
  CloseDescriptor();
  path_.clear();
}

bool CreateMarkedDir(const std::string& final_dir, const std::string& marker_name, const std::string& command,
                     RunMarker* marker) {
  static std::atomic<unsigned> counter{0};
  const fs::path target(final_dir);
  const std::string tmp = (target.parent_path() / ("." + target.filename().string() + ".starting-" +
                                                   std::to_string(::getpid()) + "-" + std::to_string(counter++)))
                              .string();
  if (::mkdir(tmp.c_str(), 0755) != 0) {
    throw std::runtime_error("cannot create run folder " + final_dir + ": cannot create " + tmp + ": " +
                             std::strerror(errno));
  }
  auto discard = [&] {
    marker->Remove();
    ::rmdir(tmp.c_str());
  };
  try {
    marker->Create(tmp, marker_name, command);
  } catch (...) {
    ::rmdir(tmp.c_str());
    throw;
  }
  if (::renameat2(AT_FDCWD, tmp.c_str(), AT_FDCWD, final_dir.c_str(), RENAME_NOREPLACE) == 0) {
    marker->path_ = (target / marker_name).string();
    return true;
  }
  const int err = errno;
  if (err == EEXIST) {
    discard();
    return false;
  }
  if (err != EINVAL && err != ENOSYS && err != EOPNOTSUPP) {
    discard();
    throw std::runtime_error("cannot create run folder " + final_dir + ": " + std::strerror(err));
  }
  // No RENAME_NOREPLACE on this file system: reserve the name with mkdir, then rename the prepared
  // folder over the empty one (a reader may see it empty for that instant).
  if (::mkdir(final_dir.c_str(), 0755) != 0) {
    const int e = errno;
    discard();
    if (e == EEXIST) return false;
    throw std::runtime_error("cannot create run folder " + final_dir + ": " + std::strerror(e));
  }
  if (::rename(tmp.c_str(), final_dir.c_str()) != 0) {
    const int e = errno;
    discard();
    ::rmdir(final_dir.c_str());
    throw std::runtime_error("cannot create run folder " + final_dir + ": " + std::strerror(e));
  }
  marker->path_ = (target / marker_name).string();
  return true;
}

MarkerLock ProbeMarker(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return MarkerLock::kFree;  // gone: its process finished (or it was cleaned) meanwhile
  if (::flock(fd, LOCK_SH | LOCK_NB) == 0) {
    ::flock(fd, LOCK_UN);
    ::close(fd);
    return MarkerLock::kFree;
  }
  const int err = errno;
  ::close(fd);
  if (err == EWOULDBLOCK) return MarkerLock::kHeld;
  // No locks here: fall back on the recorded pid, which only means something on the same host.
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(ReadFile(path));
  } catch (...) {
    return MarkerLock::kUnknown;
  }
  if (j.value("host", std::string()) != HostName()) return MarkerLock::kUnknown;
  const long long pid = j.value("pid", 0LL);
  if (pid <= 0) return MarkerLock::kUnknown;
  return ::kill(static_cast<pid_t>(pid), 0) == 0 || errno == EPERM ? MarkerLock::kHeld : MarkerLock::kFree;
}

}  // namespace issmpc::internal

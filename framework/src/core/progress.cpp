// Progress lines on the terminal (progress.h).
#include "issmpc/progress.h"

#include <unistd.h>

#include <cstdio>

namespace issmpc {

bool ProgressLineWanted(bool requested) { return requested && ::isatty(2); }

void WriteProgressLine(const std::string& label, const std::string& text) {
  std::fprintf(stderr, "\r[%s] %s", label.c_str(), text.c_str());
  std::fflush(stderr);
}

void ClearProgressLine() {
  std::fprintf(stderr, "\r\033[K");
  std::fflush(stderr);
}

Progress::Progress(std::string label, int total, bool enabled)
    : label_(std::move(label)),
      total_(total),
      enabled_(ProgressLineWanted(enabled)),
      start_(std::chrono::steady_clock::now()) {}

Progress::~Progress() { Finish(); }

void Progress::Tick(int done, const std::string& detail) {
  if (!enabled_) return;
  std::lock_guard<std::mutex> lock(mu_);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  char seconds[32];
  std::snprintf(seconds, sizeof seconds, "  %.1f s", s);
  WriteProgressLine(label_, std::to_string(done) + "/" + std::to_string(total_) + detail + seconds);
}

void Progress::Finish() {
  std::lock_guard<std::mutex> lock(mu_);
  if (!enabled_ || finished_) return;
  finished_ = true;
  ClearProgressLine();
}

}  // namespace issmpc

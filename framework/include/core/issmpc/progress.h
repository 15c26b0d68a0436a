#pragma once
// Progress of long work on the terminal: one line on stderr, rewritten in place ("\r[label] …") and
// cleared at the end, only when asked for and stderr is a TTY (quiet in CI, in pipes and in tests).
#include <chrono>
#include <mutex>
#include <string>

namespace issmpc {

/// True when a progress line was asked for (`requested`) and stderr is a terminal.
bool ProgressLineWanted(bool requested);
/// Rewrites the progress line as "[label] text" (the caller checked ProgressLineWanted).
void WriteProgressLine(const std::string& label, const std::string& text);
/// Clears the progress line (the caller checked ProgressLineWanted).
void ClearProgressLine();

/// A counted progress line: "[label] done/total<detail>  12.3 s", seconds since construction.
/// Tick is thread-safe; the line is cleared by Finish() or at destruction.
class Progress {
 public:
  Progress(std::string label, int total, bool enabled);
  ~Progress();
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;
  void Tick(int done, const std::string& detail = "");
  void Finish();

 private:
  std::string label_;
  int total_;
  bool enabled_;
  bool finished_ = false;
  std::mutex mu_;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace issmpc

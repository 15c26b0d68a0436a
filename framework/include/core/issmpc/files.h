#pragma once
// Atomic file output: every result file is written to a temporary name in the same folder and renamed
// into place, so a killed run never leaves a half-written file under its final name.
#include <string>

namespace issmpc {

/// A temporary path next to `final_path` ("<dir>/.<name>.tmp-<pid>-<n>").
std::string TempPathFor(const std::string& final_path);
/// Flushes `temp_path` to disk and renames it to `final_path` (throws std::runtime_error on failure).
void CommitTempFile(const std::string& temp_path, const std::string& final_path);
/// Writes `content` to `final_path` atomically.
void WriteFileAtomic(const std::string& final_path, const std::string& content);
/// Reads a whole file; throws InputError "cannot read <path>: <reason>" when it cannot.
std::string ReadFile(const std::string& path);
/// Creates a folder and its parents (no error if it exists).
void MakeDirectories(const std::string& path);
/// `text` made safe for a terminal: valid UTF-8 sequences and printable ASCII are kept, every other
/// byte (control characters, invalid UTF-8 from a binary or mis-encoded file) becomes '?'. Messages
/// that quote a file's content pass through it.
std::string PrintableText(const std::string& text);

}  // namespace issmpc

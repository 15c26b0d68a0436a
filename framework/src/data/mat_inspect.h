#pragma once
// Internal to the data layer: the structural check of a MATLAB .mat file that runs before MATIO reads
// it (matio_file.cpp opens no file it has not passed). MATIO trusts the sizes written in the file: a
// corrupt one makes it read past the end or allocate gigabytes (a fuzzing finding), so nothing may
// reach MATIO before this check.
#include <cstddef>
#include <string>

namespace issmpc::internal {

/// The two container formats of a .mat file: v5 (MATLAB's `-v7` too: a header and data elements, some
/// zlib-compressed) and v7.3 (HDF5 after a 512-byte user block).
enum class MatKind { kV5, kV73 };

/// What InspectMatFile found.
struct MatLayout {
  MatKind kind = MatKind::kV5;
  /// v5: the number of top-level data elements (one per variable); v7.3: 0 (HDF5 checks its own file).
  std::size_t num_elements = 0;
};

/// Checks `path` before MATIO sees it. Throws InputError "cannot read <path>: no such file" (also "it
/// is a folder, not a file", "permission denied or unreadable"), and "<path>: not a MATLAB .mat file or
/// corrupt (<what>)" unless the file has a MAT v5/v7.3 header and, for v5, every top-level element fits
/// in the file, the sub-elements of every variable fit in it, and every compressed element inflates
/// intact to the end of its stream (at most 256 MiB).
MatLayout InspectMatFile(const std::string& path);

/// The one wording of a refused .mat file: throws InputError "<path>: not a MATLAB .mat file or corrupt
/// (<detail>)".
[[noreturn]] void ThrowNotMatFile(const std::string& path, const std::string& detail);

}  // namespace issmpc::internal

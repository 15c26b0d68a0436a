#pragma once
// Internal to the framework library: the structural check of a .mat file that LoadDataset runs before
// MATIO reads it (dataset_io.cpp), shared with ReadSignal (signal_io.cpp).
#include <string>

namespace issmpc::internal {

/// Throws InputError ("<path>: not a MATLAB .mat file or corrupt (...)") unless the file has a MAT
/// v5/v7.3 header and, for v5, every top-level element fits in the file and every compressed element
/// inflates intact to the end of its stream. MATIO trusts the sizes written in the file: a corrupt one
/// makes it read past the end or allocate gigabytes (a fuzzing finding), so nothing may reach MATIO
/// before this check.
void CheckMatFileStructure(const std::string& path);

}  // namespace issmpc::internal

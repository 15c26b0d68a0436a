#pragma once
// Reading and writing plain signals (one column per channel): a column of a CSV file or a variable
// of a MATLAB .mat file. Used by `issmpc simulate` and by anything that replays a recorded input.
#include <string>
#include <vector>

#include <Eigen/Core>

namespace issmpc {

/// A T × 1 signal: from a .mat file the variable `name` (a vector; default: the only/first
/// variable), from a .csv file the column `name` (default: the first column). Throws InputError naming
/// the file and variable/column when the file is missing or corrupt, the variable is absent (listing
/// the ones present), not a real vector, empty, or holds NaN/Inf.
Eigen::VectorXd ReadSignal(const std::string& path, const std::string& name = "");

/// Writes a CSV with a header and one column per name, full precision, atomically.
void WriteCsv(const std::string& path, const std::vector<std::string>& columns, const Eigen::MatrixXd& data);

}  // namespace issmpc

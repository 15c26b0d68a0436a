#pragma once
// Internal to the stages layer (the run layer above sees it too; never installed): the file
// closed_loop/<observer>+<solver>.csv of a run, one row per sample of a pair's closed loop. The
// control stage writes it and a sweep's merge reads its solve times back; its columns are named here
// only. docs/scenario-format.md describes each column.
#include <string>
#include <vector>

#include <Eigen/Core>

#include "issmpc/closed_loop.h"

namespace issmpc::internal {

/// The columns of a closed-loop CSV, in file order, each `<y>` column once per output and each `<u>`
/// column once per input (in the plant's order): time_s, setpoint_<y>…, <u>…, <y>…, <y>_measured…,
/// <y>_hat…, solve_time_s, observer_time_s, iterations, solve_status, fallback, observer_failed,
/// plant_failed; then each disturbed parameter; then, with offset-free MPC, d_hat_<y>… and
/// target_clamped.
struct ClosedLoopCsvLayout {
  std::vector<std::string> input_names = {"u"};   ///< <u>: the plant's inputs
  std::vector<std::string> output_names = {"y"};  ///< <y>: the plant's outputs
  std::vector<std::string> parameter_names;       ///< the disturbed plant parameters, in the trace's order
  bool offset_free = false;                       ///< the two offset-free columns at the end
  /// The header, in file order.
  std::vector<std::string> Columns() const;
};

/// The run-folder-relative name of a pair's CSV: "closed_loop/<observer>+<solver>.csv" (the instance names).
std::string ClosedLoopCsvName(const std::string& observer, const std::string& solver);

/// Writes the completed samples of `trace` to `path` (atomically, full precision) in the layout of
/// `input_names`, `output_names` (one per column of the trace's u and y), the trace's parameter names
/// and `offset_free`.
void WriteClosedLoopCsv(const std::string& path, const ClosedLoopTrace& trace,
                        const std::vector<std::string>& input_names, const std::vector<std::string>& output_names,
                        bool offset_free);

/// A closed-loop CSV read back: the layout its header spells and one row per sample.
struct ClosedLoopCsv {
  std::string path;  ///< the file it was read from (for messages)
  ClosedLoopCsvLayout layout;
  Eigen::MatrixXd data;  ///< samples × layout.Columns().size(), as written (NaN where NaN was written)
  /// The column `name`; InputError naming the file's columns when it has none of that name.
  Eigen::VectorXd Column(const std::string& name) const;
};

/// Reads a file that WriteClosedLoopCsv wrote. InputError naming the file when it cannot be read, when
/// its header is not a closed-loop layout (a missing, extra, repeated or misplaced column: the message
/// says which and lists the columns allowed), when a row has another number of fields than the
/// header, or when a field is not a number ("nan" and "inf" are numbers).
ClosedLoopCsv ReadClosedLoopCsv(const std::string& path);

}  // namespace issmpc::internal

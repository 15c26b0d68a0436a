#pragma once
// The report of a results folder: one self-contained report.html that shows a run or a sweep at a
// glance (docs/scenario-format.md#the-report). A run's report holds its summary as tables (the
// side-by-side pair table, FIT, the certificate, ρ_w, the data set), every figure of figures/ as
// inline SVG, the scenario as run and the plugins that ran; a sweep's its aggregate tables (sortable
// by any column, in the page's own script), its figures and a table of the cases with a link to each
// case's own report (written too when missing). No file outside the page is needed to view it: no
// network, no style sheet, no script, no image files.
#include <string>

namespace issmpc {

struct ReportResult {
  std::string path;   ///< the report.html written
  std::string notes;  ///< what was left out and why (e.g. figures without gnuplot); empty: nothing
};

/// Writes `folder`/report.html (atomically) for a complete run folder (summary.json) or a sweep folder
/// (sweep.json, with each case's report). A figure whose SVG is missing is drawn from its gnuplot
/// script into figures/<name>.svg first. Throws InputError naming the folder when it is neither a
/// complete run nor a merged sweep (a failed or running run, a file, a folder of something else).
ReportResult WriteReport(const std::string& folder);

}  // namespace issmpc

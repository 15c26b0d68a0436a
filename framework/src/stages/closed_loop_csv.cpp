#include "closed_loop_csv.h"

#include <cmath>
#include <cstdlib>
#include <set>
#include <sstream>

#include "issmpc/error.h"
#include "issmpc/files.h"
#include "issmpc/signal_io.h"
#include "issmpc/text.h"

namespace issmpc::internal {
namespace {

/// time_s … plant_failed: the paper's series and the per-sample flags, in every file.
constexpr Eigen::Index kFixedColumns = 12;
const char* const kSetpointPrefix = "setpoint_";
const char* const kDisturbancePrefix = "d_hat_";
const char* const kTargetClamped = "target_clamped";

std::vector<std::string> SplitFields(const std::string& line) {
  std::vector<std::string> fields;
  std::stringstream in(line);
  for (std::string f; std::getline(in, f, ',');) fields.push_back(f);
  if (!line.empty() && line.back() == ',') fields.emplace_back();  // a trailing empty field counts
  return fields;
}

/// What a header that is not a closed-loop layout gets wrong: the first column that differs.
std::string HeaderProblem(const std::vector<std::string>& expected, const std::vector<std::string>& header) {
  for (std::size_t i = 0; i < expected.size(); ++i) {
    if (i >= header.size())
      return "column '" + expected[i] + "' is missing (the header ends after " + std::to_string(header.size()) +
             " columns)";
    if (header[i] != expected[i]) {
      return "column " + std::to_string(i + 1) + " is '" + header[i] + "' where '" + expected[i] + "' belongs";
    }
  }
  return "it has " + std::to_string(header.size() - expected.size()) + " column(s) too many";
}

/// The layout a header spells (the names of <u>, <y> and the parameters are read from it), checked:
/// InputError when it is none.
ClosedLoopCsvLayout LayoutOfHeader(const std::vector<std::string>& header, const std::string& path) {
  ClosedLoopCsvLayout layout;
  const std::string setpoint = kSetpointPrefix;
  if (header.size() >= 3 && header[1].rfind(setpoint, 0) == 0) {
    layout.output_name = header[1].substr(setpoint.size());
    layout.input_name = header[2];
  }
  std::size_t end = header.size();
  if (end >= static_cast<std::size_t>(kFixedColumns) + 2 &&
      header[end - 2] == kDisturbancePrefix + layout.output_name && header[end - 1] == kTargetClamped) {
    layout.offset_free = true;
    end -= 2;
  }
  for (auto i = static_cast<std::size_t>(kFixedColumns); i < end; ++i) layout.parameter_names.push_back(header[i]);
  const std::vector<std::string> expected = layout.Columns();
  if (expected != header) {
    ClosedLoopCsvLayout named;
    named.input_name = "<u>";
    named.output_name = "<y>";
    throw InputError(path + ": not a closed-loop CSV: " + HeaderProblem(expected, header) + " (allowed: " +
                     Join(named.Columns()) + ", then one column per disturbed parameter, then with offset-free MPC " +
                     kDisturbancePrefix + "<y>, " + kTargetClamped + ")");
  }
  std::set<std::string> seen;
  for (const std::string& c : header) {
    if (!seen.insert(c).second) {
      throw InputError(path + ": not a closed-loop CSV: column '" + c +
                       "' appears twice (a disturbed parameter's column may not repeat another column)");
    }
  }
  return layout;
}

double ParseField(const std::string& field, const std::string& path, int line_no, const std::string& column) {
  char* end = nullptr;
  const double v = std::strtod(field.c_str(), &end);
  if (field.empty() || *end != '\0') {
    throw InputError(path + ":" + std::to_string(line_no) + ": column '" + column + "': '" + field +
                     "' is not a number");
  }
  return v;
}

}  // namespace

std::vector<std::string> ClosedLoopCsvLayout::Columns() const {
  const std::string& y = output_name;
  std::vector<std::string> columns = {"time_s",        kSetpointPrefix + y, input_name,        y,
                                      y + "_measured", y + "_hat",          "solve_time_s",    "iterations",
                                      "solve_status",  "fallback",          "observer_failed", "plant_failed"};
  columns.insert(columns.end(), parameter_names.begin(), parameter_names.end());
  if (offset_free) {
    columns.push_back(kDisturbancePrefix + y);
    columns.emplace_back(kTargetClamped);
  }
  return columns;
}

std::string ClosedLoopCsvName(const std::string& observer, const std::string& solver) {
  return "closed_loop/" + observer + "+" + solver + ".csv";
}

/// plant_failed = 1 marks the sample during which the plant failed: the last row of an incomplete
/// series. The values go in the order of ClosedLoopCsvLayout::Columns.
void WriteClosedLoopCsv(const std::string& path, const ClosedLoopTrace& tr, const std::string& input_name,
                        const std::string& output_name, bool offset_free) {
  const int n = tr.samples_completed;
  const auto n_par = static_cast<Eigen::Index>(tr.parameter_names.size());
  Eigen::MatrixXd data(n, kFixedColumns + n_par + (offset_free ? 2 : 0));
  for (int k = 0; k < n; ++k) {
    data.row(k).head(kFixedColumns) << tr.time_s[k], tr.setpoint(k, 0), tr.u(k, 0), tr.y(k, 0), tr.y_measured(k, 0),
        tr.y_hat(k, 0), tr.solve_time_s[k], tr.iterations[k],
        std::isnan(tr.solve_time_s[k]) ? -1.0 : static_cast<double>(tr.status[k]), static_cast<double>(tr.fallback[k]),
        static_cast<double>(tr.observer_failed[k]), (!tr.complete() && k == n - 1) ? 1.0 : 0.0;
    if (n_par > 0) data.row(k).segment(kFixedColumns, n_par) = tr.parameters.row(k);
    if (offset_free) {
      data(k, kFixedColumns + n_par) = tr.disturbance_estimate(k, 0);
      data(k, kFixedColumns + 1 + n_par) = tr.target_clamped[k];
    }
  }
  ClosedLoopCsvLayout layout;
  layout.input_name = input_name;
  layout.output_name = output_name;
  layout.parameter_names = tr.parameter_names;
  layout.offset_free = offset_free;
  WriteCsv(path, layout.Columns(), data);
}

Eigen::VectorXd ClosedLoopCsv::Column(const std::string& name) const {
  const std::vector<std::string> columns = layout.Columns();
  for (std::size_t i = 0; i < columns.size(); ++i) {
    if (columns[i] == name) return data.col(static_cast<Eigen::Index>(i));
  }
  throw InputError(path + ": no column '" + name + "' (columns: " + Join(columns) + ")");
}

ClosedLoopCsv ReadClosedLoopCsv(const std::string& path) {
  std::istringstream in(ReadFile(path));
  std::string line;
  if (!std::getline(in, line)) throw InputError(path + ": empty file (a closed-loop CSV starts with its header)");
  ClosedLoopCsv out;
  out.path = path;
  out.layout = LayoutOfHeader(SplitFields(line), path);
  const std::vector<std::string> columns = out.layout.Columns();
  std::vector<std::vector<double>> rows;
  for (int line_no = 2; std::getline(in, line); ++line_no) {
    const std::vector<std::string> fields = SplitFields(line);
    if (fields.size() != columns.size()) {
      throw InputError(path + ":" + std::to_string(line_no) + ": " + std::to_string(fields.size()) +
                       " fields, the header has " + std::to_string(columns.size()) + " columns");
    }
    rows.emplace_back();
    for (std::size_t c = 0; c < fields.size(); ++c)
      rows.back().push_back(ParseField(fields[c], path, line_no, columns[c]));
  }
  out.data.resize(static_cast<Eigen::Index>(rows.size()), static_cast<Eigen::Index>(columns.size()));
  for (std::size_t r = 0; r < rows.size(); ++r) {
    for (std::size_t c = 0; c < columns.size(); ++c) {
      out.data(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(c)) = rows[r][c];
    }
  }
  return out;
}

}  // namespace issmpc::internal

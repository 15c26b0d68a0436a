#include "closed_loop_csv.h"

#include <cmath>
#include <cstdlib>
#include <limits>
#include <set>
#include <sstream>
#include <stdexcept>

#include "issmpc/error.h"
#include "issmpc/files.h"
#include "issmpc/signal_io.h"
#include "issmpc/text.h"

namespace issmpc::internal {
namespace {

/// The per-sample flags after the signals: solve_time_s … plant_failed, in every file.
constexpr Eigen::Index kFlagColumns = 7;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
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

/// The names of a header's leading setpoint_<y> columns (from column 1 on).
std::vector<std::string> OutputNamesOfHeader(const std::vector<std::string>& header) {
  std::vector<std::string> names;
  const std::string setpoint = kSetpointPrefix;
  for (std::size_t i = 1; i < header.size() && header[i].rfind(setpoint, 0) == 0; ++i)
    names.push_back(header[i].substr(setpoint.size()));
  return names;
}

/// The layout a header spells (the names of <u>, <y> and the parameters are read from it), checked:
/// InputError when it is none.
ClosedLoopCsvLayout LayoutOfHeader(const std::vector<std::string>& header, const std::string& path) {
  ClosedLoopCsvLayout layout;
  const std::vector<std::string> outputs = OutputNamesOfHeader(header);
  if (!outputs.empty()) {
    layout.output_names = outputs;
    // The inputs: the columns after the set-points up to the first output's (when that is missing,
    // as many as outputs, so that the message names the first column out of place).
    const std::size_t first = 1 + outputs.size();
    std::size_t n_in = outputs.size();
    for (std::size_t i = first; i < header.size(); ++i) {
      if (header[i] == outputs[0]) {
        n_in = i - first;
        break;
      }
    }
    layout.input_names.clear();
    for (std::size_t i = first; i < first + n_in && i < header.size(); ++i) layout.input_names.push_back(header[i]);
  }
  const std::size_t ny = layout.output_names.size(), nu = layout.input_names.size();
  const std::size_t fixed = 1 + 4 * ny + nu + kFlagColumns;
  std::size_t end = header.size();
  bool offset_free = end >= fixed + ny + 1 && header[end - 1] == kTargetClamped;
  for (std::size_t j = 0; offset_free && j < ny; ++j)
    offset_free = header[end - 1 - ny + j] == kDisturbancePrefix + layout.output_names[j];
  if (offset_free) {
    layout.offset_free = true;
    end -= ny + 1;
  }
  for (std::size_t i = fixed; i < end; ++i) layout.parameter_names.push_back(header[i]);
  const std::vector<std::string> expected = layout.Columns();
  if (expected != header) {
    ClosedLoopCsvLayout named;
    named.input_names = {"<u>"};
    named.output_names = {"<y>"};
    throw InputError(path + ": not a closed-loop CSV: " + HeaderProblem(expected, header) + " (allowed: " +
                     Join(named.Columns()) + ", each <y> column once per output and each <u> once per input, " +
                     "then one column per disturbed parameter, then with offset-free MPC " + kDisturbancePrefix +
                     "<y> per output, " + kTargetClamped + ")");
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
  std::vector<std::string> columns = {"time_s"};
  for (const std::string& y : output_names) columns.push_back(kSetpointPrefix + y);
  columns.insert(columns.end(), input_names.begin(), input_names.end());
  columns.insert(columns.end(), output_names.begin(), output_names.end());
  for (const std::string& y : output_names) columns.push_back(y + "_measured");
  for (const std::string& y : output_names) columns.push_back(y + "_hat");
  for (const char* c :
       {"solve_time_s", "observer_time_s", "iterations", "solve_status", "fallback", "observer_failed", "plant_failed"})
    columns.emplace_back(c);
  columns.insert(columns.end(), parameter_names.begin(), parameter_names.end());
  if (offset_free) {
    for (const std::string& y : output_names) columns.push_back(kDisturbancePrefix + y);
    columns.emplace_back(kTargetClamped);
  }
  return columns;
}

std::string ClosedLoopCsvName(const std::string& observer, const std::string& solver) {
  return "closed_loop/" + observer + "+" + solver + ".csv";
}

/// plant_failed = 1 marks the sample during which the plant failed: the last row of an incomplete
/// series. The values go in the order of ClosedLoopCsvLayout::Columns.
void WriteClosedLoopCsv(const std::string& path, const ClosedLoopTrace& tr, const std::vector<std::string>& input_names,
                        const std::vector<std::string>& output_names, bool offset_free) {
  const int n = tr.samples_completed;
  const Eigen::Index nu = tr.u.cols(), ny = tr.y.cols();
  if (static_cast<Eigen::Index>(input_names.size()) != nu || static_cast<Eigen::Index>(output_names.size()) != ny) {
    throw std::invalid_argument("WriteClosedLoopCsv: " + std::to_string(input_names.size()) + " input and " +
                                std::to_string(output_names.size()) + " output name(s) for a trace of " +
                                std::to_string(nu) + " input(s) and " + std::to_string(ny) + " output(s)");
  }
  const auto n_par = static_cast<Eigen::Index>(tr.parameter_names.size());
  const Eigen::Index signals = 1 + 4 * ny + nu;
  Eigen::MatrixXd data(n, signals + kFlagColumns + n_par + (offset_free ? ny + 1 : 0));
  for (int k = 0; k < n; ++k) {
    data(k, 0) = tr.time_s[k];
    data.row(k).segment(1, ny) = tr.setpoint.row(k);
    data.row(k).segment(1 + ny, nu) = tr.u.row(k);
    data.row(k).segment(1 + ny + nu, ny) = tr.y.row(k);
    data.row(k).segment(1 + 2 * ny + nu, ny) = tr.y_measured.row(k);
    data.row(k).segment(1 + 3 * ny + nu, ny) = tr.y_hat.row(k);
    const double observer_time = k < tr.observer_time_s.size() ? tr.observer_time_s[k] : kNaN;
    data.row(k).segment(signals, kFlagColumns) << tr.solve_time_s[k], observer_time, tr.iterations[k],
        std::isnan(tr.solve_time_s[k]) ? -1.0 : static_cast<double>(tr.status[k]), static_cast<double>(tr.fallback[k]),
        static_cast<double>(tr.observer_failed[k]), (!tr.complete() && k == n - 1) ? 1.0 : 0.0;
    if (n_par > 0) data.row(k).segment(signals + kFlagColumns, n_par) = tr.parameters.row(k);
    if (offset_free) {
      data.row(k).segment(signals + kFlagColumns + n_par, ny) = tr.disturbance_estimate.row(k);
      data(k, signals + kFlagColumns + n_par + ny) = tr.target_clamped[k];
    }
  }
  ClosedLoopCsvLayout layout;
  layout.input_names = input_names;
  layout.output_names = output_names;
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

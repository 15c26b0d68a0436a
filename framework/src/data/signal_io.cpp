#include "issmpc/signal_io.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <sstream>

#include "issmpc/error.h"
#include "issmpc/files.h"
#include "issmpc/text.h"
#include "matio_file.h"

namespace issmpc {
namespace {

void CheckFinite(const Eigen::VectorXd& v, const std::string& path, const std::string& what) {
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    if (!std::isfinite(v[i])) {
      throw InputError(path + ": " + what + " has a non-finite value (" + std::to_string(v[i]) + ") at sample " +
                       std::to_string(i));
    }
  }
}

Eigen::VectorXd ReadMat(const std::string& path, const std::string& name) {
  internal::MatioReader file(path);
  const std::vector<std::string>& names = file.names();
  std::string var = name;
  if (var.empty()) {
    if (names.empty()) throw InputError(path + ": holds no variables");
    var = names.front();
  }
  if (!file.Has(var)) {
    const std::string list = Join(names, ", ");
    throw InputError(path + ": variable '" + var + "' not found (variables: " + (list.empty() ? "none" : list) + ")");
  }
  const internal::MatVariable v = file.Read(var);
  const std::size_t d0 = v.dims.size() >= 1 ? v.dims[0] : 0, d1 = v.dims.size() >= 2 ? v.dims[1] : 0;
  if (!v.is_double || v.dims.size() != 2 || v.is_complex || !v.has_data || (d0 != 1 && d1 != 1)) {
    throw InputError(path + ": variable '" + var + "' must be a real double vector, got a " + std::to_string(d0) + "×" +
                     std::to_string(d1) + " array of another kind");
  }
  if (v.values.size() != d0 * d1) file.ThrowCorrupt("variable '" + var + "' has no data");
  Eigen::VectorXd out = Eigen::Map<const Eigen::VectorXd>(v.values.data(), static_cast<Eigen::Index>(v.values.size()));
  if (out.size() == 0) throw InputError(path + ": variable '" + var + "' is empty");
  CheckFinite(out, path, "variable '" + var + "'");
  return out;
}

std::vector<std::string> SplitCsv(const std::string& line) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : line) {
    if (c == ',') {
      out.push_back(cur);
      cur.clear();
    } else if (c != '\r')
      cur += c;
  }
  out.push_back(cur);
  for (auto& s : out) {
    const auto b = s.find_first_not_of(" \t\"");
    const auto e = s.find_last_not_of(" \t\"");
    s = b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
  }
  return out;
}

Eigen::VectorXd ReadCsv(const std::string& path, const std::string& name) {
  const std::string text = ReadFile(path);
  std::istringstream in(text);
  std::string line;
  int line_no = 0;
  std::vector<std::string> header;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty() || line[0] == '#') continue;
    header = SplitCsv(line);
    break;
  }
  if (header.empty()) throw InputError(path + ": empty CSV file (it needs a header line and data)");
  int col = 0;
  if (!name.empty()) {
    col = -1;
    for (std::size_t i = 0; i < header.size(); ++i)
      if (header[i] == name) col = static_cast<int>(i);
    if (col < 0) {
      std::string list;
      for (std::size_t i = 0; i < header.size(); ++i) list += (i ? ", " : "") + header[i];
      throw InputError(path + ": column '" + name + "' not found (columns: " + list + ")");
    }
  }
  std::vector<double> values;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty() || line[0] == '#' || line == "\r") continue;
    const auto cells = SplitCsv(line);
    if (cells.size() != header.size()) {
      throw InputError(path + ":" + std::to_string(line_no) + ": " + std::to_string(cells.size()) +
                       " values, the header has " + std::to_string(header.size()));
    }
    const std::string& c = cells[static_cast<std::size_t>(col)];
    char* end = nullptr;
    const double v = std::strtod(c.c_str(), &end);
    if (c.empty() || *end != '\0') {
      throw InputError(path + ":" + std::to_string(line_no) + ": column '" + header[static_cast<std::size_t>(col)] +
                       "': '" + c + "' is not a number");
    }
    if (!std::isfinite(v)) {
      throw InputError(path + ":" + std::to_string(line_no) + ": column '" + header[static_cast<std::size_t>(col)] +
                       "' holds a non-finite value (" + c + ")");
    }
    values.push_back(v);
  }
  if (values.empty())
    throw InputError(path + ": column '" + header[static_cast<std::size_t>(col)] + "' has no data rows");
  return Eigen::Map<const Eigen::VectorXd>(values.data(), static_cast<Eigen::Index>(values.size()));
}

}  // namespace

Eigen::VectorXd ReadSignal(const std::string& path, const std::string& name) {
  const std::string ext = Lower(std::filesystem::path(path).extension().string());
  try {
    if (ext == ".mat") return ReadMat(path, name);
    if (ext == ".csv") return ReadCsv(path, name);
  } catch (const InputError& e) {
    throw InputError(PrintableText(e.what()));  // messages quote the file's cells
  }
  throw InputError(path + ": unknown file type '" + ext + "' (allowed: .mat, .csv)");
}

void WriteCsv(const std::string& path, const std::vector<std::string>& columns, const Eigen::MatrixXd& data) {
  if (static_cast<Eigen::Index>(columns.size()) != data.cols()) {
    throw std::logic_error("WriteCsv: " + std::to_string(columns.size()) + " names for " + std::to_string(data.cols()) +
                           " columns");
  }
  std::string out;
  for (std::size_t i = 0; i < columns.size(); ++i) out += (i ? "," : "") + columns[i];
  out += "\n";
  char buf[40];
  for (Eigen::Index r = 0; r < data.rows(); ++r) {
    for (Eigen::Index c = 0; c < data.cols(); ++c) {
      std::snprintf(buf, sizeof(buf), "%.17g", data(r, c));
      if (c) out += ',';
      out += buf;
    }
    out += '\n';
  }
  WriteFileAtomic(path, out);
}

}  // namespace issmpc

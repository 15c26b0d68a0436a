// The data set as an issmpc CSV long table (the format is described in dataset.h): the writer and the
// reader, which says on which line and in which column a file is wrong.
#include <charconv>
#include <cmath>
#include <iterator>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

#include "dataset_formats.h"
#include "issmpc/error.h"
#include "issmpc/files.h"
#include "issmpc/text.h"

namespace issmpc::internal {
namespace {

void AppendDouble(std::string* out, double v) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof(buf), v);
  out->append(buf, r.ptr);
}

std::string_view Trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

// Locale-independent, whole-field number parsing; accepts "nan", "inf" (reported later as non-finite).
bool ParseDouble(std::string_view s, double* v) {
  s = Trim(s);
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty()) return false;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), *v);
  if (r.ec == std::errc::result_out_of_range) {
    // from_chars leaves *v unchanged on overflow/underflow; treat overflow as ±Inf like strtod would.
    *v = (s.front() == '-') ? -std::numeric_limits<double>::infinity() : std::numeric_limits<double>::infinity();
    return r.ptr == s.data() + s.size();
  }
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

bool ParseIndex(std::string_view s, long* v) {
  s = Trim(s);
  if (s.empty()) return false;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), *v);
  return r.ec == std::errc() && r.ptr == s.data() + s.size() && *v >= 0;
}

std::vector<std::string_view> SplitFields(std::string_view line, char sep) {
  std::vector<std::string_view> out;
  size_t start = 0;
  while (true) {
    const size_t pos = line.find(sep, start);
    if (pos == std::string_view::npos) {
      out.push_back(Trim(line.substr(start)));
      return out;
    }
    out.push_back(Trim(line.substr(start, pos - start)));
    start = pos + 1;
  }
}

std::string NonFiniteName(double v) { return std::isnan(v) ? "NaN" : (v > 0 ? "+Inf" : "-Inf"); }

constexpr const char* kCsvMagic = "# issmpc dataset v1";
constexpr const char* kFixedColumns[] = {"split", "experiment", "k", "t_s"};

bool ValidCsvName(const std::string& name) {
  if (name.empty()) return false;
  for (unsigned char c : name) {
    if (c <= ' ' || c == ',' || c == '=' || c == '#' || c == '"' || c == '\'' || c == 0x7f) return false;
  }
  return true;
}

std::string CommentList(const Eigen::VectorXd& v) {
  std::string s;
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    if (i) s += ',';
    AppendDouble(&s, v(i));
  }
  return s;
}

// The header's columns; refuses names that would not survive the trip through the header and line 1
// unquoted. `any_clean`: some experiment has a noise-free output, so the _clean columns are written.
std::vector<std::string> CsvColumns(const Dataset& d, const std::string& path, bool any_clean) {
  std::vector<std::string> columns(std::begin(kFixedColumns), std::end(kFixedColumns));
  for (const std::string& n : d.input_names) columns.push_back(n);
  for (const std::string& n : d.output_names) columns.push_back(n);
  if (any_clean)
    for (const std::string& n : d.output_names) columns.push_back(n + "_clean");
  std::set<std::string> seen;
  for (size_t i = 0; i < columns.size(); ++i) {
    if (i >= 4 && !ValidCsvName(columns[i])) {
      throw InputError(path + ": cannot write the variable name '" + columns[i] +
                       "' to CSV (names must be non-empty, without spaces, commas, '=', '#' or quotes)");
    }
    if (!seen.insert(columns[i]).second) {
      throw InputError(path + ": the CSV column name '" + columns[i] +
                       "' would appear twice (input and output names must be distinct and differ from "
                       "split, experiment, k, t_s)");
    }
  }
  return columns;
}

// Line 1: the names and the metadata.
std::string CsvFirstLine(const Dataset& d) {
  std::string out = kCsvMagic;
  out += " inputs=" + Join(d.input_names, ",") + " outputs=" + Join(d.output_names, ",");
  out += " sample_time_s=" + FormatDouble(d.sample_time_s);
  const Normalization& n = d.normalization;
  if (UsableRange(n.u_min, n.u_max, d.num_inputs())) {
    out += " u_min=" + CommentList(n.u_min) + " u_max=" + CommentList(n.u_max);
  }
  if (UsableRange(n.y_min, n.y_max, d.num_outputs())) {
    out += " y_min=" + CommentList(n.y_min) + " y_max=" + CommentList(n.y_max);
  }
  return out + '\n';
}

// The rows of experiment `e` of split `s`, one per sample.
void AppendRows(const Dataset& d, Split s, size_t e, bool any_clean, std::string* out) {
  const Experiment& x = d.split(s)[e];
  const std::string prefix = std::string(ToString(s)) + "," + std::to_string(e) + ",";
  const bool clean = x.has_clean_output();
  for (Eigen::Index k = 0; k < x.u.rows(); ++k) {
    *out += prefix;
    *out += std::to_string(k);
    *out += ',';
    AppendDouble(out, static_cast<double>(k) * d.sample_time_s);
    for (Eigen::Index j = 0; j < x.u.cols(); ++j) {
      *out += ',';
      AppendDouble(out, x.u(k, j));
    }
    for (Eigen::Index j = 0; j < x.y.cols(); ++j) {
      *out += ',';
      AppendDouble(out, x.y(k, j));
    }
    if (any_clean) {
      for (int j = 0; j < d.num_outputs(); ++j) {
        *out += ',';
        if (clean) AppendDouble(out, x.y_clean(k, j));
      }
    }
    *out += '\n';
  }
}

// Rows of the experiment being read, row-major, turned into an Experiment when the block ends.
struct CsvBlock {
  bool active = false;
  Split split = Split::kTrain;
  long experiment = -1;
  long next_k = 0;
  long first_line = 0;
  int clean_state = -1;  // -1 unknown, 0 absent, 1 present
  std::vector<double> u, y, c;
};

class CsvReader {
 public:
  CsvReader(const std::string& path, const DatasetImportOptions& options) : path_(path), options_(options) {}

  Dataset Read() {
    const std::string text = ReadFile(path_);
    if (text.empty()) {
      throw InputError(path_ + ": the file is empty (expected a first line '" + std::string(kCsvMagic) +
                       " inputs=<names> outputs=<names> ...' and a header line)");
    }
    size_t pos = 0;
    long line_no = 0;
    bool have_comment = false, have_header = false;
    while (pos < text.size()) {
      size_t end = text.find('\n', pos);
      if (end == std::string::npos) end = text.size();
      std::string_view line(text.data() + pos, end - pos);
      pos = end + 1;
      ++line_no;
      if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
      if (!have_comment) {
        ParseComment(line, line_no);
        have_comment = true;
        continue;
      }
      if (Trim(line).empty() || line.front() == '#') continue;
      if (!have_header) {
        ParseHeader(line, line_no);
        have_header = true;
        continue;
      }
      ParseRow(line, line_no);
    }
    if (!have_header) {
      throw InputError(path_ + ": no header line (expected '" + ExpectedHeader() + "' after line 1)");
    }
    FinishBlock();
    dataset_.Validate(path_);
    ranges_.u_names = "u_min/u_max on line 1";
    ranges_.y_names = "y_min/y_max on line 1";
    SetNormalizationFromFile(&dataset_, path_, std::move(ranges_));
    return std::move(dataset_);
  }

 private:
  [[noreturn]] void Fail(long line, const std::string& message) const {
    throw InputError(path_ + ":" + std::to_string(line) + ": " + PrintableText(message));
  }

  std::string ExpectedHeader() const {
    std::vector<std::string> cols(std::begin(kFixedColumns), std::end(kFixedColumns));
    for (const auto& n : dataset_.input_names) cols.push_back(n);
    for (const auto& n : dataset_.output_names) cols.push_back(n);
    std::string s = Join(cols, ",");
    std::vector<std::string> clean;
    for (const auto& n : dataset_.output_names) clean.push_back(n + "_clean");
    if (!clean.empty()) s += "[," + Join(clean, ",") + "]";
    return s;
  }

  std::vector<std::string> NameList(std::string_view value, long line, const std::string& key) const {
    std::vector<std::string> names;
    for (std::string_view f : SplitFields(value, ',')) {
      std::string n(f);
      if (!ValidCsvName(n)) Fail(line, key + "=" + std::string(value) + ": '" + n + "' is not a valid name");
      names.push_back(n);
    }
    return names;
  }

  Eigen::VectorXd NumberList(std::string_view value, long line, const std::string& key, size_t expected,
                             const char* what) const {
    const std::vector<std::string_view> fields = SplitFields(value, ',');
    if (fields.size() != expected) {
      Fail(line, key + " has " + std::to_string(fields.size()) + " values but there " +
                     (expected == 1 ? "is 1 " : "are " + std::to_string(expected) + " ") + what +
                     (expected == 1 ? "" : "s"));
    }
    Eigen::VectorXd v(static_cast<Eigen::Index>(expected));
    for (size_t i = 0; i < expected; ++i) {
      if (!ParseDouble(fields[i], &v(static_cast<Eigen::Index>(i))) || !std::isfinite(v(i))) {
        Fail(line, key + ": '" + std::string(fields[i]) + "' is not a finite number");
      }
    }
    return v;
  }

  void ParseComment(std::string_view line, long line_no) {
    const std::string_view magic(kCsvMagic);
    if (line.substr(0, magic.size()) != magic ||
        (line.size() > magic.size() && line[magic.size()] != ' ' && line[magic.size()] != '\t')) {
      const std::string prefix = "# issmpc dataset ";
      if (line.substr(0, prefix.size()) == prefix) {
        Fail(line_no, "unsupported format version in '" + std::string(line.substr(0, 40)) + "' (this build reads v1)");
      }
      Fail(line_no, "expected the first line '" + std::string(kCsvMagic) +
                        " inputs=<names> outputs=<names> [sample_time_s=..] [u_min=.. u_max=..] [y_min=.. y_max=..]'"
                        " (found '" +
                        std::string(line.substr(0, 60)) + "')");
    }
    std::map<std::string, std::string> kv;
    std::istringstream tokens{std::string(line.substr(magic.size()))};
    std::string tok;
    while (tokens >> tok) {
      const size_t eq = tok.find('=');
      if (eq == std::string::npos || eq == 0) Fail(line_no, "'" + tok + "' is not key=value");
      const std::string key = tok.substr(0, eq);
      static const std::set<std::string> kKnown = {"inputs", "outputs", "sample_time_s", "u_min",
                                                   "u_max",  "y_min",   "y_max"};
      if (kKnown.count(key) == 0) {
        Fail(line_no, "unknown key '" + key + "' (known: inputs, outputs, sample_time_s, u_min, u_max, y_min, y_max)");
      }
      if (!kv.emplace(key, tok.substr(eq + 1)).second) Fail(line_no, "key '" + key + "' given twice");
    }
    if (kv.count("inputs") == 0 || kv.count("outputs") == 0) {
      Fail(line_no, std::string("the first line must name the ") + (kv.count("inputs") ? "outputs" : "inputs") +
                        " (e.g. '" + kCsvMagic + " inputs=q3 outputs=pH sample_time_s=10')");
    }
    dataset_.input_names = NameList(kv["inputs"], line_no, "inputs");
    dataset_.output_names = NameList(kv["outputs"], line_no, "outputs");
    dataset_.sample_time_s = options_.sample_time_s;
    if (kv.count("sample_time_s")) {
      double ts;
      if (!ParseDouble(kv["sample_time_s"], &ts) || !std::isfinite(ts) || !(ts > 0)) {
        Fail(line_no, "sample_time_s=" + kv["sample_time_s"] + " is not a positive number");
      }
      dataset_.sample_time_s = ts;
    }
    const size_t n_u = dataset_.input_names.size(), n_y = dataset_.output_names.size();
    for (const char* pair : {"u", "y"}) {
      const std::string lo = std::string(pair) + "_min", hi = std::string(pair) + "_max";
      if (kv.count(lo) != kv.count(hi)) {
        Fail(line_no, (kv.count(lo) ? lo : hi) + " is given but " + (kv.count(lo) ? hi : lo) +
                          " is missing (give both or neither)");
      }
      if (!kv.count(lo)) continue;
      const bool is_u = pair[0] == 'u';
      const size_t n = is_u ? n_u : n_y;
      const char* what = is_u ? "input" : "output";
      (is_u ? ranges_.u_min : ranges_.y_min) = NumberList(kv[lo], line_no, lo, n, what);
      (is_u ? ranges_.u_max : ranges_.y_max) = NumberList(kv[hi], line_no, hi, n, what);
    }
  }

  void ParseHeader(std::string_view line, long line_no) {
    const std::vector<std::string_view> cols = SplitFields(line, ',');
    header_line_ = line_no;
    for (size_t i = 0; i < 4; ++i) {
      if (i >= cols.size() || cols[i] != kFixedColumns[i]) {
        Fail(line_no, "the header must start with 'split,experiment,k,t_s' (expected '" + ExpectedHeader() +
                          "', found '" + std::string(line.substr(0, 80)) + "')");
      }
    }
    std::map<std::string, std::pair<int, int>> known;  // name → (kind 0=u 1=y 2=clean, channel)
    for (size_t j = 0; j < dataset_.input_names.size(); ++j) known[dataset_.input_names[j]] = {0, int(j)};
    for (size_t j = 0; j < dataset_.output_names.size(); ++j) {
      known[dataset_.output_names[j]] = {1, int(j)};
      known[dataset_.output_names[j] + "_clean"] = {2, int(j)};
    }
    if (known.size() != 2 * dataset_.output_names.size() + dataset_.input_names.size()) {
      Fail(1, "input and output names must be distinct (inputs=" + Join(dataset_.input_names, ",") +
                  " outputs=" + Join(dataset_.output_names, ",") + ")");
    }
    std::set<std::string> seen;
    int clean_count = 0;
    for (size_t i = 4; i < cols.size(); ++i) {
      const std::string name(cols[i]);
      const auto it = known.find(name);
      if (it == known.end()) {
        Fail(line_no, "unknown column '" + name + "' (line 1 names inputs=" + Join(dataset_.input_names, ",") +
                          " outputs=" + Join(dataset_.output_names, ",") + "; expected '" + ExpectedHeader() + "')");
      }
      if (!seen.insert(name).second) Fail(line_no, "column '" + name + "' appears twice");
      columns_.push_back({name, it->second.first, it->second.second});
      clean_count += it->second.first == 2;
    }
    for (const auto& n : dataset_.input_names)
      if (!seen.count(n)) Fail(line_no, "missing column '" + n + "' (expected '" + ExpectedHeader() + "')");
    for (const auto& n : dataset_.output_names)
      if (!seen.count(n)) Fail(line_no, "missing column '" + n + "' (expected '" + ExpectedHeader() + "')");
    has_clean_ = clean_count > 0;
    if (has_clean_ && clean_count != int(dataset_.output_names.size())) {
      for (const auto& n : dataset_.output_names) {
        if (!seen.count(n + "_clean")) {
          Fail(line_no, "missing column '" + n + "_clean' (give a _clean column for every output or for none)");
        }
      }
    }
    num_columns_ = cols.size();
  }

  void FinishBlock() {
    if (!block_.active) return;
    const Eigen::Index t = block_.next_k;
    const Eigen::Index n_u = dataset_.num_inputs(), n_y = dataset_.num_outputs();
    using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
    Experiment x;
    x.u = Eigen::Map<const RowMajor>(block_.u.data(), t, n_u);
    x.y = Eigen::Map<const RowMajor>(block_.y.data(), t, n_y);
    if (block_.clean_state == 1) x.y_clean = Eigen::Map<const RowMajor>(block_.c.data(), t, n_y);
    dataset_.split(block_.split).push_back(std::move(x));
    block_ = CsvBlock();
  }

  Split ParseSplit(std::string_view field, long line_no) const {
    if (field == "train") return Split::kTrain;
    if (field == "validation") return Split::kValidation;
    if (field == "test") return Split::kTest;
    Fail(line_no, "unknown split '" + std::string(field) + "' (allowed: train, validation, test)");
  }

  void ParseRow(std::string_view line, long line_no) {
    const std::vector<std::string_view> f = SplitFields(line, ',');
    if (f.size() != num_columns_) {
      Fail(line_no, std::to_string(f.size()) + " fields but the header (line " + std::to_string(header_line_) +
                        ") has " + std::to_string(num_columns_) + " columns");
    }
    const Split split = ParseSplit(f[0], line_no);
    long experiment, k;
    if (!ParseIndex(f[1], &experiment)) {
      Fail(line_no, "column 'experiment': '" + std::string(f[1]) + "' is not a non-negative integer");
    }
    if (!ParseIndex(f[2], &k)) Fail(line_no, "column 'k': '" + std::string(f[2]) + "' is not a non-negative integer");
    double t_s;
    if (!ParseDouble(f[3], &t_s)) Fail(line_no, "column 't_s': '" + std::string(f[3]) + "' is not a number");

    const std::string where = std::string(ToString(split)) + " experiment " + std::to_string(experiment);
    AdvanceBlock(split, experiment, k, line_no, where);
    const int clean_here = StoreValues(f, line_no, where, k);
    if (has_clean_) {
      if (block_.clean_state >= 0 && clean_here != block_.clean_state) {
        Fail(line_no, std::string("the _clean columns are ") + (clean_here ? "given" : "empty") + " but " +
                          (block_.clean_state ? "given" : "empty") + " on line " + std::to_string(block_.first_line) +
                          " of " + where + " (give them on every row of an experiment or on none)");
      }
      block_.clean_state = clean_here;
    }
    block_.next_k = k + 1;
  }

  // Row (split, experiment, k) either continues the experiment being read (k the next sample) or
  // starts the next experiment of its split at k = 0, after finishing the one before.
  void AdvanceBlock(Split split, long experiment, long k, long line_no, const std::string& where) {
    if (block_.active && block_.split == split && block_.experiment == experiment) {
      if (k != block_.next_k) {
        Fail(line_no, "k = " + std::to_string(k) + " after k = " + std::to_string(block_.next_k - 1) + " in " + where +
                          " (k must count 0, 1, 2, ... without gaps)");
      }
      return;
    }
    FinishBlock();
    const long count = static_cast<long>(dataset_.split(split).size());
    if (experiment < count) {
      Fail(line_no, where + " appears again (the rows of an experiment must be contiguous)");
    }
    if (experiment > count) {
      Fail(line_no, where + " follows " +
                        (count == 0 ? std::string("no earlier ") + ToString(split) + " experiment"
                                    : "experiment " + std::to_string(count - 1)) +
                        " (the experiments of a split must be numbered 0, 1, 2, ... in file order)");
    }
    if (k != 0) {
      Fail(line_no,
           where + " starts at k = " + std::to_string(k) + " (k must count 0, 1, 2, ... within an experiment)");
    }
    block_.active = true;
    block_.split = split;
    block_.experiment = experiment;
    block_.first_line = line_no;
  }

  // Stores the row's input, output and _clean values in the block; returns whether the _clean fields
  // are given (1), empty (0), or absent from the header (-1).
  int StoreValues(const std::vector<std::string_view>& f, long line_no, const std::string& where, long k) {
    const size_t n_u = dataset_.input_names.size(), n_y = dataset_.output_names.size();
    const size_t base_u = block_.u.size(), base_y = block_.y.size();
    block_.u.resize(base_u + n_u);
    block_.y.resize(base_y + n_y);
    int clean_here = -1;
    if (has_clean_) block_.c.resize(base_y + n_y);
    for (size_t i = 4; i < f.size(); ++i) {
      const Column& col = columns_[i - 4];
      if (col.kind == 2) {
        const int present = f[i].empty() ? 0 : 1;
        if (clean_here >= 0 && present != clean_here) {
          Fail(line_no, "the _clean columns must all be given or all be empty on a row");
        }
        clean_here = present;
        if (!present) continue;
      }
      double v;
      if (!ParseDouble(f[i], &v)) {
        Fail(line_no, "column '" + col.name + "': '" + std::string(f[i]) + "' is not a number");
      }
      if (!std::isfinite(v)) {
        Fail(line_no,
             "column '" + col.name + "' is " + NonFiniteName(v) + " (" + where + ", k = " + std::to_string(k) + ")");
      }
      (col.kind == 0   ? block_.u[base_u + col.channel]
       : col.kind == 1 ? block_.y[base_y + col.channel]
                       : block_.c[base_y + col.channel]) = v;
    }
    return clean_here;
  }

  struct Column {
    std::string name;
    int kind;  // 0 input, 1 output, 2 clean output
    int channel;
  };

  const std::string& path_;
  const DatasetImportOptions& options_;
  Dataset dataset_;
  FileRanges ranges_;
  std::vector<Column> columns_;
  size_t num_columns_ = 0;
  long header_line_ = 0;
  bool has_clean_ = false;
  CsvBlock block_;
};

}  // namespace

Dataset LoadCsvDataset(const std::string& path, const DatasetImportOptions& options) {
  return CsvReader(path, options).Read();
}

void SaveCsvDataset(const Dataset& d, const std::string& path) {
  bool any_clean = false;
  for (Split s : kAllSplits)
    for (const Experiment& e : d.split(s)) any_clean = any_clean || e.has_clean_output();
  const std::vector<std::string> columns = CsvColumns(d, path, any_clean);
  std::string out = CsvFirstLine(d);
  out += Join(columns, ",");
  out += '\n';
  for (Split s : kAllSplits)
    for (size_t e = 0; e < d.split(s).size(); ++e) AppendRows(d, s, e, any_clean, &out);
  WriteFileAtomic(path, out);
}

}  // namespace issmpc::internal

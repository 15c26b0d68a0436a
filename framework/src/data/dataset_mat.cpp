// The data set as a MATLAB .mat file (the variables of the authors' Dataset_6000.mat, dataset.h), read
// and written through the MATIO wrapper.
#include <algorithm>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "dataset_formats.h"
#include "issmpc/error.h"
#include "matio_file.h"

namespace issmpc::internal {
namespace {

std::string Shape(const Eigen::MatrixXd& m) { return std::to_string(m.rows()) + "×" + std::to_string(m.cols()); }

// The data set's variables of an open file: T × E matrices, scalars and pairs of scalars.
class DatasetVariables {
 public:
  explicit DatasetVariables(MatioReader* file) : file_(file) {}

  /// A real double T × E matrix, or nullopt when the variable is absent.
  std::optional<Eigen::MatrixXd> Matrix(const std::string& name) {
    if (!file_->Has(name)) return std::nullopt;
    const MatVariable var = file_->Read(name);
    if (!var.is_double || var.is_complex || var.is_logical || var.dims.size() != 2) {
      throw InputError(file_->path() + ": variable '" + name + "' must be a real double matrix (it is " +
                       var.Describe() + ")");
    }
    std::size_t n = 0;
    if (!var.ElementCount(&n)) file_->ThrowCorrupt("variable '" + name + "' has impossible dimensions");
    if (n > 0 && var.values.size() != n) file_->ThrowCorrupt("variable '" + name + "' has no data");
    Eigen::MatrixXd m(static_cast<Eigen::Index>(var.dims[0]), static_cast<Eigen::Index>(var.dims[1]));
    if (n > 0) m = Eigen::Map<const Eigen::MatrixXd>(var.values.data(), m.rows(), m.cols());
    return m;
  }

  std::optional<double> Scalar(const std::string& name) {
    const std::optional<Eigen::MatrixXd> m = Matrix(name);
    if (!m) return std::nullopt;
    if (m->rows() != 1 || m->cols() != 1) {
      throw InputError(file_->path() + ": variable '" + name + "' must be a scalar (it is " + Shape(*m) + ")");
    }
    return (*m)(0, 0);
  }

  /// A pair of scalars that must come together (U_min/U_max, Y_min/Y_max).
  void Range(const std::string& lo_name, const std::string& hi_name, std::optional<Eigen::VectorXd>* lo,
             std::optional<Eigen::VectorXd>* hi) {
    if (file_->Has(lo_name) != file_->Has(hi_name)) {
      const std::string& present = file_->Has(lo_name) ? lo_name : hi_name;
      const std::string& absent = file_->Has(lo_name) ? hi_name : lo_name;
      throw InputError(file_->path() + ": variable '" + present + "' is present but '" + absent +
                       "' is missing (give both or neither)");
    }
    if (!file_->Has(lo_name)) return;
    *lo = Eigen::VectorXd::Constant(1, *Scalar(lo_name));
    *hi = Eigen::VectorXd::Constant(1, *Scalar(hi_name));
  }

 private:
  MatioReader* file_;
};

void CheckRequiredVariables(const MatioReader& file) {
  static const char* const kRequired[] = {"U_train", "Y_train", "U_val", "Y_val", "U_test", "Y_test"};
  for (const char* name : kRequired) {
    if (!file.Has(name)) {
      throw InputError(file.path() + ": variable '" + name +
                       "' is missing (a data set file needs U_train, Y_train, U_val, Y_val, U_test, Y_test)");
    }
  }
}

// The experiments of split `s`: column e of U_<s>, Y_<s> (and Y_<s>_clean when present) is experiment e.
void ReadSplit(DatasetVariables* vars, const std::string& path, Split s, std::vector<Experiment>* experiments) {
  const std::string suffix = MatSuffix(s);
  const std::string u_name = "U_" + suffix, y_name = "Y_" + suffix, c_name = "Y_" + suffix + "_clean";
  const Eigen::MatrixXd u = *vars->Matrix(u_name);
  const Eigen::MatrixXd y = *vars->Matrix(y_name);
  const std::optional<Eigen::MatrixXd> clean = vars->Matrix(c_name);
  if (u.cols() != y.cols()) {
    throw InputError(path + ": " + u_name + " is " + Shape(u) + " but " + y_name + " is " + Shape(y) +
                     " (T × E, one column per experiment: the number of columns must match)");
  }
  if (clean && (clean->rows() != y.rows() || clean->cols() != y.cols())) {
    throw InputError(path + ": " + c_name + " is " + Shape(*clean) + " but " + y_name + " is " + Shape(y) +
                     " (they must have the same size)");
  }
  experiments->resize(static_cast<size_t>(u.cols()));
  for (Eigen::Index e = 0; e < u.cols(); ++e) {
    (*experiments)[e].u = u.col(e);
    (*experiments)[e].y = y.col(e);
    if (clean) (*experiments)[e].y_clean = clean->col(e);
  }
}

// Builds the T × E matrix of one split; all experiments must have the same length.
Eigen::MatrixXd SplitMatrix(const std::vector<Experiment>& experiments, Split s, const std::string& path,
                            const Eigen::MatrixXd Experiment::*member) {
  const Eigen::Index t = experiments.front().num_samples();
  Eigen::MatrixXd m(t, static_cast<Eigen::Index>(experiments.size()));
  for (size_t e = 0; e < experiments.size(); ++e) {
    const Eigen::MatrixXd& v = experiments[e].*member;
    if (v.rows() != t) {
      throw InputError(path + ": the " + std::string(ToString(s)) + " experiments have different lengths (" +
                       std::to_string(t) + " and " + std::to_string(v.rows()) +
                       " samples), which a .mat T × E matrix cannot hold; save as .csv instead");
    }
    m.col(static_cast<Eigen::Index>(e)) = v.col(0);
  }
  return m;
}

}  // namespace

Dataset LoadMatDataset(const std::string& path, const DatasetImportOptions& options) {
  MatioReader file(path);
  CheckRequiredVariables(file);
  DatasetVariables vars(&file);
  Dataset d;
  d.input_names = {options.input_name};
  d.output_names = {options.output_name};
  d.sample_time_s = vars.Scalar("Ts").value_or(options.sample_time_s);
  for (Split s : kAllSplits) ReadSplit(&vars, path, s, &d.split(s));
  // Validates before the normalisation is fitted, so NaN/Inf are reported with the variable name.
  d.Validate(path);

  FileRanges ranges;
  ranges.u_names = "U_min/U_max";
  ranges.y_names = "Y_min/Y_max";
  vars.Range("U_min", "U_max", &ranges.u_min, &ranges.u_max);
  vars.Range("Y_min", "Y_max", &ranges.y_min, &ranges.y_max);
  SetNormalizationFromFile(&d, path, std::move(ranges));
  return d;
}

void SaveMatDataset(const Dataset& d, const std::string& path) {
  if (d.num_inputs() != 1 || d.num_outputs() != 1) {
    throw InputError(path + ": .mat export supports one input and one output (this data set has " +
                     std::to_string(d.num_inputs()) + " inputs and " + std::to_string(d.num_outputs()) +
                     " outputs); save as .csv instead");
  }
  // Everything is assembled before the file is created, so a refusal leaves nothing behind.
  std::vector<MatMatrix> vars;
  for (Split s : kAllSplits) {
    const std::vector<Experiment>& ex = d.split(s);
    const std::string suffix = MatSuffix(s);
    vars.emplace_back("U_" + suffix, SplitMatrix(ex, s, path, &Experiment::u));
    vars.emplace_back("Y_" + suffix, SplitMatrix(ex, s, path, &Experiment::y));
  }
  for (Split s : kAllSplits) {
    const std::vector<Experiment>& ex = d.split(s);
    const bool all_clean = std::all_of(ex.begin(), ex.end(), [](const Experiment& e) { return e.has_clean_output(); });
    if (all_clean)
      vars.emplace_back("Y_" + std::string(MatSuffix(s)) + "_clean", SplitMatrix(ex, s, path, &Experiment::y_clean));
  }
  const Normalization& n = d.normalization;
  auto scalar = [](double v) { return Eigen::MatrixXd::Constant(1, 1, v); };
  if (UsableRange(n.u_min, n.u_max, 1)) {
    vars.emplace_back("U_min", scalar(n.u_min(0)));
    vars.emplace_back("U_max", scalar(n.u_max(0)));
  }
  if (UsableRange(n.y_min, n.y_max, 1)) {
    vars.emplace_back("Y_min", scalar(n.y_min(0)));
    vars.emplace_back("Y_max", scalar(n.y_max(0)));
  }
  vars.emplace_back("Ts", scalar(d.sample_time_s));
  WriteMatV5(path, vars);
}

}  // namespace issmpc::internal

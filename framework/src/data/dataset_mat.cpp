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

std::string Shape(const std::vector<std::size_t>& dims) {
  std::string s;
  for (std::size_t i = 0; i < dims.size(); ++i) s += (i ? "×" : "") + std::to_string(dims[i]);
  return s;
}

/// A split's signal: T × E × n (n channels; n = 1 is a T × E matrix), values in column-major order.
struct SignalArray {
  std::vector<std::size_t> dims;       // always three: T, E, n
  std::vector<std::size_t> file_dims;  // as the file has them (for messages)
  std::vector<double> values;
  std::size_t samples() const { return dims[0]; }
  std::size_t experiments() const { return dims[1]; }
  std::size_t channels() const { return dims[2]; }
  std::string shape() const { return Shape(file_dims); }
  /// Experiment e as a T × n matrix.
  Eigen::MatrixXd Experiment(std::size_t e) const {
    Eigen::MatrixXd m(static_cast<Eigen::Index>(samples()), static_cast<Eigen::Index>(channels()));
    for (std::size_t j = 0; j < channels(); ++j)
      for (std::size_t k = 0; k < samples(); ++k)
        m(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(j)) = values[k + samples() * (e + experiments() * j)];
    return m;
  }
};

// The data set's variables of an open file: T × E (× n) arrays, scalars and ranges.
class DatasetVariables {
 public:
  explicit DatasetVariables(MatioReader* file) : file_(file) {}

  /// A real double array of two or three dimensions (T × E, or T × E × n), or nullopt when absent.
  std::optional<SignalArray> Array(const std::string& name) {
    if (!file_->Has(name)) return std::nullopt;
    const MatVariable var = file_->Read(name);
    if (!var.is_double || var.is_complex || var.is_logical || var.dims.size() < 2 || var.dims.size() > 3) {
      throw InputError(file_->path() + ": variable '" + name +
                       "' must be a real double matrix, or a T × E × n array of n channels (it is " + var.Describe() +
                       ")");
    }
    std::size_t n = 0;
    if (!var.ElementCount(&n)) file_->ThrowCorrupt("variable '" + name + "' has impossible dimensions");
    if (n > 0 && var.values.size() != n) file_->ThrowCorrupt("variable '" + name + "' has no data");
    SignalArray a;
    a.dims = a.file_dims = var.dims;
    if (a.dims.size() == 2) a.dims.push_back(1);
    a.values = var.values;
    a.values.resize(n);
    return a;
  }

  /// A matrix (two dimensions), or nullopt when absent.
  std::optional<Eigen::MatrixXd> Matrix(const std::string& name) {
    const std::optional<SignalArray> a = Array(name);
    if (!a) return std::nullopt;
    if (a->channels() != 1) {
      throw InputError(file_->path() + ": variable '" + name + "' must be a matrix (it is " + a->shape() + ")");
    }
    Eigen::MatrixXd m(static_cast<Eigen::Index>(a->samples()), static_cast<Eigen::Index>(a->experiments()));
    if (m.size() > 0) m = Eigen::Map<const Eigen::MatrixXd>(a->values.data(), m.rows(), m.cols());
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

  /// A pair of ranges that must come together (U_min/U_max, Y_min/Y_max): `channels` values each, a
  /// scalar for one channel, a vector (1 × n or n × 1) for several.
  void Range(const std::string& lo_name, const std::string& hi_name, std::size_t channels,
             std::optional<Eigen::VectorXd>* lo, std::optional<Eigen::VectorXd>* hi) {
    if (file_->Has(lo_name) != file_->Has(hi_name)) {
      const std::string& present = file_->Has(lo_name) ? lo_name : hi_name;
      const std::string& absent = file_->Has(lo_name) ? hi_name : lo_name;
      throw InputError(file_->path() + ": variable '" + present + "' is present but '" + absent +
                       "' is missing (give both or neither)");
    }
    if (!file_->Has(lo_name)) return;
    *lo = Vector(lo_name, channels);
    *hi = Vector(hi_name, channels);
  }

 private:
  Eigen::VectorXd Vector(const std::string& name, std::size_t channels) {
    const Eigen::MatrixXd m = *Matrix(name);
    if (std::min(m.rows(), m.cols()) != 1 || static_cast<std::size_t>(m.size()) != channels) {
      throw InputError(file_->path() + ": variable '" + name + "' must hold one value per channel (" +
                       std::to_string(channels) + (channels == 1 ? ": a scalar" : ": a vector") + "; it is " +
                       Shape(m) + ")");
    }
    return Eigen::Map<const Eigen::VectorXd>(m.data(), m.size());
  }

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

// The experiments of split `s`: U_<s>(:, e, :), Y_<s>(:, e, :) (and Y_<s>_clean when present) is
// experiment e. Returns the channel counts (n_u, n_y).
std::pair<std::size_t, std::size_t> ReadSplit(DatasetVariables* vars, const std::string& path, Split s,
                                              std::vector<Experiment>* experiments) {
  const std::string suffix = MatSuffix(s);
  const std::string u_name = "U_" + suffix, y_name = "Y_" + suffix, c_name = "Y_" + suffix + "_clean";
  const SignalArray u = *vars->Array(u_name);
  const SignalArray y = *vars->Array(y_name);
  const std::optional<SignalArray> clean = vars->Array(c_name);
  if (u.experiments() != y.experiments()) {
    throw InputError(path + ": " + u_name + " is " + u.shape() + " but " + y_name + " is " + y.shape() +
                     " (T × E × channels, one column per experiment: the number of columns must match)");
  }
  if (clean && clean->dims != y.dims) {
    throw InputError(path + ": " + c_name + " is " + clean->shape() + " but " + y_name + " is " + y.shape() +
                     " (they must have the same size)");
  }
  experiments->resize(u.experiments());
  for (std::size_t e = 0; e < u.experiments(); ++e) {
    (*experiments)[e].u = u.Experiment(e);
    (*experiments)[e].y = y.Experiment(e);
    if (clean) (*experiments)[e].y_clean = clean->Experiment(e);
  }
  return {u.channels(), y.channels()};
}

// Builds the T × E × n array of one split; all experiments must have the same length.
MatMatrix SplitArray(const std::string& name, const std::vector<Experiment>& experiments, Split s,
                     const std::string& path, const Eigen::MatrixXd Experiment::*member) {
  const Eigen::Index t = experiments.front().num_samples();
  const Eigen::Index channels = (experiments.front().*member).cols();
  const auto n_exp = static_cast<Eigen::Index>(experiments.size());
  std::vector<double> values(static_cast<std::size_t>(t * n_exp * channels));
  for (Eigen::Index e = 0; e < n_exp; ++e) {
    const Eigen::MatrixXd& v = experiments[static_cast<std::size_t>(e)].*member;
    if (v.rows() != t) {
      throw InputError(path + ": the " + std::string(ToString(s)) + " experiments have different lengths (" +
                       std::to_string(t) + " and " + std::to_string(v.rows()) +
                       " samples), which a .mat T × E array cannot hold; save as .csv instead");
    }
    for (Eigen::Index j = 0; j < channels; ++j)
      for (Eigen::Index k = 0; k < t; ++k) values[static_cast<std::size_t>(k + t * (e + n_exp * j))] = v(k, j);
  }
  std::vector<std::size_t> dims = {static_cast<std::size_t>(t), static_cast<std::size_t>(n_exp)};
  if (channels > 1) dims.push_back(static_cast<std::size_t>(channels));
  return {name, dims, values};
}

/// The names of `n` channels: the options' list when it has n, else `single` (one channel) or
/// single1, single2, ….
std::vector<std::string> ChannelNames(const std::vector<std::string>& names, const std::string& single, std::size_t n) {
  if (names.size() == n) return names;
  if (n == 1) return {single};
  std::vector<std::string> out;
  for (std::size_t j = 0; j < n; ++j) out.push_back(single + std::to_string(j + 1));
  return out;
}

}  // namespace

Dataset LoadMatDataset(const std::string& path, const DatasetImportOptions& options) {
  MatioReader file(path);
  CheckRequiredVariables(file);
  DatasetVariables vars(&file);
  Dataset d;
  d.sample_time_s = vars.Scalar("Ts").value_or(options.sample_time_s);
  std::pair<std::size_t, std::size_t> channels;
  for (Split s : kAllSplits) {
    const auto c = ReadSplit(&vars, path, s, &d.split(s));
    if (s != Split::kTrain && c != channels) {
      throw InputError(path + ": the " + std::string(ToString(s)) + " split has " + std::to_string(c.first) +
                       " input(s) and " + std::to_string(c.second) + " output(s), the training split " +
                       std::to_string(channels.first) + " and " + std::to_string(channels.second) +
                       " (the third dimension of U_* and Y_* must agree)");
    }
    channels = c;
  }
  d.input_names = ChannelNames(options.input_names, options.input_name, channels.first);
  d.output_names = ChannelNames(options.output_names, options.output_name, channels.second);
  // Validates before the normalisation is fitted, so NaN/Inf are reported with the variable name.
  d.Validate(path);

  FileRanges ranges;
  ranges.u_names = "U_min/U_max";
  ranges.y_names = "Y_min/Y_max";
  vars.Range("U_min", "U_max", channels.first, &ranges.u_min, &ranges.u_max);
  vars.Range("Y_min", "Y_max", channels.second, &ranges.y_min, &ranges.y_max);
  SetNormalizationFromFile(&d, path, std::move(ranges));
  return d;
}

void SaveMatDataset(const Dataset& d, const std::string& path) {
  // Everything is assembled before the file is created, so a refusal leaves nothing behind.
  std::vector<MatMatrix> vars;
  for (Split s : kAllSplits) {
    const std::vector<Experiment>& ex = d.split(s);
    const std::string suffix = MatSuffix(s);
    vars.push_back(SplitArray("U_" + suffix, ex, s, path, &Experiment::u));
    vars.push_back(SplitArray("Y_" + suffix, ex, s, path, &Experiment::y));
  }
  for (Split s : kAllSplits) {
    const std::vector<Experiment>& ex = d.split(s);
    const bool all_clean = std::all_of(ex.begin(), ex.end(), [](const Experiment& e) { return e.has_clean_output(); });
    if (all_clean)
      vars.push_back(SplitArray("Y_" + std::string(MatSuffix(s)) + "_clean", ex, s, path, &Experiment::y_clean));
  }
  const Normalization& n = d.normalization;
  // A scalar per range for one channel (the authors' files), a 1 × n row for several.
  auto row = [](const Eigen::VectorXd& v) { return Eigen::MatrixXd(v.transpose()); };
  if (UsableRange(n.u_min, n.u_max, d.num_inputs())) {
    vars.emplace_back("U_min", row(n.u_min));
    vars.emplace_back("U_max", row(n.u_max));
  }
  if (UsableRange(n.y_min, n.y_max, d.num_outputs())) {
    vars.emplace_back("Y_min", row(n.y_min));
    vars.emplace_back("Y_max", row(n.y_max));
  }
  vars.emplace_back("Ts", Eigen::MatrixXd::Constant(1, 1, d.sample_time_s));
  WriteMatV5(path, vars);
}

}  // namespace issmpc::internal

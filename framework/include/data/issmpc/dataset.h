#pragma once
// Identification data sets: experiments grouped in train / validation / test splits, the min–max
// normalisation fitted on the training split, and import/export as CSV and MATLAB .mat.
#include <string>
#include <vector>

#include <Eigen/Core>

namespace issmpc {

/// One experiment: aligned samples at the data set's sample time. Matrices are T × n (row = sample).
struct Experiment {
  Eigen::MatrixXd u;        ///< recorded input (physical units; noisy if the recording was)
  Eigen::MatrixXd y;        ///< measured output (physical units)
  Eigen::MatrixXd y_clean;  ///< noise-free plant output, when known (0 rows when not)
  int num_samples() const { return static_cast<int>(u.rows()); }
  bool has_clean_output() const { return y_clean.rows() == y.rows() && y_clean.rows() > 0; }
};

enum class Split { kTrain, kValidation, kTest };
const char* ToString(Split split);  ///< "train", "validation", "test"
/// "train", "val", "test": the suffix of the split's .mat variable names (U_train, U_val, U_test).
const char* MatSuffix(Split split);

/// Min–max normalisation to [−1, 1]: v_n = 2 (v − min) / (max − min) − 1, per channel.
/// docs/paper-notes.md#normalisation: the input uses the plant's admissible range (q3 ∈ [12.5, 17] → u ∈ [−1, 1]);
/// the output uses the minimum and maximum of the measured training output.
struct Normalization {
  Eigen::VectorXd u_min, u_max, y_min, y_max;
  Eigen::MatrixXd NormalizeU(const Eigen::MatrixXd& u) const;
  Eigen::MatrixXd NormalizeY(const Eigen::MatrixXd& y) const;
  Eigen::MatrixXd DenormalizeU(const Eigen::MatrixXd& u_n) const;
  Eigen::MatrixXd DenormalizeY(const Eigen::MatrixXd& y_n) const;
  /// The same maps for one sample (a vector of channels), bit for bit as the matrix forms, into `out`
  /// (resized; no allocation when it has the right size already: the closed loop's per-sample path).
  /// `out` may be the input itself (the maps go channel by channel).
  void NormalizeU(const Eigen::VectorXd& u, Eigen::VectorXd* u_n) const;
  void NormalizeY(const Eigen::VectorXd& y, Eigen::VectorXd* y_n) const;
  void DenormalizeU(const Eigen::VectorXd& u_n, Eigen::VectorXd* u) const;
  void DenormalizeY(const Eigen::VectorXd& y_n, Eigen::VectorXd* y) const;
  bool valid() const;
};

struct Dataset {
  double sample_time_s = 10.0;
  std::vector<std::string> input_names{"u"};
  std::vector<std::string> output_names{"y"};
  std::vector<Experiment> train, validation, test;
  Normalization normalization;

  int num_inputs() const { return static_cast<int>(input_names.size()); }
  int num_outputs() const { return static_cast<int>(output_names.size()); }
  const std::vector<Experiment>& split(Split s) const;
  std::vector<Experiment>& split(Split s);

  /// Fits `normalization`: u from [u_min, u_max] (the admissible input range), y from the training split.
  void FitNormalization(const Eigen::VectorXd& u_min, const Eigen::VectorXd& u_max);
  /// Throws InputError (naming `source` and the split/experiment) when a split is empty, lengths do
  /// not match, sizes disagree with the names, or a value is NaN/Inf.
  void Validate(const std::string& source) const;
};

/// Per-split statistics, as reported in summary.json.
struct SplitSummary {
  int experiments = 0;
  int samples = 0;
  Eigen::VectorXd u_min, u_max, y_min, y_max;
};
SplitSummary Summarize(const std::vector<Experiment>& experiments);

// ---- I/O ---------------------------------------------------------------------------------------
// MATLAB .mat (MATIO, v5 or v7.3): variables as in the authors' Dataset_6000.mat:
//   U_train, Y_train, U_val, Y_val, U_test, Y_test: T × E matrices for one input and one output (one
//   column per experiment; Dataset_6000.mat has E = 1), scalars U_min, U_max; with n channels a
//   T × E × n array (U_train(:, e, j) is input j of experiment e; MATLAB drops a trailing 1, so one
//   channel is the T × E matrix) and 1 × n ranges. Written in addition by issmpc: Y_train_clean,
//   Y_val_clean, Y_test_clean (when known), Y_min, Y_max, Ts. A .mat file holds no channel names:
//   DatasetImportOptions gives them.
//   Reading: each variable must be a real double array of two or three dimensions; Ts, U_min/U_max,
//   Y_min/Y_max and Y_*_clean are optional (pairs come together). Writing: MAT v5 (zlib-compressed), all
//   experiments of a split of equal length (else use CSV).
// CSV: one long table, header `split,experiment,k,t_s,<inputs>,<outputs>[,<output>_clean...]`.
//   Line 1 (required) names the variables and carries the metadata, space-separated key=value, lists
//   comma-separated, one value per channel:
//     # issmpc dataset v1 inputs=q3 outputs=pH sample_time_s=10 u_min=12.5 u_max=17 y_min=5.9 y_max=9.2
//   inputs and outputs are required; sample_time_s (else DatasetImportOptions::sample_time_s) and the
//   pairs u_min/u_max, y_min/y_max (else taken from the training split as for .mat) are optional.
//   Line 2 is the header; after split,experiment,k,t_s it holds every input and output named on line 1
//   (in any order) and, optionally, `<output>_clean` for every output. Then one row per sample:
//     train,0,0,0,15.6,7.03,7.02
//   split ∈ {train, validation, test}; the rows of one experiment are contiguous with k = 0, 1, 2, …;
//   experiments of a split are numbered 0, 1, 2, … in file order; t_s = k·sample_time_s is informational.
//   `_clean` fields are empty for an experiment without a noise-free output. Numbers are written in the
//   shortest form that reads back to the same double (a round trip is exact); NaN/Inf are rejected.
//   Blank lines and further lines starting with '#' are ignored; names contain no spaces, commas, '=',
//   '#' or quotes.

struct DatasetImportOptions {
  double sample_time_s = 10.0;  ///< used when the file does not say
  /// The channels' names for .mat (which has none): input_names when it has one name per input of
  /// the file, else input_name for one input, input_name1, input_name2, … for several; the outputs alike.
  std::string input_name = "u";
  std::string output_name = "y";
  std::vector<std::string> input_names, output_names;
};

/// Reads a data set from a .mat or .csv file (by extension). Throws InputError naming the file and
/// variable on: missing file, unreadable/truncated/corrupt file, missing variable, empty split,
/// mismatched U/Y lengths, NaN or Inf. Normalisation is taken from U_min/U_max (and Y_min/Y_max if
/// present, else fitted on the training split).
Dataset LoadDataset(const std::string& path, const DatasetImportOptions& options = {});
/// Writes .mat or .csv by extension, atomically (temporary file, then rename).
void SaveDataset(const Dataset& dataset, const std::string& path);

}  // namespace issmpc

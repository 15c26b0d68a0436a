#pragma once
// Internal to the data layer: the data set's two file formats behind LoadDataset and SaveDataset
// (dataset_io.cpp picks one by extension; the formats are described in dataset.h): MATLAB .mat
// (dataset_mat.cpp) and the issmpc CSV long table (dataset_csv.cpp), and the normalisation rules both
// share (dataset_io.cpp).
#include <optional>
#include <string>

#include <Eigen/Core>

#include "issmpc/dataset.h"

namespace issmpc::internal {

/// The splits in file order.
inline constexpr Split kAllSplits[] = {Split::kTrain, Split::kValidation, Split::kTest};

/// The normalisation ranges a data set file gives (each pair present or absent together), and how
/// messages name them ("U_min/U_max", "u_min/u_max on line 1").
struct FileRanges {
  std::optional<Eigen::VectorXd> u_min, u_max, y_min, y_max;
  const char* u_names = "";
  const char* y_names = "";
};

/// Sets `d->normalization` from what the file gave and fills the rest as LoadDataset documents: u from
/// the training input's range, y fitted on the training output. Throws InputError naming `path` and
/// the file's variables when a range is unusable.
void SetNormalizationFromFile(Dataset* d, const std::string& path, FileRanges ranges);

/// A normalisation range worth writing: one finite interval with max > min per channel. Anything else
/// is left out of the file, so the loader derives it from the data instead of refusing the file.
bool UsableRange(const Eigen::VectorXd& lo, const Eigen::VectorXd& hi, int channels);

/// Reads a .mat data set (LoadDataset's documentation); `options` names the channels.
Dataset LoadMatDataset(const std::string& path, const DatasetImportOptions& options);
/// Writes a validated data set as a MAT v5 file; refuses (InputError) splits whose experiments differ
/// in length, before anything is written.
void SaveMatDataset(const Dataset& d, const std::string& path);

/// Reads an issmpc CSV data set; `options.sample_time_s` is used when line 1 does not give one.
Dataset LoadCsvDataset(const std::string& path, const DatasetImportOptions& options);
/// Writes a validated data set as an issmpc CSV file; refuses (InputError) names that cannot stand
/// unquoted in the header, before anything is written.
void SaveCsvDataset(const Dataset& d, const std::string& path);

}  // namespace issmpc::internal

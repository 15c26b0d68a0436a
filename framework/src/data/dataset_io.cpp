// Data set import/export (LoadDataset, SaveDataset): the format a path names, and what the formats
// share, the normalisation a file carries. The formats themselves are dataset_mat.cpp (.mat, through
// the MATIO wrapper of matio_file.h) and dataset_csv.cpp (the issmpc CSV long table).
#include <cmath>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <utility>

#include "dataset_formats.h"
#include "issmpc/dataset.h"
#include "issmpc/error.h"
#include "issmpc/text.h"

namespace issmpc {
namespace internal {

void SetNormalizationFromFile(Dataset* d, const std::string& path, FileRanges ranges) {
  const bool u_from_file = ranges.u_min.has_value();
  if (!u_from_file) {
    // The training split's input range stands in for the admissible one.
    const SplitSummary s = Summarize(d->train);
    ranges.u_min = s.u_min;
    ranges.u_max = s.u_max;
  }
  try {
    d->FitNormalization(*ranges.u_min, *ranges.u_max);
  } catch (const InputError& e) {
    if (!ranges.y_min || std::string(e.what()).find("output normalisation") == std::string::npos) {
      throw InputError(path + ": " + e.what() +
                       (u_from_file
                            ? std::string(" (from ") + ranges.u_names + ")"
                            : std::string(" (") + ranges.u_names + " not given: taken from the training input)"));
    }
    // The training output is unusable for fitting, but the file gives the y range explicitly.
    d->normalization.u_min = *ranges.u_min;
    d->normalization.u_max = *ranges.u_max;
  }
  if (!ranges.y_min) return;
  const Eigen::VectorXd& y_min = *ranges.y_min;
  const Eigen::VectorXd& y_max = *ranges.y_max;
  d->normalization.y_min = y_min;
  d->normalization.y_max = y_max;
  for (Eigen::Index i = 0; i < y_min.size(); ++i) {
    if (!std::isfinite(y_min(i)) || !std::isfinite(y_max(i)) || !(y_max(i) > y_min(i))) {
      throw InputError(path + ": output range [" + FormatDouble(y_min(i)) + ", " + FormatDouble(y_max(i)) + "] from " +
                       ranges.y_names + " is not a finite interval with max > min");
    }
  }
}

bool UsableRange(const Eigen::VectorXd& lo, const Eigen::VectorXd& hi, int channels) {
  if (lo.size() != channels || hi.size() != channels) return false;
  for (int i = 0; i < channels; ++i) {
    if (!std::isfinite(lo(i)) || !std::isfinite(hi(i)) || !(hi(i) > lo(i))) return false;
  }
  return true;
}

}  // namespace internal

namespace {

enum class Format { kMat, kCsv };

Format FormatOf(const std::string& path) {
  const std::string ext = Lower(std::filesystem::path(path).extension().string());
  if (ext == ".mat") return Format::kMat;
  if (ext == ".csv") return Format::kCsv;
  throw InputError(path + ": unknown data set file type " +
                   (ext.empty() ? std::string("(no extension)") : "'" + ext + "'") + " (allowed: .mat, .csv)");
}

}  // namespace

Dataset LoadDataset(const std::string& path, const DatasetImportOptions& options) {
  switch (FormatOf(path)) {
    case Format::kMat:
      return internal::LoadMatDataset(path, options);
    case Format::kCsv:
      return internal::LoadCsvDataset(path, options);
  }
  throw std::logic_error("unreachable");
}

void SaveDataset(const Dataset& dataset, const std::string& path) {
  const Format format = FormatOf(path);
  // A file the loader would refuse is not worth writing.
  dataset.Validate(path);
  switch (format) {
    case Format::kMat:
      internal::SaveMatDataset(dataset, path);
      return;
    case Format::kCsv:
      internal::SaveCsvDataset(dataset, path);
      return;
  }
}

}  // namespace issmpc

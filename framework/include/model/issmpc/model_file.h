#pragma once
// A model file of any model class (issmpc/model.h), read by one parser in two formats:
//   - "format": "issmpc-lstm", version 1: the paper's LSTM as the pipeline first wrote it, {"nx", "nu",
//     "ny", "weights", …}; its class is kLegacyModelClass (an optional "class" field must say so);
//   - "format": "issmpc-model", version 1: any class, {"class": "<model plugin>", "layers": [n_x, …],
//     "nu", "ny", "weights": {…the class's own…}, "normalization", optional "sample_time_s",
//     "input_names", "output_names", "certificate" (recomputed on load, stored for readers) and
//     "metadata"}.
// The model plugin named by "class" reads its weights (RecurrentModel::LoadWeights).
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "issmpc/dataset.h"
#include "issmpc/model.h"
#include "issmpc/plugin.h"

namespace issmpc {

/// The class of an "issmpc-lstm" file: the paper's LSTM, whose model plugin reads its weights.
inline constexpr char kLegacyModelClass[] = "lstm";

/// What every model file holds besides the class's weights and certificate: the normalisation of the
/// data the model was trained on, the plant's sample time and signal names, free-form metadata.
struct ModelFileEnvelope {
  Normalization normalization;
  double sample_time_s = 10.0;
  std::vector<std::string> input_names, output_names;
  std::map<std::string, std::string> metadata;
  /// Whether the file records sample_time_s / input_names and output_names (a file written before
  /// they existed does not: then sample_time_s is 10 and the names are u0…, y0…, and a run cannot
  /// check them against the plant). A file is written with a field only when it is recorded.
  bool records_sample_time = true;
  bool records_names = true;
};

struct ModelFile : ModelFileEnvelope {
  /// The file's format: "issmpc-model" (written by default), or "issmpc-lstm" (an old file read, written
  /// back in its own layout; only a one-layer model of kLegacyModelClass).
  std::string format = "issmpc-model";
  std::string model_class;                ///< the model plugin's name (its "class" field)
  std::unique_ptr<RecurrentModel> model;  ///< its weights, shape() as in the file
};

/// Reads and checks a model file of either format. Throws InputError naming the file and the field
/// (as LoadModelFile), and for an unknown "class" the registry's message (the model plugins loaded,
/// the closest name, the folders searched).
ModelFile LoadAnyModelFile(const std::string& path, const PluginRegistry& registry);
ModelFile ParseAnyModelFile(const std::string& text, const std::string& source, const PluginRegistry& registry);
/// Writes the file's format atomically, with the certificate computed for u_max = 1. Throws
/// std::invalid_argument for an "issmpc-lstm" file of another class or more than one layer.
void SaveAnyModelFile(const ModelFile& file, const std::string& path);

}  // namespace issmpc

#pragma once
// A model file of any model class (issmpc/model.h). Two formats are read:
//   - "format": "issmpc-lstm", version 1 (issmpc/lstm_io.h): the paper's LSTM; an optional
//     "class" field must then say "lstm";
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

struct ModelFile {
  std::string format = "issmpc-model";    ///< the file's format: "issmpc-model" or "issmpc-lstm" (read only)
  std::string model_class;                ///< the model plugin's name ("lstm", "gru", …)
  std::unique_ptr<RecurrentModel> model;  ///< its weights, shape() as in the file
  Normalization normalization;
  double sample_time_s = 10.0;
  std::vector<std::string> input_names, output_names;
  std::map<std::string, std::string> metadata;
  bool records_sample_time = true;  ///< as LstmModelFile's
  bool records_names = true;
};

/// Reads and checks a model file of either format. Throws InputError naming the file and the field
/// (as LoadModelFile), and for an unknown "class" the registry's message (the model plugins loaded,
/// the closest name, the folders searched).
ModelFile LoadAnyModelFile(const std::string& path, const PluginRegistry& registry);
ModelFile ParseAnyModelFile(const std::string& text, const std::string& source, const PluginRegistry& registry);
/// Writes the "issmpc-model" format atomically, with the certificate computed for u_max = 1.
void SaveAnyModelFile(const ModelFile& file, const std::string& path);

}  // namespace issmpc

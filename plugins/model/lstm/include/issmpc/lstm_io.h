#pragma once
// The model file: a documented JSON file holding an LSTM's weights, the normalisation of the data it
// was trained on, its certificate and free-form training metadata. Format (version 1):
// {
//   "format": "issmpc-lstm", "version": 1,
//   "nx": 7, "nu": 1, "ny": 1, "sample_time_s": 10, "input_names": ["q3"], "output_names": ["pH"],
//   (sample_time_s and the names are optional: the plant the model was identified on; a run refuses a
//    model whose sample time or signal names differ from its plant's)
//   "weights": { "W_f": [[..n_u..] × n_x], "W_i", "W_o", "W_c", "U_f": [[..n_x..] × n_x], "U_i", "U_o", "U_c",
//                "b_f": [..n_x..], "b_i", "b_o", "b_c", "C": [[..n_x..] × n_y], "b_y": [..n_y..] },
//   "normalization": { "u_min": [..], "u_max": [..], "y_min": [..], "y_max": [..] },
//   "certificate": { ... as `issmpc certify --json` prints; recomputed on load, stored for readers ... },
//   "metadata": { "trainer": "ceres", ... strings ... }
// }
// Matrices are lists of rows. Gate names follow the paper (f forget, i input, o output, c cell).
#include <map>
#include <string>
#include <vector>

#include "issmpc/certificate.h"
#include "issmpc/dataset.h"
#include "issmpc/lstm.h"
#include "issmpc/model_file.h"

namespace issmpc {

/// An LSTM's model file: its weights and the envelope every model file has (model_file.h).
struct LstmModelFile : ModelFileEnvelope {
  LstmModel model;
};

/// Writes the file atomically (the certificate is computed from the weights with u_max = 1).
void SaveModelFile(const LstmModelFile& file, const std::string& path);
/// Reads and checks a model file. Throws InputError naming the file and the field on: unreadable or
/// malformed JSON, wrong format/version, missing field, a matrix of the wrong shape, a non-finite
/// weight, an invalid normalisation.
LstmModelFile LoadModelFile(const std::string& path);
/// Parses from text (`source` names it in messages).
LstmModelFile ParseModelFile(const std::string& text, const std::string& source);
/// The model file's "weights" object of a network (JSON text), and back: LstmWeightsFromJson checks
/// every matrix's shape and finiteness for n_x, n_u, n_y and names `source` and the field in its
/// InputError (the `lstm` model plugin's LoadWeights).
std::string LstmWeightsJson(const LstmModel& model);
LstmModel LstmWeightsFromJson(const std::string& text, int nx, int nu, int ny, const std::string& source);
/// The certificate as JSON text (the figures `issmpc certify --json` prints).
std::string CertificateJson(const LstmCertificate& c, int indent = 2);
/// The certificate as `issmpc certify` prints it: Props. 1–2 in full, lines of text.
std::string CertificateReport(const LstmCertificate& c);

}  // namespace issmpc

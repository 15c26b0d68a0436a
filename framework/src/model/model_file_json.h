#pragma once
// Framework-internal (not installed): the JSON helpers of the model file formats (lstm_io.cpp,
// model_file.cpp) — matrices as lists of rows, located InputErrors naming the file and the field —
// and the part every model file shares: normalisation, sample time, signal names, metadata.
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "issmpc/dataset.h"
#include "issmpc/model_file.h"

namespace issmpc::model_file_json {
using nlohmann::json;

json Rows(const Eigen::MatrixXd& m);
json Vec(const Eigen::VectorXd& v);
/// InputError "<source>: model file field '<field>' <what>".
[[noreturn]] void Bad(const std::string& source, const std::string& field, const std::string& what);
/// j[key], or Bad(…, "is missing") naming path.key.
const json& Field(const json& j, const std::string& key, const std::string& source, const std::string& path);
double Number(const json& j, const std::string& source, const std::string& field);
Eigen::MatrixXd ReadRows(const json& j, int rows, int cols, const std::string& source, const std::string& field);
Eigen::VectorXd ReadVec(const json& j, int n, const std::string& source, const std::string& field);
/// An integer field in [1, 10000].
int Dim(const json& j, const std::string& key, const std::string& source);

/// What every model file holds besides the class's weights and certificate (model_file.h).
using Envelope = ModelFileEnvelope;
/// Reads and checks the envelope of a file for n_u inputs and n_y outputs.
Envelope ReadEnvelope(const json& j, int nu, int ny, const std::string& source);
/// Throws std::runtime_error "refusing to save <path>: …" for an envelope LoadModelFile would refuse.
void CheckEnvelopeForSave(const Envelope& e, int nu, int ny, const std::string& path);
/// Writes the envelope's fields into j (sample time and names only when recorded).
void WriteEnvelope(const Envelope& e, json* j);

}  // namespace issmpc::model_file_json

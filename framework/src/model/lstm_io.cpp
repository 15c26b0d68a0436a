#include "issmpc/lstm_io.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <utility>

#include <nlohmann/json.hpp>

#include "issmpc/error.h"
#include "issmpc/files.h"
#include "model_file_json.h"

namespace issmpc {
namespace {
using nlohmann::json;
using namespace model_file_json;  // NOLINT(google-build-using-namespace): the file format's helpers

const char* kGateNames[4] = {"f", "i", "o", "c"};

json Mat2(const Eigen::Matrix2d& m) { return Rows(m); }

json CertificateToJson(const LstmCertificate& c) {
  const LstmBounds& b = c.bounds;
  return {{"u_max", c.u_max},
          {"sigma_g_f", b.sigma_g_f},
          {"sigma_g_i", b.sigma_g_i},
          {"sigma_g_o", b.sigma_g_o},
          {"sigma_c_c", b.sigma_c_c},
          {"sigma_c_x", c.sigma_c_x},
          {"norm_U_f", b.norm_U_f},
          {"norm_U_i", b.norm_U_i},
          {"norm_U_o", b.norm_U_o},
          {"norm_U_c", b.norm_U_c},
          {"A", Mat2(c.A)},
          {"rho_a", c.rho_A},
          {"iss_residual", c.iss_residual},
          {"iss", c.iss},
          {"alpha", c.alpha},
          {"A_delta", Mat2(c.A_delta)},
          {"rho_a_delta", c.rho_A_delta},
          {"r1", c.r1},
          {"r2", c.r2},
          {"delta_iss", c.delta_iss},
          {"x_bound", c.x_bound}};
}

json WeightsToJson(const LstmModel& m) {
  json w;
  for (int g = 0; g < 4; ++g) {
    const auto gate = static_cast<LstmGate>(g);
    w[std::string("W_") + kGateNames[g]] = Rows(m.Wg(gate));
    w[std::string("U_") + kGateNames[g]] = Rows(m.Ug(gate));
    w[std::string("b_") + kGateNames[g]] = Vec(m.bg(gate));
  }
  w["C"] = Rows(m.C);
  w["b_y"] = Vec(m.b_y);
  return w;
}

LstmModel WeightsFromJson(const json& w, int nx, int nu, int ny, const std::string& source) {
  LstmModel model(nx, nu, ny);
  for (int g = 0; g < 4; ++g) {
    const auto gate = static_cast<LstmGate>(g);
    const std::string W = std::string("W_") + kGateNames[g], U = std::string("U_") + kGateNames[g],
                      b = std::string("b_") + kGateNames[g];
    model.Wg(gate) = ReadRows(Field(w, W, source, "weights"), nx, nu, source, "weights." + W);
    model.Ug(gate) = ReadRows(Field(w, U, source, "weights"), nx, nx, source, "weights." + U);
    model.bg(gate) = ReadVec(Field(w, b, source, "weights"), nx, source, "weights." + b);
  }
  model.C = ReadRows(Field(w, "C", source, "weights"), ny, nx, source, "weights.C");
  model.b_y = ReadVec(Field(w, "b_y", source, "weights"), ny, source, "weights.b_y");
  return model;
}

}  // namespace

std::string LstmWeightsJson(const LstmModel& model) { return WeightsToJson(model).dump(); }

LstmModel LstmWeightsFromJson(const std::string& text, int nx, int nu, int ny, const std::string& source) {
  json w;
  try {
    w = json::parse(text);
  } catch (const json::exception& e) {
    throw InputError(source + ": the weights are not valid JSON (" + PrintableText(e.what()) + ")");
  }
  if (!w.is_object()) Bad(source, "weights", "must be a JSON object");
  return WeightsFromJson(w, nx, nu, ny, source);
}

std::string CertificateJson(const LstmCertificate& c, int indent) { return CertificateToJson(c).dump(indent); }

namespace {

/// The file's "format" is "issmpc-lstm" (version 1) and its optional "class" is "lstm"; a file of the
/// generic format names its class in the message (the caller needs an LSTM).
void CheckLstmFormat(const json& j, const std::string& source) {
  const json& fmt = Field(j, "format", source, "");
  if (fmt.is_string() && fmt.get<std::string>() == "issmpc-model") {
    const std::string cls = j.contains("class") && j["class"].is_string() ? j["class"].get<std::string>() : "?";
    if (cls != "lstm") {
      Bad(source, "class", "is '" + cls + "': this needs the paper's LSTM (a file of class lstm, format issmpc-lstm)");
    }
    Bad(source, "format", R"(is "issmpc-model"; an LSTM file here has "format": "issmpc-lstm")");
  }
  if (!fmt.is_string() || fmt.get<std::string>() != "issmpc-lstm") Bad(source, "format", "must be \"issmpc-lstm\"");
  const json& ver = Field(j, "version", source, "");
  if (!ver.is_number_integer() || ver.get<std::int64_t>() != 1)
    Bad(source, "version", "must be 1 (this issmpc reads version 1)");
  if (j.contains("class") && (!j["class"].is_string() || j["class"].get<std::string>() != "lstm")) {
    Bad(source, "class", "must be \"lstm\" in an issmpc-lstm file");
  }
}

}  // namespace

void SaveModelFile(const LstmModelFile& f, const std::string& path) {
  const LstmModel& m = f.model;
  if (!m.AllFinite()) throw std::runtime_error("refusing to save " + path + ": the model has non-finite weights");
  // Never write a file that LoadModelFile would refuse.
  const Envelope e = EnvelopeOf(f);
  CheckEnvelopeForSave(e, m.nu(), m.ny(), path);
  json j;
  j["format"] = "issmpc-lstm";
  j["version"] = 1;
  j["class"] = "lstm";
  j["nx"] = m.nx();
  j["nu"] = m.nu();
  j["ny"] = m.ny();
  j["weights"] = WeightsToJson(m);
  WriteEnvelope(e, &j);
  j["certificate"] = CertificateToJson(Certify(m, 1.0));
  WriteFileAtomic(path, j.dump(2) + "\n");
}

LstmModelFile ParseModelFile(const std::string& text, const std::string& source) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::exception& e) {
    // The parser quotes the bytes it stopped at, which for a binary file are not printable.
    throw InputError(source + ": not a valid JSON model file (" + PrintableText(e.what()) + ")");
  }
  if (!j.is_object()) throw InputError(source + ": a model file must be a JSON object");
  CheckLstmFormat(j, source);
  const int nx = Dim(j, "nx", source), nu = Dim(j, "nu", source), ny = Dim(j, "ny", source);
  LstmModelFile f;
  f.model = WeightsFromJson(Field(j, "weights", source, ""), nx, nu, ny, source);
  AdoptEnvelope(ReadEnvelope(j, nu, ny, source), &f);
  return f;
}

LstmModelFile LoadModelFile(const std::string& path) { return ParseModelFile(ReadFile(path), path); }

}  // namespace issmpc

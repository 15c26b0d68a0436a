// The LSTM's model file (lstm_io.h): its "weights" object and certificate figures; the file itself is
// read and written by the framework's one model-file parser (issmpc/model_file.h), with a registry
// that knows the lstm class alone.
#include "issmpc/lstm_io.h"

#include <cstdio>
#include <stdexcept>
#include <utility>

#include <nlohmann/json.hpp>

#include "issmpc/error.h"
#include "issmpc/files.h"
#include "issmpc/model_file.h"
#include "issmpc/model_lstm.h"
#include "issmpc/model_weights.h"

namespace issmpc {
namespace {
using nlohmann::json;

const char* kGateNames[4] = {"f", "i", "o", "c"};

json Mat2(const Eigen::Matrix2d& m) {
  return json::array({json::array({m(0, 0), m(0, 1)}), json::array({m(1, 0), m(1, 1)})});
}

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

/// A registry holding the lstm model plugin alone: what LoadModelFile parses with.
const PluginRegistry& LstmRegistry() {
  static const PluginRegistry* registry = [] {
    auto* r = new PluginRegistry();  // NOLINT(cppcoreguidelines-owning-memory): lives as long as the program
    r->Add(LstmPluginDescriptor(), LstmPluginFactory());
    return r;
  }();
  return *registry;
}

}  // namespace

std::string LstmWeightsJson(const LstmModel& model) {
  WeightsWriter w;
  for (int g = 0; g < 4; ++g) {
    const auto gate = static_cast<LstmGate>(g);
    w.Matrix(std::string("W_") + kGateNames[g], model.Wg(gate));
    w.Matrix(std::string("U_") + kGateNames[g], model.Ug(gate));
    w.Vector(std::string("b_") + kGateNames[g], model.bg(gate));
  }
  w.Matrix("C", model.C);
  w.Vector("b_y", model.b_y);
  return w.Json();
}

LstmModel LstmWeightsFromJson(const std::string& text, int nx, int nu, int ny, const std::string& source) {
  const WeightsReader w(text, source);
  LstmModel model(nx, nu, ny);
  for (int g = 0; g < 4; ++g) {
    const auto gate = static_cast<LstmGate>(g);
    model.Wg(gate) = w.Matrix(std::string("W_") + kGateNames[g], nx, nu);
    model.Ug(gate) = w.Matrix(std::string("U_") + kGateNames[g], nx, nx);
    model.bg(gate) = w.Vector(std::string("b_") + kGateNames[g], nx);
  }
  model.C = w.Matrix("C", ny, nx);
  model.b_y = w.Vector("b_y", ny);
  return model;
}

std::string CertificateJson(const LstmCertificate& c, int indent) { return CertificateToJson(c).dump(indent); }

std::string CertificateReport(const LstmCertificate& c) {
  const LstmBounds& b = c.bounds;
  char line[512];
  std::string out = "  bounds (eqs. model:bound:*, docs/paper-notes.md#sigma-bar-norms):\n";
  std::snprintf(line, sizeof line,
                "    sigma_g^f = %.4f   sigma_g^i = %.4f   sigma_g^o = %.4f   sigma_c^c = %.4f   sigma_c^x = %.4f\n",
                b.sigma_g_f, b.sigma_g_i, b.sigma_g_o, b.sigma_c_c, c.sigma_c_x);
  out += line;
  std::snprintf(line, sizeof line, "    ||U_f|| = %.4f   ||U_i|| = %.4f   ||U_o|| = %.4f   ||U_c|| = %.4f\n",
                b.norm_U_f, b.norm_U_i, b.norm_U_o, b.norm_U_c);
  out += line;
  std::snprintf(line, sizeof line, "    invariant set of x: |x_j| <= %.4f\n", c.x_bound);
  out += line;
  std::snprintf(line, sizeof line,
                "  ISS (Thm 1, Prop 1):  A = [[%.4f, %.4f], [%.4f, %.4f]]  rho(A) = %.4f  residual %+.4f  -> %s\n",
                c.A(0, 0), c.A(0, 1), c.A(1, 0), c.A(1, 1), c.rho_A, c.iss_residual, c.iss ? "ISS" : "not certified");
  out += line;
  std::snprintf(line, sizeof line,
                "  dISS (Thm 2, Prop 2): alpha = %.4f  A_delta = [[%.4f, %.4f], [%.4f, %.4f]]  rho(A_delta) = %.4f\n",
                c.alpha, c.A_delta(0, 0), c.A_delta(0, 1), c.A_delta(1, 0), c.A_delta(1, 1), c.rho_A_delta);
  out += line;
  std::snprintf(line, sizeof line, "                        r1 = %+.4f  r2 = %+.4f  -> %s\n", c.r1, c.r2,
                c.delta_iss ? "deltaISS (and so ISS, Corollary 1)" : "not certified");
  return out + line;
}

void SaveModelFile(const LstmModelFile& f, const std::string& path) {
  ModelFile file;
  file.format = "issmpc-lstm";
  file.model_class = kLstmClass;
  file.model = MakeLstmRecurrentModel(f.model);
  static_cast<ModelFileEnvelope&>(file) = f;  // the fields every model file has
  SaveAnyModelFile(file, path);
}

LstmModelFile ParseModelFile(const std::string& text, const std::string& source) {
  // A file of another class is named as such (the LSTM registry knows no other class).
  const json j = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_object() && j.contains("class") && j["class"].is_string() && j["class"] != kLstmClass) {
    throw InputError(source + ": model file field 'class' is '" + j["class"].get<std::string>() +
                     "': this needs the paper's LSTM (a file of class lstm)");
  }
  const ModelFile file = ParseAnyModelFile(text, source, LstmRegistry());
  LstmModelFile f;
  f.model = LstmModelOf(*file.model);
  static_cast<ModelFileEnvelope&>(f) = file;
  return f;
}

LstmModelFile LoadModelFile(const std::string& path) { return ParseModelFile(ReadFile(path), path); }

}  // namespace issmpc

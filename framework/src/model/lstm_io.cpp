#include "issmpc/lstm_io.h"

#include <algorithm>
#include <cmath>

#include <nlohmann/json.hpp>

#include "issmpc/error.h"
#include "issmpc/files.h"

namespace issmpc {
namespace {
using nlohmann::json;

const char* kGateNames[4] = {"f", "i", "o", "c"};

json Rows(const Eigen::MatrixXd& m) {
  json j = json::array();
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    json row = json::array();
    for (Eigen::Index c = 0; c < m.cols(); ++c) row.push_back(m(r, c));
    j.push_back(row);
  }
  return j;
}
json Vec(const Eigen::VectorXd& v) {
  json j = json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) j.push_back(v[i]);
  return j;
}
json Mat2(const Eigen::Matrix2d& m) { return Rows(m); }

[[noreturn]] void Bad(const std::string& source, const std::string& field, const std::string& what) {
  throw InputError(source + ": model file field '" + field + "' " + what);
}

const json& Field(const json& j, const std::string& key, const std::string& source, const std::string& path) {
  if (!j.is_object() || !j.contains(key)) Bad(source, path.empty() ? key : path + "." + key, "is missing");
  return j.at(key);
}

double Number(const json& j, const std::string& source, const std::string& field) {
  if (!j.is_number()) Bad(source, field, "must be a number");
  const double v = j.get<double>();
  if (!std::isfinite(v)) Bad(source, field, "is not finite");
  return v;
}

Eigen::MatrixXd ReadRows(const json& j, int rows, int cols, const std::string& source, const std::string& field) {
  if (!j.is_array() || static_cast<int>(j.size()) != rows) {
    Bad(source, field, "must be a list of " + std::to_string(rows) + " rows (" + std::to_string(rows) + " × " +
                           std::to_string(cols) + ")" + (j.is_array() ? ", got " + std::to_string(j.size()) + " rows" : ""));
  }
  Eigen::MatrixXd m(rows, cols);
  for (int r = 0; r < rows; ++r) {
    const json& row = j[r];
    if (!row.is_array() || static_cast<int>(row.size()) != cols) {
      Bad(source, field + "[" + std::to_string(r) + "]", "must hold " + std::to_string(cols) + " numbers (" +
                                                             std::to_string(rows) + " × " + std::to_string(cols) + ")");
    }
    for (int c = 0; c < cols; ++c) {
      if (row[c].is_null()) Bad(source, field + "[" + std::to_string(r) + "][" + std::to_string(c) + "]", "is not finite (null/NaN)");
      m(r, c) = Number(row[c], source, field + "[" + std::to_string(r) + "][" + std::to_string(c) + "]");
    }
  }
  return m;
}

Eigen::VectorXd ReadVec(const json& j, int n, const std::string& source, const std::string& field) {
  if (!j.is_array() || static_cast<int>(j.size()) != n) {
    Bad(source, field, "must be a list of " + std::to_string(n) + " numbers" +
                           (j.is_array() ? ", got " + std::to_string(j.size()) : ""));
  }
  Eigen::VectorXd v(n);
  for (int i = 0; i < n; ++i) {
    if (j[i].is_null()) Bad(source, field + "[" + std::to_string(i) + "]", "is not finite (null/NaN)");
    v[i] = Number(j[i], source, field + "[" + std::to_string(i) + "]");
  }
  return v;
}

int Dim(const json& j, const std::string& key, const std::string& source) {
  const json& v = Field(j, key, source, "");
  if (!v.is_number_integer()) Bad(source, key, "must be an integer >= 1 and <= 10000");
  const std::int64_t n = v.get<std::int64_t>();
  if (n < 1 || n > 10000) Bad(source, key, "must be an integer >= 1 and <= 10000, got " + std::to_string(n));
  return static_cast<int>(n);
}

json CertificateToJson(const LstmCertificate& c) {
  const LstmBounds& b = c.bounds;
  return {{"u_max", c.u_max},
          {"sigma_g_f", b.sigma_g_f}, {"sigma_g_i", b.sigma_g_i}, {"sigma_g_o", b.sigma_g_o},
          {"sigma_c_c", b.sigma_c_c}, {"sigma_c_x", c.sigma_c_x},
          {"norm_U_f", b.norm_U_f}, {"norm_U_i", b.norm_U_i}, {"norm_U_o", b.norm_U_o}, {"norm_U_c", b.norm_U_c},
          {"A", Mat2(c.A)}, {"rho_a", c.rho_A}, {"iss_residual", c.iss_residual}, {"iss", c.iss},
          {"alpha", c.alpha}, {"A_delta", Mat2(c.A_delta)}, {"rho_a_delta", c.rho_A_delta},
          {"r1", c.r1}, {"r2", c.r2}, {"delta_iss", c.delta_iss}, {"x_bound", c.x_bound}};
}

}  // namespace

std::string CertificateJson(const LstmCertificate& c, int indent) { return CertificateToJson(c).dump(indent); }

void SaveModelFile(const LstmModelFile& f, const std::string& path) {
  const LstmModel& m = f.model;
  if (!m.AllFinite()) throw std::runtime_error("refusing to save " + path + ": the model has non-finite weights");
  // Never write a file that LoadModelFile would refuse.
  const Normalization& nz = f.normalization;
  if (!nz.valid() || nz.u_min.size() != m.nu() || nz.u_max.size() != m.nu() || nz.y_min.size() != m.ny() ||
      nz.y_max.size() != m.ny()) {
    throw std::runtime_error("refusing to save " + path + ": the normalization (model file field 'normalization') must have " + std::to_string(m.nu()) +
                             " input and " + std::to_string(m.ny()) + " output channel(s) with max > min");
  }
  if ((!f.input_names.empty() && static_cast<int>(f.input_names.size()) != m.nu()) ||
      (!f.output_names.empty() && static_cast<int>(f.output_names.size()) != m.ny())) {
    throw std::runtime_error("refusing to save " + path + ": the input/output names do not match n_u/n_y");
  }
  json w;
  for (int g = 0; g < 4; ++g) {
    const auto gate = static_cast<LstmGate>(g);
    w[std::string("W_") + kGateNames[g]] = Rows(m.Wg(gate));
    w[std::string("U_") + kGateNames[g]] = Rows(m.Ug(gate));
    w[std::string("b_") + kGateNames[g]] = Vec(m.bg(gate));
  }
  w["C"] = Rows(m.C);
  w["b_y"] = Vec(m.b_y);
  json j;
  j["format"] = "issmpc-lstm";
  j["version"] = 1;
  j["nx"] = m.nx();
  j["nu"] = m.nu();
  j["ny"] = m.ny();
  if (f.records_sample_time) j["sample_time_s"] = f.sample_time_s;
  if (f.records_names) {
    j["input_names"] = f.input_names;
    j["output_names"] = f.output_names;
  }
  j["weights"] = w;
  j["normalization"] = {{"u_min", Vec(f.normalization.u_min)}, {"u_max", Vec(f.normalization.u_max)},
                        {"y_min", Vec(f.normalization.y_min)}, {"y_max", Vec(f.normalization.y_max)}};
  j["certificate"] = CertificateToJson(Certify(m, 1.0));
  j["metadata"] = f.metadata;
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
  const json& fmt = Field(j, "format", source, "");
  if (!fmt.is_string() || fmt.get<std::string>() != "issmpc-lstm") Bad(source, "format", "must be \"issmpc-lstm\"");
  const json& ver = Field(j, "version", source, "");
  if (!ver.is_number_integer() || ver.get<int>() != 1) Bad(source, "version", "must be 1 (this issmpc reads version 1)");
  const int nx = Dim(j, "nx", source), nu = Dim(j, "nu", source), ny = Dim(j, "ny", source);
  LstmModelFile f;
  f.model = LstmModel(nx, nu, ny);
  const json& w = Field(j, "weights", source, "");
  for (int g = 0; g < 4; ++g) {
    const auto gate = static_cast<LstmGate>(g);
    const std::string W = std::string("W_") + kGateNames[g], U = std::string("U_") + kGateNames[g],
                      b = std::string("b_") + kGateNames[g];
    f.model.Wg(gate) = ReadRows(Field(w, W, source, "weights"), nx, nu, source, "weights." + W);
    f.model.Ug(gate) = ReadRows(Field(w, U, source, "weights"), nx, nx, source, "weights." + U);
    f.model.bg(gate) = ReadVec(Field(w, b, source, "weights"), nx, source, "weights." + b);
  }
  f.model.C = ReadRows(Field(w, "C", source, "weights"), ny, nx, source, "weights.C");
  f.model.b_y = ReadVec(Field(w, "b_y", source, "weights"), ny, source, "weights.b_y");
  const json& nz = Field(j, "normalization", source, "");
  f.normalization.u_min = ReadVec(Field(nz, "u_min", source, "normalization"), nu, source, "normalization.u_min");
  f.normalization.u_max = ReadVec(Field(nz, "u_max", source, "normalization"), nu, source, "normalization.u_max");
  f.normalization.y_min = ReadVec(Field(nz, "y_min", source, "normalization"), ny, source, "normalization.y_min");
  f.normalization.y_max = ReadVec(Field(nz, "y_max", source, "normalization"), ny, source, "normalization.y_max");
  if (!f.normalization.valid()) Bad(source, "normalization", "must have max > min for every channel");
  f.records_sample_time = j.contains("sample_time_s");
  if (f.records_sample_time) {
    f.sample_time_s = Number(j["sample_time_s"], source, "sample_time_s");
    if (!(f.sample_time_s > 0)) Bad(source, "sample_time_s", "must be > 0");
  }
  // Names that are absent, not a list of n strings, count as not recorded (u0…, y0…).
  auto names = [&](const char* key, int n, const char* prefix, bool* recorded) {
    std::vector<std::string> out;
    if (j.contains(key) && j[key].is_array()) {
      for (const auto& s : j[key]) out.push_back(s.is_string() ? s.get<std::string>() : std::string());
    }
    *recorded = static_cast<int>(out.size()) == n &&
                std::none_of(out.begin(), out.end(), [](const std::string& s) { return s.empty(); });
    if (static_cast<int>(out.size()) != n) {
      out.clear();
      for (int i = 0; i < n; ++i) out.push_back(prefix + std::to_string(i));
    }
    return out;
  };
  bool inputs_named = false, outputs_named = false;
  f.input_names = names("input_names", nu, "u", &inputs_named);
  f.output_names = names("output_names", ny, "y", &outputs_named);
  f.records_names = inputs_named && outputs_named;
  if (j.contains("metadata") && j["metadata"].is_object()) {
    for (const auto& [k, v] : j["metadata"].items()) f.metadata[k] = v.is_string() ? v.get<std::string>() : v.dump();
  }
  return f;
}

LstmModelFile LoadModelFile(const std::string& path) { return ParseModelFile(ReadFile(path), path); }

}  // namespace issmpc

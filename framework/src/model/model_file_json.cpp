// The model files' shared JSON helpers and envelope (model_file_json.h).
#include "model_file_json.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "issmpc/error.h"

namespace issmpc::model_file_json {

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
    Bad(source, field,
        "must be a list of " + std::to_string(rows) + " rows (" + std::to_string(rows) + " × " + std::to_string(cols) +
            ")" + (j.is_array() ? ", got " + std::to_string(j.size()) + " rows" : ""));
  }
  Eigen::MatrixXd m(rows, cols);
  for (int r = 0; r < rows; ++r) {
    const json& row = j[r];
    if (!row.is_array() || static_cast<int>(row.size()) != cols) {
      Bad(source, field + "[" + std::to_string(r) + "]",
          "must hold " + std::to_string(cols) + " numbers (" + std::to_string(rows) + " × " + std::to_string(cols) +
              ")");
    }
    for (int c = 0; c < cols; ++c) {
      if (row[c].is_null())
        Bad(source, field + "[" + std::to_string(r) + "][" + std::to_string(c) + "]", "is not finite (null/NaN)");
      m(r, c) = Number(row[c], source, field + "[" + std::to_string(r) + "][" + std::to_string(c) + "]");
    }
  }
  return m;
}

Eigen::VectorXd ReadVec(const json& j, int n, const std::string& source, const std::string& field) {
  if (!j.is_array() || static_cast<int>(j.size()) != n) {
    Bad(source, field,
        "must be a list of " + std::to_string(n) + " numbers" +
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

Envelope ReadEnvelope(const json& j, int nu, int ny, const std::string& source) {
  Envelope e;
  const json& nz = Field(j, "normalization", source, "");
  e.normalization.u_min = ReadVec(Field(nz, "u_min", source, "normalization"), nu, source, "normalization.u_min");
  e.normalization.u_max = ReadVec(Field(nz, "u_max", source, "normalization"), nu, source, "normalization.u_max");
  e.normalization.y_min = ReadVec(Field(nz, "y_min", source, "normalization"), ny, source, "normalization.y_min");
  e.normalization.y_max = ReadVec(Field(nz, "y_max", source, "normalization"), ny, source, "normalization.y_max");
  if (!e.normalization.valid()) Bad(source, "normalization", "must have max > min for every channel");
  e.records_sample_time = j.contains("sample_time_s");
  if (e.records_sample_time) {
    e.sample_time_s = Number(j["sample_time_s"], source, "sample_time_s");
    if (!(e.sample_time_s > 0)) Bad(source, "sample_time_s", "must be > 0");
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
  e.input_names = names("input_names", nu, "u", &inputs_named);
  e.output_names = names("output_names", ny, "y", &outputs_named);
  e.records_names = inputs_named && outputs_named;
  if (j.contains("metadata") && j["metadata"].is_object()) {
    for (const auto& [k, v] : j["metadata"].items()) e.metadata[k] = v.is_string() ? v.get<std::string>() : v.dump();
  }
  return e;
}

void CheckEnvelopeForSave(const Envelope& e, int nu, int ny, const std::string& path) {
  const Normalization& nz = e.normalization;
  if (!nz.valid() || nz.u_min.size() != nu || nz.u_max.size() != nu || nz.y_min.size() != ny || nz.y_max.size() != ny) {
    throw std::runtime_error("refusing to save " + path +
                             ": the normalization (model file field 'normalization') must have " + std::to_string(nu) +
                             " input and " + std::to_string(ny) + " output channel(s) with max > min");
  }
  if ((!e.input_names.empty() && static_cast<int>(e.input_names.size()) != nu) ||
      (!e.output_names.empty() && static_cast<int>(e.output_names.size()) != ny)) {
    throw std::runtime_error("refusing to save " + path + ": the input/output names do not match n_u/n_y");
  }
}

void WriteEnvelope(const Envelope& e, json* j) {
  if (e.records_sample_time) (*j)["sample_time_s"] = e.sample_time_s;
  if (e.records_names) {
    (*j)["input_names"] = e.input_names;
    (*j)["output_names"] = e.output_names;
  }
  (*j)["normalization"] = {{"u_min", Vec(e.normalization.u_min)},
                           {"u_max", Vec(e.normalization.u_max)},
                           {"y_min", Vec(e.normalization.y_min)},
                           {"y_max", Vec(e.normalization.y_max)}};
  (*j)["metadata"] = e.metadata;
}

}  // namespace issmpc::model_file_json

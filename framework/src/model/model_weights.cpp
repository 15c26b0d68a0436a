// The "weights" object of a model file for any model class (model_weights.h), on the located readers
// of the model file formats (model_file_json.h).
#include "issmpc/model_weights.h"

#include <utility>

#include <nlohmann/json.hpp>

#include "issmpc/error.h"
#include "issmpc/files.h"
#include "model_file_json.h"

namespace issmpc {
namespace mfj = model_file_json;

namespace {
nlohmann::json ParseWeights(const std::string& weights_json, const std::string& source) {
  nlohmann::json w;
  try {
    w = nlohmann::json::parse(weights_json);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(source + ": the weights are not valid JSON (" + PrintableText(e.what()) + ")");
  }
  if (!w.is_object()) mfj::Bad(source, "weights", "must be a JSON object");
  return w;
}
}  // namespace

struct WeightsReader::Impl {
  Impl(nlohmann::json w, std::string s) : weights(std::move(w)), source(std::move(s)) {}
  nlohmann::json weights;
  std::string source;
};

WeightsReader::WeightsReader(const std::string& weights_json, const std::string& source)
    : impl_(std::make_unique<Impl>(ParseWeights(weights_json, source), source)) {}

WeightsReader::~WeightsReader() = default;

Eigen::MatrixXd WeightsReader::Matrix(const std::string& name, int rows, int cols) const {
  const nlohmann::json& j = mfj::Field(impl_->weights, name, impl_->source, "weights");
  return mfj::ReadRows(j, rows, cols, impl_->source, "weights." + name);
}

Eigen::VectorXd WeightsReader::Vector(const std::string& name, int size) const {
  const nlohmann::json& j = mfj::Field(impl_->weights, name, impl_->source, "weights");
  return mfj::ReadVec(j, size, impl_->source, "weights." + name);
}

std::vector<std::string> WeightsReader::Objects(const std::string& name, int count) const {
  const nlohmann::json& j = mfj::Field(impl_->weights, name, impl_->source, "weights");
  const auto all_objects = [&j] {
    for (const nlohmann::json& o : j)
      if (!o.is_object()) return false;
    return true;
  };
  if (!j.is_array() || j.size() != static_cast<std::size_t>(count) || !all_objects()) {
    mfj::Bad(impl_->source, "weights." + name, "must list the weights of the " + std::to_string(count) + " layers");
  }
  std::vector<std::string> out;
  out.reserve(j.size());
  for (const nlohmann::json& o : j) out.push_back(o.dump());
  return out;
}

struct WeightsWriter::Impl {
  explicit Impl(nlohmann::json w) : weights(std::move(w)) {}
  nlohmann::json weights;
};

WeightsWriter::WeightsWriter() : impl_(std::make_unique<Impl>(nlohmann::json::object())) {}
WeightsWriter::~WeightsWriter() = default;

void WeightsWriter::Matrix(const std::string& name, const Eigen::MatrixXd& m) { impl_->weights[name] = mfj::Rows(m); }
void WeightsWriter::Vector(const std::string& name, const Eigen::VectorXd& v) { impl_->weights[name] = mfj::Vec(v); }
void WeightsWriter::Objects(const std::string& name, const std::vector<std::string>& objects_json) {
  nlohmann::json list = nlohmann::json::array();
  for (const std::string& o : objects_json) list.push_back(nlohmann::json::parse(o));
  impl_->weights[name] = std::move(list);
}
std::string WeightsWriter::Json() const { return impl_->weights.dump(); }

}  // namespace issmpc

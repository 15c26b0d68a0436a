// Model files of any model class (model_file.h): the generic "issmpc-model" format, and the
// paper's "issmpc-lstm" format read through the `lstm` model plugin.
#include "issmpc/model_file.h"

#include <cstdint>
#include <stdexcept>
#include <string>
#include <utility>

#include <nlohmann/json.hpp>

#include "issmpc/error.h"
#include "issmpc/files.h"
#include "model_file_json.h"

namespace issmpc {
namespace {
using nlohmann::json;
using namespace model_file_json;  // NOLINT(google-build-using-namespace): the file format's helpers

/// The shape of a file: "layers" (issmpc-model) or "nx" (issmpc-lstm), with "nu" and "ny".
ModelShape ShapeOf(const json& j, bool generic, const std::string& source) {
  ModelShape shape;
  shape.nu = Dim(j, "nu", source);
  shape.ny = Dim(j, "ny", source);
  if (!generic) {
    shape.layers = {Dim(j, "nx", source)};
    return shape;
  }
  const json& layers = Field(j, "layers", source, "");
  if (!layers.is_array() || layers.empty() || layers.size() > 8) {
    Bad(source, "layers", "must list the state size of each layer (1 to 8 integers)");
  }
  shape.layers.clear();
  for (std::size_t l = 0; l < layers.size(); ++l) {
    const std::string field = "layers[" + std::to_string(l) + "]";
    if (!layers[l].is_number_integer() || layers[l].get<std::int64_t>() < 1 || layers[l].get<std::int64_t>() > 1000) {
      Bad(source, field, "must be an integer >= 1 and <= 1000");
    }
    shape.layers.push_back(layers[l].get<int>());
  }
  return shape;
}

}  // namespace

ModelFile ParseAnyModelFile(const std::string& text, const std::string& source, const PluginRegistry& registry) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::exception& e) {
    throw InputError(source + ": not a valid JSON model file (" + PrintableText(e.what()) + ")");
  }
  if (!j.is_object()) throw InputError(source + ": a model file must be a JSON object");
  const json& fmt = Field(j, "format", source, "");
  const bool generic = fmt.is_string() && fmt.get<std::string>() == "issmpc-model";
  if (!generic && !(fmt.is_string() && fmt.get<std::string>() == "issmpc-lstm")) {
    Bad(source, "format", R"(must be "issmpc-model" (any model class) or "issmpc-lstm" (the paper's LSTM))");
  }
  const json& ver = Field(j, "version", source, "");
  if (!ver.is_number_integer() || ver.get<std::int64_t>() != 1)
    Bad(source, "version", "must be 1 (this issmpc reads version 1)");
  ModelFile f;
  f.format = fmt.get<std::string>();
  f.model_class = kLegacyModelClass;  // issmpc-lstm files before the class field
  if (generic || j.contains("class")) {
    const json& cls = Field(j, "class", source, "");
    if (!cls.is_string() || cls.get<std::string>().empty())
      Bad(source, "class", "must name a model plugin (e.g. \"gru\")");
    f.model_class = cls.get<std::string>();
    if (!generic && f.model_class != kLegacyModelClass) {
      Bad(source, "class", std::string("must be \"") + kLegacyModelClass + "\" in an issmpc-lstm file");
    }
  }
  if (!registry.Has(PluginCategory::kModel, f.model_class)) {
    Bad(source, "class",
        "names no loaded model plugin: " + registry.UnknownPluginMessage(PluginCategory::kModel, f.model_class));
  }
  const ModelShape shape = ShapeOf(j, generic, source);
  f.model = registry.CreateWithDefaults<RecurrentModel>(f.model_class);
  f.model->LoadWeights(shape, Field(j, "weights", source, "").dump(), source);
  static_cast<ModelFileEnvelope&>(f) = ReadEnvelope(j, shape.nu, shape.ny, source);
  return f;
}

ModelFile LoadAnyModelFile(const std::string& path, const PluginRegistry& registry) {
  return ParseAnyModelFile(ReadFile(path), path, registry);
}

void SaveAnyModelFile(const ModelFile& f, const std::string& path) {
  if (!f.model) throw std::invalid_argument("SaveAnyModelFile: no model");
  if (!f.model->AllFinite())
    throw std::runtime_error("refusing to save " + path + ": the model has non-finite weights");
  const Envelope& e = f;
  const ModelShape& shape = f.model->shape();
  CheckEnvelopeForSave(e, shape.nu, shape.ny, path);
  const bool legacy = f.format == "issmpc-lstm";
  if (legacy && (f.model_class != kLegacyModelClass || shape.layers.size() != 1)) {
    throw std::invalid_argument("SaveAnyModelFile: an issmpc-lstm file holds a one-layer " +
                                std::string(kLegacyModelClass) + ", not a '" + f.model_class + "' of " +
                                std::to_string(shape.layers.size()) + " layer(s)");
  }
  if (!legacy && f.format != "issmpc-model") {
    throw std::invalid_argument("SaveAnyModelFile: unknown format '" + f.format + "'");
  }
  json j;
  j["format"] = f.format;
  j["version"] = 1;
  j["class"] = f.model_class;
  if (legacy) {
    j["nx"] = shape.layers[0];
  } else {
    j["layers"] = shape.layers;
  }
  j["nu"] = shape.nu;
  j["ny"] = shape.ny;
  j["weights"] = json::parse(f.model->WeightsJson());
  WriteEnvelope(e, &j);
  if (f.model->Has(ModelCapability::kCertificate)) j["certificate"] = json::parse(f.model->Certify(1.0).json);
  WriteFileAtomic(path, j.dump(2) + "\n");
}

}  // namespace issmpc

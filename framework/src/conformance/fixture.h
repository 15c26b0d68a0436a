#pragma once
// The model the conformance checks run on: the certified pH LSTM of scenarios/models/ph_lstm_nx7.json
// (n_x = 7, n_u = n_y = 1, ρ(A_δ) = 0.95; see scenarios/models/README.md), compiled into the library
// so that `issmpc conformance` needs no data files wherever it is installed. It is read like any
// model file (issmpc/model_file.h), by the model plugin its file names (an issmpc-lstm file: the
// paper's LSTM), so the checks see it through the model seam only.
#include <memory>
#include <string>

#include "issmpc/model.h"
#include "issmpc/model_file.h"
#include "issmpc/plugin.h"

namespace issmpc::conformance {

/// The fixture's JSON text and the name its messages use.
const char* FixtureJson();
const char* FixtureSource();

/// The registry the checks build models with: `registry` when given, else one loaded once from the
/// default plugin folders (PluginRegistry::LoadDefault: next to the executable, $ISSMPC_PLUGIN_PATH).
const PluginRegistry& ModelRegistry(const PluginRegistry* registry = nullptr);
/// The fixture read with ModelRegistry(registry)'s model plugins (read once for the default
/// registry); throws std::runtime_error with the registry's message when the plugin of the fixture's
/// class is not loaded.
const ModelFile& FixtureModel();
ModelFile ReadFixture(const PluginRegistry* registry);
/// The fixture's model (a copy), as ReadFixture(registry) reads it.
std::unique_ptr<RecurrentModel> FixtureSeamModel(const PluginRegistry* registry = nullptr);

}  // namespace issmpc::conformance

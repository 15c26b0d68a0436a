#pragma once
// The model the conformance checks run on: the certified pH LSTM of scenarios/models/ph_lstm_nx7.json
// (n_x = 7, n_u = n_y = 1, ρ(A_δ) = 0.95; see scenarios/models/README.md), compiled into the library
// so that `issmpc conformance` needs no data files wherever it is installed.
#include <memory>

#include "issmpc/lstm_io.h"
#include "issmpc/model.h"
#include "issmpc/plugin.h"

namespace issmpc::conformance {

/// Parsed once, on first use.
const LstmModelFile& FixtureModel();

/// The registry the checks build models with: `registry` when given, else one loaded once from the
/// default plugin folders (PluginRegistry::LoadDefault: next to the executable, $ISSMPC_PLUGIN_PATH).
const PluginRegistry& ModelRegistry(const PluginRegistry* registry = nullptr);
/// The fixture as the `lstm` model plugin of ModelRegistry(registry) (θ copied exactly); throws
/// std::runtime_error when there is no `lstm` model plugin.
std::unique_ptr<RecurrentModel> FixtureSeamModel(const PluginRegistry* registry = nullptr);

}  // namespace issmpc::conformance

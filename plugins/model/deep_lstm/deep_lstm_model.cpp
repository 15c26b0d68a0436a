// The `deep_lstm` model plugin: a deep network of L ≥ 2 LSTM layers (docs/models.md#deep-networks),
// the StackedModel of plugins/model/stacked (issmpc/stacked_model.h) over layers of the `lstm` model plugin, which
// it gets from the plugin registry when a model is created. Layer ℓ > 1 is fed layer ℓ − 1's ξ⁺; the
// output is y = C ξ^L + b_y; the certificate is Props. 1–2 per layer (residuals layer<ℓ>.r1, .r2).
#include <utility>

#include "issmpc/plugin.h"
#include "issmpc/stacked_model.h"

ISSMPC_PLUGIN_ENTRY(registrar) {
  issmpc::PluginDescriptor descriptor;
  descriptor.name = "deep_lstm";
  descriptor.description =
      "A stack of 2 to 8 LSTM layers (docs/models.md#deep-networks, e.g. layers: [8, 8]), each fed the layer below's "
      "xi+, certified per layer (residuals layer<l>.r1, layer<l>.r2)";
  issmpc::AddStackedModelPlugin(registrar, std::move(descriptor), "lstm");
}

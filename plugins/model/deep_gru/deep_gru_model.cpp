// The `deep_gru` model plugin: a deep network of L ≥ 2 GRU layers (docs/models.md#deep-networks), the
// StackedModel of plugins/model/stacked (issmpc/stacked_model.h) over layers of the `gru` model plugin, which it
// gets from the plugin registry when a model is created. Layer ℓ > 1 is fed layer ℓ − 1's x⁺; the
// output is y = C x^L + b_y; the certificate is the GRU's per layer (residuals layer<ℓ>.nu_delta_iss).
#include <utility>

#include "issmpc/plugin.h"
#include "issmpc/stacked_model.h"

ISSMPC_PLUGIN_ENTRY(registrar) {
  issmpc::PluginDescriptor descriptor;
  descriptor.name = "deep_gru";
  descriptor.description =
      "A stack of 2 to 8 GRU layers (docs/models.md#deep-networks, e.g. layers: [8, 8]), each fed the layer below's "
      "x+, certified per layer (residuals layer<l>.nu_delta_iss)";
  issmpc::AddStackedModelPlugin(registrar, std::move(descriptor), "gru");
}

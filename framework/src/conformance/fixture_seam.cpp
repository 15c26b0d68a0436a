// The conformance fixture behind the model seam (fixture.h): the observer and MPC checks take a
// RecurrentModel, so the certified pH LSTM is handed to them as the `lstm` model plugin.
#include <mutex>
#include <stdexcept>

#include "fixture.h"

namespace issmpc::conformance {

const PluginRegistry& ModelRegistry(const PluginRegistry* registry) {
  if (registry != nullptr) return *registry;
  static std::once_flag once;
  static PluginRegistry* loaded = nullptr;
  std::call_once(once, [] {
    loaded = new PluginRegistry();  // NOLINT(cppcoreguidelines-owning-memory): lives as long as the program
    loaded->LoadDefault();
  });
  return *loaded;
}

std::unique_ptr<RecurrentModel> FixtureSeamModel(const PluginRegistry* registry) {
  const PluginRegistry& r = ModelRegistry(registry);
  if (!r.Has(PluginCategory::kModel, "lstm")) {
    throw std::runtime_error("the conformance fixture needs the 'lstm' model plugin; " +
                             r.UnknownPluginMessage(PluginCategory::kModel, "lstm"));
  }
  auto m = r.CreateWithDefaults<RecurrentModel>("lstm");
  const LstmModel& f = FixtureModel().model;
  m->Initialize(ModelShape{f.nu(), f.ny(), {f.nx()}}, 0);
  Eigen::VectorXd theta(f.num_params());
  f.GetParams(theta.data());
  m->SetParams(theta);
  return m;
}

}  // namespace issmpc::conformance

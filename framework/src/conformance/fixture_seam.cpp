// The conformance fixture behind the model seam (fixture.h): read as any model file, by the model
// plugin of the class its file names.
#include <mutex>
#include <stdexcept>

#include "fixture.h"
#include "issmpc/error.h"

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

ModelFile ReadFixture(const PluginRegistry* registry) {
  try {
    return ParseAnyModelFile(FixtureJson(), FixtureSource(), ModelRegistry(registry));
  } catch (const InputError& e) {
    throw std::runtime_error(std::string("the conformance fixture cannot be read: ") + e.what());
  }
}

const ModelFile& FixtureModel() {
  static const ModelFile f = ReadFixture(nullptr);
  return f;
}

std::unique_ptr<RecurrentModel> FixtureSeamModel(const PluginRegistry* registry) { return ReadFixture(registry).model; }

}  // namespace issmpc::conformance

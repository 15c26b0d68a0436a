// libFuzzer target: the scenario loader (YAML text → Scenario, plugin sections checked against the
// plugins of the fuzz build) and the round trip of the scenario as run. See fuzz_inputs.h.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "fuzz_inputs.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  // The registry of the build's plugin modules, loaded once (as the CLI does, but from the fixed build
  // folder: $ISSMPC_PLUGIN_PATH must not change what is fuzzed).
  static const issmpc::PluginRegistry* const registry = [] {
    auto* r = new issmpc::PluginRegistry();  // never destroyed: the modules stay loaded to the end
    r->LoadFolder(ISSMPC_BUILD_PLUGIN_DIR);
    if (r->List().empty() || !r->load_errors().empty()) __builtin_trap();  // a broken build, not a finding
    return r;
  }();
  issmpc::fuzz::FeedScenario(std::string_view(reinterpret_cast<const char*>(data), size), *registry);
  return 0;
}

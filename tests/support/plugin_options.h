#pragma once
// Options of a plugin of the build from text values ("key" → "YAML value"), checked against the
// plugin's schema as a scenario's <section>.options would be (messages name `section`).
#include <map>
#include <string>

#include "issmpc/options.h"
#include "issmpc/plugin.h"
#include "test_util.h"

namespace issmpc::test {

using KeyValues = std::map<std::string, std::string>;

inline Options ParsePluginOptions(PluginCategory category, const std::string& name, const KeyValues& kv,
                                  const std::string& section) {
  std::map<std::string, RawValue> raw;
  for (const auto& [k, v] : kv) {
    RawValue r;
    r.text = v;
    r.location = "test";
    raw[k] = r;
  }
  return ParseOptions(BuildRegistry().Descriptor(category, name).options, raw, section);
}

}  // namespace issmpc::test

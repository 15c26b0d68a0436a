// The scenario file's `sweep:` section (sweep.h): read from the file's YAML, changed by
// `--set sweep.<key>=[...]`, and the short labels of its values. Its expansion into cases is the run
// layer's (framework/src/run/sweep_expansion.cpp); a case is loaded back through LoadSweepCase.
#pragma once

#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "issmpc/scenario.h"

namespace issmpc {

/// The sweep section is not a scenario key: its items are overrides of the cases, kept as YAML text
/// and removed from `root`, so the strict flattener never sees its nested lists.
std::vector<SweepAxis> TakeSweepSection(YAML::Node& root, const std::string& path);

/// --set sweep.<key>=[values] replaces (or adds) an axis of `sweep`; returns the other overrides,
/// which may not set a swept key (the sweep would silently win).
std::vector<std::string> ApplySweepOverrides(const std::vector<std::string>& overrides, std::vector<SweepAxis>* sweep);

}  // namespace issmpc

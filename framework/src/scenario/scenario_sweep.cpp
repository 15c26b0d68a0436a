#include "scenario_sweep.h"

#include <algorithm>
#include <set>

#include "issmpc/error.h"
#include "yaml_text.h"

namespace issmpc {
namespace {

/// Reads the `sweep:` section: a mapping of scenario keys (dotted, or nested mappings) to lists of values.
void ParseSweep(const YAML::Node& node, const std::string& prefix, const std::string& file,
                std::vector<SweepAxis>* axes) {
  for (auto it = node.begin(); it != node.end(); ++it) {
    const YAML::Node k = it->first;
    const YAML::Node v = it->second;
    const std::string where = MarkText(file, k.Mark());
    if (!k.IsScalar() || k.Scalar().empty()) throw InputError(where + ": 'sweep' keys must be scenario keys");
    const std::string key = prefix.empty() ? k.Scalar() : prefix + "." + k.Scalar();
    if (v.IsMap()) {
      ParseSweep(v, key, file, axes);
      continue;
    }
    if (!v.IsSequence()) {
      throw InputError(where + ": 'sweep." + key + "' must be a list of the values '" + key + "' takes (e.g. sweep: {" +
                       key + ": [a, b]}; a list-valued key takes a list of lists)");
    }
    if (v.size() == 0) throw InputError(where + ": 'sweep." + key + "' needs at least one value");
    for (const auto& a : *axes) {
      if (a.key == key) throw InputError(where + ": duplicated key 'sweep." + key + "'");
    }
    SweepAxis axis;
    axis.key = key;
    axis.location = where;
    for (const auto& item : v) axis.values.push_back(FlowText(item));
    axes->push_back(axis);
  }
}

/// A scalar's label: a file path shows its file name ("../data/Dataset_6000.mat" → "Dataset_6000.mat");
/// other text (e.g. a pair "ekf/ipopt", which has no extension) is kept.
std::string ShortScalar(const std::string& text) {
  const std::size_t slash = text.find_last_of('/');
  if (slash == std::string::npos) return text;
  const std::string name = text.substr(slash + 1);
  const std::size_t dot = name.find('.');
  return dot != std::string::npos && dot > 0 && dot + 1 < name.size() ? name : text;
}

std::string ShortNode(const YAML::Node& node) { return node.IsScalar() ? ShortScalar(node.Scalar()) : FlowText(node); }

/// The labels of mapping values: the entries whose text is not the same in every value (a missing
/// entry counts as a text of its own), values only, in first-seen key order; one value shows all.
std::vector<std::string> MappingLabels(const std::vector<YAML::Node>& nodes) {
  std::vector<std::string> keys;
  for (const auto& n : nodes) {
    for (auto it = n.begin(); it != n.end(); ++it) {
      if (!it->first.IsScalar()) continue;  // a complex key: not a scenario key, and not shown
      const std::string k = it->first.Scalar();
      if (std::find(keys.begin(), keys.end(), k) == keys.end()) keys.push_back(k);
    }
  }
  std::vector<std::string> shown;
  for (const auto& k : keys) {
    std::set<std::string> texts;
    for (const auto& n : nodes) texts.insert(n[k] ? FlowText(n[k]) : std::string("\x01"));
    if (texts.size() > 1 || nodes.size() == 1) shown.push_back(k);
  }
  std::vector<std::string> labels;
  for (const auto& n : nodes) {
    std::string label;
    for (const auto& k : shown) {
      if (n[k]) label += (label.empty() ? "" : " ") + ShortNode(n[k]);
    }
    labels.push_back(label);
  }
  return labels;
}

/// A swept key must be one that a case can override: not the sweep itself, not the name (it names
/// the sweep's results folder, shared by all cases).
void CheckSweepKey(const SweepAxis& axis) {
  if (axis.key == "name" || axis.key == "sweep" || axis.key.rfind("sweep.", 0) == 0) {
    throw InputError(axis.location + ": 'sweep." + axis.key + "': '" + axis.key +
                     "' cannot be swept (the name is the sweep's results folder; sweeps do not nest)");
  }
}

/// The keys an axis sets: its key, or for values that are mappings (linked values, set together)
/// the keys below it that they name.
void LeafKeys(const YAML::Node& v, const std::string& key, std::set<std::string>* out) {
  if (!v.IsMap()) {
    out->insert(key);
    return;
  }
  for (auto it = v.begin(); it != v.end(); ++it) {
    if (it->first.IsScalar()) LeafKeys(it->second, key + "." + it->first.Scalar(), out);
  }
}
std::set<std::string> SweptKeys(const SweepAxis& axis) {
  std::set<std::string> keys;
  for (const std::string& value : axis.values) {
    YAML::Node v;
    try {
      v = YAML::Load(value);
    } catch (const YAML::Exception&) {
      keys.insert(axis.key);  // the case's own validation reports it
      continue;
    }
    LeafKeys(v, axis.key, &keys);
  }
  return keys;
}

}  // namespace

std::vector<SweepAxis> TakeSweepSection(YAML::Node& root, const std::string& path) {
  std::vector<SweepAxis> sweep;
  int count = 0;
  for (auto it = root.begin(); it != root.end(); ++it) {
    const YAML::Node k = it->first;
    if (!k.IsScalar() || k.Scalar() != "sweep") continue;
    if (++count > 1) throw InputError(MarkText(path, k.Mark()) + ": duplicated key 'sweep'");
    const YAML::Node v = it->second;
    if (!v.IsMap() && !v.IsNull()) {
      throw InputError(
          MarkText(path, v.Mark()) +
          ": 'sweep' must be a mapping of scenario keys to lists of values (e.g. sweep: {seed: [1, 2, 3]})");
    }
    if (v.IsMap()) ParseSweep(v, "", path, &sweep);
  }
  if (count) root.remove("sweep");
  return sweep;
}

std::vector<std::string> ApplySweepOverrides(const std::vector<std::string>& overrides, std::vector<SweepAxis>* sweep) {
  std::vector<std::string> plain_overrides;
  for (const auto& ov : overrides) {
    const auto eq = ov.find('=');
    const std::string key = eq == std::string::npos ? ov : ov.substr(0, eq);
    if (key == "sweep") throw InputError("--set " + ov + ": set one axis at a time: --set sweep.<key>=[value, ...]");
    if (key.rfind("sweep.", 0) != 0 || eq == std::string::npos) {
      plain_overrides.push_back(ov);
      continue;
    }
    const std::string where = "--set " + ov;
    const std::string value = ov.substr(eq + 1);
    const YAML::Node v = ParseYaml(value.empty() ? "''" : value, where);
    if (!v.IsSequence() || v.size() == 0) {
      throw InputError(where + ": a sweep axis takes a non-empty list of values (e.g. --set " + key + "=[1, 2])");
    }
    SweepAxis axis;
    axis.key = key.substr(6);
    axis.location = where;
    for (const auto& item : v) axis.values.push_back(FlowText(item));
    bool replaced = false;
    for (auto& a : *sweep) {
      if (a.key == axis.key) {
        a = axis;
        replaced = true;
      }
    }
    if (!replaced) sweep->push_back(axis);
  }
  for (const auto& axis : *sweep) CheckSweepKey(axis);
  for (const auto& ov : plain_overrides) {
    const std::string key = ov.substr(0, ov.find('='));
    for (const auto& axis : *sweep) {
      for (const std::string& swept : SweptKeys(axis)) {
        if (key == swept || key.rfind(swept + ".", 0) == 0 || swept.rfind(key + ".", 0) == 0) {
          throw InputError("--set " + ov + ": '" + swept + "' is swept (" + axis.location +
                           "); change its values with --set sweep." + axis.key + "=[...]");
        }
      }
    }
  }
  return plain_overrides;
}

std::vector<std::string> SweepValueLabels(const std::vector<std::string>& values) {
  std::vector<YAML::Node> nodes;
  bool all_maps = !values.empty();
  for (const auto& v : values) {
    try {
      nodes.push_back(YAML::Load(v));
    } catch (const YAML::Exception&) {
      nodes.emplace_back();  // not YAML: kept as it is
    }
    all_maps = all_maps && nodes.back().IsMap();
  }
  std::vector<std::string> labels;
  if (all_maps) {
    labels = MappingLabels(nodes);
  } else {
    for (std::size_t i = 0; i < values.size(); ++i) {
      labels.push_back(nodes[i].IsScalar() ? ShortScalar(nodes[i].Scalar()) : values[i]);
    }
  }
  for (std::size_t i = 0; i < labels.size(); ++i) {
    if (labels[i].empty()) labels[i] = values[i];
  }
  if (std::set<std::string>(labels.begin(), labels.end()).size() != labels.size()) return values;
  return labels;
}

}  // namespace issmpc

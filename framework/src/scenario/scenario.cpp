#include "issmpc/scenario.h"

#include <algorithm>
#include <filesystem>
#include <set>
#include <stdexcept>

#include <yaml-cpp/yaml.h>

#include "issmpc/error.h"
#include "issmpc/files.h"
#include "issmpc/text.h"
#include "scenario_sweep.h"
#include "yaml_text.h"

namespace issmpc {
namespace {

using RawMap = std::map<std::string, RawValue>;

/// Flattens the file's mappings into dotted key paths; `key_locations` gets where every key (sections
/// too) is written, so a message about an unknown section can point at its name.
void Flatten(const YAML::Node& node, const std::string& prefix, const std::string& file, RawMap* out,
             std::map<std::string, std::string>* key_locations) {
  for (auto it = node.begin(); it != node.end(); ++it) {
    // Copies: yaml-cpp's iterator yields a temporary pair, so references to its members would
    // dangle (found by AddressSanitizer: stack-use-after-scope).
    const YAML::Node k = it->first;
    const YAML::Node v = it->second;
    const std::string where = MarkText(file, k.Mark());
    if (!k.IsScalar()) throw InputError(where + ": keys must be plain names");
    const std::string& key = k.Scalar();  // k (a copy) outlives it
    if (key.empty() || key.find('.') != std::string::npos) {
      throw InputError(where + ": key '" + key + "' is not a valid name (use nested mappings, not dots)");
    }
    const std::string path = prefix.empty() ? key : prefix + "." + key;
    // Duplicated keys: yaml-cpp keeps both pairs; a second one is an error, never silently ignored.
    bool child_seen = false;
    for (const auto& [p, raw] : *out) {
      if (p == path || p.rfind(path + ".", 0) == 0) {
        child_seen = true;
        break;
      }
    }
    if (child_seen) throw InputError(where + ": duplicated key '" + path + "'");
    key_locations->emplace(path, where);
    if (v.IsMap()) {
      if (v.size() == 0) {
        RawValue raw;
        raw.is_map = true;
        raw.key_location = where;
        raw.location = MarkText(file, v.Mark());
        (*out)[path + ".{}"] = raw;  // an empty mapping; recorded so 'x: {}' under a leaf is caught
        continue;
      }
      Flatten(v, path, file, out, key_locations);
    } else if (v.IsSequence()) {
      RawValue raw;
      raw.is_list = true;
      raw.key_location = where;
      raw.location = MarkText(file, v.Mark());
      for (const auto& item : v) raw.items.push_back(ListItemText(item, path, MarkText(file, item.Mark())));
      (*out)[path] = raw;
    } else {
      RawValue raw;
      raw.key_location = where;
      raw.location = MarkText(file, v.Mark().line >= 0 ? v.Mark() : k.Mark());
      raw.text = v.IsScalar() ? v.Scalar() : std::string();
      (*out)[path] = raw;
    }
  }
}

std::string Parent(const std::string& path) {
  const auto pos = path.rfind('.');
  return pos == std::string::npos ? std::string() : path.substr(0, pos);
}
std::string Leaf(const std::string& path) {
  const auto pos = path.rfind('.');
  return pos == std::string::npos ? path : path.substr(pos + 1);
}

/// A list item as the scenario's YAML writes it back: the mapping it was read from (ListItemText's
/// "{name: value, …}" text, when it reads back to the same text), else the plain value.
YAML::Node ListItemNode(const std::string& text) {
  if (text.empty() || text.front() != '{') return YAML::Node(text);
  try {
    const YAML::Node m = YAML::Load(text);
    if (m.IsMap() && ListItemText(m, "", "") == text) {
      YAML::Node out = m;
      out.SetStyle(YAML::EmitterStyle::Flow);
      return out;
    }
  } catch (const std::exception&) {  // not YAML, or not a mapping of plain values: a plain string
  }
  return YAML::Node(text);
}

void SetNested(YAML::Node node, const std::vector<std::string>& parts, std::size_t i, const OptionValue& v) {
  if (i + 1 == parts.size()) {
    if (auto* d = std::get_if<std::vector<double>>(&v)) {
      YAML::Node seq(YAML::NodeType::Sequence);
      for (double x : *d) seq.push_back(FormatOptionValue(x));
      seq.SetStyle(YAML::EmitterStyle::Flow);
      node[parts[i]] = seq;
    } else if (auto* s = std::get_if<std::vector<std::string>>(&v)) {
      YAML::Node seq(YAML::NodeType::Sequence);
      for (const auto& x : *s) seq.push_back(ListItemNode(x));
      seq.SetStyle(YAML::EmitterStyle::Flow);
      node[parts[i]] = seq;
    } else {
      node[parts[i]] = FormatOptionValue(v);
    }
    return;
  }
  YAML::Node child = node[parts[i]];
  SetNested(child, parts, i + 1, v);
}

std::vector<std::string> Split(const std::string& path) {
  std::vector<std::string> parts;
  std::size_t start = 0;
  while (true) {
    const auto pos = path.find('.', start);
    parts.push_back(path.substr(start, pos == std::string::npos ? std::string::npos : pos - start));
    if (pos == std::string::npos) break;
    start = pos + 1;
  }
  return parts;
}

}  // namespace

std::string Scenario::Location(const std::string& key_path) const {
  auto it = locations_.find(key_path);
  return it != locations_.end() ? it->second : path_;
}

void Scenario::Fail(const std::string& key_path, const std::string& problem) const {
  throw InputError(Location(key_path) + ": '" + key_path + "' " + problem);
}

namespace {
template <class Sets>
const auto& FindInstance(const Scenario& sc, const Sets& sets, const std::string& section,
                         const std::string& instance) {
  const auto sec = sets.find(section);
  if (sec == sets.end()) throw std::invalid_argument("scenario: no plugin-set section '" + section + "'");
  const auto it = sec->second.find(instance);
  if (it == sec->second.end()) {
    std::vector<std::string> known;
    for (const auto& [name, inst] : sec->second) known.push_back(name);
    throw InputError(sc.Location(section) + ": '" + section + "': no instance '" + instance +
                     "' (known: " + (known.empty() ? std::string("none") : Join(known)) + ")");
  }
  return it->second;
}
}  // namespace

const Options& Scenario::plugin_set_options(const std::string& section, const std::string& instance) const {
  return FindInstance(*this, plugin_sets_, section, instance).options;
}

const std::string& Scenario::plugin_set_plugin(const std::string& section, const std::string& instance) const {
  return FindInstance(*this, plugin_sets_, section, instance).plugin;
}

const std::map<std::string, PluginSetInstance>& Scenario::plugin_set_instances(const std::string& section) const {
  static const std::map<std::string, PluginSetInstance> none;
  const auto sec = plugin_sets_.find(section);
  return sec == plugin_sets_.end() ? none : sec->second;
}

bool Scenario::has_plugin_set_instance(const std::string& section, const std::string& instance) const {
  const auto sec = plugin_sets_.find(section);
  return sec != plugin_sets_.end() && sec->second.count(instance) != 0;
}

bool Scenario::HasStage(const std::string& stage) const {
  const auto& s = values_.GetStringList("stages");
  return std::find(s.begin(), s.end(), stage) != s.end();
}

namespace {
bool NeededByAStage(const Scenario& sc, const std::vector<std::string>& stages) {
  bool needed = stages.empty();
  for (const auto& st : stages) needed = needed || sc.HasStage(st);
  return needed;
}

/// The instances of `set` the scenario's stages use: the set's part of each 'a/b' item of its
/// used_in list (none when no stage that uses the set runs).
std::set<std::string> UsedInstances(const Scenario& sc, const PluginSetSpec& set) {
  std::set<std::string> used;
  if (set.used_in.empty() || !NeededByAStage(sc, set.stages)) return used;
  if (set.used_part < 0) return {sc.values().GetString(set.used_in)};
  for (const auto& item : sc.values().GetStringList(set.used_in)) {
    const auto slash = item.find('/');
    if (slash == std::string::npos) continue;
    used.insert(set.used_part == 0 ? item.substr(0, slash) : item.substr(slash + 1));
  }
  return used;
}
}  // namespace

std::string Scenario::AsRunYaml() const {
  YAML::Node root(YAML::NodeType::Map);
  const ScenarioSchema& schema = GetScenarioSchema();
  std::set<std::string> plugin_sections;
  for (const auto& ps : schema.plugin_sections) plugin_sections.insert(ps.section);
  // Schema order (keys of a section stay together), plugin options at the end of their section.
  for (const auto& spec : schema.keys) {
    SetNested(root, Split(spec.name), 0, values_.values().at(spec.name));
    const std::string section = Parent(spec.name);
    // A section that selects an instance (trainer.name: ceres_fast) has its options in the instance.
    if (Leaf(spec.name) == "name" && plugin_sections.count(section) && instance_name(section) == plugin_name(section)) {
      const Options& po = plugin_options_.at(section);
      if (po.values().empty()) {
        root[section]["options"] = YAML::Node(YAML::NodeType::Map);
      }
      for (const auto& [k, v] : po.values()) SetNested(root, Split(section + ".options." + k), 0, v);
    }
  }
  // Plugin-set sections: the instances written in the file and those a stage uses (not every loaded
  // plugin's: the file must reload on a machine that has only the plugins the run used).
  for (const auto& set : schema.plugin_sets) {
    const auto sec = plugin_sets_.find(set.section);
    if (sec == plugin_sets_.end()) continue;
    const std::set<std::string> used = UsedInstances(*this, set);
    for (const auto& [name, inst] : sec->second) {
      if (!inst.written && !used.count(name)) continue;
      if (inst.plugin != name) SetNested(root, {set.section, name, "plugin"}, 0, inst.plugin);
      if (inst.options.values().empty() && inst.plugin == name)
        root[set.section][name] = YAML::Node(YAML::NodeType::Map);
      for (const auto& [k, v] : inst.options.values()) SetNested(root, {set.section, name, k}, 0, v);
    }
  }
  YAML::Emitter out;
  out << root;
  return std::string("# scenario as run: every key with its value, defaults filled in\n") + out.c_str() + "\n";
}

Scenario LoadScenario(const std::string& path, const std::vector<std::string>& overrides,
                      const PluginRegistry& registry) {
  std::string text;
  try {
    text = ReadFile(path);
  } catch (const InputError& e) {
    throw InputError(std::string("scenario: ") + e.what());
  }
  return LoadScenarioText(text, path, overrides, registry);
}

namespace {

/// The file's text as a YAML mapping (an empty file or a list is named as such).
YAML::Node ParseRoot(const std::string& text, const std::string& path) {
  YAML::Node root = ParseYaml(text, path);
  if (!root.IsDefined() || root.IsNull())
    throw InputError(path + ": the scenario file is empty (it needs at least 'name')");
  if (!root.IsMap())
    throw InputError(MarkText(path, root.Mark()) + ": a scenario must be a mapping of keys, got a " +
                     (root.IsSequence() ? "list" : "plain value"));
  return root;
}

/// One --set value at `key`: replaces whatever the file had at that key (and below it). A mapping
/// sets each of its keys below `key` in turn (the others keep their values): the linked values of a
/// sweep axis, `identification={model: gru, layers: [8]}`.
void ApplyOverrideValue(const std::string& key, const YAML::Node& v, const std::string& where, RawMap* raw) {
  if (v.IsMap()) {
    if (v.size() == 0) throw InputError(where + ": an empty mapping sets nothing");
    for (auto it = v.begin(); it != v.end(); ++it) {
      if (!it->first.IsScalar() || it->first.Scalar().empty())
        throw InputError(where + ": mapping keys must be key names");
      ApplyOverrideValue(key + "." + it->first.Scalar(), it->second, where, raw);
    }
    return;
  }
  RawValue r;
  r.location = where;
  if (v.IsSequence()) {
    r.is_list = true;
    for (const auto& item : v) r.items.push_back(ListItemText(item, key, where));
  } else {
    r.text = v.IsScalar() ? v.Scalar() : std::string();
  }
  for (auto it = raw->begin(); it != raw->end();) {
    if (it->first == key || it->first.rfind(key + ".", 0) == 0)
      it = raw->erase(it);
    else
      ++it;
  }
  (*raw)[key] = r;
}

/// --set key.path=value overrides, in order (ApplyOverrideValue).
void ApplyOverrides(const std::vector<std::string>& plain_overrides, RawMap* raw) {
  for (const auto& ov : plain_overrides) {
    const auto eq = ov.find('=');
    if (eq == std::string::npos || eq == 0) {
      throw InputError("--set " + ov + ": expected key.path=value (e.g. --set plant.sample_time_s=10)");
    }
    const std::string where = "--set " + ov;
    const std::string value = ov.substr(eq + 1);
    ApplyOverrideValue(ov.substr(0, eq), ParseYaml(value.empty() ? "''" : value, where), where, raw);
  }
}

/// The schema indexed for sorting the file's keys, and where each key was written.
struct KeyIndex {
  const ScenarioSchema& schema;
  std::map<std::string, const OptionSpec*> specs;
  std::map<std::string, const PluginSectionSpec*> sections;
  const std::map<std::string, std::string>& key_locations;

  KeyIndex(const ScenarioSchema& s, const std::map<std::string, std::string>& locations)
      : schema(s), key_locations(locations) {
    for (const auto& spec : schema.keys) specs[spec.name] = &spec;
    for (const auto& ps : schema.plugin_sections) sections[ps.section] = &ps;
  }
};

/// The raw values sorted by owner: framework keys, plugin-section options, plugin-set options.
struct SortedRaw {
  RawMap top;
  std::map<std::string, RawMap> plugin;                             // section → option
  std::map<std::string, std::map<std::string, RawMap>> plugin_set;  // section → plugin → option
};

/// `<section>.<plugin>.<option>` of a plugin-set section; false when `clean_key` is not in one.
bool SortPluginSetKey(const KeyIndex& ix, const std::string& key, const std::string& clean_key, const RawValue& value,
                      SortedRaw* out, std::map<std::string, std::string>* locations) {
  for (const auto& set : ix.schema.plugin_sets) {
    if (clean_key == set.section) {
      if (Leaf(key) != "{}") {
        throw InputError(value.location + ": '" + set.section + "' must be a mapping of " + ToString(set.category) +
                         " plugin names to their options (e.g. " + set.section + ": {<plugin>: {<option>: <value>}})");
      }
      return true;
    }
    if (clean_key.rfind(set.section + ".", 0) != 0) continue;
    const std::string rest = clean_key.substr(set.section.size() + 1);
    const auto dot = rest.find('.');
    if (dot == std::string::npos) {
      if (Leaf(key) != "{}") {
        throw InputError(value.location + ": '" + clean_key + "' must be a mapping of the " + ToString(set.category) +
                         " plugin '" + rest + "''s options, got a plain value");
      }
      out->plugin_set[set.section][rest];  // named with no options
      (*locations)[clean_key] = value.location;
      return true;
    }
    const std::string plugin = rest.substr(0, dot), opt = rest.substr(dot + 1);
    if (opt.find('.') != std::string::npos) {
      throw InputError(value.location + ": '" + clean_key + "' is nested too deeply: plugin options are plain values");
    }
    if (!locations->count(set.section + "." + plugin)) (*locations)[set.section + "." + plugin] = value.location;
    out->plugin_set[set.section][plugin][opt] = value;
    return true;
  }
  return false;
}

/// `<section>.options.<option>` of a plugin section (checked later by the plugin's own schema).
bool SortPluginOptionKey(const KeyIndex& ix, const std::string& key, const std::string& clean_key,
                         const RawValue& value, SortedRaw* out) {
  for (const auto& [sec, ps] : ix.sections) {
    const std::string prefix = sec + ".options";
    if (clean_key == prefix) {
      if (Leaf(key) != "{}") {
        throw InputError(value.location + ": '" + prefix + "' must be a mapping of " + ToString(ps->category) +
                         " plugin options");
      }
      return true;
    }
    if (clean_key.rfind(prefix + ".", 0) == 0) {
      const std::string opt = clean_key.substr(prefix.size() + 1);
      if (opt.find('.') != std::string::npos) {
        throw InputError(value.location + ": '" + clean_key +
                         "' is nested too deeply: plugin options are plain values");
      }
      out->plugin[sec][opt] = value;
      return true;
    }
  }
  return false;
}

/// "unknown key 'x'; did you mean 'y'? (allowed in 'p': a, b)".
[[noreturn]] void ThrowUnknown(const std::string& at, const std::string& unknown, const std::string& up,
                               const std::vector<std::string>& known) {
  std::string msg = at + ": unknown key '" + unknown + "'";
  const std::string near = ClosestName(Leaf(unknown), known);
  if (!near.empty()) msg += "; did you mean '" + (up.empty() ? near : up + "." + near) + "'?";
  msg += " (allowed" + (up.empty() ? std::string(" at the top level") : " in '" + up + "'") + ": " + Join(known) + ")";
  throw InputError(msg);
}

/// Inside an unknown section ('plnt: {name: x}') the section is what is unknown: named at its key.
void CheckUnknownSection(const KeyIndex& ix, const std::string& clean_key, const RawValue& value) {
  auto is_section_name = [&](const std::string& s) {
    if (ix.sections.count(s)) return true;
    for (const auto& spec : ix.schema.keys) {
      if (spec.name.rfind(s + ".", 0) == 0) return true;
    }
    return false;
  };
  std::string unknown = clean_key;
  while (!Parent(unknown).empty() && !is_section_name(Parent(unknown))) unknown = Parent(unknown);
  if (unknown == clean_key) return;
  const auto loc = ix.key_locations.find(unknown);
  const std::string at =
      loc != ix.key_locations.end() ? loc->second : (value.key_location.empty() ? value.location : value.key_location);
  std::vector<std::string> sections_known;
  std::set<std::string> seen_sections;
  const std::string up = Parent(unknown);
  for (const auto& spec : ix.schema.keys) {
    if (!up.empty() && spec.name.rfind(up + ".", 0) != 0) continue;
    std::string rest = up.empty() ? spec.name : spec.name.substr(up.size() + 1);
    rest = rest.substr(0, rest.find('.'));
    if (seen_sections.insert(rest).second) sections_known.push_back(rest);
  }
  if (up.empty()) {
    for (const auto& set : ix.schema.plugin_sets) {
      if (seen_sections.insert(set.section).second) sections_known.push_back(set.section);
    }
  }
  ThrowUnknown(at, unknown, up, sections_known);
}

/// A key the schema does not know: say why as precisely as possible (always throws).
[[noreturn]] void ThrowUnknownKey(const KeyIndex& ix, const std::string& clean_key, const RawValue& value) {
  std::string p = clean_key;
  while (!(p = Parent(p)).empty()) {
    const auto spec = ix.specs.find(p);
    if (spec != ix.specs.end()) {
      throw InputError(value.location + ": '" + p + "' must be " + spec->second->AllowedText() + ", got a mapping");
    }
  }
  CheckUnknownSection(ix, clean_key, value);
  std::vector<std::string> siblings;
  std::set<std::string> seen;
  const std::string parent = Parent(clean_key);
  bool is_section = false;
  for (const auto& s : ix.schema.keys) {
    if (s.name.rfind(clean_key + ".", 0) == 0) is_section = true;
    if (parent.empty() ? true : (s.name.rfind(parent + ".", 0) == 0)) {
      std::string rest = parent.empty() ? s.name : s.name.substr(parent.size() + 1);
      rest = rest.substr(0, rest.find('.'));
      if (seen.insert(rest).second) siblings.push_back(rest);
    }
  }
  if (!parent.empty() && ix.sections.count(parent) && seen.insert("options").second) siblings.emplace_back("options");
  if (parent.empty()) {
    for (const auto& set : ix.schema.plugin_sets) {
      if (seen.insert(set.section).second) siblings.push_back(set.section);
    }
  }
  if (is_section) {
    throw InputError(value.location + ": '" + clean_key + "' must be a mapping (a section), got a plain value");
  }
  ThrowUnknown(value.key_location.empty() ? value.location : value.key_location, clean_key, parent, siblings);
}

/// Sorts every raw value to its owner and records where each was written; unknown keys throw.
SortedRaw SortKeys(const KeyIndex& ix, const RawMap& raw, std::map<std::string, std::string>* locations) {
  SortedRaw out;
  for (const auto& [key, value] : raw) {
    const std::string clean_key = (Leaf(key) == "{}") ? Parent(key) : key;
    if (Leaf(key) != "{}") (*locations)[key] = value.location;
    if (SortPluginSetKey(ix, key, clean_key, value, &out, locations)) continue;
    if (SortPluginOptionKey(ix, key, clean_key, value, &out)) continue;
    const auto spec = ix.specs.find(clean_key);
    if (spec == ix.specs.end()) ThrowUnknownKey(ix, clean_key, value);
    if (Leaf(key) == "{}") {
      throw InputError(value.location + ": '" + clean_key + "' must be " + spec->second->AllowedText() +
                       ", got a mapping");
    }
    out.top[clean_key] = value;
  }
  return out;
}

/// Type and range checks of every framework key; defaults for the absent ones.
Options ParseFrameworkKeys(const ScenarioSchema& schema, const RawMap& top, const std::string& path) {
  Options values;
  for (const auto& spec : schema.keys) {
    auto it = top.find(spec.name);
    if (it == top.end()) {
      if (spec.required)
        throw InputError(path + ": missing required key '" + spec.name + "' (" + spec.AllowedText() + ")");
      values.Set(spec.name, spec.default_value);
    } else {
      values.Set(spec.name, ParseOptionValue(spec, it->second, spec.name));
    }
  }
  // The scenario name defaults to the file's stem.
  if (values.GetString("name").empty()) values.Set("name", std::filesystem::path(path).stem().string());
  return values;
}

/// The name becomes a folder name, so it must be safe.
void CheckName(const Scenario& sc) {
  const std::string& n = sc.values().GetString("name");
  const bool safe = !n.empty() && n != "." && n != ".." && std::all_of(n.begin(), n.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.';
  });
  if (!safe)
    sc.Fail("name", "= '" + n + "' must use only letters, digits, '_', '-' and '.' (it names the results folder)");
}

using PluginSets = std::map<std::string, std::map<std::string, PluginSetInstance>>;  // section → instance

/// The instance of another plugin that `name` selects in `ps`'s instances section (trainer.name:
/// ceres_fast), or null: `name` is then a plugin name.
const PluginSetInstance* SelectedInstance(const PluginSectionSpec& ps, const std::string& name,
                                          const PluginSets& sets) {
  if (ps.instances_section.empty()) return nullptr;
  const auto sec = sets.find(ps.instances_section);
  if (sec == sets.end()) return nullptr;
  const auto it = sec->second.find(name);
  return it == sec->second.end() || it->second.plugin == name ? nullptr : &it->second;
}

struct PluginSections {
  std::map<std::string, Options> options;    // section → options
  std::map<std::string, std::string> names;  // section → plugin
};

/// Plugin sections: the name must be a loaded plugin (or an instance of one), the options must fit
/// its schema.
PluginSections ParsePluginSections(const Scenario& sc, const ScenarioSchema& schema, const PluginRegistry& registry,
                                   std::map<std::string, RawMap>& plugin_raw, const PluginSets& sets) {
  PluginSections out;
  for (const auto& ps : schema.plugin_sections) {
    const std::string key = ps.section + ".name";
    const std::string& name = sc.values().GetString(key);
    out.names[ps.section] = name;
    if (const PluginSetInstance* inst = SelectedInstance(ps, name, sets)) {
      const RawMap& given = plugin_raw[ps.section];
      if (!given.empty()) {
        throw InputError(given.begin()->second.location + ": '" + ps.section + ".options' is given, but " + key +
                         " = '" + name + "' selects the instance " + ps.instances_section + "." + name +
                         " (of plugin '" + inst->plugin + "'): give its options there");
      }
      out.names[ps.section] = inst->plugin;
      out.options[ps.section] = inst->options;
      continue;
    }
    if (!NeededByAStage(sc, ps.stages) && !registry.Has(ps.category, name)) {
      out.options[ps.section] = Options();
      continue;
    }
    if (!registry.Has(ps.category, name)) {
      try {
        registry.Descriptor(ps.category, name);
      } catch (const InputError& e) {
        sc.Fail(key, e.what() + (ps.instances_section.empty()
                                     ? std::string()
                                     : "; or an instance of " + ps.instances_section + " (" + ps.instances_section +
                                           ": {" + name + ": {plugin: <plugin>, …}})"));
      }
    }
    const PluginDescriptor& d = registry.Descriptor(ps.category, name);
    try {
      out.options[ps.section] = ParseOptions(d.options, plugin_raw[ps.section], ps.section + ".options");
    } catch (const MissingKeyError& e) {
      // A required option that is absent has no value to point at: point at the plugin's name.
      throw InputError(sc.Location(key) + ": " + e.what() + " for " + ToString(ps.category) + " plugin '" + name + "'");
    }
  }
  return out;
}

/// An instance name labels a pair in tables, CSV file names and figure legends.
void CheckInstanceName(const Scenario& sc, const std::string& key, const std::string& name) {
  const bool safe = !name.empty() && std::all_of(name.begin(), name.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-';
  });
  if (!safe) {
    sc.Fail(key,
            "is an instance name and must use only letters, digits, '_' and '-' (it labels the pair in "
            "tables, file names and figures)");
  }
}

/// The plugin an entry of a plugin-set section configures: its own name, or its `plugin:` key's value
/// (taken out of *opts). Empty when that plugin is not loaded and no stage needs the section.
std::string EntryPlugin(const Scenario& sc, const PluginSetSpec& set, const PluginRegistry& registry,
                        const std::string& name, RawMap* opts, bool needed) {
  const std::string key = set.section + "." + name, category = ToString(set.category);
  std::string plugin = name;
  const auto it = opts->find("plugin");
  const bool named = it != opts->end();
  if (named) {
    if (it->second.is_list || it->second.text.empty())
      sc.Fail(key + ".plugin", "must name a loaded " + category + " plugin");
    plugin = it->second.text;
    opts->erase(it);
    if (plugin != name && registry.Has(set.category, name)) {
      sc.Fail(key + ".plugin", "= '" + plugin + "', but '" + name + "' is a loaded " + category +
                                   " plugin's own name: an instance of another plugin needs another name");
    }
  }
  CheckInstanceName(sc, key, name);
  if (registry.Has(set.category, plugin)) return plugin;
  if (!needed) return "";
  // The registry's message names the search path, the closest name and any refused module.
  sc.Fail(named ? key + ".plugin" : key,
          registry.UnknownPluginMessage(set.category, plugin) +
              (named ? "" : "; an instance of another plugin says which with 'plugin: <name>'"));
}

/// Plugin-set sections: every entry is an instance of a loaded plugin (an error when a stage uses the
/// section and its plugin is not loaded); every loaded plugin is also an instance of its own name,
/// with the options the file gives it or its defaults.
PluginSets ParsePluginSets(const Scenario& sc, const ScenarioSchema& schema, const PluginRegistry& registry,
                           std::map<std::string, std::map<std::string, RawMap>>& plugin_set_raw) {
  PluginSets out;
  for (const auto& set : schema.plugin_sets) {
    const bool needed = NeededByAStage(sc, set.stages);
    auto& instances = out[set.section];
    auto parse = [&](const std::string& name, const std::string& plugin, const RawMap& opts, bool written) {
      const PluginDescriptor& d = registry.Descriptor(set.category, plugin);
      try {
        instances[name] = {plugin, ParseOptions(d.options, opts, set.section + "." + name), written};
      } catch (const MissingKeyError& e) {
        throw InputError(sc.Location(set.section + "." + name) + ": " + e.what());
      }
    };
    for (auto& [name, opts] : plugin_set_raw[set.section]) {
      RawMap rest = opts;
      const std::string plugin = EntryPlugin(sc, set, registry, name, &rest, needed);
      if (!plugin.empty()) parse(name, plugin, rest, true);
    }
    for (const auto& plugin : registry.Names(set.category)) {
      if (!instances.count(plugin)) parse(plugin, plugin, RawMap(), false);
    }
  }
  return out;
}

}  // namespace

Scenario Scenario::LoadImpl(const std::string& text, const std::string& path, const std::vector<std::string>& overrides,
                            const std::vector<std::string>* case_overrides, const PluginRegistry& registry) {
  const ScenarioSchema& schema = GetScenarioSchema();
  YAML::Node root = ParseRoot(text, path);
  std::vector<SweepAxis> sweep = TakeSweepSection(root, path);
  RawMap raw;
  std::map<std::string, std::string> key_locations;
  Flatten(root, "", path, &raw, &key_locations);
  std::vector<std::string> plain_overrides = ApplySweepOverrides(overrides, &sweep);
  if (case_overrides) {
    sweep.clear();  // a case is a plain scenario
    plain_overrides.insert(plain_overrides.end(), case_overrides->begin(), case_overrides->end());
  }
  ApplyOverrides(plain_overrides, &raw);

  Scenario sc;
  sc.path_ = path;
  sc.sweep_ = sweep;
  sc.text_ = text;
  sc.overrides_ = overrides;
  SortedRaw sorted = SortKeys(KeyIndex(schema, key_locations), raw, &sc.locations_);
  sc.values_ = ParseFrameworkKeys(schema, sorted.top, path);
  CheckName(sc);
  // Sets first: a plugin section's name may select one of their instances (trainer.name: ceres_fast).
  sc.plugin_sets_ = ParsePluginSets(sc, schema, registry, sorted.plugin_set);
  PluginSections sections = ParsePluginSections(sc, schema, registry, sorted.plugin, sc.plugin_sets_);
  sc.plugin_options_ = std::move(sections.options);
  sc.plugin_names_ = std::move(sections.names);
  return sc;
}

Scenario LoadScenarioText(const std::string& text, const std::string& path, const std::vector<std::string>& overrides,
                          const PluginRegistry& registry) {
  // Messages quote keys and values of the file; a binary or mis-encoded file must not reach the terminal raw.
  try {
    return Scenario::LoadImpl(text, path, overrides, nullptr, registry);
  } catch (const InputError& e) {
    throw InputError(PrintableText(e.what()));
  }
}

Scenario LoadSweepCase(const Scenario& base, const std::vector<std::string>& case_overrides,
                       const PluginRegistry& registry) {
  try {
    return Scenario::LoadImpl(base.text_, base.path_, base.overrides_, &case_overrides, registry);
  } catch (const InputError& e) {
    throw InputError(PrintableText(e.what()));
  }
}

}  // namespace issmpc

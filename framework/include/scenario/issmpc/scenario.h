#pragma once
// Scenario files (YAML): loading, strict validation against the framework's schema and the selected
// plugins' option schemas, `--set key.path=value` overrides, and the "scenario as run" dump with
// every default filled in. Every problem is an InputError naming file, line, key path and what is
// allowed, raised before any work starts. The format is documented key by key in
// docs/scenario-format.md; `issmpc schema` prints the same table from the code.
#include <map>
#include <string>
#include <vector>

#include "issmpc/options.h"
#include "issmpc/plot.h"
#include "issmpc/plugin.h"

namespace issmpc {

/// A section whose `name` key selects a plugin of `category` and whose `options` map is checked
/// against that plugin's schema (e.g. section "plant", category kPlant).
struct PluginSectionSpec {
  std::string section;
  PluginCategory category;
  std::string default_name;
  /// Stages that use the plugin. The name must be a loaded plugin when one of them is run; otherwise
  /// an unknown name is not an error (its options are still checked when the plugin is loaded).
  std::vector<std::string> stages;
};

/// A section holding the options of several plugins of one category at once, keyed by plugin name
/// (e.g. `observers: {ekf: {measurement_variance: 1e-3}}`), for stages that compare plugins side
/// by side. Every loaded plugin of the category gets its options (defaults where not written).
struct PluginSetSpec {
  std::string section;
  PluginCategory category;
  std::string doc;
  /// Stages that use the plugins: when one runs, a name that is not a loaded plugin is an error.
  std::vector<std::string> stages;
};

/// The framework's scenario schema: flat dotted keys ("dataset.hold_min_samples") plus plugin sections.
struct ScenarioSchema {
  std::vector<OptionSpec> keys;
  std::vector<PluginSectionSpec> plugin_sections;
  std::vector<PluginSetSpec> plugin_sets;
};
/// The schema every scenario is checked against (all stages' keys).
const ScenarioSchema& GetScenarioSchema();

/// One axis of a scenario's `sweep:` section: a scenario key and the values it takes, each kept as
/// YAML flow text so that it applies as a `--set key=value` override (a list-valued key has lists as
/// values: `control.pairs: [[lstm_observer/ipopt], [ekf/ipopt]]` gives "[lstm_observer/ipopt]", ...).
struct SweepAxis {
  std::string key;                  ///< dotted scenario key, e.g. "mpc.horizon_steps"
  std::vector<std::string> values;  ///< YAML text of each value, in file order
  std::string location;             ///< where the axis was written ("file:line:col" or "--set ...")
};

/// A validated scenario.
class Scenario {
 public:
  const std::string& path() const { return path_; }
  /// Folder of the scenario file (relative data paths are resolved against the working directory,
  /// not this; kept for messages).
  const Options& values() const { return values_; }
  /// Validated options of the plugin chosen in `section` (e.g. "plant").
  const Options& plugin_options(const std::string& section) const { return plugin_options_.at(section); }
  const std::string& plugin_name(const std::string& section) const { return values_.GetString(section + ".name"); }
  /// Validated options of plugin `plugin` in the plugin-set section `section` (e.g. "observers",
  /// "ekf"). Throws InputError naming the known plugins when `plugin` is not loaded.
  const Options& plugin_set_options(const std::string& section, const std::string& plugin) const;
  /// Where a key was written ("file:line:col" or "--set ..."), or the file name when it came from a default.
  std::string Location(const std::string& key_path) const;
  /// Throws InputError "<location>: '<key_path>' <problem>" — for checks that need more than one key.
  [[noreturn]] void Fail(const std::string& key_path, const std::string& problem) const;
  /// The scenario as run: YAML with every key, defaults filled, plugin options included.
  std::string AsRunYaml() const;

  // Shorthands.
  const std::string& name() const { return values_.GetString("name"); }
  std::int64_t seed() const { return values_.GetInt("seed"); }
  bool HasStage(const std::string& stage) const;
  /// The figures the run draws: output.figures and output.figure_formats.
  FigureOutput figure_output() const {
    return {values_.GetBool("output.figures"), values_.GetStringList("output.figure_formats")};
  }

  /// The `sweep:` section's axes in file order (`--set sweep.<key>=[...]` replaces an axis in place or
  /// appends one). Empty for a plain scenario and for the scenario of a sweep case. The scenario's own
  /// values are the base of every case: the sweep is not applied to them.
  const std::vector<SweepAxis>& sweep() const { return sweep_; }
  bool has_sweep() const { return !sweep_.empty(); }

 private:
  friend Scenario LoadScenarioText(const std::string&, const std::string&, const std::vector<std::string>&,
                                   const PluginRegistry&);
  friend Scenario LoadSweepCase(const Scenario&, const std::vector<std::string>&, const PluginRegistry&);
  // case_overrides != nullptr: load a sweep case (the sweep is dropped, the case's overrides applied last).
  static Scenario LoadImpl(const std::string& text, const std::string& path, const std::vector<std::string>& overrides,
                           const std::vector<std::string>* case_overrides, const PluginRegistry& registry);
  std::string path_;
  Options values_;
  std::map<std::string, Options> plugin_options_;
  std::map<std::string, std::map<std::string, Options>> plugin_set_options_;
  std::map<std::string, std::string> locations_;
  std::vector<SweepAxis> sweep_;
  std::string text_;  // the file's text and the user's overrides, to load sweep cases
  std::vector<std::string> overrides_;
};

/// Loads and validates a scenario file. `overrides` are "key.path=value" strings (value in YAML
/// syntax: 10, true, [1, 2], text). Throws InputError on any problem.
Scenario LoadScenario(const std::string& path, const std::vector<std::string>& overrides,
                      const PluginRegistry& registry);
/// Same, from text (`path` is used for messages only).
Scenario LoadScenarioText(const std::string& text, const std::string& path, const std::vector<std::string>& overrides,
                          const PluginRegistry& registry);

/// The scenario of one sweep case: `base`'s file with the user's overrides, then `case_overrides`
/// ("key=value", the case's values of the sweep axes), validated like any scenario; its sweep() is
/// empty and its AsRunYaml() has no sweep section. Throws InputError on any problem.
Scenario LoadSweepCase(const Scenario& base, const std::vector<std::string>& case_overrides,
                       const PluginRegistry& registry);

}  // namespace issmpc

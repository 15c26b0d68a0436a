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
  /// A plugin-set section whose named instances `name` may also select (e.g. "trainers" for
  /// "trainer": `trainer.name: ceres_fast` with `trainers: {ceres_fast: {plugin: ceres, …}}`, so a
  /// sweep can compare configurations of one trainer); empty: `name` is a plugin name only.
  std::string instances_section;
};

/// A section holding the options of several plugin instances of one category at once, for stages
/// that compare plugins side by side. Each entry is an instance: keyed by a plugin name it configures
/// that plugin (`observers: {ekf: {measurement_variance: 1e-3}}`); keyed by another name, its
/// `plugin:` key says which plugin it configures, so one plugin can run in several configurations
/// (`mpc_solvers: {ipopt_lbfgs: {plugin: ipopt, hessian: lbfgs}}`). Every loaded plugin also is an
/// instance of its own name (defaults where not written).
struct PluginSetSpec {
  std::string section;
  PluginCategory category;
  std::string doc;
  /// Stages that use the instances: when one runs, an entry of a plugin that is not loaded is an error.
  std::vector<std::string> stages;
  /// The key that names the instances a run uses: a list of 'a/b' items (control.pairs) with
  /// used_part 0 (before the '/') or 1 (after), or a string key (trainer.name) with used_part −1.
  /// The scenario as run records the instances used and those written, not every loaded plugin's.
  std::string used_in;
  int used_part = 0;
};

/// One instance of a plugin-set section: the plugin it configures and its validated options.
struct PluginSetInstance {
  std::string plugin;
  Options options;
  bool written = false;  ///< an entry of the file (or --set), not only a loaded plugin's defaults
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

/// Short labels of one axis's values (SweepAxis::values, YAML flow text) for figures, in the same
/// order. A mapping value (linked values, `{model: gru, layers: [8]}`) shows the values of only those
/// entries that differ between the axis's values, without their keys (`gru [8]`); a file path shows
/// its file name. Text that is not YAML is kept as it is; when two labels would coincide, every label
/// is the full text.
std::vector<std::string> SweepValueLabels(const std::vector<std::string>& values);

/// A validated scenario.
class Scenario {
 public:
  const std::string& path() const { return path_; }
  /// Folder of the scenario file (relative data paths are resolved against the working directory,
  /// not this; kept for messages).
  const Options& values() const { return values_; }
  /// Validated options of the plugin chosen in `section` (e.g. "plant").
  const Options& plugin_options(const std::string& section) const { return plugin_options_.at(section); }
  /// The plugin chosen in `section`: its `name`, or the plugin behind the instance `name` selects.
  const std::string& plugin_name(const std::string& section) const { return plugin_names_.at(section); }
  /// What `section.name` says: the plugin name, or an instance name (for labels).
  const std::string& instance_name(const std::string& section) const { return values_.GetString(section + ".name"); }
  /// Validated options of instance `instance` of the plugin-set section `section` (e.g. "observers",
  /// "ekf"). Throws InputError naming the known instances when there is no such instance.
  const Options& plugin_set_options(const std::string& section, const std::string& instance) const;
  /// The plugin that instance `instance` of `section` configures (the instance's own name for a
  /// plugin's default instance). Throws like plugin_set_options.
  const std::string& plugin_set_plugin(const std::string& section, const std::string& instance) const;
  /// Whether `section` has an instance `instance` (a loaded plugin or an entry with `plugin:`).
  bool has_plugin_set_instance(const std::string& section, const std::string& instance) const;
  /// Every instance of `section` by name (empty for an unknown section).
  const std::map<std::string, PluginSetInstance>& plugin_set_instances(const std::string& section) const;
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
  std::map<std::string, std::string> plugin_names_;                              // section → plugin
  std::map<std::string, std::map<std::string, PluginSetInstance>> plugin_sets_;  // section → instance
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

#pragma once
// Typed, documented, validated options: the framework's one way of turning a scenario's key/value
// text into typed settings. Plugins declare a schema (a list of OptionSpec); the framework checks the
// user's keys against it (unknown key -> error naming the allowed keys, wrong type, out of range) and
// hands the plugin an Options object in which every key is present (defaults filled).
#include <cstdint>
#include <limits>
#include <map>
#include <string>
#include <variant>
#include <vector>

namespace issmpc {

enum class OptionType { kBool, kInt, kDouble, kString, kDoubleList, kStringList };
const char* ToString(OptionType type);

using OptionValue =
    std::variant<bool, std::int64_t, double, std::string, std::vector<double>, std::vector<std::string>>;

/// Renders a value the way it would be written in YAML (used for "scenario as run" and messages).
std::string FormatOptionValue(const OptionValue& value);

/// One documented option. Ranges apply to kInt/kDouble and to every element of kDoubleList.
struct OptionSpec {
  std::string name;  ///< key, snake_case with a unit suffix where it has a unit (e.g. "rtol", "sample_time_s")
  OptionType type = OptionType::kDouble;
  OptionValue default_value;  ///< used when the user does not give the key; must match `type`
  std::string doc;            ///< one sentence: meaning, unit, reference to the paper or docs/paper-notes.md
  double min = -std::numeric_limits<double>::infinity();  ///< inclusive lower bound
  double max = std::numeric_limits<double>::infinity();   ///< inclusive upper bound
  bool min_exclusive = false;                             ///< lower bound is strict (e.g. > 0)
  std::vector<std::string> choices;                       ///< for kString/kStringList: allowed values (empty = any)
  bool required = false;                                  ///< no default: the user must give it
  std::size_t min_length = 0;                             ///< for list types: minimum number of elements

  // Builders (so schemas read as one line per option).
  static OptionSpec Double(std::string name, double def, std::string doc,
                           double lo = -std::numeric_limits<double>::infinity(),
                           double hi = std::numeric_limits<double>::infinity(), bool lo_exclusive = false);
  static OptionSpec Int(std::string name, std::int64_t def, std::string doc,
                        double lo = -std::numeric_limits<double>::infinity(),
                        double hi = std::numeric_limits<double>::infinity());
  static OptionSpec Bool(std::string name, bool def, std::string doc);
  static OptionSpec String(std::string name, std::string def, std::string doc, std::vector<std::string> choices = {});
  static OptionSpec DoubleList(std::string name, std::vector<double> def, std::string doc,
                               double lo = -std::numeric_limits<double>::infinity(),
                               double hi = std::numeric_limits<double>::infinity(), std::size_t min_length = 0);
  static OptionSpec StringList(std::string name, std::vector<std::string> def, std::string doc,
                               std::vector<std::string> choices = {}, std::size_t min_length = 0);
  OptionSpec& Required() {
    required = true;
    return *this;
  }

  /// Human text of what is allowed, e.g. "a number > 0", "one of: a, b".
  std::string AllowedText() const;
};

/// A value as the user wrote it, before typing: a scalar's text or a list of scalar texts, plus where
/// it was written ("scenarios/x.yaml:12:5" or "--set plant.sample_time_s=10").
struct RawValue {
  bool is_list = false;
  bool is_map = false;             ///< a nested mapping where a scalar/list was expected (always an error)
  std::string text;                ///< scalar text (when !is_list)
  std::vector<std::string> items;  ///< list items (when is_list)
  std::string location;            ///< where the value was written, for messages about the value
  std::string key_location;        ///< where the key was written (for "unknown key"); empty: `location`
};

/// Validated options: every key of the schema is present.
class Options {
 public:
  Options() = default;
  bool Has(const std::string& name) const { return values_.count(name) != 0; }
  bool GetBool(const std::string& name) const;
  std::int64_t GetInt(const std::string& name) const;
  double GetDouble(const std::string& name) const;
  const std::string& GetString(const std::string& name) const;
  const std::vector<double>& GetDoubleList(const std::string& name) const;
  const std::vector<std::string>& GetStringList(const std::string& name) const;
  void Set(const std::string& name, OptionValue value) { values_[name] = std::move(value); }
  const std::map<std::string, OptionValue>& values() const { return values_; }

  /// Options holding every default of `schema` (throws InputError if a spec is required).
  static Options Defaults(const std::vector<OptionSpec>& schema);

 private:
  const OptionValue& Get(const std::string& name) const;
  std::map<std::string, OptionValue> values_;
};

/// Types and checks `raw` against `schema`. `key_path` prefixes key names in messages
/// ("plant.options"). Throws InputError naming location, key path and what is allowed; an unknown key
/// lists the known keys (and the closest one, for typos).
Options ParseOptions(const std::vector<OptionSpec>& schema, const std::map<std::string, RawValue>& raw,
                     const std::string& key_path);

/// Types one raw value against one spec (throws InputError mentioning `key_path`).
OptionValue ParseOptionValue(const OptionSpec& spec, const RawValue& raw, const std::string& key_path);

/// What keeps `spec`'s default from being written out and read back as a value of the option, or ""
/// when nothing does: a default of another type than `type`, a number that is not finite or lies
/// outside [min, max], a string not among `choices`, a list shorter than `min_length`, e.g.
/// "default 5 is outside its own range (a finite number >= 0 and <= 1)". A required option has no
/// default to check. The plugin loader refuses a schema with such a default (plugin.cpp), so a run's
/// scenario.yaml, which writes every default, always reloads.
std::string DefaultValueProblem(const OptionSpec& spec);

/// The known name closest to `name` by edit distance, or "" if none is close.
std::string ClosestName(const std::string& name, const std::vector<std::string>& known);

}  // namespace issmpc

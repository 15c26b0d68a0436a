#include "issmpc/options.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

#include "issmpc/error.h"
#include "issmpc/text.h"

namespace issmpc {

const char* ToString(OptionType type) {
  switch (type) {
    case OptionType::kBool:
      return "boolean";
    case OptionType::kInt:
      return "integer";
    case OptionType::kDouble:
      return "number";
    case OptionType::kString:
      return "string";
    case OptionType::kDoubleList:
      return "list of numbers";
    case OptionType::kStringList:
      return "list of strings";
  }
  return "?";
}

namespace {
// A number as a scenario spells it: .nan/.inf, integers without an exponent ("10", not "1e+01"),
// anything else the shortest %g text that reads back to the same double.
std::string YamlNumber(double v) {
  if (std::isnan(v)) return ".nan";
  if (std::isinf(v)) return v > 0 ? ".inf" : "-.inf";
  if (v == std::floor(v) && std::fabs(v) < 1e15) {
    char buf[32];
    std::snprintf(buf, sizeof(buf), "%.0f", v);
    return buf;
  }
  for (int p = 1; p < 17; ++p) {
    std::string t = Num(v, p);
    if (std::strtod(t.c_str(), nullptr) == v) return t;
  }
  return Num(v, 17);  // 17 significant digits always read back
}
std::string Where(const RawValue& raw, const std::string& key_path) {
  std::string s = raw.location.empty() ? std::string() : raw.location + ": ";
  return s + "'" + key_path + "'";
}
}  // namespace

std::string FormatOptionValue(const OptionValue& value) {
  struct V {
    std::string operator()(bool b) const { return b ? "true" : "false"; }
    std::string operator()(std::int64_t i) const { return std::to_string(i); }
    std::string operator()(double d) const { return YamlNumber(d); }
    std::string operator()(const std::string& s) const { return s; }
    std::string operator()(const std::vector<double>& v) const {
      std::vector<std::string> parts;
      parts.reserve(v.size());
      for (double d : v) parts.push_back(YamlNumber(d));
      return "[" + Join(parts) + "]";
    }
    std::string operator()(const std::vector<std::string>& v) const { return "[" + Join(v) + "]"; }
  };
  return std::visit(V{}, value);
}

OptionSpec OptionSpec::Double(std::string name, double def, std::string doc, double lo, double hi, bool lo_exclusive) {
  OptionSpec s;
  s.name = std::move(name);
  s.type = OptionType::kDouble;
  s.default_value = def;
  s.doc = std::move(doc);
  s.min = lo;
  s.max = hi;
  s.min_exclusive = lo_exclusive;
  return s;
}
OptionSpec OptionSpec::Int(std::string name, std::int64_t def, std::string doc, double lo, double hi) {
  OptionSpec s;
  s.name = std::move(name);
  s.type = OptionType::kInt;
  s.default_value = def;
  s.doc = std::move(doc);
  s.min = lo;
  s.max = hi;
  return s;
}
OptionSpec OptionSpec::Bool(std::string name, bool def, std::string doc) {
  OptionSpec s;
  s.name = std::move(name);
  s.type = OptionType::kBool;
  s.default_value = def;
  s.doc = std::move(doc);
  return s;
}
OptionSpec OptionSpec::String(std::string name, std::string def, std::string doc, std::vector<std::string> choices) {
  OptionSpec s;
  s.name = std::move(name);
  s.type = OptionType::kString;
  s.default_value = std::move(def);
  s.doc = std::move(doc);
  s.choices = std::move(choices);
  return s;
}
OptionSpec OptionSpec::DoubleList(std::string name, std::vector<double> def, std::string doc, double lo, double hi,
                                  std::size_t min_length) {
  OptionSpec s;
  s.name = std::move(name);
  s.type = OptionType::kDoubleList;
  s.default_value = std::move(def);
  s.doc = std::move(doc);
  s.min = lo;
  s.max = hi;
  s.min_length = min_length;
  return s;
}
OptionSpec OptionSpec::StringList(std::string name, std::vector<std::string> def, std::string doc,
                                  std::vector<std::string> choices, std::size_t min_length) {
  OptionSpec s;
  s.name = std::move(name);
  s.type = OptionType::kStringList;
  s.default_value = std::move(def);
  s.doc = std::move(doc);
  s.choices = std::move(choices);
  s.min_length = min_length;
  return s;
}

std::string OptionSpec::AllowedText() const {
  std::string base;
  switch (type) {
    case OptionType::kBool:
      return "true or false";
    case OptionType::kInt:
      base = "an integer";
      break;
    case OptionType::kDouble:
      base = "a finite number";
      break;
    case OptionType::kString:
      return choices.empty() ? "a string" : "one of: " + Join(choices);
    case OptionType::kDoubleList:
      base = "a list of finite numbers";
      break;
    case OptionType::kStringList:
      return choices.empty() ? "a list of strings" : "a list of: " + Join(choices);
  }
  std::vector<std::string> cond;
  if (std::isfinite(min)) cond.push_back((min_exclusive ? "> " : ">= ") + YamlNumber(min));
  if (std::isfinite(max)) cond.push_back("<= " + YamlNumber(max));
  if (type == OptionType::kDoubleList && min_length > 0)
    cond.push_back("at least " + std::to_string(min_length) + " element(s)");
  if (!cond.empty())
    base += (type == OptionType::kDoubleList ? " (each " : " ") + Join(cond, " and ") +
            (type == OptionType::kDoubleList ? ")" : "");
  return base;
}

Options Options::Defaults(const std::vector<OptionSpec>& schema) {
  Options o;
  for (const auto& s : schema) {
    if (s.required) throw InputError("option '" + s.name + "' is required (" + s.AllowedText() + ")");
    o.values_[s.name] = s.default_value;
  }
  return o;
}

const OptionValue& Options::Get(const std::string& name) const {
  auto it = values_.find(name);
  if (it == values_.end()) throw std::logic_error("issmpc: option '" + name + "' is not in the schema");
  return it->second;
}
bool Options::GetBool(const std::string& name) const { return std::get<bool>(Get(name)); }
std::int64_t Options::GetInt(const std::string& name) const { return std::get<std::int64_t>(Get(name)); }
double Options::GetDouble(const std::string& name) const {
  const OptionValue& v = Get(name);
  if (auto* i = std::get_if<std::int64_t>(&v)) return static_cast<double>(*i);
  return std::get<double>(v);
}
const std::string& Options::GetString(const std::string& name) const { return std::get<std::string>(Get(name)); }
const std::vector<double>& Options::GetDoubleList(const std::string& name) const {
  return std::get<std::vector<double>>(Get(name));
}
const std::vector<std::string>& Options::GetStringList(const std::string& name) const {
  return std::get<std::vector<std::string>>(Get(name));
}

namespace {
bool ParseDoubleText(const std::string& text, double* out) {
  if (text.empty()) return false;
  const std::string& t = text;
  if (t == ".nan" || t == ".NaN" || t == "nan" || t == "NaN") {
    *out = NAN;
    return true;
  }
  if (t == ".inf" || t == ".Inf" || t == "inf" || t == "+.inf") {
    *out = INFINITY;
    return true;
  }
  if (t == "-.inf" || t == "-.Inf" || t == "-inf") {
    *out = -INFINITY;
    return true;
  }
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(t.c_str(), &end);
  if (end == t.c_str() || *end != '\0' || errno == ERANGE) return false;
  *out = v;
  return true;
}

/// v inside the spec's bounds (finite v only).
bool WithinBounds(const OptionSpec& spec, double v) {
  const bool below = spec.min_exclusive ? !(v > spec.min) : !(v >= spec.min);
  return !below && !(v > spec.max);
}

void CheckRange(const OptionSpec& spec, double v, const std::string& where, const std::string& shown) {
  if (!std::isfinite(v)) throw InputError(where + " must be " + spec.AllowedText() + ", got " + shown);
  if (!WithinBounds(spec, v)) {
    throw InputError(where + " = " + shown + " is out of range: must be " + spec.AllowedText());
  }
}

double ParseNumber(const OptionSpec& spec, const std::string& text, const std::string& where) {
  double v;
  if (!ParseDoubleText(text, &v)) throw InputError(where + " must be " + spec.AllowedText() + ", got '" + text + "'");
  CheckRange(spec, v, where, text);
  return v;
}

void CheckChoice(const OptionSpec& spec, const std::string& value, const std::string& where) {
  if (spec.choices.empty()) return;
  if (std::find(spec.choices.begin(), spec.choices.end(), value) != spec.choices.end()) return;
  std::string msg = where + ": unknown value '" + value + "' (allowed: " + Join(spec.choices) + ")";
  const std::string near = ClosestName(value, spec.choices);
  if (!near.empty()) msg += "; did you mean '" + near + "'?";
  throw InputError(msg);
}
}  // namespace

OptionValue ParseOptionValue(const OptionSpec& spec, const RawValue& raw, const std::string& key_path) {
  const std::string where = Where(raw, key_path);
  const bool list_type = spec.type == OptionType::kDoubleList || spec.type == OptionType::kStringList;
  if (raw.is_map) throw InputError(where + " must be " + spec.AllowedText() + ", got a mapping");
  if (raw.is_list && !list_type) throw InputError(where + " must be " + spec.AllowedText() + ", got a list");
  switch (spec.type) {
    case OptionType::kBool: {
      const std::string& t = raw.text;
      if (t == "true" || t == "True" || t == "yes" || t == "on") return true;
      if (t == "false" || t == "False" || t == "no" || t == "off") return false;
      throw InputError(where + " must be true or false, got '" + t + "'");
    }
    case OptionType::kInt: {
      char* end = nullptr;
      errno = 0;
      const long long v = std::strtoll(raw.text.c_str(), &end, 10);
      if (raw.text.empty() || end == raw.text.c_str() || *end != '\0' || errno == ERANGE) {
        throw InputError(where + " must be " + spec.AllowedText() + ", got '" + raw.text + "'");
      }
      CheckRange(spec, static_cast<double>(v), where, raw.text);
      return static_cast<std::int64_t>(v);
    }
    case OptionType::kDouble:
      return ParseNumber(spec, raw.text, where);
    case OptionType::kString:
      CheckChoice(spec, raw.text, where);
      return raw.text;
    case OptionType::kDoubleList: {
      std::vector<std::string> items = raw.is_list ? raw.items : std::vector<std::string>{raw.text};
      if (items.size() < spec.min_length) {
        throw InputError(where + " must have at least " + std::to_string(spec.min_length) + " element(s), got " +
                         std::to_string(items.size()));
      }
      std::vector<double> out;
      for (std::size_t i = 0; i < items.size(); ++i) {
        out.push_back(ParseNumber(spec, items[i], Where(raw, key_path + "[" + std::to_string(i) + "]")));
      }
      return out;
    }
    case OptionType::kStringList: {
      std::vector<std::string> items = raw.is_list ? raw.items : std::vector<std::string>{raw.text};
      if (items.size() < spec.min_length) {
        throw InputError(where + " must have at least " + std::to_string(spec.min_length) + " element(s), got " +
                         std::to_string(items.size()));
      }
      for (std::size_t i = 0; i < items.size(); ++i)
        CheckChoice(spec, items[i], Where(raw, key_path + "[" + std::to_string(i) + "]"));
      return items;
    }
  }
  throw std::logic_error("unreachable");
}

Options ParseOptions(const std::vector<OptionSpec>& schema, const std::map<std::string, RawValue>& raw,
                     const std::string& key_path) {
  std::vector<std::string> known;
  known.reserve(schema.size());
  for (const auto& s : schema) known.push_back(s.name);
  for (const auto& [key, value] : raw) {
    if (std::find(known.begin(), known.end(), key) != known.end()) continue;
    const std::string path = key_path.empty() ? key : key_path + "." + key;
    const std::string& at = value.key_location.empty() ? value.location : value.key_location;
    std::string msg = (at.empty() ? std::string() : at + ": ") + "unknown key '" + path + "'";
    const std::string near = ClosestName(key, known);
    if (!near.empty()) msg += "; did you mean '" + near + "'?";
    msg += known.empty() ? " (this section takes no keys)" : " (allowed: " + Join(known) + ")";
    throw InputError(msg);
  }
  Options out;
  for (const auto& spec : schema) {
    const std::string path = key_path.empty() ? spec.name : key_path + "." + spec.name;
    auto it = raw.find(spec.name);
    if (it == raw.end()) {
      if (spec.required) throw MissingKeyError("missing required key '" + path + "' (" + spec.AllowedText() + ")");
      out.Set(spec.name, spec.default_value);
    } else {
      out.Set(spec.name, ParseOptionValue(spec, it->second, path));
    }
  }
  return out;
}

namespace {
/// The default holds the alternative its type reads (Options::Get...); a kDouble default may be an
/// integer (Options::GetDouble reads both, and the integer's text reads back as a number).
bool DefaultHasType(OptionType type, const OptionValue& v) {
  switch (type) {
    case OptionType::kBool:
      return std::holds_alternative<bool>(v);
    case OptionType::kInt:
      return std::holds_alternative<std::int64_t>(v);
    case OptionType::kDouble:
      return std::holds_alternative<double>(v) || std::holds_alternative<std::int64_t>(v);
    case OptionType::kString:
      return std::holds_alternative<std::string>(v);
    case OptionType::kDoubleList:
      return std::holds_alternative<std::vector<double>>(v);
    case OptionType::kStringList:
      return std::holds_alternative<std::vector<std::string>>(v);
  }
  return false;
}

bool NumberAllowed(const OptionSpec& spec, double v) { return std::isfinite(v) && WithinBounds(spec, v); }
bool ChoiceAllowed(const OptionSpec& spec, const std::string& v) {
  return spec.choices.empty() || std::find(spec.choices.begin(), spec.choices.end(), v) != spec.choices.end();
}
}  // namespace

std::string DefaultValueProblem(const OptionSpec& spec) {
  if (spec.required) return "";
  const OptionValue& v = spec.default_value;
  const auto* text = std::get_if<std::string>(&v);
  const std::string shown = "default " + (text ? "'" + *text + "'" : FormatOptionValue(v));
  const std::string allowed = " (" + spec.AllowedText() + ")";
  if (!DefaultHasType(spec.type, v)) return shown + " is not of the option's type" + allowed;
  std::size_t length = 0;
  bool ok = true;
  if (const auto* i = std::get_if<std::int64_t>(&v)) ok = NumberAllowed(spec, static_cast<double>(*i));
  if (const auto* d = std::get_if<double>(&v)) ok = NumberAllowed(spec, *d);
  if (text) ok = ChoiceAllowed(spec, *text);
  if (const auto* list = std::get_if<std::vector<double>>(&v)) {
    length = list->size();
    for (double d : *list) ok = ok && NumberAllowed(spec, d);
  }
  if (const auto* list = std::get_if<std::vector<std::string>>(&v)) {
    length = list->size();
    for (const auto& t : *list) ok = ok && ChoiceAllowed(spec, t);
  }
  if (!ok) {
    return shown + (spec.choices.empty() ? " is outside its own range" : " is not one of its own choices") + allowed;
  }
  const bool list_type = spec.type == OptionType::kDoubleList || spec.type == OptionType::kStringList;
  if (list_type && length < spec.min_length) {
    return shown + " has " + std::to_string(length) + " element(s), fewer than its own minimum of " +
           std::to_string(spec.min_length);
  }
  return "";
}

std::string ClosestName(const std::string& name, const std::vector<std::string>& known) {
  std::string best;
  std::size_t best_d = std::string::npos;
  for (const auto& k : known) {
    const std::size_t n = name.size(), m = k.size();
    std::vector<std::size_t> prev(m + 1), cur(m + 1);
    for (std::size_t j = 0; j <= m; ++j) prev[j] = j;
    for (std::size_t i = 1; i <= n; ++i) {
      cur[0] = i;
      for (std::size_t j = 1; j <= m; ++j) {
        const std::size_t sub = prev[j - 1] + (name[i - 1] == k[j - 1] ? 0 : 1);
        cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, sub});
      }
      std::swap(prev, cur);
    }
    // A known name that extends what was typed (a dropped unit suffix: "q3_max" for "q3_max_mL_s")
    // counts as a near miss.
    std::size_t d = prev[m];
    if (name.size() >= 3 && k.size() > name.size() && k.compare(0, name.size(), name) == 0) d = 1;
    if (d < best_d) {
      best_d = d;
      best = k;
    }
  }
  // Close enough to be a typo: at most a third of the name's length (and at least 1) edits.
  const std::size_t limit = std::max<std::size_t>(1, name.size() / 3);
  return best_d <= limit ? best : std::string();
}

}  // namespace issmpc

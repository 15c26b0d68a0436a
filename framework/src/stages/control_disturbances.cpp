// Stage "control": the plant's scheduled disturbances (control.disturbances), the model–plant
// mismatch (control.plant_parameters) and the MPC's output bounds (mpc.output_*), parsed and checked
// before the run.
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <map>
#include <regex>
#include <string>
#include <utility>
#include <vector>

#include "control_stage.h"
#include "issmpc/error.h"
#include "issmpc/text.h"

namespace issmpc::internal {
namespace {

constexpr const char* kDisturbanceFormat =
    "'<parameter> = <value> at <t> s' or '<parameter> = <value> at <t> s over <ramp> s', e.g. "
    "'q2_mL_s = 0.4 at 2500 s', or a mapping {parameter: q2_mL_s, value: 0.4, at_s: 2500, ramp_s: 300} (ramp_s "
    "optional)";

/// The whole of `text` as a finite number, or false.
bool ParseNumber(const std::string& text, double* value) {
  if (text.empty()) return false;
  errno = 0;
  char* end = nullptr;
  *value = std::strtod(text.c_str(), &end);
  return errno == 0 && end == text.c_str() + text.size() && std::isfinite(*value);
}

/// The fields of a mapping item "{name: value, …}" (the scenario layer's text of a YAML mapping in a
/// list, ListItemText), in order; false when `item` is not one.
bool MappingFields(const std::string& item, std::vector<std::pair<std::string, std::string>>* fields) {
  static const std::regex kField(R"(^\s*([^:\s]+)\s*:\s*(\S+)\s*$)");
  const auto open = item.find_first_not_of(" \t");
  if (open == std::string::npos || item[open] != '{' || item.back() != '}') return false;
  const std::string body = item.substr(open + 1, item.size() - open - 2);
  fields->clear();
  std::size_t start = 0;
  while (start <= body.size()) {
    const std::size_t end = std::min(body.find(',', start), body.size());
    std::smatch m;
    const std::string field = body.substr(start, end - start);
    if (!std::regex_match(field, m, kField)) return false;
    fields->emplace_back(m[1], m[2]);
    start = end + 1;
  }
  return true;
}

/// A mapping item's fields by name: each of `required` must be there, `optional` may be, nothing
/// else (InputError at `key` naming the field and the allowed ones).
std::map<std::string, std::string> ReadFields(const Scenario& sc, const char* key, const std::string& item,
                                              const std::vector<std::pair<std::string, std::string>>& fields,
                                              const std::vector<std::string>& required,
                                              const std::vector<std::string>& optional) {
  std::vector<std::string> allowed = required;
  allowed.insert(allowed.end(), optional.begin(), optional.end());
  std::map<std::string, std::string> out;
  for (const auto& [name, value] : fields) {
    if (std::find(allowed.begin(), allowed.end(), name) == allowed.end())
      sc.Fail(key, "item " + item + ": unknown field '" + name + "' (allowed: " + Join(allowed) + ")");
    if (!out.emplace(name, value).second) sc.Fail(key, "item " + item + ": field '" + name + "' is given twice");
  }
  for (const std::string& name : required) {
    if (!out.count(name))
      sc.Fail(key, "item " + item + ": field '" + name + "' is missing (allowed: " + Join(allowed) + ")");
  }
  return out;
}

/// A disturbance written as a mapping: {parameter: <name>, value: <v>, at_s: <t>[, ramp_s: <r>]}.
PlantDisturbance DisturbanceOfFields(const Scenario& sc, const std::string& item,
                                     const std::vector<std::pair<std::string, std::string>>& fields) {
  const auto f = ReadFields(sc, "control.disturbances", item, fields, {"parameter", "value", "at_s"}, {"ramp_s"});
  PlantDisturbance d;
  d.parameter = f.at("parameter");
  auto number = [&](const char* name, double* out) {
    if (!ParseNumber(f.at(name), out)) {
      sc.Fail("control.disturbances", "item " + item + ": " + name + " '" + f.at(name) + "' is not a finite number");
    }
  };
  number("value", &d.value);
  number("at_s", &d.at_s);
  if (f.count("ramp_s")) number("ramp_s", &d.ramp_s);
  return d;
}

PlantDisturbance ParseDisturbance(const Scenario& sc, const std::string& item) {
  std::vector<std::pair<std::string, std::string>> fields;
  if (MappingFields(item, &fields)) return DisturbanceOfFields(sc, item, fields);
  static const std::regex kPattern(
      R"(^\s*([A-Za-z_][A-Za-z0-9_]*)\s*=\s*(\S+)\s+at\s+(\S+?)\s*s(?:\s+over\s+(\S+?)\s*s)?\s*$)");
  std::smatch m;
  if (!std::regex_match(item, m, kPattern)) {
    sc.Fail("control.disturbances", "item '" + item + "' must read " + kDisturbanceFormat);
  }
  PlantDisturbance d;
  d.parameter = m[1];
  auto number = [&](const std::string& text, const char* what, double* out) {
    if (!ParseNumber(text, out)) {
      sc.Fail("control.disturbances",
              "item '" + item + "': " + what + " '" + text + "' is not a finite number (" + kDisturbanceFormat + ")");
    }
  };
  number(m[2], "the value", &d.value);
  number(m[3], "the time", &d.at_s);
  if (m[4].matched) number(m[4], "the ramp", &d.ramp_s);
  return d;
}

}  // namespace

void ReadDisturbanceKeys(const Scenario& sc, ControlSetup* setup) {
  const auto& v = sc.values();
  setup->loop.rejection_band = v.GetDouble("control.rejection_band");
  setup->loop.offset_free.enabled = v.GetBool("control.offset_free");
  setup->loop.offset_free.filter_gain = v.GetDouble("control.disturbance_filter_gain");
  setup->loop.disturbances.clear();
  for (const std::string& item : v.GetStringList("control.disturbances")) {
    setup->loop.disturbances.push_back(ParseDisturbance(sc, item));
  }
  const std::string problem = setup->loop.ValidateDisturbances();
  if (!problem.empty()) sc.Fail("control.disturbances", problem);
  static const std::regex kAssign(R"(^\s*([A-Za-z_][A-Za-z0-9_]*)\s*=\s*(\S+)\s*$)");
  setup->plant_parameters.clear();
  for (const std::string& item : v.GetStringList("control.plant_parameters")) {
    std::string name;
    double value = 0;
    std::vector<std::pair<std::string, std::string>> fields;
    std::smatch m;
    if (MappingFields(item, &fields)) {  // {parameter: <name>, value: <v>}
      const auto f = ReadFields(sc, "control.plant_parameters", item, fields, {"parameter", "value"}, {});
      name = f.at("parameter");
      if (!ParseNumber(f.at("value"), &value))
        sc.Fail("control.plant_parameters", "item " + item + ": value '" + f.at("value") + "' is not a finite number");
    } else if (std::regex_match(item, m, kAssign) && ParseNumber(m[2], &value)) {
      name = m[1];
    } else {
      sc.Fail("control.plant_parameters", "item '" + item +
                                              "' must read '<parameter> = <value>' with a finite value, e.g. 'pk2 = "
                                              "10.4', or be a mapping {parameter: pk2, value: 10.4}");
    }
    for (const auto& [other, old] : setup->plant_parameters) {
      if (other == name) sc.Fail("control.plant_parameters", "sets " + name + " twice");
    }
    setup->plant_parameters.emplace_back(name, value);
  }
}

void CheckDisturbancesOnPlant(const Scenario& sc, const ControlSetup& setup, Plant* plant) {
  auto check = [&](const char* key, const std::string& name, double value, const std::string& when) {
    PlantResult r;
    try {
      r = plant->SetParameter(name, value);
    } catch (const InputError& e) {  // not one of the plant's parameters
      sc.Fail(key, e.what());
    }
    if (!r.ok()) sc.Fail(key, name + " = " + Num(value) + when + ": " + r.message);
  };
  for (const auto& [name, value] : setup.plant_parameters) check("control.plant_parameters", name, value, "");
  for (const PlantDisturbance& d : setup.loop.disturbances) {
    check("control.disturbances", d.parameter, d.value, " (at " + Num(d.at_s) + " s)");
  }
}

void ApplyPlantParameters(const ControlSetup& setup, Plant* plant) {
  for (const auto& [name, value] : setup.plant_parameters) {
    const PlantResult r = plant->SetParameter(name, value);
    if (!r.ok()) throw StageError("control: the plant refused " + name + " = " + Num(value) + ": " + r.message);
  }
}

namespace {
Eigen::VectorXd BoundList(const Scenario& sc, const char* key, int ny) {
  const auto& v = sc.values().GetDoubleList(key);
  if (v.empty()) return {};
  if (static_cast<int>(v.size()) != ny) {
    sc.Fail(key,
            "has " + std::to_string(v.size()) + " value(s); give one per output (" + std::to_string(ny) + ") or none");
  }
  return Eigen::Map<const Eigen::VectorXd>(v.data(), ny);
}
}  // namespace

void ReadOutputBoundKeys(const Scenario& sc, int ny, ControlSetup* setup) {
  setup->loop.output_min = BoundList(sc, "mpc.output_min", ny);
  setup->loop.output_max = BoundList(sc, "mpc.output_max", ny);
  const Eigen::VectorXd& lo = setup->loop.output_min;
  const Eigen::VectorXd& hi = setup->loop.output_max;
  for (int j = 0; j < lo.size() && j < hi.size(); ++j) {
    if (!(lo[j] < hi[j])) {
      sc.Fail("mpc.output_min",
              "= " + Num(lo[j]) + " must be < mpc.output_max = " + Num(hi[j]) + " (output " + std::to_string(j) + ")");
    }
  }
  setup->tighten_by_rho_w = sc.values().GetString("mpc.output_tightening") == "rho_w";
  if (setup->tighten_by_rho_w && !setup->has_output_bounds()) {
    sc.Fail("mpc.output_tightening",
            "= rho_w tightens the output bounds, but mpc.output_min and mpc.output_max are empty");
  }
  if (setup->tighten_by_rho_w && !sc.HasStage("mismatch")) {
    sc.Fail("mpc.output_tightening", "= rho_w needs the mismatch stage in stages (it computes ρ_w in the same run)");
  }
}

void SetMpcOutputBounds(const Normalization& norm, const Eigen::VectorXd& rho_w_physical, ControlSetup* setup) {
  const Eigen::Index ny = std::max(setup->loop.output_min.size(), setup->loop.output_max.size());
  setup->output_shift = setup->tighten_by_rho_w ? rho_w_physical : Eigen::VectorXd::Zero(ny);
  if (setup->output_shift.size() != ny) {
    throw StageError("control: " + std::to_string(setup->output_shift.size()) + " ρ_w value(s) for " +
                     std::to_string(ny) + " output bound(s)");
  }
  Eigen::VectorXd lo = setup->loop.output_min, hi = setup->loop.output_max;
  if (lo.size() > 0) lo += setup->output_shift;
  if (hi.size() > 0) hi -= setup->output_shift;
  for (int j = 0; j < lo.size() && j < hi.size(); ++j) {
    if (!(lo[j] < hi[j])) {
      throw StageError("control: the output band tightened by ρ_w = " + Num(setup->output_shift[j]) + " is empty: [" +
                       Num(lo[j]) + ", " + Num(hi[j]) + "] (output " + std::to_string(j) +
                       "); widen mpc.output_min/max or set mpc.output_tightening: none");
    }
  }
  // The normalisation is affine per channel: a bound maps like an output.
  if (lo.size() > 0) norm.NormalizeY(lo, &setup->mpc.y_min);
  if (hi.size() > 0) norm.NormalizeY(hi, &setup->mpc.y_max);
}

}  // namespace issmpc::internal

// A sweep's cases: the Cartesian product of the scenario's `sweep:` axes (sweep.h gives the order
// and the ids), each validated as a scenario of its own before anything runs. The section itself is
// read with the scenario (scenario.h: Scenario::sweep()).
#include <algorithm>
#include <cctype>

#include "issmpc/error.h"
#include "issmpc/runner.h"
#include "issmpc/sweep.h"

namespace issmpc {
namespace {

/// Folder-safe text of a value: letters, digits, '.', '-' kept; runs of anything else become one '_'.
std::string Sanitize(const std::string& text, std::size_t max_chars) {
  std::string out;
  for (char c : text) {
    const bool keep = std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '-';
    if (keep) {
      out += c;
    } else if (!out.empty() && out.back() != '_') {
      out += '_';
    }
  }
  while (!out.empty() && out.back() == '_') out.pop_back();
  if (out.size() > max_chars) out.resize(max_chars);
  return out.empty() ? std::string("x") : out;
}

std::string CaseLabel(const SweepCase& c) {
  std::string s;
  for (const auto& [k, v] : c.overrides) s += (s.empty() ? "" : ", ") + k + "=" + v;
  return s;
}

/// "c" and the index with at least `width` digits (zeros in front).
std::string IndexPart(std::size_t index, int width) {
  const std::string digits = std::to_string(index);
  return "c" +
         std::string(static_cast<std::size_t>(width) - std::min(digits.size(), static_cast<std::size_t>(width)), '0') +
         digits;
}

}  // namespace

std::vector<std::string> SweepCase::SetStrings() const {
  std::vector<std::string> s;
  for (const auto& [k, v] : overrides) s.push_back(k + "=" + v);
  return s;
}

std::vector<SweepCase> ExpandSweep(const Scenario& scenario) {
  const auto& axes = scenario.sweep();
  if (axes.empty()) throw InputError(scenario.path() + ": the scenario has no 'sweep' section");
  std::size_t total = 1;
  for (const auto& a : axes) {
    total *= a.values.size();
    if (total > 100000) throw InputError(scenario.path() + ": the sweep has more than 100000 cases");
  }
  const int width = std::max<int>(3, static_cast<int>(std::to_string(total - 1).size()));
  std::vector<SweepCase> cases;
  for (std::size_t i = 0; i < total; ++i) {
    SweepCase c;
    c.index = static_cast<int>(i);
    // Mixed radix, last axis fastest.
    std::vector<std::size_t> digit(axes.size());
    std::size_t rest = i;
    for (std::size_t a = axes.size(); a-- > 0;) {
      digit[a] = rest % axes[a].values.size();
      rest /= axes[a].values.size();
    }
    c.id = IndexPart(i, width);
    for (std::size_t a = 0; a < axes.size(); ++a) {
      const std::string& v = axes[a].values[digit[a]];
      c.overrides.emplace_back(axes[a].key, v);
      c.id += "-" + Sanitize(axes[a].key, 40) + "_" + Sanitize(v, 40);
    }
    cases.push_back(std::move(c));
  }
  return cases;
}

std::vector<Scenario> ValidateSweep(const Scenario& scenario, const std::vector<SweepCase>& cases,
                                    const PluginRegistry& registry) {
  std::vector<Scenario> out;
  out.reserve(cases.size());
  for (const auto& c : cases) {
    try {
      std::vector<std::string> set = c.SetStrings();
      // output.case_figures false: the sweep turns the cases' figures off (the aggregate keeps its own).
      if (!scenario.values().GetBool("output.case_figures")) set.emplace_back("output.figures=false");
      out.push_back(LoadSweepCase(scenario, set, registry));
      ValidateScenarioForRun(out.back(), registry);
    } catch (const InputError& e) {
      throw InputError("sweep case " + c.id + " (" + CaseLabel(c) + "): " + e.what());
    }
  }
  return out;
}

}  // namespace issmpc

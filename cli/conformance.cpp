// `issmpc conformance CATEGORY NAME`: the conformance checks of a category (issmpc/conformance.h) on
// one loaded plugin, in-tree or out-of-tree; docs/writing-a-plugin.md, "Conformance". Exit status 0
// when every check passed (or was skipped), 1 when one failed, 2 on bad input.
#include <cstdio>
#include <iostream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "commands.h"
#include "issmpc/conformance.h"
#include "issmpc/error.h"
#include "issmpc/model.h"
#include "issmpc/mpc.h"
#include "issmpc/observer.h"
#include "issmpc/plant.h"
#include "issmpc/text.h"
#include "issmpc/trainer.h"
#include "malloc_counter.h"

namespace issmpc_cli {
namespace {
using issmpc::InputError;
using issmpc::PluginCategory;

struct ConformanceArgs {
  std::string category, name;
  std::vector<std::string> plugin_paths, sets, only;
  bool json = false, list = false;
};

PluginCategory ParseCategory(const std::string& text) {
  std::vector<std::string> known;
  for (PluginCategory c : issmpc::AllPluginCategories()) {
    if (text == issmpc::ToString(c)) return c;
    known.emplace_back(issmpc::ToString(c));
  }
  const std::string near = issmpc::ClosestName(text, known);
  throw InputError("unknown plugin category '" + text + "' (known: " + issmpc::Join(known) + ")" +
                   (near.empty() ? "" : "; did you mean '" + near + "'?"));
}

/// The --plugin-path folders first, then the default search path; module problems are warnings.
std::unique_ptr<issmpc::PluginRegistry> LoadRegistry(const std::vector<std::string>& plugin_paths) {
  auto reg = std::make_unique<issmpc::PluginRegistry>();
  for (const std::string& dir : plugin_paths) reg->LoadFolder(dir);
  reg->LoadDefault();
  for (const auto& e : reg->load_errors()) std::cerr << "issmpc: warning: " << e << "\n";
  return reg;
}

/// --set option=value, checked against the plugin's option schema.
std::unique_ptr<issmpc::PluginObject> MakeObject(const issmpc::PluginRegistry& reg, PluginCategory category,
                                                 const std::string& name, const issmpc::Options& options) {
  switch (category) {
    case PluginCategory::kPlant:
      return reg.Create<issmpc::Plant>(name, options);
    case PluginCategory::kTrainer:
      return reg.Create<issmpc::Trainer>(name, options);
    case PluginCategory::kObserver:
      return reg.Create<issmpc::Observer>(name, options);
    case PluginCategory::kMpcSolver:
      return reg.Create<issmpc::MpcSolver>(name, options);
    case PluginCategory::kModel:
      return reg.Create<issmpc::RecurrentModel>(name, options);
  }
  throw std::logic_error("MakeObject: unknown category");
}

nlohmann::json ReportJson(const issmpc::ConformanceReport& report) {
  nlohmann::json checks = nlohmann::json::array();
  int passed = 0, skipped = 0;
  for (const auto& c : report.checks) {
    passed += c.status == issmpc::CheckStatus::kPassed ? 1 : 0;
    skipped += c.status == issmpc::CheckStatus::kSkipped ? 1 : 0;
    checks.push_back(
        {{"name", c.name}, {"status", issmpc::ToString(c.status)}, {"message", c.message}, {"time_s", c.time_s}});
  }
  return {{"category", issmpc::ToString(report.category)},
          {"plugin", report.plugin},
          {"checks", checks},
          {"passed", passed},
          {"failed", report.num_failed()},
          {"skipped", skipped}};
}

int CmdConformance(const ConformanceArgs& a) {
  const PluginCategory category = ParseCategory(a.category);
  const std::vector<issmpc::ConformanceCheck>& all = issmpc::ConformanceChecks(category);
  if (all.empty()) throw InputError("no conformance checks for " + a.category + " yet");
  if (a.list) {
    for (const auto& c : all) std::cout << "- `" << c.name << "`: " << c.description << "\n";
    return kExitOk;
  }
  if (a.name.empty()) throw InputError("issmpc conformance " + a.category + ": the plugin NAME is missing");
  const auto reg = LoadRegistry(a.plugin_paths);
  const issmpc::PluginDescriptor& d = reg->Descriptor(category, a.name);  // InputError naming the known ones
  const issmpc::Options options = PluginOptionsFromFlags(d, a.sets, "--set");
  issmpc::CheckTarget target;
  target.descriptor = &d;
  target.make = [&] { return MakeObject(*reg, category, a.name, options); };  // a fresh plugin per check
  target.count_allocations = CountHeapAllocations;
  target.registry = reg.get();
  std::vector<std::string> names = a.only;
  if (names.empty()) {
    for (const auto& c : all) names.push_back(c.name);
  }
  for (const std::string& n : names) {
    bool known = false;
    for (const auto& c : all) known = known || c.name == n;
    // An unknown name: RunConformance throws the InputError (naming the checks) before it runs any.
    if (!known) issmpc::RunConformance(category, a.name, target, {n});
  }
  issmpc::ConformanceReport report;
  report.category = category;
  report.plugin = a.name;
  for (std::size_t i = 0; i < names.size(); ++i) {
    std::cerr << "[" << i + 1 << "/" << names.size() << "] " << names[i] << " ..." << std::flush;
    const issmpc::CheckResult r = issmpc::RunConformance(category, a.name, target, {names[i]}).checks.at(0);
    char took[32];
    std::snprintf(took, sizeof took, " (%.3f s)", r.time_s);
    std::cerr << " " << issmpc::ToString(r.status) << took << "\n";
    report.checks.push_back(r);
  }
  if (a.json) {
    std::cout << ReportJson(report).dump(2) << "\n";
  } else {
    std::cout << issmpc::FormatReport(report);
  }
  return report.passed() ? kExitOk : kExitFailed;
}

}  // namespace

Subcommand AddConformance(CLI::App& app) {
  auto a = std::make_shared<ConformanceArgs>();
  auto* sub = app.add_subcommand("conformance",
                                 "Run a plugin category's conformance checks on one loaded plugin "
                                 "(docs/writing-a-plugin.md): a pass/fail table; exit 1 when a check failed");
  sub->add_option("category", a->category, "Plugin category: plant, trainer, observer or mpc_solver")->required();
  sub->add_option("name", a->name, "Plugin name (as `issmpc plugins` lists it; not needed with --list)");
  sub->add_flag("--list", a->list, "List the category's checks with the promise each tests, and run none");
  sub->add_option("--plugin-path", a->plugin_paths,
                  "Folder of plugin modules, searched before the default search path (repeatable)");
  sub->add_option("--set", a->sets, "Plugin option option=value, checked against its schema (repeatable)");
  sub->add_option("--only", a->only, "Run only this check (repeatable; default: all of the category)");
  sub->add_flag("--json", a->json, "The report as JSON");
  return {sub, [a] { return CmdConformance(*a); }};
}

}  // namespace issmpc_cli

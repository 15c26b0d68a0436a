#include "issmpc/conformance.h"

#include <chrono>
#include <cstdio>
#include <exception>
#include <sstream>

#include "checks.h"
#include "issmpc/error.h"
#include "issmpc/text.h"

namespace issmpc {

const char* ToString(CheckStatus status) {
  switch (status) {
    case CheckStatus::kPassed:
      return "passed";
    case CheckStatus::kFailed:
      return "FAILED";
    case CheckStatus::kSkipped:
      return "skipped";
  }
  return "?";
}

bool CheckContext::Expect(bool ok, const std::string& what) {
  if (!ok) failures_.push_back(what);
  return ok;
}

void CheckContext::Skip(const std::string& reason) { skip_reason_ = reason; }

void CheckContext::Note(const std::string& text) { notes_ += (notes_.empty() ? "" : "; ") + text; }

CheckResult CheckContext::Finish(const std::string& name, double time_s) const {
  CheckResult r;
  r.name = name;
  r.time_s = time_s;
  if (!failures_.empty()) {
    r.status = CheckStatus::kFailed;
    r.message = Join(failures_, "; ");
  } else if (!skip_reason_.empty()) {
    r.status = CheckStatus::kSkipped;
    r.message = skip_reason_;
  } else {
    r.message = notes_;
  }
  return r;
}

const std::vector<ConformanceCheck>& ConformanceChecks(PluginCategory category) {
  static const std::vector<ConformanceCheck> plant = conformance::PlantChecks();
  static const std::vector<ConformanceCheck> trainer = conformance::TrainerChecks();
  static const std::vector<ConformanceCheck> observer = conformance::ObserverChecks();
  static const std::vector<ConformanceCheck> solver = conformance::MpcSolverChecks();
  static const std::vector<ConformanceCheck> model = conformance::ModelChecks();
  switch (category) {
    case PluginCategory::kPlant:
      return plant;
    case PluginCategory::kTrainer:
      return trainer;
    case PluginCategory::kObserver:
      return observer;
    case PluginCategory::kMpcSolver:
      return solver;
    case PluginCategory::kModel:
      return model;
  }
  return plant;
}

int ConformanceReport::num_failed() const {
  int n = 0;
  for (const auto& c : checks) n += c.status == CheckStatus::kFailed ? 1 : 0;
  return n;
}

namespace {
std::vector<const ConformanceCheck*> Selected(PluginCategory category, const std::vector<std::string>& only) {
  const auto& all = ConformanceChecks(category);
  std::vector<const ConformanceCheck*> out;
  if (only.empty()) {
    for (const auto& c : all) out.push_back(&c);
    return out;
  }
  std::vector<std::string> names;
  names.reserve(all.size());
  for (const auto& c : all) names.push_back(c.name);
  for (const auto& want : only) {
    const ConformanceCheck* found = nullptr;
    for (const auto& c : all) found = c.name == want ? &c : found;
    if (found == nullptr) {
      const std::string near = ClosestName(want, names);
      throw InputError("no " + std::string(ToString(category)) + " conformance check '" + want + "'" +
                       (near.empty() ? "" : "; did you mean '" + near + "'?") + " (checks: " + Join(names) + ")");
    }
    out.push_back(found);
  }
  return out;
}
}  // namespace

ConformanceReport RunConformance(PluginCategory category, const std::string& plugin_label, const CheckTarget& target,
                                 const std::vector<std::string>& only) {
  if (!target.make) throw std::invalid_argument("RunConformance: the target has no make()");
  ConformanceReport report;
  report.category = category;
  report.plugin = plugin_label;
  for (const ConformanceCheck* c : Selected(category, only)) {
    CheckContext ctx;
    const auto start = std::chrono::steady_clock::now();
    try {
      c->run(target, &ctx);
    } catch (const std::exception& e) {
      ctx.Expect(false, std::string("threw: ") + e.what());
    } catch (...) {
      ctx.Expect(false, "threw a non-standard exception");
    }
    const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    report.checks.push_back(ctx.Finish(c->name, dt));
  }
  return report;
}

std::string FormatReport(const ConformanceReport& report) {
  std::size_t width = 5;
  for (const auto& c : report.checks) width = std::max(width, c.name.size());
  std::ostringstream out;
  out << ToString(report.category) << " '" << report.plugin << "': conformance\n";
  char line[64];
  int passed = 0, skipped = 0;
  for (const auto& c : report.checks) {
    passed += c.status == CheckStatus::kPassed ? 1 : 0;
    skipped += c.status == CheckStatus::kSkipped ? 1 : 0;
    std::snprintf(line, sizeof line, "  %-7s %8.3f s  ", ToString(c.status), c.time_s);
    out << line << c.name << std::string(width - c.name.size(), ' ') << (c.message.empty() ? "" : "  " + c.message)
        << "\n";
  }
  out << passed << " of " << report.checks.size() << " checks passed, " << report.num_failed() << " failed, " << skipped
      << " skipped\n";
  return out.str();
}

}  // namespace issmpc

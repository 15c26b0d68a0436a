#pragma once
// The conformance suite: what every plugin of a category must do, as checks that run on any loaded
// plugin (in-tree or out-of-tree). `issmpc conformance CATEGORY NAME` runs them from the command
// line; the in-tree tests run the same checks (tests/*conformance_test.cpp), so the two cannot drift.
// docs/writing-a-plugin.md lists the checks of each category and what they expect.
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "issmpc/plugin.h"

namespace issmpc {

enum class CheckStatus {
  kPassed,
  kFailed,
  kSkipped,  ///< does not apply to this plugin (the message says why), e.g. a claim it does not make
};
const char* ToString(CheckStatus status);

/// One check's outcome. `message` says what was expected and what the plugin did (every failed
/// expectation, in order); for a pass it may carry a short figure (e.g. "‖z − z*‖∞ = 3e-9").
struct CheckResult {
  std::string name;
  CheckStatus status = CheckStatus::kPassed;
  std::string message;
  double time_s = 0;
};

/// What a check is given: a fresh plugin object on every call of make(), built from the options the
/// user chose, and the plugin's descriptor (for the claims it makes, e.g. thread_safe).
struct CheckTarget {
  const PluginDescriptor* descriptor = nullptr;
  std::function<std::unique_ptr<PluginObject>()> make;
  /// The heap allocations made while running its argument, or −1 when they cannot be counted. The
  /// library cannot replace malloc for its program, so the program installs it (the issmpc CLI and
  /// the tests do, tests/support/malloc_counter.h); when empty, the checks that count allocations
  /// are skipped with that reason.
  std::function<long(const std::function<void()>&)> count_allocations;
  /// The registry the plugin came from, for checks that need plugins of another category (the trainer
  /// checks train, and the observer checks build, models of its model classes). When null, the
  /// observer checks load a registry from the default plugin folders and the trainer checks fail saying so.
  const PluginRegistry* registry = nullptr;
  /// make() cast to the category's base class (the caller guarantees the category).
  template <class Base>
  std::unique_ptr<Base> Make() const {
    return std::unique_ptr<Base>(static_cast<Base*>(make().release()));
  }
};

/// Collects a check's expectations: a check calls Expect for each promise it tests and may stop
/// early after a failure that makes the rest meaningless (return after `if (!ctx.Expect(...))`).
class CheckContext {
 public:
  /// Records `what` as a failure when !ok; returns ok.
  bool Expect(bool ok, const std::string& what);
  /// Marks the check skipped with the reason (a later failure still makes it failed).
  void Skip(const std::string& reason);
  /// A note for the report (shown for passed checks too).
  void Note(const std::string& text);
  CheckResult Finish(const std::string& name, double time_s) const;

 private:
  std::vector<std::string> failures_;
  std::string skip_reason_;
  std::string notes_;
};

struct ConformanceCheck {
  std::string name;         ///< snake_case, stable (used by --only and as the test name)
  std::string description;  ///< one line: the promise it tests
  std::function<void(const CheckTarget&, CheckContext*)> run;
};

/// The checks of a category, in the order they run (empty for a category without a suite yet).
const std::vector<ConformanceCheck>& ConformanceChecks(PluginCategory category);

struct ConformanceReport {
  PluginCategory category = PluginCategory::kPlant;
  std::string plugin;  ///< the name the report shows (the plugin name, or an instance label)
  std::vector<CheckResult> checks;
  int num_failed() const;
  bool passed() const { return num_failed() == 0; }
};

/// Runs the checks of `category` on `target` (all of them, or those named in `only`; an unknown name
/// in `only` throws InputError listing the known ones). An exception escaping a check is a failure
/// of that check with the exception's message; it never stops the suite.
ConformanceReport RunConformance(PluginCategory category, const std::string& plugin_label, const CheckTarget& target,
                                 const std::vector<std::string>& only = {});

/// The report as a fixed-width table (check, result, time, message), one row per check, and a last
/// line "<n> of <m> checks passed, <k> failed, <s> skipped".
std::string FormatReport(const ConformanceReport& report);

}  // namespace issmpc

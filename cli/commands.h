#pragma once
// The subcommands of the issmpc command line (main.cpp runs them). Each Add* function declares its
// subcommand's arguments on the parser and returns what runs it once the command line is parsed.
#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <vector>

#include "issmpc/plugin.h"

namespace issmpc_cli {

constexpr int kExitOk = 0;
constexpr int kExitFailed = 1;
constexpr int kExitBadInput = 2;

/// Registry with every module of the default search path; module problems are printed as warnings.
issmpc::PluginRegistry& Registry();

/// A plugin's options from repeated `<flag_name> option=value` arguments (--option, --set), checked
/// against its schema; a malformed argument or a bad value is an InputError naming the argument.
issmpc::Options PluginOptionsFromFlags(const issmpc::PluginDescriptor& plugin, const std::vector<std::string>& flags,
                                       const std::string& flag_name);

/// A declared subcommand and what runs it (returns the exit status; throws InputError on bad input).
struct Subcommand {
  CLI::App* app;
  std::function<int()> run;
};

// tools.cpp: information and single-plant tools.
Subcommand AddPlugins(CLI::App& app);
Subcommand AddSchema(CLI::App& app);
Subcommand AddCertify(CLI::App& app);
Subcommand AddSteadyState(CLI::App& app);
Subcommand AddSimulate(CLI::App& app);

// runs.cpp: scenarios, sweeps and their result folders. `command` is the whole command line, for
// the run folder's marker.
Subcommand AddRun(CLI::App& app, const std::string& command);
Subcommand AddRuns(CLI::App& app);
Subcommand AddMerge(CLI::App& app);
Subcommand AddValidate(CLI::App& app);
Subcommand AddReport(CLI::App& app);
Subcommand AddSubmit(CLI::App& app);  // submit.cpp

// conformance.cpp: a category's conformance checks on one plugin (issmpc/conformance.h).
Subcommand AddConformance(CLI::App& app);

}  // namespace issmpc_cli

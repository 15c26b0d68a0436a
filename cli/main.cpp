// issmpc: the command-line front end. Exit status: 0 success, 1 a run or computation failed,
// 2 bad input (scenario, file, option or command line), with one message saying what and where.
// The subcommands are in tools.cpp, runs.cpp and conformance.cpp (commands.h).
#include <CLI/CLI.hpp>
#include <iostream>
#include <string>
#include <vector>

#include "commands.h"
#include "issmpc/error.h"
#include "issmpc/version.h"

namespace issmpc_cli {
namespace {

// The whole command line, run by main() below.
int RunCli(int argc, char** argv) {
  CLI::App app{"issmpc " ISSMPC_VERSION_STRING
               ": learning-based MPC with stability-certified LSTM networks (Terzi, Bonassi, Farina, Scattolini)"};
  app.require_subcommand(1);
  app.set_version_flag("--version", ISSMPC_VERSION_STRING);
  std::string command;
  for (int i = 0; i < argc; ++i) command += (i ? " " : "") + std::string(argv[i]);
  // In the order `issmpc --help` lists them.
  const std::vector<Subcommand> subcommands = {AddPlugins(app),     AddSchema(app),   AddRun(app, command),
                                               AddRuns(app),        AddMerge(app),    AddValidate(app),
                                               AddReport(app),      AddSubmit(app),   AddCertify(app),
                                               AddSteadyState(app), AddSimulate(app), AddConformance(app)};
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? kExitOk : kExitBadInput;
  }
  try {
    for (const Subcommand& s : subcommands) {
      if (*s.app) return s.run();
    }
  } catch (const issmpc::InputError& e) {
    std::cerr << "issmpc: error: " << e.what() << "\n";
    return kExitBadInput;
  } catch (const std::exception& e) {
    std::cerr << "issmpc: failed: " << e.what() << "\n";
    return kExitFailed;
  }
  return kExitOk;
}

}  // namespace
}  // namespace issmpc_cli

int main(int argc, char** argv) {
  // Building the command-line parser can throw too (std::bad_alloc, CLI::ConstructionError), before
  // RunCli's own handlers are in place: no exception leaves the program uncaught.
  try {
    return issmpc_cli::RunCli(argc, argv);
  } catch (const std::exception& e) {
    std::cerr << "issmpc: failed: " << e.what() << "\n";
    return issmpc_cli::kExitFailed;
  }
}

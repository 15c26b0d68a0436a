// The loader as the command line shows it: `issmpc plugins` (and --json) lists the folders searched
// with their warnings and every module with its path, framework version, ABI fingerprint and status;
// a wrong ISSMPC_PLUGIN_PATH warns once per run on stderr; a scenario naming a plugin whose module was
// refused exits 2 naming the refused module and writes nothing; summary.json records the plugins a
// run used with their module and framework version.
#include <sys/wait.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "issmpc/runner.h"
#include "issmpc/scenario.h"
#include "issmpc/version.h"
#include "test_util.h"

namespace issmpc {
namespace {
namespace fs = std::filesystem;

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string Quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

struct Outcome {
  int status = -1;
  std::string out, err;
};

/// `issmpc <args>` in `dir` with ISSMPC_PLUGIN_PATH=<plugin_path>; stdout and stderr apart.
Outcome Cli(const std::string& dir, const std::string& plugin_path, const std::string& args) {
  const std::string cmd = "cd " + Quote(dir) + " && ISSMPC_PLUGIN_PATH=" + Quote(plugin_path) + " " +
                          Quote(test::CliPath()) + " " + args + " >out.txt 2>err.txt";
  const int st = std::system(cmd.c_str());
  Outcome o;
  o.status = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + (WIFSIGNALED(st) ? WTERMSIG(st) : 0);
  o.out = ReadText(dir + "/out.txt");
  o.err = ReadText(dir + "/err.txt");
  return o;
}

std::size_t Count(const std::string& text, const std::string& part) {
  std::size_t n = 0;
  for (std::size_t at = text.find(part); at != std::string::npos; at = text.find(part, at + part.size())) ++n;
  return n;
}

const std::string kPhReactor = std::string(ISSMPC_BUILD_PLUGIN_DIR) + "/issmpc_plugin_plant_ph_reactor.so";

TEST(PluginLoaderCli, AWrongPluginPathWarnsOnceAndPluginsListsTheFolders) {
  const std::string dir = test::TempDir("loader-cli-path");
  const std::string empty = dir + "/empty";
  fs::create_directories(empty);
  const std::string path = "/nonexistent/plugins:" + empty + ":" + kPhReactor + ":/a;/b";
  const Outcome o = Cli(dir, path, "plugins");
  ASSERT_EQ(o.status, 0) << o.err;
  const std::vector<std::string> warnings = {
      "issmpc: warning: plugin folder '/nonexistent/plugins' (ISSMPC_PLUGIN_PATH) does not exist\n",
      "issmpc: warning: plugin folder '" + empty +
          "' (ISSMPC_PLUGIN_PATH) holds no plugin module (issmpc_plugin_*.so)\n",
      "issmpc: warning: plugin folder '" + kPhReactor + "' (ISSMPC_PLUGIN_PATH) is a file, not a folder",
      "issmpc: warning: plugin folder '/a;/b' (ISSMPC_PLUGIN_PATH) contains ';': ISSMPC_PLUGIN_PATH separates folders "
      "with ':'"};
  for (const std::string& w : warnings) EXPECT_EQ(Count(o.err, w), 1u) << "'" << w << "' once in:\n" << o.err;
  EXPECT_EQ(Count(o.err, "issmpc: warning: "), warnings.size()) << o.err;
  // stdout: the plugins as before, then the folders in order with their problems, then the modules.
  EXPECT_NE(o.out.find("plant:\n"), std::string::npos) << o.out;
  const std::size_t folders = o.out.find("plugin folders searched:\n");
  ASSERT_NE(folders, std::string::npos) << o.out;
  std::size_t at = folders;
  const std::vector<std::string> lines = {" (next to the executable): ",
                                          "  /nonexistent/plugins (ISSMPC_PLUGIN_PATH): warning: does not exist\n",
                                          "  " + empty + " (ISSMPC_PLUGIN_PATH): warning: holds no plugin module",
                                          "  " + kPhReactor + " (ISSMPC_PLUGIN_PATH): warning: is a file, not a folder",
                                          "  /a;/b (ISSMPC_PLUGIN_PATH): warning: contains ';'",
                                          "modules (framework " ISSMPC_VERSION_STRING ", plugin ABI " ISSMPC_PLUGIN_ABI
                                          "):\n"};
  for (const std::string& line : lines) {
    const std::size_t next = o.out.find(line, at);
    ASSERT_NE(next, std::string::npos) << "'" << line << "' (in this order) not in:\n" << o.out;
    at = next;
  }
  EXPECT_NE(
      o.out.find("issmpc_plugin_plant_ph_reactor.so  issmpc " ISSMPC_VERSION_STRING ", ABI " ISSMPC_PLUGIN_ABI "\n"),
      std::string::npos)
      << o.out;
}

TEST(PluginLoaderCli, PluginsJsonRecordsFoldersAndModules) {
  const std::string dir = test::TempDir("loader-cli-json");
  const Outcome o = Cli(dir, ISSMPC_REFUSED_PLUGIN_DIR ":/nonexistent/plugins", "plugins --json");
  ASSERT_EQ(o.status, 0) << o.err;
  const nlohmann::json j = nlohmann::json::parse(o.out);
  ASSERT_EQ(j["search_path"].size(), 3u) << j["search_path"].dump(1);
  EXPECT_EQ(j["search_path"][0]["origin"], "next to the executable");
  EXPECT_EQ(j["search_path"][0]["problem"], "");
  EXPECT_GT(j["search_path"][0]["modules"].get<int>(), 0);
  EXPECT_EQ(j["search_path"][1]["folder"], ISSMPC_REFUSED_PLUGIN_DIR);
  EXPECT_EQ(j["search_path"][1]["origin"], "ISSMPC_PLUGIN_PATH");
  EXPECT_GE(j["search_path"][1]["modules"].get<int>(), 5);
  EXPECT_EQ(j["search_path"][2]["problem"], "does not exist");
  ASSERT_EQ(j["warnings"].size(), 1u);
  EXPECT_EQ(j["warnings"][0], "plugin folder '/nonexistent/plugins' (ISSMPC_PLUGIN_PATH) does not exist");
  // Every module of the refused fixtures' folder is refused, each with its reason.
  EXPECT_EQ(j["load_errors"].size(), j["search_path"][1]["modules"].get<std::size_t>());
  bool saw_loaded = false, saw_other_version = false;
  for (const auto& m : j["modules"]) {
    const std::string path = m["path"];
    if (path.find("issmpc_plugin_plant_ph_reactor.so") != std::string::npos) {
      saw_loaded = true;
      EXPECT_EQ(m["status"], "loaded");
      EXPECT_EQ(m["framework_version"], ISSMPC_VERSION_STRING);
      EXPECT_EQ(m["plugin_abi_fingerprint"], ISSMPC_PLUGIN_ABI);
      EXPECT_EQ(m["reason"], "");
      EXPECT_EQ(m["plugins"], nlohmann::json::array({"plant ph_reactor"}));
    }
    if (path == std::string(ISSMPC_REFUSED_PLUGIN_DIR) + "/issmpc_plugin_plant_other_version.so") {
      saw_other_version = true;
      EXPECT_EQ(m["status"], "refused");
      EXPECT_EQ(m["framework_version"], "0.0.1-other");
      EXPECT_EQ(m["plugin_abi_fingerprint"], ISSMPC_PLUGIN_ABI);
      EXPECT_NE(m["reason"].get<std::string>().find("another framework version"), std::string::npos) << m.dump();
      EXPECT_TRUE(m["plugins"].empty());
    }
  }
  EXPECT_TRUE(saw_loaded && saw_other_version) << j["modules"].dump(1);
  // The plugins themselves as before: the refused modules' plants are not listed.
  for (const auto& p : j["plant"]) EXPECT_EQ(p["name"].get<std::string>().find("bad_"), std::string::npos) << p.dump();
}

TEST(PluginLoaderCli, AScenarioNamingARefusedPluginExitsTwoNamingTheModuleAndWritesNothing) {
  // A module built against other headers (another fingerprint) and one of another framework version.
  for (const std::string plugin : {"other_fingerprint", "other_version"}) {
    SCOPED_TRACE(plugin);
    const std::string dir = test::TempDir("loader-cli-run-" + plugin);
    std::ofstream(dir + "/s.yaml") << "name: refused\nstages: [dataset]\nplant:\n  name: " << plugin << "\n";
    const Outcome o = Cli(dir, ISSMPC_REFUSED_PLUGIN_DIR, "run s.yaml --results results --quiet");
    EXPECT_EQ(o.status, 2) << o.err;
    const std::string module = std::string(ISSMPC_REFUSED_PLUGIN_DIR) + "/issmpc_plugin_plant_" + plugin + ".so";
    const std::size_t error = o.err.find("issmpc: error: ");
    ASSERT_NE(error, std::string::npos) << o.err;
    const std::string message = o.err.substr(error);
    EXPECT_NE(message.find("unknown plant plugin '" + plugin + "'"), std::string::npos) << message;
    EXPECT_NE(message.find("plugin folders searched: "), std::string::npos) << message;
    EXPECT_NE(message.find("refused: "), std::string::npos) << message;
    EXPECT_NE(message.find("plugin module " + module + " was built against issmpc "), std::string::npos) << message;
    EXPECT_EQ(Count(message, "\n"), 1u) << "one line: " << message;
    // Each refusal was printed once as a warning before the error (once per run).
    EXPECT_EQ(Count(o.err.substr(0, error), "issmpc: warning: plugin module " + module), 1u) << o.err;
    EXPECT_FALSE(fs::exists(dir + "/results")) << "a run folder was written";
  }
}

// A short closed loop on the fixture model (tests/fixtures/ph_lstm_nx7.json; the data set only for
// FIT): the plugins it creates are the plant, one observer and one solver, not the trainer.
const char* kUsedPluginsScenario = R"(name: used_plugins
seed: 3
stages: [dataset, identification, control]
dataset:
  train_experiments: 1
  validation_experiments: 1
  test_experiments: 1
  samples_per_experiment: 100
  save: []
identification:
  washout_steps: 20
control:
  start_time_s: 100
  setpoints: [7]
  hold_time_s: [200]
  initial_input: [15.6]
output:
  figures: false
)";

TEST(PluginLoaderRun, SummaryRecordsEachUsedPluginsModuleAndFrameworkVersion) {
  PluginRegistry& reg = test::BuildRegistry();
  const auto solvers = reg.Names(PluginCategory::kMpcSolver);
  if (solvers.empty() || !reg.Has(PluginCategory::kObserver, "open_loop")) {
    GTEST_SKIP() << "needs the open_loop observer and an mpc_solver plugin";
  }
  std::string solver = solvers.front();
  for (const char* preferred : {"nlopt", "ipopt"}) {
    if (reg.Has(PluginCategory::kMpcSolver, preferred)) solver = preferred;
  }
  const std::string root = test::TempDir("loader-summary");
  const Scenario sc =
      LoadScenarioText(kUsedPluginsScenario, "used_plugins.yaml",
                       {"identification.model_file=" + test::SourceDir() + "/tests/fixtures/ph_lstm_nx7.json",
                        "control.pairs=[open_loop/" + solver + "]"},
                       reg);
  RunOptions o;
  o.results_root = root;
  o.quiet = true;
  o.jobs = 1;
  const RunOutcome out = RunScenario(sc, reg, o);
  ASSERT_EQ(out.status, RunStatus::kSucceeded) << out.message;
  const nlohmann::json j = nlohmann::json::parse(ReadText(out.run_dir + "/summary.json"));
  ASSERT_TRUE(j.contains("plugins")) << j.dump(1);
  const nlohmann::json& p = j["plugins"];
  const std::vector<std::pair<std::string, std::string>> used = {
      {"plant", "ph_reactor"}, {"observer", "open_loop"}, {"mpc_solver", solver}};
  for (const auto& [category, name] : used) {
    ASSERT_TRUE(p.contains(category) && p[category].contains(name)) << category << " " << name << ": " << p.dump(1);
    const auto& d = reg.Descriptor(category == "plant"      ? PluginCategory::kPlant
                                   : category == "observer" ? PluginCategory::kObserver
                                                            : PluginCategory::kMpcSolver,
                                   name);
    EXPECT_EQ(p[category][name]["module"], d.module_path);
    EXPECT_EQ(p[category][name]["framework_version"], ISSMPC_VERSION_STRING);
  }
  EXPECT_FALSE(p.contains("trainer")) << "the model came from a file: " << p.dump(1);
  EXPECT_EQ(p["observer"].size(), 1u) << p.dump(1);  // only the observer used, not every one loaded
  EXPECT_EQ(p["mpc_solver"].size(), 1u) << p.dump(1);
}

}  // namespace
}  // namespace issmpc

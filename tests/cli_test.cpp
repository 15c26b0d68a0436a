// The command line: exit statuses (0 ok, 2 bad input) and one clear message.
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "test_util.h"

namespace {

using Result = issmpc::test::ShellResult;  // stdout and stderr

Result Cli(const std::string& args) {
  return issmpc::test::RunShell("cd " + issmpc::test::SourceDir() + " && " + issmpc::test::CliPath() + " " + args +
                                " 2>&1");
}

TEST(Cli, PluginsListsByCategory) {
  const Result r = Cli("plugins");
  EXPECT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("plant:"), std::string::npos);
  EXPECT_NE(r.output.find("ph_reactor"), std::string::npos);
  EXPECT_NE(r.output.find("mpc_solver:"), std::string::npos);
}

TEST(Cli, PluginsJson) {
  const Result r = Cli("plugins --json 2>/dev/null");
  ASSERT_EQ(r.status, 0) << r.output;
  const auto j = nlohmann::json::parse(r.output);
  ASSERT_TRUE(j["plant"].is_array());
  bool found = false;
  for (const auto& p : j["plant"]) found |= p["name"] == "ph_reactor" && !p["options"].empty();
  EXPECT_TRUE(found) << r.output;
}

TEST(Cli, SteadyStateNominal) {
  const Result r = Cli("steady-state --plant ph_reactor --input 15.6 --json");
  ASSERT_EQ(r.status, 0) << r.output;
  const auto j = nlohmann::json::parse(r.output);
  // docs/paper-notes.md#ph-wa3-sign: the nominal steady state is pH 7.03, h = 13.96 cm.
  EXPECT_NEAR(j["output"]["pH"].get<double>(), 7.03, 0.01);
  EXPECT_NEAR(j["state"]["h"].get<double>(), 13.96, 0.02);
}

TEST(Cli, SteadyStateThatEmptiesTheTankIsBadInput) {
  const Result r = Cli("steady-state --input 1");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("empties the tank"), std::string::npos) << r.output;
}

TEST(Cli, UnknownPluginIsBadInput) {
  const Result r = Cli("steady-state --plant nope --input 1");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("unknown plant plugin 'nope' (known: "), std::string::npos) << r.output;
}

TEST(Cli, BadScenarioExitsTwoWithLocatedMessage) {
  const std::string dir = issmpc::test::TempDir("cli-bad");
  const std::string path = dir + "/typo.yaml";
  std::ofstream(path) << "name: typo\nplant:\n  sample_tim_s: 10\n";
  const Result r = Cli("run " + path + " --results " + dir + "/results");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find(path + ":3:3: unknown key 'plant.sample_tim_s'; did you mean 'plant.sample_time_s'?"),
            std::string::npos)
      << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir + "/results"));
}

TEST(Cli, MissingScenarioFile) {
  const Result r = Cli("run /nonexistent/x.yaml");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("no such file"), std::string::npos) << r.output;
}

TEST(Cli, ValidatePrintsScenarioAsRun) {
  const Result r = Cli("validate scenarios/ph_dataset.yaml --set seed=9");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("seed: 9"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("wa3_M: -0.00305"), std::string::npos) << r.output;
}

TEST(Cli, SimulateReplaysCsvColumn) {
  const std::string dir = issmpc::test::TempDir("cli-sim");
  {
    std::ofstream f(dir + "/u.csv");
    f << "q3\n";
    for (int k = 0; k < 60; ++k) f << (k < 10 ? 15.6 : 16.6) << "\n";
  }
  const Result r =
      Cli("simulate --plant ph_reactor --input " + dir + "/u.csv --var q3 --sample-time 10 --out " + dir + "/y.csv");
  ASSERT_EQ(r.status, 0) << r.output;
  std::ifstream in(dir + "/y.csv");
  std::string header, line, last;
  std::getline(in, header);
  EXPECT_EQ(header, "t_s,q3,pH");
  int rows = 0;
  while (std::getline(in, line)) {
    last = line;
    ++rows;
  }
  EXPECT_EQ(rows, 60);
  // Step 15.6 -> 16.6 mL/s at t = 100 s; 490 s later pH is close to the value of docs/paper-notes.md#ts-settling (8.23
  // at 600 s) and still rising.
  const double ph = std::stod(last.substr(last.rfind(',') + 1));
  EXPECT_GT(ph, 8.0);
  EXPECT_LT(ph, 8.3);
}

TEST(Cli, SimulateMissingColumnNamesTheColumns) {
  const std::string dir = issmpc::test::TempDir("cli-sim2");
  std::ofstream(dir + "/u.csv") << "a,b\n1,2\n";
  const Result r = Cli("simulate --input " + dir + "/u.csv --var q3 --out " + dir + "/y.csv");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.output.find("column 'q3' not found (columns: a, b)"), std::string::npos) << r.output;
}

// Two inputs: the columns named as the plant's inputs (or one --var each), and the outputs of the
// plant's steady state at the first sample while the input stays there.
TEST(Cli, SimulateReplaysEveryInputOfATwoInputPlant) {
  const std::string dir = issmpc::test::TempDir("cli-sim-mimo");
  {
    std::ofstream f(dir + "/u.csv");
    f << "v2,v1\n";  // in any order
    for (int k = 0; k < 20; ++k) f << 3.0 << "," << (k < 10 ? 3.0 : 3.3) << "\n";
  }
  const Result r =
      Cli("simulate --plant quadruple_tank --input " + dir + "/u.csv --sample-time 5 --out " + dir + "/y.csv");
  ASSERT_EQ(r.status, 0) << r.output;
  std::ifstream in(dir + "/y.csv");
  std::string header, line;
  std::getline(in, header);
  EXPECT_EQ(header, "t_s,v1,v2,y1,y2");
  std::getline(in, line);
  // At rest at v = (3, 3) V: h1 = 12.263 cm, so y1 = 0.5 V/cm · h1 (docs/plants.md, the steady state).
  EXPECT_TRUE(issmpc::test::Contains(line, "0,3,3,6.13"));
  const Result wrong =
      Cli("simulate --plant quadruple_tank --input " + dir + "/u.csv --var v1 --out " + dir + "/y.csv");
  EXPECT_EQ(wrong.status, 2);
  EXPECT_TRUE(issmpc::test::Contains(wrong.output,
                                     "--var is given 1 time(s), but plant 'quadruple_tank' has 2 "
                                     "input(s) (v1, v2): give one --var per input"));
}

}  // namespace

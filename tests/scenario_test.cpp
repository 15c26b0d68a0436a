// Scenario loading: strict validation with located messages, overrides, and the scenario as run.
#include "issmpc/scenario.h"

#include <gtest/gtest.h>

#include "issmpc/error.h"
#include "test_util.h"

namespace issmpc {
namespace {

Scenario Load(const std::string& text, const std::vector<std::string>& sets = {}) {
  return LoadScenarioText(text, "s.yaml", sets, test::BuildRegistry());
}

std::string ErrorOf(const std::string& text, const std::vector<std::string>& sets = {}) {
  try {
    Load(text, sets);
  } catch (const InputError& e) {
    return e.what();
  }
  return "<no error>";
}

TEST(Scenario, MinimalGetsDefaults) {
  const Scenario s = Load("name: t\n");
  EXPECT_EQ(s.name(), "t");
  EXPECT_EQ(s.seed(), 1);
  EXPECT_EQ(s.plugin_name("plant"), "ph_reactor");
  EXPECT_DOUBLE_EQ(s.values().GetDouble("plant.sample_time_s"), 10.0);
  EXPECT_EQ(s.values().GetInt("dataset.train_experiments"), 15);
  EXPECT_DOUBLE_EQ(s.plugin_options("plant").GetDouble("q3_min_mL_s"), 12.5);
  EXPECT_TRUE(s.HasStage("dataset"));
}

TEST(Scenario, NameDefaultsToFileStem) {
  const Scenario s = LoadScenarioText("seed: 3\n", "dir/my_case.yaml", {}, test::BuildRegistry());
  EXPECT_EQ(s.name(), "my_case");
}

TEST(Scenario, OverridesReplaceFileValues) {
  const Scenario s = Load("name: t\nplant:\n  sample_time_s: 10\n",
                          {"plant.sample_time_s=5", "dataset.input_min=[13]", "plant.options.q2_mL_s=0.6"});
  EXPECT_DOUBLE_EQ(s.values().GetDouble("plant.sample_time_s"), 5.0);
  EXPECT_EQ(s.values().GetDoubleList("dataset.input_min"), std::vector<double>{13});
  EXPECT_DOUBLE_EQ(s.plugin_options("plant").GetDouble("q2_mL_s"), 0.6);
  EXPECT_EQ(s.Location("plant.sample_time_s"), "--set plant.sample_time_s=5");
}

TEST(Scenario, AsRunYamlReloadsToTheSameValues) {
  const Scenario a = Load("name: t\nseed: 7\nplant:\n  options:\n    q2_mL_s: 0.5\ndataset:\n  input_max: [16.5]\n");
  const Scenario b = LoadScenarioText(a.AsRunYaml(), "as_run.yaml", {}, test::BuildRegistry());
  EXPECT_EQ(a.values().values(), b.values().values());
  EXPECT_EQ(a.plugin_options("plant").values(), b.plugin_options("plant").values());
  EXPECT_EQ(a.AsRunYaml(), b.AsRunYaml());
}

struct BadCase {
  const char* what;
  const char* text;
  std::vector<std::string> sets;
  std::vector<const char*> fragments;
};

void PrintTo(const BadCase& c, std::ostream* os) { *os << c.what; }

class ScenarioBadInput : public ::testing::TestWithParam<BadCase> {};

TEST_P(ScenarioBadInput, FailsWithLocatedMessage) {
  const BadCase& c = GetParam();
  const std::string e = ErrorOf(c.text, c.sets);
  ASSERT_NE(e, "<no error>") << c.what;
  for (const char* f : c.fragments)
    EXPECT_NE(e.find(f), std::string::npos) << c.what << ": missing '" << f << "' in: " << e;
}

INSTANTIATE_TEST_SUITE_P(
    Cases, ScenarioBadInput,
    ::testing::Values(
        BadCase{"malformed yaml", "name: t\nplant: [1, 2\n", {}, {"s.yaml:", "malformed YAML"}},
        BadCase{"tabs/garbage", "name: t\n  - x: : :\n", {}, {"s.yaml:", "malformed YAML"}},
        BadCase{"not a mapping", "- a\n- b\n", {}, {"s.yaml:1:1", "must be a mapping"}},
        BadCase{"empty file", "", {}, {"empty"}},
        BadCase{"unknown top-level key",
                "name: t\nsead: 3\n",
                {},
                {"s.yaml:2:1", "unknown key 'sead'", "did you mean 'seed'"}},
        BadCase{"misspelt nested key",
                "name: t\nplant:\n  sample_time: 10\n",
                {},
                {"s.yaml:3:3", "unknown key 'plant.sample_time'", "did you mean 'plant.sample_time_s'",
                 "allowed in 'plant'"}},
        BadCase{"duplicated key", "name: t\nseed: 1\nseed: 2\n", {}, {"s.yaml:3:1", "duplicated key 'seed'"}},
        BadCase{"duplicated nested key",
                "name: t\nplant:\n  sample_time_s: 1\n  sample_time_s: 2\n",
                {},
                {"s.yaml:4:3", "duplicated key 'plant.sample_time_s'"}},
        BadCase{"wrong type int", "name: t\nseed: abc\n", {}, {"s.yaml:2:7", "'seed' must be an integer", "'abc'"}},
        BadCase{"wrong type number",
                "name: t\nplant:\n  sample_time_s: fast\n",
                {},
                {"s.yaml:3:18", "'plant.sample_time_s' must be a finite number > 0"}},
        BadCase{
            "zero sample time", "name: t\nplant:\n  sample_time_s: 0\n", {}, {"s.yaml:3:18", "out of range", "> 0"}},
        BadCase{"negative experiments",
                "name: t\ndataset:\n  train_experiments: -1\n",
                {},
                {"'dataset.train_experiments'", ">= 1"}},
        BadCase{"list where scalar", "name: t\nseed: [1, 2]\n", {}, {"'seed'", "got a list"}},
        BadCase{"mapping where scalar",
                "name: t\nseed:\n  a: 1\n",
                {},
                {"s.yaml:3:", "'seed' must be an integer", "got a mapping"}},
        BadCase{"scalar where section", "name: t\nplant: ph_reactor\n", {}, {"'plant' must be a mapping"}},
        BadCase{"unknown choice",
                "name: t\ndataset:\n  source: generat\n",
                {},
                {"unknown value 'generat'", "allowed: generate, file", "did you mean 'generate'"}},
        BadCase{"unknown plugin",
                "name: t\nplant:\n  name: ph_reactr\n",
                {},
                {"s.yaml:3:9", "unknown plant plugin 'ph_reactr'", "known: ", "ph_reactor"}},
        BadCase{"unknown plugin option",
                "name: t\nplant:\n  options:\n    q3_max: 17\n",
                {},
                {"s.yaml:4:5", "unknown key 'plant.options.q3_max'", "did you mean 'q3_max_mL_s'"}},
        BadCase{"plugin option out of range",
                "name: t\nplant:\n  options:\n    a1_cm2: -3\n",
                {},
                {"'plant.options.a1_cm2'", "out of range"}},
        BadCase{
            "unknown stage", "name: t\nstages: [dataset, training]\n", {}, {"'stages[1]'", "unknown value 'training'"}},
        BadCase{"empty stage list", "name: t\nstages: []\n", {}, {"'stages' must have at least 1"}},
        BadCase{"unsafe name", "name: ../x\n", {}, {"'name'", "letters, digits"}},
        BadCase{"nested list", "name: t\ndataset:\n  input_min: [[1]]\n", {}, {"items must be plain values"}},
        BadCase{"dotted key", "name: t\nplant.sample_time_s: 3\n", {}, {"not a valid name"}},
        BadCase{"bad override syntax",
                "name: t\n",
                {"plant.sample_time_s"},
                {"--set plant.sample_time_s", "expected key.path=value"}},
        BadCase{"override unknown key",
                "name: t\n",
                {"plant.sampletime=3"},
                {"--set plant.sampletime=3", "unknown key 'plant.sampletime'"}},
        BadCase{"override bad value", "name: t\n", {"seed=-4"}, {"--set seed=-4", "'seed'", "out of range"}},
        BadCase{"noise negative",
                "name: t\nplant:\n  output_noise_std: [-0.1]\n",
                {},
                {"'plant.output_noise_std[0]'", ">= 0"}}),
    [](const ::testing::TestParamInfo<BadCase>& info) {
      std::string n = info.param.what;
      for (auto& c : n)
        if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
      return n;
    });

}  // namespace
}  // namespace issmpc

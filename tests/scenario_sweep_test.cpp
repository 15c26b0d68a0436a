// The scenario file's sweep section (framework/src/scenario/scenario_sweep.cpp): its axes read in
// file order (nested mappings are dotted keys), `--set sweep.<key>=[...]` replacing or adding an
// axis, every malformed section refused with its place and reason, and the labels of the values.
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "issmpc/error.h"
#include "issmpc/scenario.h"
#include "test_util.h"

namespace issmpc {
namespace {

bool Contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

std::string ErrorOf(const std::string& text, const std::vector<std::string>& sets) {
  try {
    LoadScenarioText(text, "sweep.yaml", sets, test::BuildRegistry());
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

const std::string kHead = "name: s\nstages: [dataset]\n";

TEST(ScenarioSweep, AxesAreReadInFileOrderAndLeaveTheScenarioKeys) {
  const Scenario sc = LoadScenarioText(kHead + "sweep:\n  seed: [1, 2]\n  mpc:\n    horizon_steps: [5, 10]\n" +
                                           "  control.pairs: [[ekf/ipopt], [ekf/ipopt, open_loop/ipopt]]\n",
                                       "sweep.yaml", {}, test::BuildRegistry());
  ASSERT_EQ(sc.sweep().size(), 3u);
  EXPECT_EQ(sc.sweep()[0].key, "seed");
  EXPECT_EQ(sc.sweep()[1].key, "mpc.horizon_steps");    // a nested mapping is a dotted key
  EXPECT_EQ(sc.sweep()[1].location, "sweep.yaml:6:5");  // where horizon_steps is written
  EXPECT_EQ(sc.sweep()[2].values, (std::vector<std::string>{"[ekf/ipopt]", "[ekf/ipopt, open_loop/ipopt]"}));
  EXPECT_FALSE(Contains(sc.AsRunYaml(), "\nsweep:"));  // not a scenario key
  EXPECT_TRUE(LoadScenarioText(kHead + "sweep:\n", "s.yaml", {}, test::BuildRegistry()).sweep().empty());
}

TEST(ScenarioSweep, SetReplacesOrAddsAnAxis) {
  const std::string text = kHead + "sweep:\n  seed: [1, 2, 3]\n";
  const Scenario replaced = LoadScenarioText(text, "s.yaml", {"sweep.seed=[4]"}, test::BuildRegistry());
  ASSERT_EQ(replaced.sweep().size(), 1u);
  EXPECT_EQ(replaced.sweep()[0].values, (std::vector<std::string>{"4"}));
  EXPECT_EQ(replaced.sweep()[0].location, "--set sweep.seed=[4]");
  const Scenario added = LoadScenarioText(text, "s.yaml", {"sweep.mpc.horizon_steps=[5, 10]", "plant.sample_time_s=5"},
                                          test::BuildRegistry());
  ASSERT_EQ(added.sweep().size(), 2u);
  EXPECT_EQ(added.sweep()[1].key, "mpc.horizon_steps");
  EXPECT_DOUBLE_EQ(added.values().GetDouble("plant.sample_time_s"), 5.0);  // a plain --set still applies
}

TEST(ScenarioSweep, BadSectionsAndSetsAreRefusedWithTheirPlace) {
  struct Bad {
    std::string text;
    std::vector<std::string> sets;
    std::vector<std::string> needles;
  };
  const std::vector<Bad> bad = {
      {kHead + "sweep: [1, 2]\n", {}, {"sweep.yaml:3:8", "'sweep' must be a mapping"}},
      {kHead + "sweep:\n  seed: 3\n", {}, {"sweep.yaml:4:3", "'sweep.seed' must be a list"}},
      {kHead + "sweep:\n  seed: []\n", {}, {"'sweep.seed' needs at least one value"}},
      {kHead + "sweep:\n  seed: [1]\n  seed: [2]\n", {}, {"sweep.yaml:5:3", "duplicated key 'sweep.seed'"}},
      {kHead + "sweep:\n  seed: [1]\nsweep:\n  seed: [2]\n", {}, {"duplicated key 'sweep'"}},
      {kHead + "sweep:\n  name: [a, b]\n", {}, {"'name' cannot be swept"}},
      {kHead + "sweep:\n  seed: [1]\n", {"seed=4"}, {"--set seed=4", "'seed' is swept", "--set sweep.seed=[...]"}},
      {kHead + "sweep:\n  seed: [1]\n", {"sweep.seed=3"}, {"a sweep axis takes a non-empty list"}},
      {kHead + "sweep:\n  seed: [1]\n", {"sweep.seed=[]"}, {"a sweep axis takes a non-empty list"}},
      {kHead + "sweep:\n  seed: [1]\n", {"sweep={seed: [2]}"}, {"set one axis at a time"}},
      {kHead + "sweep:\n  seed: [1]\n", {"sweep.sweep.seed=[2]"}, {"sweeps do not nest"}},
      // A mapping value sets the keys below its axis: those cannot be --set either.
      {kHead + "sweep:\n  dataset: [{train_experiments: 2}]\n",
       {"dataset.train_experiments=3"},
       {"'dataset.train_experiments' is swept"}},
  };
  for (const auto& b : bad) {
    const std::string e = ErrorOf(b.text, b.sets);
    ASSERT_FALSE(e.empty()) << "no error for:\n" << b.text;
    for (const auto& n : b.needles) EXPECT_TRUE(Contains(e, n)) << "'" << n << "' not in: " << e;
  }
}

// The figures' labels of an axis's values: the entries of mapping values that differ, values only;
// file paths as file names; full texts when short ones would coincide.
TEST(ScenarioSweep, ValueLabelsAreShortAndDistinct) {
  using V = std::vector<std::string>;
  EXPECT_EQ(SweepValueLabels(
                {"{model: lstm, layers: [7]}", "{model: gru, layers: [8]}", "{model: deep_lstm, layers: [7, 7]}"}),
            (V{"lstm [7]", "gru [8]", "deep_lstm [7, 7]"}));
  EXPECT_EQ(SweepValueLabels({"{model: gru, layers: [8]}", "{model: gru, layers: [16]}"}), (V{"[8]", "[16]"}));
  // An entry missing from one value differs too.
  EXPECT_EQ(SweepValueLabels({"{source: file, file: ../shared/data/Dataset_6000.mat}", "{source: generate}"}),
            (V{"file Dataset_6000.mat", "generate"}));
  EXPECT_EQ(SweepValueLabels({"{horizon_steps: 10}"}), (V{"10"}));  // one value: all its entries
  EXPECT_EQ(SweepValueLabels({"3", "5"}), (V{"3", "5"}));
  EXPECT_EQ(SweepValueLabels({"ekf/ipopt", "[lstm_observer/ipopt]"}), (V{"ekf/ipopt", "[lstm_observer/ipopt]"}));
  EXPECT_EQ(SweepValueLabels({"data/a.mat", "more/b.mat"}), (V{"a.mat", "b.mat"}));
  EXPECT_EQ(SweepValueLabels({"x/a.mat", "y/a.mat"}), (V{"x/a.mat", "y/a.mat"}));  // would coincide
  EXPECT_EQ(SweepValueLabels({"{a: 1, b: 2}", "{a: 1, b: 2}"}), (V{"{a: 1, b: 2}", "{a: 1, b: 2}"}));
  EXPECT_EQ(SweepValueLabels({"{a: [", "2"}), (V{"{a: [", "2"}));  // not YAML: as it is
  EXPECT_TRUE(SweepValueLabels({}).empty());
}

}  // namespace
}  // namespace issmpc

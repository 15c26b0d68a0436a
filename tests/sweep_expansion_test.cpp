// A sweep's expansion (sweep.h: ExpandSweep, ValidateSweep; framework/src/run/sweep_expansion.cpp):
// the Cartesian product in the documented order (axes in file order, the last fastest), the case ids
// (index with at least three digits, then each key and value made folder-safe), the overrides of
// each case, and every case validated before anything runs.
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "issmpc/error.h"
#include "issmpc/scenario.h"
#include "issmpc/sweep.h"
#include "test_util.h"

namespace issmpc {
namespace {

bool Contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

Scenario Load(const std::string& sweep, const std::vector<std::string>& sets = {}) {
  return LoadScenarioText("name: ex\nstages: [dataset]\nsweep:\n" + sweep, "ex.yaml", sets, test::BuildRegistry());
}

TEST(SweepExpansion, IsTheCrossProductWithTheLastAxisFastest) {
  // sweep.h's example: {seed: [1, 2], mpc.horizon_steps: [5, 10]} gives (1, 5), (1, 10), (2, 5), (2, 10);
  // a third axis of three values makes 2 × 2 × 3 = 12 cases, case i = (i / 6, (i / 3) mod 2, i mod 3).
  const std::vector<SweepCase> cases =
      ExpandSweep(Load("  seed: [1, 2]\n  mpc.horizon_steps: [5, 10]\n  dataset.train_experiments: [2, 3, 4]\n"));
  ASSERT_EQ(cases.size(), 12u);
  const std::vector<std::string> seeds = {"1", "2"}, horizons = {"5", "10"}, trains = {"2", "3", "4"};
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const SweepCase& c = cases[i];
    EXPECT_EQ(c.index, static_cast<int>(i));
    const std::vector<std::pair<std::string, std::string>> expected = {{"seed", seeds[i / 6]},
                                                                       {"mpc.horizon_steps", horizons[(i / 3) % 2]},
                                                                       {"dataset.train_experiments", trains[i % 3]}};
    EXPECT_EQ(c.overrides, expected) << i;
  }
  EXPECT_EQ(cases[0].id, "c000-seed_1-mpc.horizon_steps_5-dataset.train_experiments_2");
  EXPECT_EQ(cases[11].id, "c011-seed_2-mpc.horizon_steps_10-dataset.train_experiments_4");
  EXPECT_EQ(cases[4].SetStrings(),
            (std::vector<std::string>{"seed=1", "mpc.horizon_steps=10", "dataset.train_experiments=3"}));
}

TEST(SweepExpansion, IdsAreFolderSafeAndSortInCaseOrder) {
  // 1001 cases: the index gets four digits, so the folders sort in case order.
  std::string seeds = "  seed: [";
  for (int s = 0; s < 1001; ++s) seeds += (s ? ", " : "") + std::to_string(s);
  const std::vector<SweepCase> many = ExpandSweep(Load(seeds + "]\n"));
  ASSERT_EQ(many.size(), 1001u);
  EXPECT_EQ(many[7].id, "c0007-seed_7");
  EXPECT_EQ(many[1000].id, "c1000-seed_1000");
  // Anything but letters, digits, '.' and '-' becomes one '_' (none at the ends); nothing left: "x";
  // at most 40 characters per value.
  const std::vector<SweepCase> odd =
      ExpandSweep(Load("  control.pairs: [[ekf/ipopt, open_loop/ipopt]]\n  plant.name: ['']\n"
                       "  dataset.file: [aaaaaaaaaabbbbbbbbbbccccccccccdddddddddd-and-more.mat]\n"));
  ASSERT_EQ(odd.size(), 1u);
  EXPECT_EQ(odd[0].id,
            "c000-control.pairs_ekf_ipopt_open_loop_ipopt-plant.name_x-dataset.file_"
            "aaaaaaaaaabbbbbbbbbbccccccccccdddddddddd");
  EXPECT_EQ(odd[0].overrides[0].second, "[ekf/ipopt, open_loop/ipopt]");  // the override keeps the YAML text
}

TEST(SweepExpansion, RefusesAScenarioWithoutASweepOrTooManyCases) {
  const Scenario plain = LoadScenarioText("name: ex\nstages: [dataset]\n", "plain.yaml", {}, test::BuildRegistry());
  try {
    ExpandSweep(plain);
    ADD_FAILURE() << "a scenario without a sweep expanded";
  } catch (const InputError& e) {
    EXPECT_TRUE(Contains(e.what(), "plain.yaml: the scenario has no 'sweep' section")) << e.what();
  }
  std::string values = "[";
  for (int v = 0; v < 320; ++v) values += (v ? ", " : "") + std::to_string(v);
  values += "]";
  // 320² = 102400 > 100000.
  EXPECT_THROW(ExpandSweep(Load("  seed: " + values + "\n  dataset.train_experiments: " + values + "\n")), InputError);
}

TEST(SweepExpansion, ValidatesEveryCaseAndTurnsTheCasesFiguresOffWhenAsked) {
  PluginRegistry& reg = test::BuildRegistry();
  const Scenario sc = Load("  seed: [1, 2]\n  dataset.train_experiments: [2, 0]\n");
  try {
    ValidateSweep(sc, ExpandSweep(sc), reg);
    ADD_FAILURE() << "a case with 0 training experiments passed";
  } catch (const InputError& e) {
    // The first bad case in expansion order: seed 1, train_experiments 0.
    EXPECT_TRUE(Contains(e.what(),
                         "sweep case c001-seed_1-dataset.train_experiments_0 (seed=1, "
                         "dataset.train_experiments=0): "))
        << e.what();
  }
  const Scenario good = Load("  seed: [1, 2]\n");
  const std::vector<Scenario> cases = ValidateSweep(good, ExpandSweep(good), reg);
  ASSERT_EQ(cases.size(), 2u);
  EXPECT_EQ(cases[1].seed(), 2);
  EXPECT_TRUE(cases[1].figure_output().enabled);  // output.case_figures defaults to true
  const Scenario quiet = Load("  seed: [1, 2]\n", {"output.case_figures=false"});
  EXPECT_FALSE(ValidateSweep(quiet, ExpandSweep(quiet), reg)[0].figure_output().enabled);
}

}  // namespace
}  // namespace issmpc

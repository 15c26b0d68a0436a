// Figures (plot.h) and the scenario keys that choose them: output.figures (none at all: no gnuplot,
// no figures/ folder), output.figure_formats (png, pdf, svg through gnuplot's cairo terminals) and
// output.case_figures (a sweep turns its cases' figures off, its aggregate keeps them).
#include "issmpc/plot.h"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "issmpc/error.h"
#include "issmpc/files.h"
#include "issmpc/runner.h"
#include "issmpc/scenario.h"
#include "issmpc/sweep.h"
#include "test_util.h"

namespace issmpc {
namespace {
namespace fs = std::filesystem;

bool Contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

bool HaveGnuplot() { return std::system("gnuplot --version > /dev/null 2>&1") == 0; }

Figure TwoPanels() {
  Figure f;
  f.title = "two panels";
  Eigen::VectorXd t = Eigen::VectorXd::LinSpaced(50, 0.0, 49.0);
  Eigen::VectorXd y = t.array().sin();
  f.panels = {PlotPanel{"u", {{"input", t, y, "steps", "#1f77b4", 1.5}}},
              PlotPanel{"y", {{"output", t, 2 * y, "lines", "#d62728", 1.5}, {"ref", t, y, "dotted", "", 1.5}}}};
  return f;
}

TEST(Figures, OutputOptionsAreValidated) {
  EXPECT_EQ(FigureOutput{}.Validate(), "");
  EXPECT_EQ((FigureOutput{true, {"png", "pdf", "svg"}}.Validate()), "");
  EXPECT_TRUE(Contains((FigureOutput{true, {"jpg"}}.Validate()), "'jpg'"));
  EXPECT_TRUE(Contains((FigureOutput{true, {}}.Validate()), "at least one"));
  EXPECT_EQ((FigureOutput{false, {}}.Validate()), "");  // nothing drawn: the formats do not matter
  EXPECT_THROW(RenderFigure(TwoPanels(), test::TempDir("fig-bad") + "/x.png", FigureOutput{true, {"gif"}}),
               std::invalid_argument);
}

TEST(Figures, WritesPngPdfAndSvgFromOneScript) {
  if (!HaveGnuplot()) GTEST_SKIP() << "needs gnuplot";
  const std::string dir = test::TempDir("fig-formats");
  RenderFigure(TwoPanels(), dir + "/two.png", FigureOutput{true, {"png", "pdf", "svg", "pdf"}});
  const std::string png = ReadFile(dir + "/two.png"), pdf = ReadFile(dir + "/two.pdf"),
                    svg = ReadFile(dir + "/two.svg");
  EXPECT_EQ(png.substr(0, 4), "\x89PNG");
  EXPECT_EQ(pdf.substr(0, 5), "%PDF-");
  EXPECT_TRUE(Contains(svg, "<svg")) << svg.substr(0, 200);
  const std::string gp = ReadFile(dir + "/two.gp");
  EXPECT_TRUE(Contains(gp, "pdfcairo") && Contains(gp, "pngcairo") && Contains(gp, "set terminal svg")) << gp;
  EXPECT_TRUE(fs::exists(dir + "/two.dat"));
  std::size_t files = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    ++files;
    EXPECT_EQ(e.path().filename().string().find(".tmp-"), std::string::npos) << e.path();
  }
  EXPECT_EQ(files, 5u);  // png, pdf, svg, gp, dat
  // Only the PDF: no PNG.
  const std::string only = test::TempDir("fig-pdf-only");
  RenderFigure(TwoPanels(), only + "/two.png", FigureOutput{true, {"pdf"}});
  EXPECT_TRUE(fs::exists(only + "/two.pdf"));
  EXPECT_FALSE(fs::exists(only + "/two.png"));
}

TEST(Figures, DisabledWritesNothing) {
  const std::string dir = test::TempDir("fig-off");
  RenderFigure(TwoPanels(), dir + "/two.png", FigureOutput{false, {"png"}});
  EXPECT_TRUE(fs::is_empty(dir));
}

// A small data set run (as tests/runner_test.cpp).
const char* kSmall = R"(name: small_figures
seed: 42
stages: [dataset]
dataset:
  train_experiments: 2
  validation_experiments: 1
  test_experiments: 1
  samples_per_experiment: 120
  hold_min_samples: 10
  hold_max_samples: 30
)";

RunOutcome RunSmall(const std::string& root, const std::vector<std::string>& sets) {
  const Scenario sc = LoadScenarioText(kSmall, "small_figures.yaml", sets, test::BuildRegistry());
  RunOptions o;
  o.results_root = root;
  o.quiet = true;
  return RunScenario(sc, test::BuildRegistry(), o);
}

nlohmann::json SummaryWithoutTimings(const std::string& run_dir) {
  nlohmann::json j = nlohmann::json::parse(ReadFile(run_dir + "/summary.json"));
  j.erase("timing");
  j.erase("run_id");
  return j;
}

TEST(Figures, ScenarioKeysHaveTheirDefaultsAndAreChecked) {
  const PluginRegistry& reg = test::BuildRegistry();
  const Scenario sc = LoadScenarioText(kSmall, "s.yaml", {}, reg);
  // The defaults are FigureOutput's (one source of truth: scenario_schema.cpp takes them from it).
  EXPECT_EQ(sc.figure_output().enabled, FigureOutput{}.enabled);
  EXPECT_EQ(sc.figure_output().formats, FigureOutput{}.formats);
  EXPECT_EQ(FigureOutput{}.formats, std::vector<std::string>{"png"});
  EXPECT_TRUE(sc.values().GetBool("output.case_figures"));
  const Scenario all =
      LoadScenarioText(kSmall, "s.yaml", {"output.figure_formats=[svg, pdf]", "output.figures=false"}, reg);
  EXPECT_FALSE(all.figure_output().enabled);
  EXPECT_EQ(all.figure_output().formats, (std::vector<std::string>{"svg", "pdf"}));
  for (const std::string& bad : {"output.figure_formats=[jpg]", "output.figure_formats=[]", "output.figures=maybe"}) {
    try {
      LoadScenarioText(kSmall, "s.yaml", {bad}, reg);
      ADD_FAILURE() << bad << " was accepted";
    } catch (const InputError& e) {
      EXPECT_TRUE(Contains(e.what(), bad.substr(0, bad.find('=')))) << e.what();
    }
  }
  // The solver comparison draws no figure per case but keeps the aggregate's.
  const Scenario cmp = LoadScenario(test::SourceDir() + "/scenarios/solver_comparison.yaml", {}, reg);
  EXPECT_TRUE(cmp.figure_output().enabled);
  EXPECT_FALSE(cmp.values().GetBool("output.case_figures"));
}

// The data set's figure has a panel per input and per output: one each for the pH reactor, two each
// (v1, v2 in V; y1, y2 in V) for the quadruple tank.
TEST(Figures, TheDataSetFigureHasAPanelPerChannel) {
  if (!HaveGnuplot()) GTEST_SKIP() << "needs gnuplot";
  const PluginRegistry& reg = test::BuildRegistry();
  if (!reg.Has(PluginCategory::kPlant, "quadruple_tank")) GTEST_SKIP() << "needs the plant plugin quadruple_tank";
  const std::string root = test::TempDir("fig-channels");
  const RunOutcome siso = RunSmall(root, {});
  ASSERT_EQ(siso.status, RunStatus::kSucceeded) << siso.message;
  const std::string siso_gp = ReadFile(siso.run_dir + "/figures/dataset_test_0.gp");
  EXPECT_TRUE(Contains(siso_gp, "set multiplot layout 2,1")) << siso_gp;
  EXPECT_TRUE(Contains(siso_gp, "q3 [mL/s]"));
  EXPECT_TRUE(Contains(siso_gp, "set ylabel \"pH\"")) << "the unit pH is the name: not repeated";
  const char* two = R"(name: two_channels
stages: [dataset]
plant:
  name: quadruple_tank
  sample_time_s: 5
  input_noise_std: [0, 0]
  output_noise_std: [0.01, 0.01]
dataset:
  train_experiments: 1
  validation_experiments: 1
  test_experiments: 1
  samples_per_experiment: 60
  save: [csv]
)";
  RunOptions o;
  o.results_root = root;
  o.quiet = true;
  const RunOutcome mimo = RunScenario(LoadScenarioText(two, "two.yaml", {}, reg), reg, o);
  ASSERT_EQ(mimo.status, RunStatus::kSucceeded) << mimo.message;
  const std::string gp = ReadFile(mimo.run_dir + "/figures/dataset_test_0.gp");
  EXPECT_TRUE(Contains(gp, "set multiplot layout 4,1")) << gp;
  for (const char* label : {"v1 [V]", "v2 [V]", "y1 [V]", "y2 [V]", "recorded v2", "measured y2"}) {
    EXPECT_TRUE(Contains(gp, label)) << label;
  }
}

TEST(Figures, ARunWritesEveryFormatOrNoneAndTheSameSummary) {
  if (!HaveGnuplot()) GTEST_SKIP() << "needs gnuplot";
  const std::string root = test::TempDir("fig-run");
  const RunOutcome png = RunSmall(root, {});
  const RunOutcome three = RunSmall(root, {"output.figure_formats=[png, pdf, svg]"});
  const RunOutcome none = RunSmall(root, {"output.figures=false"});
  for (const RunOutcome* o : {&png, &three, &none}) ASSERT_EQ(o->status, RunStatus::kSucceeded) << o->message;
  for (const char* ext : {".png", ".pdf", ".svg", ".gp", ".dat"}) {
    EXPECT_TRUE(fs::exists(three.run_dir + "/figures/dataset_test_0" + ext)) << ext;
  }
  EXPECT_FALSE(fs::exists(png.run_dir + "/figures/dataset_test_0.pdf"));
  EXPECT_FALSE(fs::exists(none.run_dir + "/figures")) << "figures off: no figures/ folder";
  EXPECT_TRUE(Contains(ReadFile(none.run_dir + "/scenario.yaml"), "figures: false"));
  EXPECT_EQ(SummaryWithoutTimings(none.run_dir), SummaryWithoutTimings(png.run_dir));
  EXPECT_EQ(SummaryWithoutTimings(three.run_dir), SummaryWithoutTimings(png.run_dir));
  EXPECT_EQ(ReadFile(none.run_dir + "/dataset.csv"), ReadFile(png.run_dir + "/dataset.csv"));
}

TEST(Figures, ASweepWithoutCaseFiguresDrawsNoneInItsCases) {
  const std::string text = std::string(kSmall) + "output:\n  case_figures: false\nsweep:\n  seed: [1, 2]\n";
  const PluginRegistry& reg = test::BuildRegistry();
  const Scenario sc = LoadScenarioText(text, "sweep_figures.yaml", {}, reg);
  const std::vector<Scenario> cases = ValidateSweep(sc, ExpandSweep(sc), reg);
  ASSERT_EQ(cases.size(), 2u);
  for (const Scenario& c : cases) EXPECT_FALSE(c.figure_output().enabled);
  SweepOptions o;
  o.results_root = test::TempDir("fig-sweep");
  o.jobs = 1;
  o.quiet = true;
  const SweepOutcome out = RunSweep(sc, reg, o);
  ASSERT_EQ(out.cases_failed, 0) << out.message;
  int seen = 0;
  for (const auto& e : fs::directory_iterator(out.sweep_dir + "/cases")) {
    ++seen;
    EXPECT_TRUE(fs::exists(e.path() / "summary.json")) << e.path();
    EXPECT_FALSE(fs::exists(e.path() / "figures")) << e.path();
  }
  EXPECT_EQ(seen, 2);
  // The aggregate's figure settings travel in the shard record (merge reads them from there).
  const nlohmann::json shard = nlohmann::json::parse(ReadFile(out.sweep_dir + "/shards/shard-1-of-1.json"));
  EXPECT_EQ(shard["figures"]["enabled"], true);
  EXPECT_EQ(shard["figures"]["formats"], nlohmann::json::array({"png"}));
}

}  // namespace
}  // namespace issmpc

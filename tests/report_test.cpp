// report.html (framework/src/run/report.cpp): written at the end of a run by default and by
// WriteReport for a finished folder; it holds the summary's numbers with their full value, the
// figures as inline SVG with ids of their own, the scenario as run escaped; a folder that is not a
// complete run or a merged sweep is refused with what it is. tests/browser/report_browser_test.py
// opens the pages in a browser.
#include "issmpc/report.h"

#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "issmpc/error.h"
#include "issmpc/files.h"
#include "issmpc/runner.h"
#include "issmpc/scenario.h"
#include "test_util.h"

namespace issmpc {
namespace {
namespace fs = std::filesystem;

std::string ErrorOf(const std::string& folder) {
  try {
    WriteReport(folder);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(Report, ARunWritesItsReportWithTheSummarysNumbers) {
  PluginRegistry& reg = test::BuildRegistry();
  if (!reg.Has(PluginCategory::kMpcSolver, "projected_newton")) GTEST_SKIP() << "needs mpc_solver/projected_newton";
  const std::string text =
      "name: report_unit\ndescription: a <b>bold</b> & odd description\nstages: [dataset, "
      "identification, control]\ndataset: {train_experiments: 1, validation_experiments: 1, "
      "test_experiments: 1, samples_per_experiment: 100, save: []}\nidentification: {model_file: " +
      test::SourceDir() +
      "/tests/fixtures/ph_lstm_nx7.json}\ncontrol:\n  pairs: [lstm_observer/projected_newton]\n"
      "  start_time_s: 100\n  setpoints: [7]\n  hold_time_s: [200]\n  initial_input: [15.6]\n";
  RunOptions o;
  o.results_root = test::TempDir("report-run");
  o.quiet = true;
  const RunOutcome out = RunScenario(LoadScenarioText(text, "r.yaml", {}, reg), reg, o);
  ASSERT_EQ(out.status, RunStatus::kSucceeded) << out.message;
  const std::string html = ReadFile(out.run_dir + "/report.html");
  const nlohmann::json s = nlohmann::json::parse(ReadFile(out.run_dir + "/summary.json"));
  char iae[64];
  std::snprintf(iae, sizeof(iae), "data-value=\"%.17g\"", s["closed_loop"]["pairs"][0]["iae"].get<double>());
  EXPECT_TRUE(test::Contains(html, iae));  // the full value, as summary.json has it
  EXPECT_TRUE(test::Contains(html, "<table id=\"table-pairs\" class=\"sortable\">"));
  EXPECT_TRUE(test::Contains(html, "a &lt;b&gt;bold&lt;/b&gt; &amp; odd description"));  // escaped, never markup
  EXPECT_FALSE(test::Contains(html, "<b>bold</b>"));
  // Figures inline, each with its own ids (gnuplot names the same ones in every file).
  EXPECT_TRUE(test::Contains(html, "<svg class=\"figure\" data-figure=\"fit_test\""));
  EXPECT_TRUE(test::Contains(html, "id='f0-gpPt0'"));
  EXPECT_TRUE(test::Contains(html, "id='f1-gpPt0'"));
  EXPECT_FALSE(test::Contains(html, "id='gpPt0'"));
  EXPECT_TRUE(fs::exists(out.run_dir + "/figures/fit_test.svg"));  // drawn from its script for the page
  // Self-contained: no file, style sheet, script or image is fetched.
  EXPECT_FALSE(test::Contains(html, "src=\""));
  EXPECT_FALSE(test::Contains(html, "<link"));
  // WriteReport writes the same page again.
  EXPECT_EQ(WriteReport(out.run_dir).path, out.run_dir + "/report.html");
  EXPECT_EQ(ReadFile(out.run_dir + "/report.html"), html);
}

TEST(Report, OutputReportFalseWritesNone) {
  PluginRegistry& reg = test::BuildRegistry();
  RunOptions o;
  o.results_root = test::TempDir("report-off");
  o.quiet = true;
  const RunOutcome out = RunScenario(
      LoadScenarioText("name: x\ndataset: {train_experiments: 1, validation_experiments: 1, test_experiments: 1, "
                       "samples_per_experiment: 50, save: []}\noutput: {figures: false, report: false}\n",
                       "x.yaml", {}, reg),
      reg, o);
  ASSERT_EQ(out.status, RunStatus::kSucceeded) << out.message;
  EXPECT_FALSE(fs::exists(out.run_dir + "/report.html"));
}

TEST(Report, RefusesAFolderThatIsNotAFinishedRunOrSweep) {
  const std::string dir = test::TempDir("report-refusals");
  EXPECT_TRUE(test::Contains(ErrorOf(dir + "/absent"), "not a folder (give a run or a sweep folder)"));
  EXPECT_TRUE(test::Contains(ErrorOf(dir), "neither a run folder (summary.json) nor a sweep folder (sweep.json)"));
  fs::create_directories(dir + "/failed");
  WriteFileAtomic(dir + "/failed/failure.json", "{}");
  EXPECT_TRUE(test::Contains(ErrorOf(dir + "/failed"), "a failed run (failure.json), which has no summary"));
  fs::create_directories(dir + "/unmerged/shards");
  EXPECT_TRUE(test::Contains(ErrorOf(dir + "/unmerged"), "a sweep that is not merged yet (issmpc merge it first)"));
  fs::create_directories(dir + "/broken");
  WriteFileAtomic(dir + "/broken/summary.json", "not json");
  EXPECT_TRUE(test::Contains(ErrorOf(dir + "/broken"), "summary.json: not a JSON file of issmpc"));
}

}  // namespace
}  // namespace issmpc

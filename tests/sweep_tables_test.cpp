// A sweep's aggregate tables (framework/src/run/sweep_tables.h): the statistics over the seeds, the
// CSV layout sweep.h documents (full precision, quoted fields) and the Markdown headline tables, on
// groups built by hand so every expected number is worked out in the comments.
#include "sweep_tables.h"

#include <cmath>
#include <string>

#include <gtest/gtest.h>

namespace issmpc::internal {
namespace {

bool Contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

TEST(SweepTables, StatisticsAreOverTheValuesInCaseOrder) {
  // {1, 2, 3, 4}: mean 2.5; sample variance Σ(x − 2.5)² / (n − 1) = 5 / 3.
  const Stats s = ComputeStats({4, 1, 3, 2});
  EXPECT_EQ(s.count, 4);
  EXPECT_DOUBLE_EQ(s.mean, 2.5);
  EXPECT_DOUBLE_EQ(s.std, std::sqrt(5.0 / 3.0));
  EXPECT_EQ(s.min, 1);
  EXPECT_EQ(s.max, 4);
  // One value: std 0 (not n − 1 = 0 in a denominator).
  const Stats one = ComputeStats({7.5});
  EXPECT_EQ(one.mean, 7.5);
  EXPECT_EQ(one.std, 0.0);
  // Equal values give exactly that value: (0.1 + 0.1 + 0.1) / 3 would be 0.10000000000000002.
  const Stats equal = ComputeStats({0.1, 0.1, 0.1});
  EXPECT_NE((0.1 + 0.1 + 0.1) / 3, 0.1);
  EXPECT_EQ(equal.mean, 0.1);
  EXPECT_EQ(equal.std, 0.0);
  EXPECT_EQ(ComputeStats({}).count, 0);
}

/// One swept key (horizon 3 and 5), two cases each; at N = 3 the pair open_loop/ipopt did not run in
/// one case, at N = 5 one case failed and its FIT is missing.
Aggregate TwoGroups() {
  Aggregate a;
  a.group_keys = {"mpc.horizon_steps"};
  Group& g3 = a.Find({"3"});
  g3.cases = 2;
  g3.Add("", "fit_test_percent", 90);
  g3.Add("ekf/ipopt", "iae", 10);
  g3.Add("", "fit_test_percent", 92);
  g3.Add("ekf/ipopt", "iae", 14);
  g3.TouchPair("open_loop/ipopt");
  ++g3.pair_errors["open_loop/ipopt"];
  Group& g5 = a.Find({"5"});
  g5.cases = 2;
  g5.cases_failed = 1;
  g5.Add("", "fit_test_percent", 95);
  g5.Add("ekf/ipopt", "iae", 12);
  EXPECT_EQ(&a.Find({"3"}), &a.groups[0]);  // found again, not added
  return a;
}

TEST(SweepTables, CsvHasOneRowPerGroupPairAndMetric) {
  // FIT at N = 3: mean 91, std √((1 + 1) / 1) = √2; IAE: mean 12, std √((4 + 4) / 1) = √8.
  // open_loop/ipopt has no metric (it never ran): no row, though it counts as failed in the Markdown.
  EXPECT_EQ(AggregateCsv(TwoGroups()),
            "mpc.horizon_steps,pair,metric,cases,cases_failed,count,mean,std,min,max\n"
            "3,,fit_test_percent,2,0,2,91,1.4142135623730951,90,92\n"
            "3,ekf/ipopt,iae,2,0,2,12,2.8284271247461903,10,14\n"
            "5,,fit_test_percent,2,1,1,95,0,95,95\n"
            "5,ekf/ipopt,iae,2,1,1,12,0,12,12\n");
  // A value with a comma or a quote is one quoted field.
  Aggregate q;
  q.group_keys = {"control.pairs"};
  q.Find({"[ekf/ipopt, \"x\"]"}).Add("", "m", 1);
  EXPECT_EQ(AggregateCsv(q),
            "control.pairs,pair,metric,cases,cases_failed,count,mean,std,min,max\n"
            "\"[ekf/ipopt, \"\"x\"\"]\",,m,0,0,1,1,0,1,1\n");
}

TEST(SweepTables, MarkdownHasHeadlinesAndEveryMetric) {
  const std::string md = AggregateMd(TwoGroups(), "Sweep s: aggregate", "intro", {"fit_test_percent"}, {"iae"});
  EXPECT_EQ(md.rfind("# Sweep s: aggregate\n\nintro\n\n## Model", 0), 0u) << md;
  EXPECT_TRUE(Contains(md, "| mpc.horizon_steps | cases | failed | fit_test_percent |\n|---|---|---|---|\n")) << md;
  EXPECT_TRUE(Contains(md, "| 3 | 2 | 0 | 91 ± 1.414 |\n")) << md;
  EXPECT_TRUE(Contains(md, "| 5 | 2 | 1 | 95 ± 0 (n = 1) |\n")) << md;  // one of the two cases has it
  EXPECT_TRUE(Contains(md, "| 3 | ekf/ipopt | 2 | 0 | 12 ± 2.828 |\n")) << md;
  EXPECT_TRUE(Contains(md, "| 3 | open_loop/ipopt | 2 | 1 | – |\n")) << md;  // did not run in one case
  EXPECT_TRUE(Contains(md, "## All metrics\n\n| mpc.horizon_steps | pair | metric | cases | failed | count | mean |"));
  EXPECT_TRUE(Contains(md, "| 3 | – | fit_test_percent | 2 | 0 | 2 | 91 | 1.414 | 90 | 92 |\n")) << md;
  // No headline metrics asked for, or none present: the long table only.
  const std::string plain = AggregateMd(TwoGroups(), "t", "i", {}, {"solve_time_median_s"});
  EXPECT_FALSE(Contains(plain, "## Model"));
  EXPECT_TRUE(Contains(plain, "## Closed loop"));
  EXPECT_TRUE(Contains(plain, "| 3 | ekf/ipopt | 2 | 0 | – |\n")) << plain;
  Aggregate pipes;
  pipes.Find({}).Add("a|b", "m", 1);
  EXPECT_TRUE(Contains(AggregateMd(pipes, "t", "i", {}, {}), "| a\\|b | m |"));  // '|' escaped in a cell
}

}  // namespace
}  // namespace issmpc::internal

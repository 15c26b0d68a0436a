#pragma once
// Internal to the run layer: a sweep's aggregate as tables — the values of every metric per group of
// cases (and per closed-loop pair), their statistics, and the files aggregate*.csv / aggregate*.md
// (sweep.h) that the merge writes from them.
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "issmpc/sweep.h"

namespace issmpc::internal {

/// Values of one metric in one group (and pair), in case order.
struct Cell {
  std::vector<double> values;
};

/// One group of cases: the values of the grouping keys and, per pair ("" for the run as a whole),
/// its metrics in first-seen order.
struct Group {
  std::vector<std::string> key_values;
  int cases = 0;
  int cases_failed = 0;
  std::vector<std::string> pairs;                                ///< first-seen order, "" first when present
  std::map<std::string, int> pair_errors;                        ///< pair → cases in which that pair did not run
  std::map<std::string, std::vector<std::string>> metric_order;  ///< pair → metric names, first seen
  std::map<std::string, std::map<std::string, Cell>> cells;      ///< pair → metric → values
  /// Appends value `v` of `metric` of `pair` (a new pair or metric goes last).
  void Add(const std::string& pair, const std::string& metric, double v);
  /// Lists `pair` (a pair without metrics: one that did not run).
  void TouchPair(const std::string& pair);
  /// Failed cases for `pair`: the failed cases plus those in which the pair did not run.
  int FailedFor(const std::string& pair) const;
};

/// The groups of one aggregate, in first-seen order.
struct Aggregate {
  std::vector<std::string> group_keys;
  std::vector<Group> groups;
  /// The group of `key_values`, added last when there is none yet.
  Group& Find(const std::vector<std::string>& key_values);
};

/// Statistics of one cell.
struct Stats {
  int count = 0;
  double mean = 0, std = 0, min = 0, max = 0;
};
/// Mean, sample standard deviation (n − 1; 0 for one value), min, max — summed in case order, so the
/// numbers do not depend on how the cases were scheduled. Equal values give exactly that value and 0.
Stats ComputeStats(const std::vector<double>& values);

/// aggregate.csv's layout: the grouping keys, pair, metric, cases, cases_failed, count, mean, std,
/// min, max; numbers in full precision (%.17g), fields with ',', '"' or a newline quoted.
std::string AggregateCsv(const Aggregate& aggregate);

/// Markdown: headline tables (one column per metric of `case_metrics` for the groups, of
/// `pair_metrics` per group and pair, "mean ± std"; each only when it has rows) and the long table of
/// every metric, under `title` and `intro`.
std::string AggregateMd(const Aggregate& aggregate, const std::string& title, const std::string& intro,
                        const std::vector<std::string>& case_metrics, const std::vector<std::string>& pair_metrics);

/// aggregate.{csv,md} (the deterministic numbers `det`) and aggregate_timing.{csv,md} (the wall
/// clock, `timing`) in `out_dir`; `first` is the sweep's first shard record (its scenario name and
/// axes go into the titles and the introduction), `outcome` the merge's case counts.
void WriteAggregateTables(const Aggregate& det, const Aggregate& timing, const nlohmann::json& first,
                          const SweepOutcome& outcome, const std::string& out_dir);

}  // namespace issmpc::internal

#pragma once
// Internal to the run layer: a sweep's figures (sweep.h: figures/) — the empirical CDF of the MPC
// solve times, a panel per group and a curve per pair, the tracking IAE per group, a point per
// seed, and the estimate's error over time, a panel per group and a curve per pair. The CDF shows
// wall-clock times: the figures are not part of the reproducible aggregate.
#include <map>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "issmpc/plot.h"
#include "sweep_tables.h"

namespace issmpc::internal {

/// What the figures draw besides the groups (the deterministic aggregate's, whose group indices the
/// maps use).
struct SweepFigureData {
  /// Per grouping key: its axis's values (as the cases carry them) and their short labels
  /// (SweepValueLabels).
  std::vector<std::vector<std::string>> group_values, group_labels;
  std::vector<std::string> pairs;  ///< first-seen order: a pair's colour in every figure
  /// Solve times of all steps of all seeds per (group index, pair).
  std::map<std::pair<int, std::string>, std::vector<double>> solve_times;
  /// The IAE per case: pair → (group index, iae).
  std::map<std::string, std::vector<std::pair<int, double>>> iae_points;
  /// The estimate's error max_j |ŷ_j − y_j| over time (docs/paper-notes.md#estimation-metrics) in
  /// the first case of each group (sweep order) that has the pair: (group index, pair) → (t_s, |e|).
  std::map<std::pair<int, std::string>, std::pair<Eigen::VectorXd, Eigen::VectorXd>> estimation_error;
  /// closed_loop.estimation_band of that case, per group index (drawn as the band).
  std::map<int, double> estimation_band;
};

/// Group `group_index`'s values of the grouping keys from `first_key` on, as short labels: "key =
/// label" joined by "; " (a panel's title), or the labels alone joined by ", " (a tick); "all" when none.
std::string GroupLabel(const Aggregate& groups, const SweepFigureData& data, int group_index, std::size_t first_key,
                       bool with_keys);

/// Where each group's IAE goes: its x slot and its panel, and the panels' titles.
struct IaeLayout {
  std::vector<int> slot, panel_of;
  std::vector<std::string> panel_titles;
};
/// The categories along x are the values of the first grouping key; with more grouping keys, one
/// panel per value of the others. Adds the x ticks to *figure.
IaeLayout LayOutIae(const Aggregate& groups, const SweepFigureData& data, Figure* figure);

/// The base scenario's output.figures / output.figure_formats, from the first shard record (records
/// of older versions have none: PNG).
FigureOutput FiguresOf(const nlohmann::json& first);

/// figures/solve_time_cdf.*, figures/iae.* and figures/estimation_error.* in `out_dir`, unless the
/// scenario turned figures off.
/// Returns "" or, when a figure cannot be drawn, a note for the merge's message (" (figures not
/// drawn: <why>)"): a figure is never a failed merge.
std::string DrawSweepFigures(const Aggregate& groups, const SweepFigureData& data, const nlohmann::json& first,
                             const std::string& out_dir);

}  // namespace issmpc::internal

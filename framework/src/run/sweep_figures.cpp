#include "sweep_figures.h"

#include <algorithm>
#include <filesystem>
#include <limits>
#include <set>

#include "issmpc/files.h"

namespace issmpc::internal {
namespace {
namespace fs = std::filesystem;

const char* const kSweepColors[] = {"#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e",
                                    "#8c564b", "#e377c2", "#17becf", "#7f7f7f", "#bcbd22"};

/// The index of `value` among the values of grouping key `k` (their count when it is not one of them).
std::size_t ValueIndex(const SweepFigureData& data, std::size_t k, const std::string& value) {
  const auto& values = data.group_values[k];
  return static_cast<std::size_t>(std::find(values.begin(), values.end(), value) - values.begin());
}

const char* PairColor(const SweepFigureData& data, const std::string& pair) {
  const auto i = static_cast<std::size_t>(std::find(data.pairs.begin(), data.pairs.end(), pair) - data.pairs.begin());
  return kSweepColors[i % (sizeof(kSweepColors) / sizeof(kSweepColors[0]))];
}

/// A series' key entry: its title the first time it is drawn, none after (one key for all panels).
std::string KeyTitleOnce(const std::string& title, std::set<std::string>* titled) {
  return titled->insert(title).second ? title : std::string();
}

/// One x range for all panels (a factor 1.5 of margin on the log axis), so the groups compare by eye.
void ShareLogXRange(Figure* f) {
  f->x_min = std::numeric_limits<double>::infinity();
  f->x_max = 0.0;
  for (const auto& p : f->panels) {
    for (const auto& s : p.series) {
      f->x_min = std::min(f->x_min, s.x.minCoeff() / 1.5);
      f->x_max = std::max(f->x_max, s.x.maxCoeff() * 1.5);
    }
  }
}

/// The empirical CDF of `times` (sorted here; a time below 1 ns is drawn at 1 ns, on the log axis).
PlotSeries CdfSeries(std::vector<double> times, const std::string& title, const char* color) {
  std::sort(times.begin(), times.end());
  const auto n = static_cast<Eigen::Index>(times.size());
  Eigen::VectorXd x(n), y(n);
  for (Eigen::Index k = 0; k < n; ++k) {
    x[k] = std::max(times[static_cast<std::size_t>(k)], 1e-9);
    y[k] = static_cast<double>(k + 1) / static_cast<double>(n);
  }
  return {title, x, y, "steps", color, 1.5};
}

/// figures/solve_time_cdf.png: one panel per group, in it the empirical CDF of each pair's solve times
/// (all steps of all seeds); a pair has the same colour in every panel.
void DrawSolveTimeCdf(const Aggregate& groups, const SweepFigureData& data, const std::string& name,
                      const std::string& out_dir, const FigureOutput& figures) {
  if (data.solve_times.empty()) return;
  Figure f;
  f.title = name + ": MPC solve time per pair (empirical CDF over all steps of all seeds)";
  f.xlabel = "solve time [s]";
  f.log_x = true;
  f.x_margin = true;
  f.y_min = 0.0;
  f.y_max = 1.0;
  std::set<std::string> titled;
  for (std::size_t gi = 0; gi < groups.groups.size(); ++gi) {
    const int g = static_cast<int>(gi);
    const std::string title = groups.group_keys.empty() ? std::string() : GroupLabel(groups, data, g, 0, true);
    PlotPanel panel{"fraction of solves", {}, title};
    for (const auto& pair : data.pairs) {
      const auto it = data.solve_times.find({g, pair});
      if (it == data.solve_times.end() || it->second.empty()) continue;
      panel.series.push_back(CdfSeries(it->second, KeyTitleOnce(pair, &titled), PairColor(data, pair)));
    }
    if (!panel.series.empty()) f.panels.push_back(panel);
  }
  if (f.panels.empty()) return;
  ShareLogXRange(&f);
  f.panel_height_px = f.panels.size() <= 2 ? 420 : 260;
  RenderFigure(f, (fs::path(out_dir) / "figures" / "solve_time_cdf.png").string(), figures);
}

/// The points (one per seed, x already shifted to the pair's place in its category) and the mean
/// marker of one pair's IAE in one panel.
void AddIaeSeries(const std::string& pair, const std::vector<std::pair<double, double>>& pts, const char* color,
                  std::set<std::string>* titled, PlotPanel* panel) {
  Eigen::VectorXd x(static_cast<Eigen::Index>(pts.size())), y(static_cast<Eigen::Index>(pts.size()));
  std::map<double, std::pair<double, int>> mean;
  for (std::size_t k = 0; k < pts.size(); ++k) {
    x[static_cast<Eigen::Index>(k)] = pts[k].first;
    y[static_cast<Eigen::Index>(k)] = pts[k].second;
    mean[pts[k].first].first += pts[k].second;
    ++mean[pts[k].first].second;
  }
  Eigen::VectorXd mx(static_cast<Eigen::Index>(mean.size())), my(static_cast<Eigen::Index>(mean.size()));
  Eigen::Index k = 0;
  for (const auto& [xi, s] : mean) {
    mx[k] = xi;
    my[k++] = s.first / s.second;
  }
  panel->series.push_back({KeyTitleOnce(pair + " (seeds)", titled), x, y, "points", color, 1.5});
  panel->series.push_back({KeyTitleOnce(pair + " mean", titled), mx, my, "markers", color, 1.5});
}

/// figures/iae.png: the tracking IAE, a point per seed and a marker at the mean, the pairs side by side
/// in each category (LayOutIae: e.g. the model classes along x, a panel per data set). Nothing joins
/// the categories: they are not ordered.
void DrawIae(const Aggregate& groups, const SweepFigureData& data, const std::string& name, const std::string& out_dir,
             const FigureOutput& figures) {
  if (data.iae_points.empty()) return;
  Figure f;
  f.title = name + ": tracking IAE (small points: seeds; diamond: mean)";
  f.xlabel = groups.group_keys.empty() ? std::string("all cases") : groups.group_keys[0];
  const IaeLayout l = LayOutIae(groups, data, &f);
  std::set<std::string> titled;
  const double width = 0.4;
  const std::size_t np = data.pairs.size();
  for (std::size_t pn = 0; pn < l.panel_titles.size(); ++pn) {
    PlotPanel panel{"IAE [pH s]", {}, l.panel_titles[pn]};
    for (std::size_t pi = 0; pi < np; ++pi) {
      const auto it = data.iae_points.find(data.pairs[pi]);
      if (it == data.iae_points.end()) continue;
      const double shift = np > 1 ? -width / 2 + width * static_cast<double>(pi) / static_cast<double>(np - 1) : 0.0;
      std::vector<std::pair<double, double>> pts;
      for (const auto& [gi, iae] : it->second) {
        const auto g = static_cast<std::size_t>(gi);
        if (l.panel_of[g] == static_cast<int>(pn)) pts.emplace_back(l.slot[g] + shift, iae);
      }
      if (!pts.empty()) AddIaeSeries(data.pairs[pi], pts, PairColor(data, data.pairs[pi]), &titled, &panel);
    }
    f.panels.push_back(panel);
  }
  f.panel_height_px = f.panels.size() <= 1 ? 520 : 360;
  RenderFigure(f, (fs::path(out_dir) / "figures" / "iae.png").string(), figures);
}

/// Smallest |e| drawn on the log axis of the estimation-error figure (an exact estimate has e = 0).
constexpr double kSmallestError = 1e-6;

/// figures/estimation_error.png: one panel per group, in it each pair's estimate error
/// max_j |ŷ_j − y_j| over time in the group's first case (log axis, errors below 1e-6 drawn at
/// 1e-6) and the group's estimation band, dashed; a pair has the same colour in every panel, and each
/// later pair a thinner line, so that a curve another one covers still shows at its edges.
void DrawEstimationError(const Aggregate& groups, const SweepFigureData& data, const std::string& name,
                         const std::string& out_dir, const FigureOutput& figures) {
  if (data.estimation_error.empty()) return;
  Figure f;
  f.title = name + ": estimate error |y_hat - y| per pair over time (first case of each group; dashed: the band)";
  f.log_y = true;
  f.width_px = 1300;  // the groups' titles name every swept key
  std::set<std::string> titled;
  for (std::size_t gi = 0; gi < groups.groups.size(); ++gi) {
    const int g = static_cast<int>(gi);
    const std::string title = groups.group_keys.empty() ? std::string() : GroupLabel(groups, data, g, 0, true);
    PlotPanel panel{"|y_hat - y|", {}, title};
    Eigen::VectorXd t;
    for (std::size_t pi = 0; pi < data.pairs.size(); ++pi) {
      const std::string& pair = data.pairs[pi];
      const auto it = data.estimation_error.find({g, pair});
      if (it == data.estimation_error.end() || it->second.first.size() == 0) continue;
      t = it->second.first;
      const Eigen::VectorXd e = it->second.second.cwiseMax(kSmallestError);
      const double width = std::max(0.8, 2.6 - 0.5 * static_cast<double>(pi));
      panel.series.push_back({KeyTitleOnce(pair, &titled), t, e, "lines", PairColor(data, pair), width});
    }
    const auto band = data.estimation_band.find(g);
    if (band != data.estimation_band.end() && t.size() > 0) {
      panel.series.push_back({KeyTitleOnce("estimation band", &titled), t,
                              Eigen::VectorXd::Constant(t.size(), band->second), "dashed", "#000000", 1.0});
    }
    if (!panel.series.empty()) f.panels.push_back(panel);
  }
  if (f.panels.empty()) return;
  f.panel_height_px = f.panels.size() <= 2 ? 420 : 240;
  RenderFigure(f, (fs::path(out_dir) / "figures" / "estimation_error.png").string(), figures);
}

}  // namespace

std::string GroupLabel(const Aggregate& groups, const SweepFigureData& data, int group_index, std::size_t first_key,
                       bool with_keys) {
  const auto& kv = groups.groups[static_cast<std::size_t>(group_index)].key_values;
  std::string label;
  for (std::size_t k = first_key; k < kv.size(); ++k) {
    const std::size_t i = ValueIndex(data, k, kv[k]);
    const std::string& text = i < data.group_labels[k].size() ? data.group_labels[k][i] : kv[k];
    if (!label.empty()) label += with_keys ? "; " : ", ";
    label += with_keys ? groups.group_keys[k] + " = " + text : text;
  }
  return label.empty() ? std::string("all") : label;
}

IaeLayout LayOutIae(const Aggregate& groups, const SweepFigureData& data, Figure* f) {
  const bool split = groups.group_keys.size() >= 2;
  IaeLayout l;
  l.slot.resize(groups.groups.size());
  l.panel_of.resize(groups.groups.size());
  for (std::size_t gi = 0; gi < groups.groups.size(); ++gi) {
    const int g = static_cast<int>(gi);
    if (!split) {
      l.slot[gi] = g;
      f->xtics.emplace_back(static_cast<double>(gi), GroupLabel(groups, data, g, 0, false));
      continue;
    }
    l.slot[gi] = static_cast<int>(ValueIndex(data, 0, groups.groups[gi].key_values[0]));
    const std::string title = GroupLabel(groups, data, g, 1, true);
    const auto it = std::find(l.panel_titles.begin(), l.panel_titles.end(), title);
    l.panel_of[gi] = static_cast<int>(it - l.panel_titles.begin());
    if (it == l.panel_titles.end()) l.panel_titles.push_back(title);
  }
  if (split) {
    for (std::size_t i = 0; i < data.group_labels[0].size(); ++i) {
      f->xtics.emplace_back(static_cast<double>(i), data.group_labels[0][i]);
    }
  } else {
    l.panel_titles.emplace_back();
  }
  return l;
}

FigureOutput FiguresOf(const nlohmann::json& first) {
  FigureOutput figures;
  if (first.contains("figures")) {
    figures.enabled = first["figures"].value("enabled", true);
    figures.formats = first["figures"].value("formats", figures.formats);
  }
  return figures;
}

std::string DrawSweepFigures(const Aggregate& groups, const SweepFigureData& data, const nlohmann::json& first,
                             const std::string& out_dir) {
  const FigureOutput figures = FiguresOf(first);
  if (!figures.enabled) return "";
  const std::string name = first["scenario"].get<std::string>();
  try {
    MakeDirectories((fs::path(out_dir) / "figures").string());
    DrawSolveTimeCdf(groups, data, name, out_dir, figures);
    DrawIae(groups, data, name, out_dir, figures);
    DrawEstimationError(groups, data, name, out_dir, figures);
  } catch (const std::exception& e) {
    return " (figures not drawn: " + std::string(e.what()) + ")";
  }
  return "";
}

}  // namespace issmpc::internal

#pragma once
// Figures through gnuplot's cairo terminals: PNG (pngcairo), PDF (pdfcairo) and SVG. Each figure also
// leaves its data (.dat) and script (.gp, which draws any of the three) next to it so a user can
// restyle it.
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

namespace issmpc {

struct PlotSeries {
  std::string title;  ///< the key's entry; empty: none (e.g. the same series repeated in a later panel)
  Eigen::VectorXd x, y;
  /// "lines", "dashed", "dotted", "points" (small dots), "markers" (large diamonds, e.g. a mean drawn
  /// over its points), "linespoints", "steps"
  std::string style = "lines";
  std::string color;  ///< gnuplot colour name or "#rrggbb"; empty: automatic
  double line_width = 1.5;
};
struct PlotPanel {
  PlotPanel() = default;
  explicit PlotPanel(std::string ylabel_text, std::vector<PlotSeries> series_list = {}, std::string title_text = {})
      : ylabel(std::move(ylabel_text)), series(std::move(series_list)), title(std::move(title_text)) {}
  std::string ylabel;
  std::vector<PlotSeries> series;
  std::string title;  ///< drawn above the panel (e.g. the group a panel shows); empty: none
};
struct Figure {
  std::string title;
  std::string xlabel = "time [s]";
  std::vector<PlotPanel> panels;  ///< stacked vertically, shared x axis
  int width_px = 1100;
  int panel_height_px = 330;
  bool log_x = false;  ///< logarithmic x axis (all x values must be > 0)
  bool log_y = false;  ///< logarithmic y axis (all y values must be > 0; gnuplot leaves out the others)
  /// Tick labels at given x positions (e.g. group names of a sweep); empty: numeric ticks.
  std::vector<std::pair<double, std::string>> xtics;
  /// False: x runs over [min, max] of the data exactly (time series). True: gnuplot's rounded range
  /// with a margin, for scattered points (set automatically when xtics are given).
  bool x_margin = false;
  /// Fixed x range for every panel (both finite, x_min < x_max, both > 0 with log_x), e.g. so that
  /// stacked panels of different data compare by eye; NaN: automatic, per panel.
  double x_min = std::numeric_limits<double>::quiet_NaN();
  double x_max = std::numeric_limits<double>::quiet_NaN();
  /// Fixed y range (both finite, y_min < y_max, both > 0 with log_y), e.g. [0, 1] for a CDF; NaN: automatic.
  double y_min = std::numeric_limits<double>::quiet_NaN();
  double y_max = std::numeric_limits<double>::quiet_NaN();
};

/// Which files a figure becomes (scenario keys output.figures and output.figure_formats).
struct FigureOutput {
  bool enabled = true;                         ///< false: nothing is written and gnuplot is not run
  std::vector<std::string> formats = {"png"};  ///< each "png", "pdf" or "svg"; at least one when enabled
  /// Empty when valid, else what is wrong.
  std::string Validate() const;
};

/// Renders `figure` to `<stem>.<format>` for each format of `output` (each written atomically), plus
/// `<stem>.dat` and `<stem>.gp`, where `path` (e.g. "figures/training.png") gives the folder and the
/// stem; with output.enabled false, writes nothing. Throws std::invalid_argument when `output` is not
/// valid, std::runtime_error with gnuplot's message when gnuplot is missing or fails.
void RenderFigure(const Figure& figure, const std::string& path, const FigureOutput& output = {});

/// Draws the figure of an existing script `<stem>.gp` (as RenderFigure leaves it, its .dat beside it)
/// in `format` ("png", "pdf" or "svg") to `<stem>.<format>` in the same folder, atomically. Throws
/// std::invalid_argument for another format, std::runtime_error as RenderFigure does.
void RedrawFigure(const std::string& gp_path, const std::string& format);

}  // namespace issmpc

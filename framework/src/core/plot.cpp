#include "issmpc/plot.h"

#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "issmpc/files.h"

namespace issmpc {
namespace fs = std::filesystem;

namespace {
std::string Quote(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}
std::string StyleOf(const PlotSeries& s) {
  std::ostringstream ss;
  if (s.style == "points") {
    ss << "with points pt 7 ps 0.4";
  } else if (s.style == "linespoints") {
    ss << "with linespoints pt 7 ps 0.8 lw " << s.line_width;
  } else if (s.style == "steps") {
    ss << "with steps lw " << s.line_width;
  } else {
    ss << "with lines lw " << s.line_width;
    if (s.style == "dashed") ss << " dt 2";
    if (s.style == "dotted") ss << " dt 3";
  }
  if (!s.color.empty()) ss << " lc rgb " << Quote(s.color);
  return ss.str();
}
}  // namespace

void RenderFigure(const Figure& figure, const std::string& png_path) {
  const fs::path png(png_path);
  const fs::path stem = png.parent_path() / png.stem();
  const std::string dat_path = stem.string() + ".dat";
  const std::string gp_path = stem.string() + ".gp";

  // Data: one gnuplot index block per series.
  std::ostringstream dat;
  dat.precision(10);
  int block = 0;
  for (const auto& p : figure.panels) {
    for (const auto& s : p.series) {
      dat << "# " << s.title << "\n";
      for (Eigen::Index i = 0; i < s.x.size() && i < s.y.size(); ++i) dat << s.x[i] << ' ' << s.y[i] << '\n';
      dat << "\n\n";
      ++block;
    }
  }
  WriteFileAtomic(dat_path, dat.str());

  const int panels = static_cast<int>(figure.panels.size());
  const std::string tmp_png = TempPathFor(png_path);
  std::ostringstream gp;
  gp << "set terminal pngcairo size " << figure.width_px << "," << figure.panel_height_px * std::max(1, panels)
     << " noenhanced font 'DejaVu Sans,10'\n";
  // The script writes the final PNG when a user re-runs it; the renderer redirects it to a temporary
  // file (renamed into place afterwards) through the `outfile` variable.
  gp << "# Re-run from this folder: gnuplot " << fs::path(gp_path).filename().string() << "\n";
  gp << "if (!exists(\"outfile\")) outfile = " << Quote(png.filename().string()) << "\n";
  gp << "set output outfile\n";
  // Fixed margins keep the stacked panels' x axes aligned whatever the key widths.
  gp << "set grid\nset key outside right top\nset datafile separator whitespace\n";
  gp << "set lmargin at screen 0.08\nset rmargin at screen 0.76\n";
  // x: exactly the data's range; y: 5 % headroom, so a line on a bound (e.g. an input limit) stays visible.
  if (figure.x_margin || !figure.xtics.empty()) {
    gp << "set offsets graph 0.05, graph 0.05, graph 0.05, graph 0.05\n";
  } else {
    gp << "set autoscale xfix\nset offsets 0, 0, graph 0.05, graph 0.05\n";
  }
  if (figure.log_x) gp << "set logscale x\nset format x \"%g\"\n";
  if (std::isfinite(figure.y_min) && std::isfinite(figure.y_max) && figure.y_min < figure.y_max) {
    gp << "set yrange [" << figure.y_min << ":" << figure.y_max << "]\n";
  }
  if (!figure.xtics.empty()) {
    gp << "set xtics rotate by -30 (";
    for (std::size_t i = 0; i < figure.xtics.size(); ++i) {
      gp << (i ? ", " : "") << Quote(figure.xtics[i].second) << " " << figure.xtics[i].first;
    }
    gp << ")\n";
  }
  gp << "set multiplot layout " << std::max(1, panels) << ",1 title " << Quote(figure.title) << "\n";
  block = 0;
  for (int pi = 0; pi < panels; ++pi) {
    const auto& p = figure.panels[pi];
    gp << "set ylabel " << Quote(p.ylabel) << "\n";
    gp << (pi + 1 == panels ? "set xlabel " + Quote(figure.xlabel) : std::string("unset xlabel")) << "\n";
    gp << "plot ";
    for (std::size_t si = 0; si < p.series.size(); ++si) {
      if (si) gp << ", ";
      gp << Quote(fs::path(dat_path).filename().string()) << " index " << block++ << " using 1:2 " << StyleOf(p.series[si]) << " title "
         << Quote(p.series[si].title);
    }
    if (p.series.empty()) gp << "NaN notitle";
    gp << "\n";
  }
  gp << "unset multiplot\nunset output\n";
  WriteFileAtomic(gp_path, gp.str());

    const std::string dir = png.parent_path().empty() ? std::string(".") : png.parent_path().string();
  const std::string cmd = "cd " + Quote(dir) + " && gnuplot -e " +
                          Quote("outfile='" + fs::path(tmp_png).filename().string() + "'") + " " +
                          Quote(fs::path(gp_path).filename().string()) + " 2>&1";
  FILE* pipe = ::popen(cmd.c_str(), "r");
  if (!pipe) throw std::runtime_error("cannot run gnuplot for " + png_path);
  std::string output;
  char buf[512];
  while (std::fgets(buf, sizeof(buf), pipe)) output += buf;
  const int status = ::pclose(pipe);
  if (status != 0 || !fs::exists(tmp_png)) {
    std::remove(tmp_png.c_str());
    const bool missing = WIFEXITED(status) && WEXITSTATUS(status) == 127;
    throw std::runtime_error(missing ? "gnuplot is not installed (apt-get install gnuplot-nox); cannot draw " + png_path
                                     : "gnuplot failed drawing " + png_path + ": " + output);
  }
  CommitTempFile(tmp_png, png_path);
}

}  // namespace issmpc

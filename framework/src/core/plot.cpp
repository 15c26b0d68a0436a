#include "issmpc/plot.h"

#include <sys/wait.h>

#include <algorithm>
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
  } else if (s.style == "markers") {
    ss << "with points pt 13 ps 1.6";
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

/// The terminal line of one format. PDF: the PNG's size at 128 pixels per inch (1100 px: 8.6 in), at
/// which the 10 pt text, the lines and the margins look as in the PNG (compared by eye, the PDF
/// rendered with pdftoppm at 1100 px next to the PNG).
std::string Terminal(const std::string& format, int width_px, int height_px) {
  std::ostringstream t;
  t << std::fixed;
  t.precision(2);
  if (format == "pdf") {
    t << "set terminal pdfcairo size " << width_px / 128.0 << "in," << height_px / 128.0 << "in";
  } else if (format == "svg") {
    t << "set terminal svg size " << width_px << "," << height_px << " background rgb 'white'";
  } else {
    t << "set terminal pngcairo size " << width_px << "," << height_px;
  }
  t << " noenhanced font 'DejaVu Sans,10'";
  return t.str();
}

/// The data: one gnuplot index block per series.
std::string DataText(const Figure& figure) {
  std::ostringstream dat;
  dat.precision(10);
  for (const auto& p : figure.panels) {
    for (const auto& s : p.series) {
      dat << "# " << s.title << "\n";
      for (Eigen::Index i = 0; i < s.x.size() && i < s.y.size(); ++i) dat << s.x[i] << ' ' << s.y[i] << '\n';
      dat << "\n\n";
    }
  }
  return dat.str();
}

/// The head of the script: terminal by `fmt`, output file by `outfile` (both settable with -e).
void WriteScriptHead(const Figure& figure, const std::string& stem, const std::string& script, std::ostream& gp) {
  const int height = figure.panel_height_px * std::max(1, static_cast<int>(figure.panels.size()));
  // The script writes <stem>.png when a user re-runs it; the renderer sets `fmt` and redirects the
  // output to a temporary file (renamed into place afterwards) through `outfile`.
  gp << "# Re-run from this folder: gnuplot " << script << "   (PNG; gnuplot -e \"fmt='pdf'\" " << script
     << " for PDF, fmt='svg' for SVG)\n";
  gp << "if (!exists(\"fmt\")) fmt = \"png\"\n";
  gp << "if (!exists(\"outfile\")) outfile = " << Quote(stem + ".") << " . fmt\n";
  // Nested: gnuplot 5.4 does not take `} else if (...) {`.
  gp << "if (fmt eq \"pdf\") {\n  " << Terminal("pdf", figure.width_px, height) << "\n} else {\n"
     << "  if (fmt eq \"svg\") {\n    " << Terminal("svg", figure.width_px, height) << "\n  } else {\n    "
     << Terminal("png", figure.width_px, height) << "\n  }\n}\n";
  gp << "set output outfile\n";
}

/// The gnuplot script drawing `figure` from the data file `dat_name` (in the same folder).
std::string ScriptText(const Figure& figure, const std::string& stem, const std::string& script,
                       const std::string& dat_name) {
  std::ostringstream gp;
  WriteScriptHead(figure, stem, script, gp);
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
  if (figure.log_y) gp << "set logscale y\nset format y \"%g\"\n";
  const bool x_positive = !figure.log_x || figure.x_min > 0.0;
  if (std::isfinite(figure.x_min) && std::isfinite(figure.x_max) && figure.x_min < figure.x_max && x_positive) {
    gp << "set xrange [" << figure.x_min << ":" << figure.x_max << "]\n";
  }
  const bool y_positive = !figure.log_y || figure.y_min > 0.0;
  if (std::isfinite(figure.y_min) && std::isfinite(figure.y_max) && figure.y_min < figure.y_max && y_positive) {
    gp << "set yrange [" << figure.y_min << ":" << figure.y_max << "]\n";
  }
  if (!figure.xtics.empty()) {
    gp << "set xtics rotate by -30 (";
    for (std::size_t i = 0; i < figure.xtics.size(); ++i) {
      gp << (i ? ", " : "") << Quote(figure.xtics[i].second) << " " << figure.xtics[i].first;
    }
    gp << ")\n";
  }
  const int panels = static_cast<int>(figure.panels.size());
  gp << "set multiplot layout " << std::max(1, panels) << ",1 title " << Quote(figure.title) << "\n";
  int block = 0;
  for (int pi = 0; pi < panels; ++pi) {
    const auto& p = figure.panels[pi];
    gp << "set ylabel " << Quote(p.ylabel) << "\n";
    gp << (p.title.empty() ? std::string("unset title") : "set title " + Quote(p.title)) << "\n";
    gp << (pi + 1 == panels ? "set xlabel " + Quote(figure.xlabel) : std::string("unset xlabel")) << "\n";
    gp << "plot ";
    for (std::size_t si = 0; si < p.series.size(); ++si) {
      if (si) gp << ", ";
      gp << Quote(dat_name) << " index " << block++ << " using 1:2 " << StyleOf(p.series[si]) << " title "
         << Quote(p.series[si].title);
    }
    if (p.series.empty()) gp << "NaN notitle";
    gp << "\n";
  }
  gp << "unset multiplot\nunset output\n";
  return gp.str();
}

/// Runs the script `gp_path` for `format` into `out_path` (through a temporary file in its folder).
void RunGnuplot(const std::string& gp_path, const std::string& format, const std::string& out_path) {
  const fs::path out(out_path);
  const std::string tmp = TempPathFor(out_path);
  const std::string dir = out.parent_path().empty() ? std::string(".") : out.parent_path().string();
  const std::string vars = "fmt='" + format + "'; outfile='" + fs::path(tmp).filename().string() + "'";
  const std::string cmd = "cd " + Quote(dir) + " && gnuplot -e " + Quote(vars) + " " +
                          Quote(fs::path(gp_path).filename().string()) + " 2>&1";
  FILE* pipe = ::popen(cmd.c_str(), "r");
  if (!pipe) throw std::runtime_error("cannot run gnuplot for " + out_path);
  std::string output;
  char buf[512];
  while (std::fgets(buf, sizeof(buf), pipe)) output += buf;
  const int status = ::pclose(pipe);
  if (status != 0 || !fs::exists(tmp)) {
    std::remove(tmp.c_str());
    const bool missing = WIFEXITED(status) && WEXITSTATUS(status) == 127;
    throw std::runtime_error(missing ? "gnuplot is not installed (apt-get install gnuplot-nox); cannot draw " + out_path
                                     : "gnuplot failed drawing " + out_path + ": " + output);
  }
  CommitTempFile(tmp, out_path);
}
}  // namespace

std::string FigureOutput::Validate() const {
  if (!enabled) return "";
  if (formats.empty()) return "figure formats: at least one of png, pdf, svg";
  for (const auto& f : formats) {
    if (f != "png" && f != "pdf" && f != "svg") return "figure format '" + f + "' is not one of png, pdf, svg";
  }
  return "";
}

void RenderFigure(const Figure& figure, const std::string& path, const FigureOutput& output) {
  const std::string err = output.Validate();
  if (!err.empty()) throw std::invalid_argument("RenderFigure: " + err);
  if (!output.enabled) return;
  const fs::path p(path);
  const std::string stem = p.stem().string();
  const fs::path base = p.parent_path() / stem;
  const std::string dat_path = base.string() + ".dat";
  const std::string gp_path = base.string() + ".gp";
  WriteFileAtomic(dat_path, DataText(figure));
  WriteFileAtomic(
      gp_path, ScriptText(figure, stem, fs::path(gp_path).filename().string(), fs::path(dat_path).filename().string()));
  std::vector<std::string> done;
  for (const auto& format : output.formats) {
    if (std::find(done.begin(), done.end(), format) != done.end()) continue;  // a format given twice
    RunGnuplot(gp_path, format, base.string() + "." + format);
    done.push_back(format);
  }
}

void RedrawFigure(const std::string& gp_path, const std::string& format) {
  if (format != "png" && format != "pdf" && format != "svg")
    throw std::invalid_argument("RedrawFigure: figure format '" + format + "' is not one of png, pdf, svg");
  const fs::path gp(gp_path);
  RunGnuplot(gp_path, format, (gp.parent_path() / gp.stem()).string() + "." + format);
}

}  // namespace issmpc

// report.html of a run or a sweep folder (report.h): the page's frame (style, the sorting script),
// its tables and its figures. Every number of a table cell carries its full-precision value in
// data-value, which the sorting script orders by (and a test compares with summary.json).
#include "issmpc/report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "issmpc/error.h"
#include "issmpc/files.h"
#include "issmpc/plot.h"
#include "issmpc/text.h"
#include "report_html.h"

namespace issmpc {
namespace {
namespace fs = std::filesystem;
using internal::Cell;
using internal::HtmlTable;
using nlohmann::json;

json ReadJson(const fs::path& path) {
  try {
    return json::parse(ReadFile(path.string()));
  } catch (const json::exception& e) {
    throw InputError(path.string() + ": not a JSON file of issmpc (" + e.what() + ")");
  }
}

/// A value of a summary as a cell: numbers with their full value, booleans, strings, null as "–".
Cell CellOf(const json& v) {
  if (v.is_number()) return Cell::Number(v.get<double>());
  if (v.is_boolean()) return Cell::Text(v.get<bool>() ? "yes" : "no");
  if (v.is_string()) return Cell::Text(v.get<std::string>());
  if (v.is_null()) return Cell::Text("–");
  return Cell::Text(v.dump());
}

/// j[key] as a cell: "–" when j has no such key (a summary written before it existed), `null_text`
/// when it is null (a time that never came: "never").
Cell OptionalCell(const json& j, const char* key, const char* null_text = "–") {
  if (!j.contains(key)) return Cell::Text("–");
  return j[key].is_null() ? Cell::Text(null_text) : CellOf(j[key]);
}

/// The value at `path` ("a.b.c") of `j`, or null.
json At(const json& j, const std::string& path) {
  const json* cur = &j;
  std::stringstream in(path);
  for (std::string part; std::getline(in, part, '.');) {
    if (!cur->is_object() || !cur->contains(part)) return nullptr;
    cur = &(*cur)[part];
  }
  return *cur;
}

/// "Identification": FIT per split and output, the certificate's verdicts and residuals.
std::string ModelSection(const json& s) {
  if (!s.contains("identification")) return "";
  const json& id = s["identification"];
  std::string html = "<section id=\"model\"><h2>Model</h2>";
  HtmlTable fit({"split", "FIT [%]"});
  if (id.contains("fit_percent_per_output")) {
    fit.header = {"split"};
    for (const auto& [name, v] : id["fit_percent_per_output"]["test"].items())
      fit.header.push_back("FIT " + name + " [%]");
    fit.header.emplace_back("FIT, mean [%]");
  }
  for (const char* split : {"train", "validation", "test"}) {
    std::vector<Cell> row = {Cell::Text(split)};
    if (id.contains("fit_percent_per_output")) {
      for (const auto& [name, v] : id["fit_percent_per_output"][split].items()) row.push_back(CellOf(v));
    }
    row.push_back(CellOf(At(id, std::string("fit_percent.") + split)));
    fit.rows.push_back(row);
  }
  html += "<h3>FIT (free run after the washout)</h3>" + fit.Html("fit");
  HtmlTable cert({"certificate", "value"});
  for (const auto& [name, v] : s["certificate"].items()) cert.rows.push_back({Cell::Text(name), CellOf(v)});
  html += "<h3>Certificate (residuals &lt; 0: the condition holds)</h3>" + cert.Html("certificate");
  if (s.contains("training") && s["training"].is_object()) {
    HtmlTable tr({"training", "value"});
    for (const auto& [name, v] : s["training"].items()) {
      if (!v.is_structured()) tr.rows.push_back({Cell::Text(name), CellOf(v)});
    }
    html += "<h3>Training</h3>" + tr.Html("training");
  }
  return html + "</section>";
}

/// "Mismatch": ρ_w and the scenario approach's settings.
std::string MismatchSection(const json& s) {
  if (!s.contains("rho_w")) return "";
  HtmlTable t({"rho_w", "value"});
  for (const auto& [name, v] : s["rho_w"].items()) {
    if (v.is_array()) {
      for (std::size_t j = 0; j < v.size(); ++j)
        t.rows.push_back({Cell::Text(name + "[" + std::to_string(j) + "]"), CellOf(v[j])});
    } else {
      t.rows.push_back({Cell::Text(name), CellOf(v)});
    }
  }
  return "<section id=\"mismatch\"><h2>Model–plant mismatch ρ<sub>w</sub></h2>" + t.Html("rho_w") + "</section>";
}

/// "Closed loop": the side-by-side pair table (sortable), per output where there are several.
std::string ClosedLoopSection(const json& s) {
  if (!s.contains("closed_loop")) return "";
  const json& cl = s["closed_loop"];
  const json timing = At(s, "timing.closed_loop");
  HtmlTable t({"pair", "IAE", "RMSE", "max |offset|", "estimation RMSE", "estimation RMSE (whole run)",
               "estimation RMSE (converged)", "time to estimation band [s]", "median solve [ms]", "p95 solve [ms]",
               "median observer update [µs]", "median iterations", "failures", "fallbacks", "complete"});
  t.sortable = true;
  for (const json& p : cl["pairs"]) {
    const std::string label = p["pair"].get<std::string>();
    if (p.contains("error")) {
      t.rows.push_back({Cell::Text(label), Cell::Text("error: " + p["error"].get<std::string>())});
      continue;
    }
    auto scaled = [&](const char* key, double factor) {
      const json v = At(timing, label + std::string(".") + key);
      return v.is_number() ? Cell::Number(factor * v.get<double>()) : Cell::Text("–");
    };
    t.rows.push_back(
        {Cell::Text(label), CellOf(p["iae"]), CellOf(p["rmse"]), CellOf(p["max_abs_offset"]),
         CellOf(p["estimation_rmse"]), OptionalCell(p, "estimation_rmse_whole_run"),
         OptionalCell(p, "estimation_rmse_converged"), OptionalCell(p, "estimation_time_to_band_s", "never"),
         scaled("solve_time_median_s", 1e3), scaled("solve_time_p95_s", 1e3), scaled("observer_time_median_s", 1e6),
         CellOf(p["iterations_median"]), CellOf(p["failures"]), CellOf(p["fallbacks"]), CellOf(p["complete"])});
  }
  std::string html =
      "<section id=\"closed-loop\"><h2>Closed loop</h2><p>Tracking error on the noise-free plant "
      "output (summed over the outputs); click a column to sort.</p>" +
      t.Html("pairs");
  if (!cl["pairs"].empty() && cl["pairs"][0].contains("per_output") && cl["pairs"][0]["per_output"].size() > 1) {
    HtmlTable po({"pair", "output", "IAE", "RMSE", "max |offset|", "estimation RMSE", "estimation RMSE (whole run)",
                  "estimation RMSE (converged)", "time to estimation band [s]"});
    po.sortable = true;
    for (const json& p : cl["pairs"]) {
      if (!p.contains("per_output")) continue;
      for (const auto& [y, m] : p["per_output"].items()) {
        po.rows.push_back({Cell::Text(p["pair"].get<std::string>()), Cell::Text(y), CellOf(m["iae"]), CellOf(m["rmse"]),
                           CellOf(m["max_abs_offset"]), CellOf(m["estimation_rmse"]),
                           OptionalCell(m, "estimation_rmse_whole_run"), OptionalCell(m, "estimation_rmse_converged"),
                           OptionalCell(m, "estimation_time_to_band_s", "never")});
      }
    }
    html += "<h3>Per output</h3>" + po.Html("per-output");
  }
  return html + "</section>";
}

/// "Plugins": every plugin the run made objects of, with the framework version it was built for.
std::string PluginsSection(const json& plugins) {
  HtmlTable t({"category", "plugin", "framework version", "module"});
  for (const auto& [category, list] : plugins.items()) {
    for (const auto& [name, info] : list.items()) {
      t.rows.push_back({Cell::Text(category), Cell::Text(name), CellOf(info.value("framework_version", json())),
                        Cell::Text(fs::path(info.value("module", std::string())).filename().string())});
    }
  }
  return "<section id=\"plugins\"><h2>Plugins</h2>" + t.Html("plugins") + "</section>";
}

/// The figures of `dir`/figures, each drawn from its script as SVG when that is missing.
std::string FiguresSection(const fs::path& dir, std::string* notes) {
  const fs::path figures = dir / "figures";
  if (!fs::is_directory(figures))
    return "<section id=\"figures\"><h2>Figures</h2><p>None (output.figures: false).</p></section>";
  std::vector<fs::path> scripts;
  for (const auto& e : fs::directory_iterator(figures))
    if (e.path().extension() == ".gp") scripts.push_back(e.path());
  std::sort(scripts.begin(), scripts.end());
  std::string html = "<section id=\"figures\"><h2>Figures</h2>";
  int index = 0;
  for (const fs::path& gp : scripts) {
    const fs::path svg = fs::path(gp).replace_extension(".svg");
    try {
      if (!fs::exists(svg)) RedrawFigure(gp.string(), "svg");
      html += internal::FigureHtml(gp.stem().string(), ReadFile(svg.string()), index++);
    } catch (const std::exception& e) {
      *notes += (notes->empty() ? "" : "; ") + gp.filename().string() + ": " + e.what();
    }
  }
  return html + "</section>";
}

std::string ScenarioSection(const fs::path& yaml) {
  if (!fs::exists(yaml)) return "";
  return "<section id=\"scenario\"><h2>Scenario as run</h2><pre>" + internal::Escape(ReadFile(yaml.string())) +
         "</pre></section>";
}

ReportResult RunReport(const fs::path& dir) {
  const json s = ReadJson(dir / "summary.json");
  ReportResult r;
  const std::string title = s.value("scenario", std::string("run")) + " — " + s.value("run_id", std::string());
  HtmlTable facts({"", ""});
  for (const char* key : {"description", "run_id", "seed", "issmpc_version", "stages", "fit_test_percent"})
    if (s.contains(key))
      facts.rows.push_back(
          {Cell::Text(key), CellOf(s[key].is_array() ? json(Join(s[key].get<std::vector<std::string>>())) : s[key])});
  if (At(s, "timing.total_s").is_number())
    facts.rows.push_back({Cell::Text("wall time [s]"), CellOf(At(s, "timing.total_s"))});
  std::string body = "<section id=\"run\"><h2>Run</h2>" + facts.Html("run") + "</section>";
  body += ClosedLoopSection(s) + ModelSection(s) + MismatchSection(s) + FiguresSection(dir, &r.notes) +
          ScenarioSection(dir / "scenario.yaml") + PluginsSection(s.value("plugins", json::object()));
  r.path = (dir / "report.html").string();
  WriteFileAtomic(r.path, internal::PageHtml(title, body));
  return r;
}

/// A CSV file's header and rows (aggregate.csv, aggregate_timing.csv: plain fields, no quoting).
struct CsvText {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
};
CsvText ReadCsvText(const fs::path& path) {
  CsvText csv;
  if (!fs::exists(path)) return csv;
  std::istringstream in(ReadFile(path.string()));
  auto fields = [](const std::string& l) {
    std::vector<std::string> out;
    std::stringstream ls(l);
    for (std::string f; std::getline(ls, f, ',');) out.push_back(f);
    if (!l.empty() && l.back() == ',') out.emplace_back();
    return out;
  };
  std::string line;
  if (std::getline(in, line)) csv.header = fields(line);
  while (std::getline(in, line)) csv.rows.push_back(fields(line));
  return csv;
}

Cell FieldCell(const std::string& f) {
  char* end = nullptr;
  const double v = std::strtod(f.c_str(), &end);
  return !f.empty() && *end == '\0' ? Cell::Number(v) : Cell::Text(f);
}

/// The whole CSV as a sortable table.
std::string CsvTable(const CsvText& csv, const std::string& id) {
  HtmlTable t(csv.header);
  t.sortable = true;
  t.rows.reserve(csv.rows.size());
  for (const auto& row : csv.rows) {
    std::vector<Cell> cells;
    cells.reserve(row.size());
    for (const std::string& f : row) cells.push_back(FieldCell(f));
    t.rows.push_back(cells);
  }
  return t.Html(id);
}

/// The pairs at a glance: one row per group and pair with the mean of each of `metrics` over the
/// group's cases (the columns before `pair` are the group's keys).
std::string PairPivot(const CsvText& det, const CsvText& timing, const std::string& id) {
  const auto col = [](const CsvText& c, const std::string& name) {
    return static_cast<std::size_t>(std::find(c.header.begin(), c.header.end(), name) - c.header.begin());
  };
  const std::size_t pair = col(det, "pair"), metric = col(det, "metric"), mean = col(det, "mean");
  if (pair >= det.header.size() || metric >= det.header.size() || mean >= det.header.size()) return "";
  const std::vector<std::string> metrics = {"iae",
                                            "rmse",
                                            "max_abs_offset",
                                            "failures",
                                            "fallbacks",
                                            "iterations_median",
                                            "estimation_rmse_whole_run",
                                            "estimation_time_to_band_s",
                                            "timing.closed_loop.solve_time_median_s"};
  std::vector<std::string> keys;  // group keys + pair, in first appearance
  std::map<std::string, std::map<std::string, std::string>> value;
  for (const CsvText* c : {&det, &timing}) {
    for (const auto& row : c->rows) {
      if (row.size() <= mean || row[pair].empty()) continue;
      std::string key;
      for (std::size_t i = 0; i <= pair; ++i) key += row[i] + "\x1f";
      if (!value.count(key)) keys.push_back(key);
      value[key][row[metric]] = row[mean];
    }
  }
  HtmlTable t(std::vector<std::string>(det.header.begin(), det.header.begin() + static_cast<long>(pair) + 1));
  for (const std::string& m : metrics) t.header.push_back(m == metrics.back() ? "median solve [ms]" : m);
  t.sortable = true;
  for (const std::string& key : keys) {
    std::vector<Cell> row;
    std::stringstream ks(key);
    for (std::string f; std::getline(ks, f, '\x1f');) row.push_back(FieldCell(f));
    for (const std::string& m : metrics) {
      const auto it = value[key].find(m);
      Cell c = it == value[key].end() ? Cell::Text("–") : FieldCell(it->second);
      if (c.is_number && m == metrics.back()) c = Cell::Number(1e3 * c.value);
      row.push_back(c);
    }
    t.rows.push_back(row);
  }
  return t.Html(id);
}

ReportResult SweepReport(const fs::path& dir) {
  const json sj = ReadJson(dir / "sweep.json");
  ReportResult r;
  HtmlTable cases({"case", "status", "overrides", "report"});
  cases.sortable = true;
  for (const json& c : sj["cases"]) {
    const fs::path case_dir = dir / c.value("dir", std::string());
    std::string link = "–";
    if (c.value("status", std::string()) == "succeeded" && fs::exists(case_dir / "summary.json")) {
      try {
        if (!fs::exists(case_dir / "report.html")) RunReport(case_dir);
        link = c.value("dir", std::string()) + "/report.html";
      } catch (const std::exception& e) {
        r.notes += (r.notes.empty() ? "" : "; ") + c.value("id", std::string()) + ": " + e.what();
      }
    }
    std::string overrides;
    for (const json& o : c["overrides"])
      overrides +=
          (overrides.empty() ? "" : ", ") + o["key"].get<std::string>() + " = " + o["value"].get<std::string>();
    cases.rows.push_back({Cell::Text(c.value("id", std::string())), Cell::Text(c.value("status", std::string())),
                          Cell::Text(overrides), link == "–" ? Cell::Text(link) : Cell::Link("report", link)});
  }
  const std::string name =
      sj.contains("scenario") && sj["scenario"].is_string() ? sj["scenario"].get<std::string>() : std::string("sweep");
  std::string body = "<section id=\"sweep\"><h2>Sweep</h2><p>" + std::to_string(sj.value("cases_total", 0)) +
                     " cases: " + std::to_string(sj.value("cases_run", 0)) + " run, " +
                     std::to_string(sj.value("cases_failed", 0)) + " failed, " +
                     std::to_string(sj.value("cases_missing", 0)) + " missing.</p></section>";
  const CsvText det = ReadCsvText(dir / "aggregate.csv"), timing = ReadCsvText(dir / "aggregate_timing.csv");
  body += "<section id=\"pairs\"><h2>Closed loop per group and pair (mean over the group's cases)</h2>" +
          PairPivot(det, timing, "pairs") + "</section>";
  body +=
      "<section id=\"aggregate\"><h2>Aggregate (mean, std, min, max over the cases of each group)</h2>"
      "<details><summary>" +
      std::to_string(det.rows.size()) + " rows</summary><div class=\"wide\">" + CsvTable(det, "aggregate") +
      "</div></details></section>";
  body += "<section id=\"aggregate-timing\"><h2>Wall-clock timing (not reproducible)</h2><details><summary>" +
          std::to_string(timing.rows.size()) + " rows</summary><div class=\"wide\">" +
          CsvTable(timing, "aggregate-timing") + "</div></details></section>";
  body += FiguresSection(dir, &r.notes);
  body += "<section id=\"cases\"><h2>Cases</h2>" + cases.Html("cases") + "</section>";
  body += ScenarioSection(dir / "sweep.yaml");
  r.path = (dir / "report.html").string();
  WriteFileAtomic(r.path, internal::PageHtml(name + " — sweep " + dir.filename().string(), body));
  return r;
}

}  // namespace

ReportResult WriteReport(const std::string& folder) {
  const fs::path dir(folder);
  if (!fs::is_directory(dir)) throw InputError(folder + ": not a folder (give a run or a sweep folder)");
  if (fs::exists(dir / "sweep.json")) return SweepReport(dir);
  if (fs::exists(dir / "summary.json")) return RunReport(dir);
  const std::string why = fs::exists(dir / "failure.json") ? "a failed run (failure.json), which has no summary"
                          : fs::exists(dir / "RUNNING")    ? "a run that is still running (RUNNING)"
                          : fs::exists(dir / "shards")
                              ? "a sweep that is not merged yet (issmpc merge it first)"
                              : "neither a run folder (summary.json) nor a sweep folder (sweep.json)";
  throw InputError(folder + ": " + why + "; a report is written for a complete run or a merged sweep");
}

}  // namespace issmpc

#include "sweep_tables.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "issmpc/files.h"

namespace issmpc::internal {
namespace {

std::string Exact(double v) {
  char buf[40];
  std::snprintf(buf, sizeof(buf), "%.17g", v);
  return buf;
}
std::string Short(double v) {
  char buf[40];
  std::snprintf(buf, sizeof(buf), "%.4g", v);
  return buf;
}
std::string CsvField(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) out += (c == '"') ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}
std::string MdCell(const std::string& s) {
  std::string out;
  for (char c : s) out += (c == '|') ? std::string("\\|") : std::string(1, c);
  return out;
}

/// The header of a headline table: grouping keys, the pair when `with_pair`, cases, failed, metrics.
void MdHeader(const Aggregate& a, bool with_pair, const std::vector<std::string>& metrics, std::ostringstream& out) {
  out << "|";
  for (const auto& k : a.group_keys) out << " " << MdCell(k) << " |";
  if (with_pair) out << " pair |";
  out << " cases | failed |";
  for (const auto& m : metrics) out << " " << MdCell(m) << " |";
  out << "\n|";
  const std::size_t n = a.group_keys.size() + (with_pair ? 1 : 0) + 2 + metrics.size();
  for (std::size_t i = 0; i < n; ++i) out << "---|";
  out << "\n";
}

/// A headline cell: "mean ± std", with the count when some cases lack the metric; "–" when all do.
std::string MdStatsCell(const Group& g, const std::string& pair, const std::string& metric) {
  const auto p = g.cells.find(pair);
  if (p == g.cells.end()) return "–";
  const auto m = p->second.find(metric);
  if (m == p->second.end()) return "–";
  const Stats s = ComputeStats(m->second.values);
  return Short(s.mean) + " ± " + Short(s.std) + (s.count != g.cases ? " (n = " + std::to_string(s.count) + ")" : "");
}

/// The headline tables: the model's metrics per group, the closed loop's per group and pair.
void MdHeadlines(const Aggregate& a, const std::vector<std::string>& case_metrics,
                 const std::vector<std::string>& pair_metrics, std::ostringstream& out) {
  bool any_case = false, any_pair = false;
  for (const auto& g : a.groups) {
    for (const auto& p : g.pairs) (p.empty() ? any_case : any_pair) = true;
  }
  if (!case_metrics.empty() && any_case) {
    out << "## Model (per group; mean ± std over the seeds)\n\n";
    MdHeader(a, false, case_metrics, out);
    for (const auto& g : a.groups) {
      out << "|";
      for (const auto& v : g.key_values) out << " " << MdCell(v) << " |";
      out << " " << g.cases << " | " << g.cases_failed << " |";
      for (const auto& m : case_metrics) out << " " << MdStatsCell(g, "", m) << " |";
      out << "\n";
    }
    out << "\n";
  }
  if (!pair_metrics.empty() && any_pair) {
    out << "## Closed loop (per group and pair; mean ± std over the seeds)\n\n";
    MdHeader(a, true, pair_metrics, out);
    for (const auto& g : a.groups) {
      for (const auto& pair : g.pairs) {
        if (pair.empty()) continue;
        out << "|";
        for (const auto& v : g.key_values) out << " " << MdCell(v) << " |";
        out << " " << MdCell(pair) << " | " << g.cases << " | " << g.FailedFor(pair) << " |";
        for (const auto& m : pair_metrics) out << " " << MdStatsCell(g, pair, m) << " |";
        out << "\n";
      }
    }
    out << "\n";
  }
}

/// The long table: every metric of every group and pair with all its statistics.
void MdAllMetrics(const Aggregate& a, std::ostringstream& out) {
  out << "## All metrics\n\n|";
  for (const auto& k : a.group_keys) out << " " << MdCell(k) << " |";
  out << " pair | metric | cases | failed | count | mean | std | min | max |\n|";
  for (std::size_t i = 0; i < a.group_keys.size() + 9; ++i) out << "---|";
  out << "\n";
  for (const auto& g : a.groups) {
    for (const auto& pair : g.pairs) {
      const auto order = g.metric_order.find(pair);
      if (order == g.metric_order.end()) continue;
      for (const auto& metric : order->second) {
        const Stats s = ComputeStats(g.cells.at(pair).at(metric).values);
        out << "|";
        for (const auto& v : g.key_values) out << " " << MdCell(v) << " |";
        out << " " << (pair.empty() ? "–" : MdCell(pair)) << " | " << MdCell(metric) << " | " << g.cases << " | "
            << g.FailedFor(pair) << " | " << s.count << " | " << Short(s.mean) << " | " << Short(s.std) << " | "
            << Short(s.min) << " | " << Short(s.max) << " |\n";
      }
    }
  }
}

}  // namespace

void Group::Add(const std::string& pair, const std::string& metric, double v) {
  TouchPair(pair);
  auto& m = cells[pair];
  if (!m.count(metric)) metric_order[pair].push_back(metric);
  m[metric].values.push_back(v);
}

void Group::TouchPair(const std::string& pair) {
  if (std::find(pairs.begin(), pairs.end(), pair) == pairs.end()) pairs.push_back(pair);
}

int Group::FailedFor(const std::string& pair) const {
  const auto it = pair_errors.find(pair);
  return cases_failed + (it != pair_errors.end() ? it->second : 0);
}

Group& Aggregate::Find(const std::vector<std::string>& key_values) {
  for (auto& g : groups) {
    if (g.key_values == key_values) return g;
  }
  groups.push_back(Group{});
  groups.back().key_values = key_values;
  return groups.back();
}

Stats ComputeStats(const std::vector<double>& v) {
  Stats s;
  s.count = static_cast<int>(v.size());
  if (v.empty()) return s;
  double sum = 0;
  for (double x : v) sum += x;
  s.mean = sum / static_cast<double>(v.size());
  double ss = 0;
  for (double x : v) ss += (x - s.mean) * (x - s.mean);
  s.std = v.size() > 1 ? std::sqrt(ss / static_cast<double>(v.size() - 1)) : 0.0;
  s.min = *std::min_element(v.begin(), v.end());
  s.max = *std::max_element(v.begin(), v.end());
  if (s.min == s.max) {  // equal values: exactly that value and 0, not the rounding of the sums
    s.mean = s.min;
    s.std = 0.0;
  }
  return s;
}

std::string AggregateCsv(const Aggregate& a) {
  std::ostringstream out;
  for (const auto& k : a.group_keys) out << CsvField(k) << ",";
  out << "pair,metric,cases,cases_failed,count,mean,std,min,max\n";
  for (const auto& g : a.groups) {
    for (const auto& pair : g.pairs) {
      const int failed = g.FailedFor(pair);
      const auto order = g.metric_order.find(pair);
      if (order == g.metric_order.end()) continue;
      for (const auto& metric : order->second) {
        const Stats s = ComputeStats(g.cells.at(pair).at(metric).values);
        for (const auto& v : g.key_values) out << CsvField(v) << ",";
        out << CsvField(pair) << "," << CsvField(metric) << "," << g.cases << "," << failed << "," << s.count << ","
            << Exact(s.mean) << "," << Exact(s.std) << "," << Exact(s.min) << "," << Exact(s.max) << "\n";
      }
    }
  }
  return out.str();
}

std::string AggregateMd(const Aggregate& a, const std::string& title, const std::string& intro,
                        const std::vector<std::string>& case_metrics, const std::vector<std::string>& pair_metrics) {
  std::ostringstream out;
  out << "# " << title << "\n\n" << intro << "\n\n";
  MdHeadlines(a, case_metrics, pair_metrics, out);
  MdAllMetrics(a, out);
  return out.str();
}

void WriteAggregateTables(const Aggregate& det, const Aggregate& timing, const nlohmann::json& first,
                          const SweepOutcome& out, const std::string& out_dir) {
  namespace fs = std::filesystem;
  const std::string name = first["scenario"].get<std::string>();
  std::string intro =
      std::to_string(out.cases_total) + " cases: " + std::to_string(out.cases_run) + " run, " +
      std::to_string(out.cases_failed) + " failed, " + std::to_string(out.cases_missing) +
      " missing. Statistics over the seeds (std: sample standard deviation, 0 for one value), grouped by " +
      (det.group_keys.empty() ? std::string("nothing (one group)") : "the swept keys") +
      " and the closed loop's observer/solver pair; 'failed' counts failed cases plus, per pair, "
      "cases in which the pair did not run. Axes:";
  for (const auto& a : first["axes"]) intro += " " + a["key"].get<std::string>() + " = " + a["values"].dump() + ";";
  WriteFileAtomic((fs::path(out_dir) / "aggregate.csv").string(), AggregateCsv(det));
  WriteFileAtomic((fs::path(out_dir) / "aggregate.md").string(),
                  AggregateMd(det, "Sweep " + name + ": aggregate", intro,
                              {"fit_test_percent", "certificate.delta_iss", "certificate.max_residual",
                               "certificate.r1", "certificate.r2", "rho_w.value"},
                              {"iae", "ise", "rmse", "max_abs_offset", "estimation_rmse", "estimation_rmse_whole_run",
                               "estimation_rmse_converged", "estimation_time_to_band_s", "failures", "fallbacks",
                               "observer_failures", "iterations_median"}));
  WriteFileAtomic((fs::path(out_dir) / "aggregate_timing.csv").string(), AggregateCsv(timing));
  WriteFileAtomic((fs::path(out_dir) / "aggregate_timing.md").string(),
                  AggregateMd(timing, "Sweep " + name + ": wall-clock timing (not reproducible)", intro, {},
                              {"timing.closed_loop.solve_time_median_s", "timing.closed_loop.solve_time_p95_s",
                               "timing.closed_loop.observer_time_median_s", "timing.closed_loop.observer_time_p95_s",
                               "timing.closed_loop.wall_time_s"}));
}

}  // namespace issmpc::internal

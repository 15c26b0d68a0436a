// Merging a sweep: the shard records folded into one list of cases, each case's summary.json (and
// its closed-loop CSVs' solve times) gathered into its group, then the tables, the figures and, last,
// sweep.json (sweep.h: MergeSweeps).
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <set>

#include "closed_loop_csv.h"
#include "issmpc/error.h"
#include "issmpc/files.h"
#include "issmpc/sweep.h"
#include "sweep_figures.h"
#include "sweep_record.h"
#include "sweep_tables.h"

namespace issmpc {
namespace {
namespace fs = std::filesystem;
using internal::Aggregate;
using internal::CaseRecord;
using internal::Group;
using nlohmann::json;

/// Numeric leaves of a summary object as dotted names; a boolean counts as 0 or 1, so its mean is the
/// fraction of the cases in which it holds (certificate.delta_iss: the fraction certified). Strings,
/// nulls and arrays are skipped: arrays hold per-segment or per-equilibrium details, not metrics.
void NumericLeaves(const json& j, const std::string& prefix, const std::set<std::string>& skip,
                   std::vector<std::pair<std::string, double>>* out) {
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string name = prefix.empty() ? it.key() : prefix + "." + it.key();
    if (skip.count(name)) continue;
    const json& v = it.value();
    if (v.is_object()) {
      NumericLeaves(v, name, skip, out);
    } else if (v.is_number()) {
      out->emplace_back(name, v.get<double>());
    } else if (v.is_boolean()) {
      out->emplace_back(name, v.get<bool>() ? 1.0 : 0.0);
    }
  }
}

/// Wall-clock numbers outside the summary's "timing" section (a "timing" object inside a stage's
/// section, an observer's design time): they go to the timing aggregate, never the deterministic one.
bool IsWallClock(const std::string& name) {
  auto ends = [&](const std::string& suffix) {
    return name.size() >= suffix.size() && name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0;
  };
  return name.rfind("timing.", 0) == 0 || name.find(".timing.") != std::string::npos || ends("wall_time_s") ||
         ends("design_time_s") || ends("solve_time_s") || ends("cpu_time_s");
}

/// What the merge gathers from the cases' summaries: the two aggregates and the figures' data.
struct Gathered {
  // Grouping keys (det.group_keys): every swept key but the seed (the statistics are over the seeds)
  // and control.pairs (the pair is a grouping column of its own); group_axes are their axes.
  std::vector<std::size_t> group_axes;
  Aggregate det, timing;
  internal::SweepFigureData figures;
  bool read_solve_times = true;           // the figures are drawn: they need the closed-loop CSVs
  std::vector<std::string> figure_notes;  // closed-loop CSVs whose solve times the figure lacks, and why
};

/// The grouping keys and their labels from the first shard record's axes.
Gathered StartGathering(const json& first) {
  const json& axes = first["axes"];
  Gathered g;
  g.read_solve_times = internal::FiguresOf(first).enabled;
  for (std::size_t a = 0; a < axes.size(); ++a) {
    const std::string key = axes[a]["key"].get<std::string>();
    if (key == "seed" || key == "control.pairs") continue;
    g.det.group_keys.push_back(key);
    g.group_axes.push_back(a);
    g.figures.group_values.push_back(axes[a]["values"].get<std::vector<std::string>>());
    g.figures.group_labels.push_back(SweepValueLabels(g.figures.group_values.back()));
  }
  g.timing.group_keys = g.det.group_keys;
  return g;
}

/// What the figures take from a pair's closed-loop CSV: its finite solve times (NaN rows — steps
/// without a solve — dropped) and, for the first case of its group, the estimate's error
/// max_j |ŷ_j − y_j| over time. A file that cannot be read is a note for the message, not a failed
/// merge (only the figures use them).
void ReadFigureSeries(const std::string& path, int group_index, const std::string& pair, internal::SweepFigureData* fd,
                      std::vector<std::string>* notes) {
  try {
    const internal::ClosedLoopCsv csv = internal::ReadClosedLoopCsv(path);
    const Eigen::VectorXd column = csv.Column("solve_time_s");
    auto& dst = fd->solve_times[{group_index, pair}];
    for (Eigen::Index k = 0; k < column.size(); ++k) {
      if (std::isfinite(column[k])) dst.push_back(column[k]);
    }
    if (fd->estimation_error.count({group_index, pair})) return;
    Eigen::VectorXd error = Eigen::VectorXd::Zero(csv.data.rows());
    for (const std::string& y : csv.layout.output_names)
      error = error.cwiseMax((csv.Column(y + "_hat") - csv.Column(y)).cwiseAbs());
    fd->estimation_error[{group_index, pair}] = {csv.Column("time_s"), error};
  } catch (const InputError& e) {
    notes->push_back(e.what());
  }
}

/// The metrics of one pair of a case's closed loop, its IAE and its solve times (from its CSV).
void GatherPair(const json& p, const CaseRecord& r, int group_index, Group& g, Group& gt, Gathered* all) {
  const std::string pair = p.value("pair", "");
  if (p.contains("error")) {
    g.TouchPair(pair);
    gt.TouchPair(pair);
    ++g.pair_errors[pair];
    ++gt.pair_errors[pair];
    return;
  }
  std::vector<std::pair<std::string, double>> pl;
  NumericLeaves(p, "", {}, &pl);
  for (const auto& [m, v] : pl) (IsWallClock(m) ? gt : g).Add(pair, m, v);
  internal::SweepFigureData& fd = all->figures;
  if (std::find(fd.pairs.begin(), fd.pairs.end(), pair) == fd.pairs.end()) fd.pairs.push_back(pair);
  if (p.contains("iae") && p["iae"].is_number()) fd.iae_points[pair].emplace_back(group_index, p["iae"].get<double>());
  if (!all->read_solve_times) return;
  const std::string csv = internal::ClosedLoopCsvName(p.value("observer", ""), p.value("solver", ""));
  ReadFigureSeries((fs::path(r.dir) / csv).string(), group_index, pair, &fd, &all->figure_notes);
}

/// The summary's "timing" section: wall-clock numbers, to the timing aggregate only.
void GatherTiming(const json& summary, Group& gt) {
  if (!summary.contains("timing")) return;
  const json& t = summary["timing"];
  std::vector<std::pair<std::string, double>> tl;
  NumericLeaves(t, "timing", {"timing.closed_loop"}, &tl);
  for (const auto& [m, v] : tl) gt.Add("", m, v);
  if (!t.contains("closed_loop")) return;
  for (auto it = t["closed_loop"].begin(); it != t["closed_loop"].end(); ++it) {
    std::vector<std::pair<std::string, double>> pl;
    NumericLeaves(it.value(), "timing.closed_loop", {}, &pl);
    for (const auto& [m, v] : pl) gt.Add(it.key(), m, v);
  }
}

/// One case into its group; a succeeded case without summary.json becomes a failed one.
void GatherCase(CaseRecord& r, Gathered* all, SweepOutcome* out) {
  static const std::set<std::string> kSkipCase = {"seed", "timing", "closed_loop.pairs"};
  if (r.status == SweepCaseStatus::kNotRun) {
    ++out->cases_missing;
    return;
  }
  ++out->cases_run;
  std::vector<std::string> kv;
  kv.reserve(all->group_axes.size());
  for (std::size_t a : all->group_axes) kv.push_back(r.sweep_case.overrides[a].second);
  Group& g = all->det.Find(kv);
  Group& gt = all->timing.Find(kv);
  const int group_index = static_cast<int>(&g - all->det.groups.data());
  ++g.cases;
  ++gt.cases;
  json summary;
  if (r.status == SweepCaseStatus::kSucceeded) {
    const std::string sp = (fs::path(r.dir) / "summary.json").string();
    if (!fs::exists(sp)) {
      r.status = SweepCaseStatus::kFailed;
      r.message = "the case folder " + r.dir + " has no summary.json";
    } else {
      summary = internal::ReadJsonFile(sp);
    }
  }
  if (r.status == SweepCaseStatus::kFailed) {
    ++out->cases_failed;
    ++g.cases_failed;
    ++gt.cases_failed;
    return;
  }
  std::vector<std::pair<std::string, double>> leaves;
  NumericLeaves(summary, "", kSkipCase, &leaves);
  for (const auto& [m, v] : leaves) (IsWallClock(m) ? gt : g).Add("", m, v);
  if (summary.contains("closed_loop") && summary["closed_loop"].contains("pairs")) {
    const json& cl = summary["closed_loop"];
    if (cl.contains("estimation_band") && cl["estimation_band"].is_number() &&
        !all->figures.estimation_band.count(group_index))
      all->figures.estimation_band[group_index] = cl["estimation_band"].get<double>();
    for (const auto& p : cl["pairs"]) GatherPair(p, r, group_index, g, gt, all);
  }
  GatherTiming(summary, gt);
}

/// sweep.json: the cases, their overrides, status and message (folders relative to out_dir when inside it).
json SweepJson(const json& first, const std::vector<std::string>& group_keys, const SweepOutcome& out,
               const std::vector<CaseRecord>& records, const std::string& out_dir) {
  json sj = {{"format", "issmpc-sweep"},         {"scenario", first["scenario"]},      {"axes", first["axes"]},
             {"group_keys", group_keys},         {"cases_total", out.cases_total},     {"cases_run", out.cases_run},
             {"cases_failed", out.cases_failed}, {"cases_missing", out.cases_missing}, {"cases", json::array()}};
  for (const auto& r : records) {
    std::string rel = r.dir;
    if (!r.dir.empty()) {
      std::error_code ec;
      const fs::path p = fs::relative(r.dir, out_dir, ec);
      if (!ec && !p.empty()) rel = p.string();
    }
    sj["cases"].push_back(internal::CaseJson(r, rel));
  }
  return sj;
}

/// The merge's note on the closed-loop CSVs the solve-time and estimation-error figures lack ("" when none).
std::string SolveTimeNote(const std::vector<std::string>& notes) {
  if (notes.empty()) return "";
  return " (" + std::to_string(notes.size()) +
         " closed-loop CSV(s) left out of the solve-time and estimation-error figures; the first: " + notes.front() +
         ")";
}

}  // namespace

SweepOutcome MergeSweeps(const std::vector<std::string>& dirs, const std::string& out_dir_arg) {
  if (dirs.empty()) throw InputError("merge: give at least one sweep folder");
  json first;  // the first shard record: axes and scenario every other must match
  std::vector<CaseRecord> records = internal::ReadShardRecords(dirs, &first);
  const std::string out_dir = out_dir_arg.empty() ? dirs.front() : out_dir_arg;
  MakeDirectories(out_dir);
  // sweep.json marks a final aggregate: it goes first and comes back last.
  const std::string sweep_json = (fs::path(out_dir) / "sweep.json").string();
  if (std::remove(sweep_json.c_str()) != 0 && errno != ENOENT) {
    throw std::runtime_error("cannot replace " + sweep_json + ": " + std::strerror(errno));
  }
  Gathered all = StartGathering(first);
  SweepOutcome out;
  out.sweep_dir = out_dir;
  out.cases_total = static_cast<int>(records.size());
  for (auto& r : records) GatherCase(r, &all, &out);
  const json sj = SweepJson(first, all.det.group_keys, out, records, out_dir);
  internal::WriteAggregateTables(all.det, all.timing, first, out, out_dir);
  const std::string figure_note = internal::DrawSweepFigures(all.det, all.figures, first, out_dir);
  WriteFileAtomic(sweep_json, sj.dump(2) + "\n");  // last: the aggregate is final
  out.message = std::to_string(out.cases_run) + " of " + std::to_string(out.cases_total) + " cases, " +
                std::to_string(out.cases_failed) + " failed" +
                (out.cases_missing ? ", " + std::to_string(out.cases_missing) + " missing" : std::string()) +
                ": aggregate in " + (fs::path(out_dir) / "aggregate.md").string() + figure_note +
                SolveTimeNote(all.figure_notes);
  return out;
}

}  // namespace issmpc

#include "issmpc/sweep.h"

#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <iterator>
#include <fstream>
#include <limits>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "issmpc/error.h"
#include "issmpc/files.h"
#include "issmpc/parallel.h"
#include "issmpc/plot.h"
#include "issmpc/progress.h"
#include "issmpc/runner.h"
#include "process_pool.h"
#include "run_marker.h"

namespace issmpc {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

/// Folder-safe text of a value: letters, digits, '.', '-' kept; runs of anything else become one '_'.
std::string Sanitize(const std::string& text, std::size_t max_chars) {
  std::string out;
  for (char c : text) {
    const bool keep = std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '-';
    if (keep) {
      out += c;
    } else if (!out.empty() && out.back() != '_') {
      out += '_';
    }
  }
  while (!out.empty() && out.back() == '_') out.pop_back();
  if (out.size() > max_chars) out.resize(max_chars);
  return out.empty() ? std::string("x") : out;
}

std::string CaseLabel(const SweepCase& c) {
  std::string s;
  for (const auto& [k, v] : c.overrides) s += (s.empty() ? "" : ", ") + k + "=" + v;
  return s;
}

std::string UtcStamp() {
  const std::time_t now = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y%m%dT%H%M%SZ", std::gmtime(&now));
  return buf;
}

bool IsPlainName(const std::string& s) {
  return !s.empty() && s[0] != '.' && s.find('/') == std::string::npos && s.find('\\') == std::string::npos;
}

json ReadJson(const std::string& path) {
  try {
    return json::parse(ReadFile(path));
  } catch (const json::exception& e) {
    throw InputError(path + ": not valid JSON: " + e.what());
  }
}

// ---- aggregation ------------------------------------------------------------------------------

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
  std::vector<std::string> pairs;                                // first-seen order, "" first when present
  std::map<std::string, int> pair_errors;                        // pair → cases in which that pair did not run
  std::map<std::string, std::vector<std::string>> metric_order;  // pair → metric names, first seen
  std::map<std::string, std::map<std::string, Cell>> cells;      // pair → metric → values
  void Add(const std::string& pair, const std::string& metric, double v) {
    if (std::find(pairs.begin(), pairs.end(), pair) == pairs.end()) pairs.push_back(pair);
    auto& m = cells[pair];
    if (!m.count(metric)) metric_order[pair].push_back(metric);
    m[metric].values.push_back(v);
  }
  void TouchPair(const std::string& pair) {
    if (std::find(pairs.begin(), pairs.end(), pair) == pairs.end()) pairs.push_back(pair);
  }
};

struct Stats {
  int count = 0;
  double mean = 0, std = 0, min = 0, max = 0;
};
/// Mean, sample standard deviation (n − 1; 0 for one value), min, max — summed in case order, so the
/// numbers do not depend on how the cases were scheduled.
Stats Compute(const std::vector<double>& v) {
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

struct Aggregate {
  std::vector<std::string> group_keys;
  std::vector<Group> groups;
  Group& Find(const std::vector<std::string>& key_values) {
    for (auto& g : groups) {
      if (g.key_values == key_values) return g;
    }
    groups.push_back(Group{});
    groups.back().key_values = key_values;
    return groups.back();
  }
};

std::string AggregateCsv(const Aggregate& a) {
  std::ostringstream out;
  for (const auto& k : a.group_keys) out << CsvField(k) << ",";
  out << "pair,metric,cases,cases_failed,count,mean,std,min,max\n";
  for (const auto& g : a.groups) {
    for (const auto& pair : g.pairs) {
      const int failed = g.cases_failed + (g.pair_errors.count(pair) ? g.pair_errors.at(pair) : 0);
      const auto order = g.metric_order.find(pair);
      if (order == g.metric_order.end()) continue;
      for (const auto& metric : order->second) {
        const Stats s = Compute(g.cells.at(pair).at(metric).values);
        for (const auto& v : g.key_values) out << CsvField(v) << ",";
        out << CsvField(pair) << "," << CsvField(metric) << "," << g.cases << "," << failed << "," << s.count << ","
            << Exact(s.mean) << "," << Exact(s.std) << "," << Exact(s.min) << "," << Exact(s.max) << "\n";
      }
    }
  }
  return out.str();
}

/// Markdown: optional headline tables (one column per metric, "mean ± std") and the full long table.
std::string AggregateMd(const Aggregate& a, const std::string& title, const std::string& intro,
                        const std::vector<std::string>& case_metrics, const std::vector<std::string>& pair_metrics) {
  std::ostringstream out;
  out << "# " << title << "\n\n" << intro << "\n\n";
  auto header = [&](bool with_pair, const std::vector<std::string>& metrics) {
    out << "|";
    for (const auto& k : a.group_keys) out << " " << MdCell(k) << " |";
    if (with_pair) out << " pair |";
    out << " cases | failed |";
    for (const auto& m : metrics) out << " " << MdCell(m) << " |";
    out << "\n|";
    const std::size_t n = a.group_keys.size() + (with_pair ? 1 : 0) + 2 + metrics.size();
    for (std::size_t i = 0; i < n; ++i) out << "---|";
    out << "\n";
  };
  auto cell = [](const Group& g, const std::string& pair, const std::string& metric) -> std::string {
    const auto p = g.cells.find(pair);
    if (p == g.cells.end()) return "–";
    const auto m = p->second.find(metric);
    if (m == p->second.end()) return "–";
    const Stats s = Compute(m->second.values);
    return Short(s.mean) + " ± " + Short(s.std) + (s.count != g.cases ? " (n = " + std::to_string(s.count) + ")" : "");
  };
  bool any_case = false, any_pair = false;
  for (const auto& g : a.groups) {
    for (const auto& p : g.pairs) (p.empty() ? any_case : any_pair) = true;
  }
  if (!case_metrics.empty() && any_case) {
    out << "## Model (per group; mean ± std over the seeds)\n\n";
    header(false, case_metrics);
    for (const auto& g : a.groups) {
      out << "|";
      for (const auto& v : g.key_values) out << " " << MdCell(v) << " |";
      out << " " << g.cases << " | " << g.cases_failed << " |";
      for (const auto& m : case_metrics) out << " " << cell(g, "", m) << " |";
      out << "\n";
    }
    out << "\n";
  }
  if (!pair_metrics.empty() && any_pair) {
    out << "## Closed loop (per group and pair; mean ± std over the seeds)\n\n";
    header(true, pair_metrics);
    for (const auto& g : a.groups) {
      for (const auto& pair : g.pairs) {
        if (pair.empty()) continue;
        const int failed = g.cases_failed + (g.pair_errors.count(pair) ? g.pair_errors.at(pair) : 0);
        out << "|";
        for (const auto& v : g.key_values) out << " " << MdCell(v) << " |";
        out << " " << MdCell(pair) << " | " << g.cases << " | " << failed << " |";
        for (const auto& m : pair_metrics) out << " " << cell(g, pair, m) << " |";
        out << "\n";
      }
    }
    out << "\n";
  }
  out << "## All metrics\n\n|";
  for (const auto& k : a.group_keys) out << " " << MdCell(k) << " |";
  out << " pair | metric | cases | failed | count | mean | std | min | max |\n|";
  for (std::size_t i = 0; i < a.group_keys.size() + 9; ++i) out << "---|";
  out << "\n";
  for (const auto& g : a.groups) {
    for (const auto& pair : g.pairs) {
      const auto order = g.metric_order.find(pair);
      if (order == g.metric_order.end()) continue;
      const int failed = g.cases_failed + (g.pair_errors.count(pair) ? g.pair_errors.at(pair) : 0);
      for (const auto& metric : order->second) {
        const Stats s = Compute(g.cells.at(pair).at(metric).values);
        out << "|";
        for (const auto& v : g.key_values) out << " " << MdCell(v) << " |";
        out << " " << (pair.empty() ? "–" : MdCell(pair)) << " | " << MdCell(metric) << " | " << g.cases << " | "
            << failed << " | " << s.count << " | " << Short(s.mean) << " | " << Short(s.std) << " | " << Short(s.min)
            << " | " << Short(s.max) << " |\n";
      }
    }
  }
  return out.str();
}

/// The solve_time_s column of a closed-loop CSV (NaN rows — steps without a solve — dropped).
std::vector<double> ReadSolveTimes(const std::string& path) {
  std::vector<double> out;
  std::ifstream in(path);
  std::string line;
  if (!std::getline(in, line)) return out;
  int col = -1, i = 0;
  std::stringstream hs(line);
  for (std::string h; std::getline(hs, h, ','); ++i) {
    if (h == "solve_time_s") col = i;
  }
  if (col < 0) return out;
  while (std::getline(in, line)) {
    std::stringstream ls(line);
    std::string f;
    for (int c = 0; c <= col && std::getline(ls, f, ','); ++c) {
    }
    const double v = std::strtod(f.c_str(), nullptr);
    if (std::isfinite(v)) out.push_back(v);
  }
  return out;
}

struct CaseRecord {
  SweepCase sweep_case;
  SweepCaseStatus status = SweepCaseStatus::kNotRun;
  std::string message;
  std::string dir;  // absolute or as given: the case's run folder
};

SweepCaseStatus StatusFromString(const std::string& s) {
  if (s == "succeeded") return SweepCaseStatus::kSucceeded;
  if (s == "failed") return SweepCaseStatus::kFailed;
  return SweepCaseStatus::kNotRun;
}

json CaseJson(const CaseRecord& r, const std::string& relative_dir) {
  json ov = json::array();
  for (const auto& [k, v] : r.sweep_case.overrides) ov.push_back({{"key", k}, {"value", v}});
  json j = {{"index", r.sweep_case.index},
            {"id", r.sweep_case.id},
            {"overrides", ov},
            {"status", ToString(r.status)},
            {"message", r.message}};
  if (r.status != SweepCaseStatus::kNotRun) j["dir"] = relative_dir;
  return j;
}

std::string AxesSignature(const json& record) { return record.at("axes").dump() + record.at("scenario").dump(); }

}  // namespace

// ---- expansion and validation --------------------------------------------------------------------

std::vector<std::string> SweepCase::SetStrings() const {
  std::vector<std::string> s;
  for (const auto& [k, v] : overrides) s.push_back(k + "=" + v);
  return s;
}

const char* ToString(SweepCaseStatus status) {
  switch (status) {
    case SweepCaseStatus::kSucceeded:
      return "succeeded";
    case SweepCaseStatus::kFailed:
      return "failed";
    case SweepCaseStatus::kNotRun:
      return "not_run";
  }
  return "not_run";
}

std::vector<SweepCase> ExpandSweep(const Scenario& scenario) {
  const auto& axes = scenario.sweep();
  if (axes.empty()) throw InputError(scenario.path() + ": the scenario has no 'sweep' section");
  std::size_t total = 1;
  for (const auto& a : axes) {
    total *= a.values.size();
    if (total > 100000) throw InputError(scenario.path() + ": the sweep has more than 100000 cases");
  }
  const int width = std::max<int>(3, static_cast<int>(std::to_string(total - 1).size()));
  std::vector<SweepCase> cases;
  for (std::size_t i = 0; i < total; ++i) {
    SweepCase c;
    c.index = static_cast<int>(i);
    // Mixed radix, last axis fastest.
    std::vector<std::size_t> digit(axes.size());
    std::size_t rest = i;
    for (std::size_t a = axes.size(); a-- > 0;) {
      digit[a] = rest % axes[a].values.size();
      rest /= axes[a].values.size();
    }
    const std::string digits = std::to_string(i);
    c.id =
        "c" +
        std::string(static_cast<std::size_t>(width) - std::min(digits.size(), static_cast<std::size_t>(width)), '0') +
        digits;
    for (std::size_t a = 0; a < axes.size(); ++a) {
      const std::string& v = axes[a].values[digit[a]];
      c.overrides.emplace_back(axes[a].key, v);
      c.id += "-" + Sanitize(axes[a].key, 40) + "_" + Sanitize(v, 40);
    }
    cases.push_back(std::move(c));
  }
  return cases;
}

std::vector<Scenario> ValidateSweep(const Scenario& scenario, const std::vector<SweepCase>& cases,
                                    const PluginRegistry& registry) {
  std::vector<Scenario> out;
  out.reserve(cases.size());
  for (const auto& c : cases) {
    try {
      std::vector<std::string> set = c.SetStrings();
      // output.case_figures false: the sweep turns the cases' figures off (the aggregate keeps its own).
      if (!scenario.values().GetBool("output.case_figures")) set.emplace_back("output.figures=false");
      out.push_back(LoadSweepCase(scenario, set, registry));
      ValidateScenarioForRun(out.back(), registry);
    } catch (const InputError& e) {
      throw InputError("sweep case " + c.id + " (" + CaseLabel(c) + "): " + e.what());
    }
  }
  return out;
}

void ParseShard(const std::string& text, int* index, int* count) {
  const auto slash = text.find('/');
  bool ok = slash != std::string::npos && slash > 0 && slash + 1 < text.size();
  long i = 0, n = 0;
  if (ok) {
    char* end = nullptr;
    const std::string a = text.substr(0, slash), b = text.substr(slash + 1);
    i = std::strtol(a.c_str(), &end, 10);
    ok = *end == '\0';
    n = std::strtol(b.c_str(), &end, 10);
    ok = ok && *end == '\0' && n >= 1 && n <= 100000 && i >= 1 && i <= n;
  }
  if (!ok) throw InputError("--shard '" + text + "': expected I/N with 1 <= I <= N (e.g. --shard 2/3)");
  *index = static_cast<int>(i);
  *count = static_cast<int>(n);
}

// ---- running ------------------------------------------------------------------------------------

namespace {

void CheckSweepOptions(const SweepOptions& options) {
  if (options.shard_count < 1 || options.shard_index < 1 || options.shard_index > options.shard_count) {
    throw InputError("--shard " + std::to_string(options.shard_index) + "/" + std::to_string(options.shard_count) +
                     ": expected I/N with 1 <= I <= N");
  }
  if (options.shard_count > 1 && options.sweep_id.empty()) {
    throw InputError("--shard " + std::to_string(options.shard_index) + "/" + std::to_string(options.shard_count) +
                     " needs --run-id <sweep id>, the same for every shard, so that the shards write into one sweep "
                     "folder");
  }
  if (!options.sweep_id.empty() && !IsPlainName(options.sweep_id)) {
    throw InputError("--run-id '" + options.sweep_id + "' must be a plain folder name");
  }
}

std::string ShardText(const SweepOptions& options) {
  return std::to_string(options.shard_index) + "-of-" + std::to_string(options.shard_count);
}

/// What an existing case folder holds when a sweep is run again with its id (resume).
enum class CaseFolder { kAbsent, kComplete, kRedo };

/// A case folder found by a resumed sweep: complete (summary.json, no live process) is kept; failed or
/// unfinished is removed to be run again; one that a live process still works in is an InputError.
CaseFolder InspectCaseFolder(const fs::path& cd) {
  if (!fs::exists(cd)) return CaseFolder::kAbsent;
  if (!fs::is_directory(cd)) {
    throw InputError("sweep case folder " + cd.string() + " is not a folder: remove it to run the case");
  }
  const fs::path marker = cd / "RUNNING";
  if (internal::ProbeMarker(marker.string()) != internal::MarkerLock::kFree) {  // kFree when there is none
    throw InputError("sweep case " + cd.string() +
                     " is still running (its RUNNING marker is held by a live "
                     "process, or by another host): wait for it, or stop it, before resuming the sweep");
  }
  if (fs::exists(cd / "summary.json") && !fs::exists(marker)) return CaseFolder::kComplete;
  return CaseFolder::kRedo;
}

/// The sweep folder: a fresh one when no id is given; with an id it is shared by the shards and may
/// exist: then the sweep resumes (docs/cluster.md#resume): this shard's complete cases are kept
/// (returned in *kept), its failed and unfinished ones removed and run again. Each shard holds its
/// marker RUNNING.shard-I-of-N there while it works (runner.h: killed or running).
std::string CreateSweepFolder(const Scenario& scenario, const SweepOptions& options,
                              const std::vector<SweepCase>& cases, const std::vector<std::size_t>& mine,
                              internal::RunMarker* marker, std::vector<std::size_t>* kept) {
  const fs::path parent = fs::path(options.results_root) / scenario.name();
  MakeDirectories(parent.string());
  const std::string marker_name = "RUNNING.shard-" + ShardText(options);
  std::string sweep_dir;
  if (options.sweep_id.empty()) {
    const std::string id = UtcStamp() + "-sweep";
    for (int n = 1; n < 10000 && sweep_dir.empty(); ++n) {
      const std::string candidate = (parent / (n == 1 ? id : id + "-" + std::to_string(n))).string();
      if (internal::CreateMarkedDir(candidate, marker_name, options.command, marker)) sweep_dir = candidate;
    }
    if (sweep_dir.empty()) throw std::runtime_error("cannot find a free sweep folder name under " + parent.string());
  } else {
    sweep_dir = (parent / options.sweep_id).string();
    const fs::path own_marker = fs::path(sweep_dir) / marker_name;
    if (internal::ProbeMarker(own_marker.string()) != internal::MarkerLock::kFree) {
      throw InputError("shard " + std::to_string(options.shard_index) + "/" + std::to_string(options.shard_count) +
                       " of sweep " + sweep_dir + " is running already (" + own_marker.string() +
                       " is held by a live process): one process per shard");
    }
    std::vector<fs::path> redo;
    for (std::size_t i : mine) {
      const fs::path cd = fs::path(sweep_dir) / "cases" / cases[i].id;
      const CaseFolder state = InspectCaseFolder(cd);
      if (state == CaseFolder::kComplete) kept->push_back(i);
      if (state == CaseFolder::kRedo) redo.push_back(cd);
    }
    MakeDirectories(sweep_dir);
    marker->Create(sweep_dir, marker_name, options.command);
    for (const fs::path& cd : redo) fs::remove_all(cd);  // only after this shard holds its marker
    // A failed task's note (issmpc submit's job script, docs/cluster.md) is void once the shard runs again.
    fs::remove(fs::path(sweep_dir) / "shards" / ("shard-" + ShardText(options) + ".failed"));
  }
  MakeDirectories((fs::path(sweep_dir) / "cases").string());
  MakeDirectories((fs::path(sweep_dir) / "shards").string());
  return sweep_dir;
}

/// sweep.yaml: the scenario as run (defaults filled) with its sweep: re-running this file repeats the sweep.
void WriteSweepYaml(const Scenario& scenario, const std::string& sweep_dir) {
  std::string yaml = scenario.AsRunYaml() + "sweep:\n";
  for (const auto& a : scenario.sweep()) {
    yaml += "  " + a.key + ": [";
    for (std::size_t i = 0; i < a.values.size(); ++i) yaml += (i ? ", " : "") + a.values[i];
    yaml += "]\n";
  }
  WriteFileAtomic((fs::path(sweep_dir) / "sweep.yaml").string(), yaml);
}

/// One case in its child process: "S" or "F<message>" for the parent.
std::string RunCaseReport(const Scenario& scenario, const PluginRegistry& registry, const std::string& dir) {
  try {
    RunOptions ro;
    ro.jobs = 1;  // the cases are the parallel work; one thread each keeps them independent
    ro.quiet = true;
    ro.run_dir = dir;
    const RunOutcome o = RunScenario(scenario, registry, ro);
    return o.status == RunStatus::kSucceeded ? std::string("S") : "F" + o.message;
  } catch (const std::exception& e) {  // an InputError found while running (e.g. after training) too
    return std::string("F") + e.what();
  } catch (...) {
    return "Fan unknown exception";
  }
}

/// The case's status from how its process ended.
void RecordChild(const internal::ChildOutcome& c, CaseRecord* r) {
  if (c.signaled) {
    r->status = SweepCaseStatus::kFailed;
    r->message = "the case's process died of signal " + std::to_string(c.signal) + " (" + strsignal(c.signal) + ")";
  } else if (c.report.empty()) {
    r->status = SweepCaseStatus::kFailed;
    r->message = "the case's process exited with status " + std::to_string(c.exit_status) + " without a report";
  } else {
    r->status = c.report[0] == 'S' ? SweepCaseStatus::kSucceeded : SweepCaseStatus::kFailed;
    r->message = c.report.substr(1);
  }
}

/// Runs this shard's cases; returns how many failed. Each case runs in a child process of its own,
/// at most `jobs` at a time. Processes, not threads: the solvers' libraries are not all thread-safe
/// (Debian's sequential MUMPS under Ipopt aborts when two solves run at once in one process), and a
/// case that crashes is then a failed case with its signal, not the end of the sweep.
int RunCases(const std::vector<Scenario>& scenarios, const PluginRegistry& registry, const SweepOptions& options,
             const std::vector<std::size_t>& mine, internal::RunMarker& marker, std::vector<CaseRecord>* records) {
  int done = 0, failed = 0;
  Progress progress("sweep", static_cast<int>(mine.size()), !options.quiet);
  progress.Tick(0, " cases, 0 failed");
  const int jobs = std::max(1, std::min(ResolveJobs(options.jobs), static_cast<int>(mine.size())));
  internal::RunInChildProcesses(
      mine, jobs, [&] { marker.CloseDescriptor(); },  // the sweep's lock stays with the sweep's process
      [&](std::size_t i) { return RunCaseReport(scenarios[i], registry, (*records)[i].dir); },
      [&](std::size_t i, const internal::ChildOutcome& c) {
        RecordChild(c, &(*records)[i]);
        if ((*records)[i].status == SweepCaseStatus::kFailed) ++failed;
        progress.Tick(++done, " cases, " + std::to_string(failed) + " failed");
      });
  progress.Finish();
  return failed;
}

/// shards/shard-I-of-N.json: every case of the sweep with this shard's statuses.
void WriteShardRecord(const Scenario& scenario, const SweepOptions& options, const std::string& sweep_dir,
                      const std::vector<CaseRecord>& records) {
  json record = {
      {"format", "issmpc-sweep-shard"},
      {"version", 1},
      {"scenario", scenario.name()},
      {"scenario_file", scenario.path()},
      {"shard", {{"index", options.shard_index}, {"count", options.shard_count}}},
      {"axes", json::array()},
      {"figures", {{"enabled", scenario.figure_output().enabled}, {"formats", scenario.figure_output().formats}}},
      {"cases", json::array()}};
  for (const auto& a : scenario.sweep()) record["axes"].push_back({{"key", a.key}, {"values", a.values}});
  for (const auto& r : records) record["cases"].push_back(CaseJson(r, "cases/" + r.sweep_case.id));
  const std::string shard_file = (fs::path(sweep_dir) / "shards" / ("shard-" + ShardText(options) + ".json")).string();
  WriteFileAtomic(shard_file, record.dump(2) + "\n");
}

}  // namespace

SweepOutcome RunSweep(const Scenario& scenario, const PluginRegistry& registry, const SweepOptions& options) {
  CheckSweepOptions(options);
  const std::vector<SweepCase> cases = ExpandSweep(scenario);
  // Every case is checked before anything is written: a bad value is found in seconds, not hours in.
  std::vector<Scenario> scenarios = ValidateSweep(scenario, cases, registry);
  std::vector<std::size_t> mine;
  for (const auto& c : cases) {
    if (c.index % options.shard_count == options.shard_index - 1) mine.push_back(static_cast<std::size_t>(c.index));
  }
  internal::RunMarker marker;
  std::vector<std::size_t> kept;  // complete cases of an earlier run of this sweep id (resume)
  const std::string sweep_dir = CreateSweepFolder(scenario, options, cases, mine, &marker, &kept);
  WriteSweepYaml(scenario, sweep_dir);

  std::vector<CaseRecord> records(cases.size());
  for (std::size_t i = 0; i < cases.size(); ++i) records[i].sweep_case = cases[i];
  for (std::size_t i : mine) records[i].dir = (fs::path(sweep_dir) / "cases" / cases[i].id).string();
  for (std::size_t i : kept) records[i].status = SweepCaseStatus::kSucceeded;  // as recorded when it ran
  std::vector<std::size_t> todo;
  std::set_difference(mine.begin(), mine.end(), kept.begin(), kept.end(), std::back_inserter(todo));
  const int failed = RunCases(scenarios, registry, options, todo, marker, &records);
  WriteShardRecord(scenario, options, sweep_dir, records);

  SweepOutcome out;
  out.sweep_dir = sweep_dir;
  out.cases_total = static_cast<int>(cases.size());
  out.cases_run = static_cast<int>(todo.size());
  out.cases_kept = static_cast<int>(kept.size());
  out.cases_failed = failed;
  const std::string kept_text =
      kept.empty() ? "" : " (" + std::to_string(kept.size()) + " complete from an earlier run kept)";
  if (options.shard_count == 1) {
    const SweepOutcome merged = MergeSweeps({sweep_dir}, sweep_dir);
    out.message = merged.message + kept_text;
    marker.Remove();
  } else {
    marker.Remove();
    out.message = "shard " + std::to_string(options.shard_index) + "/" + std::to_string(options.shard_count) + ": " +
                  std::to_string(out.cases_run) + " of " + std::to_string(out.cases_total) + " cases run" + kept_text +
                  ", " + std::to_string(out.cases_failed) + " failed, in " + sweep_dir +
                  " (aggregate the shards with: issmpc merge " + sweep_dir + ")";
  }
  return out;
}

// ---- merging and aggregating -------------------------------------------------------------------------

namespace {

/// The shard records of a sweep folder, sorted (an InputError when there are none).
std::vector<std::string> ShardFiles(const std::string& dir) {
  const fs::path shards = fs::path(dir) / "shards";
  std::vector<std::string> files;
  if (fs::is_directory(shards)) {
    for (const auto& e : fs::directory_iterator(shards)) {
      if (e.path().extension() == ".json") files.push_back(e.path().string());
    }
  }
  std::sort(files.begin(), files.end());
  if (files.empty()) {
    throw InputError("merge: " + dir +
                     " is not a sweep folder (no shards/*.json; run the sweep with issmpc run "
                     "SCENARIO [--shard I/N] first)");
  }
  return files;
}

/// The cases of the sweep, from its first shard record (every case, none run yet).
std::vector<CaseRecord> CasesOf(const json& rec) {
  std::vector<CaseRecord> records;
  for (const auto& c : rec["cases"]) {
    CaseRecord r;
    r.sweep_case.index = c["index"].get<int>();
    r.sweep_case.id = c["id"].get<std::string>();
    for (const auto& o : c["overrides"]) {
      r.sweep_case.overrides.emplace_back(o["key"].get<std::string>(), o["value"].get<std::string>());
    }
    records.push_back(r);
  }
  return records;
}

/// Every shard record of `dirs` folded into one list of cases; `first` gets the first record, whose
/// axes and scenario every other must match.
std::vector<CaseRecord> ReadShards(const std::vector<std::string>& dirs, json* first) {
  std::vector<CaseRecord> records;
  std::string first_file;
  for (const auto& dir : dirs) {
    for (const auto& f : ShardFiles(dir)) {
      const json rec = ReadJson(f);
      if (!rec.contains("format") || rec["format"] != "issmpc-sweep-shard" || !rec.contains("cases") ||
          !rec.contains("axes")) {
        throw InputError(f + ": not a sweep shard record");
      }
      if (first->is_null()) {
        *first = rec;
        first_file = f;
        records = CasesOf(rec);
      } else if (AxesSignature(rec) != AxesSignature(*first)) {
        throw InputError("merge: " + f + " belongs to another sweep than " + first_file +
                         " (different scenario name or sweep axes)");
      }
      for (const auto& c : rec["cases"]) {
        const std::size_t i = c["index"].get<std::size_t>();
        if (i >= records.size() || records[i].sweep_case.id != c["id"].get<std::string>()) {
          throw InputError("merge: " + f + " lists case " + c["id"].get<std::string>() + " that " + first_file +
                           " does not have at that position");
        }
        const SweepCaseStatus st = StatusFromString(c["status"].get<std::string>());
        if (st == SweepCaseStatus::kNotRun) continue;
        CaseRecord& r = records[i];
        // A case found twice (two shard records in one folder, or copies): the succeeded one counts.
        if (r.status == SweepCaseStatus::kSucceeded) continue;
        r.status = st;
        r.message = c.value("message", "");
        r.dir = (fs::path(dir) / c.value("dir", "cases/" + r.sweep_case.id)).string();
      }
    }
  }
  return records;
}

/// What the merge gathers from the cases' summaries: the two aggregates and the figures' data.
struct Gathered {
  // Grouping keys: every swept key but the seed (the statistics are over the seeds) and
  // control.pairs (the pair is a grouping column of its own).
  std::vector<std::string> group_keys;
  std::vector<std::size_t> group_axes;
  // Per grouping key: its axis's values (as the cases carry them) and their short labels for figures.
  std::vector<std::vector<std::string>> group_values, group_labels;
  Aggregate det, timing;
  std::vector<std::string> pairs;  // first-seen order: a pair's colour in every figure
  // The figures' data, by group index (into det.groups): solve times of all steps of all seeds per
  // (group, pair); the IAE per case.
  std::map<std::pair<int, std::string>, std::vector<double>> solve_times;
  std::map<std::string, std::vector<std::pair<int, double>>> iae_points;  // pair → (group index, iae)
};

Gathered StartGathering(const json& axes) {
  Gathered g;
  for (std::size_t a = 0; a < axes.size(); ++a) {
    const std::string key = axes[a]["key"].get<std::string>();
    if (key == "seed" || key == "control.pairs") continue;
    g.group_keys.push_back(key);
    g.group_axes.push_back(a);
    g.group_values.push_back(axes[a]["values"].get<std::vector<std::string>>());
    g.group_labels.push_back(SweepValueLabels(g.group_values.back()));
  }
  g.det.group_keys = g.timing.group_keys = g.group_keys;
  return g;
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
  if (std::find(all->pairs.begin(), all->pairs.end(), pair) == all->pairs.end()) all->pairs.push_back(pair);
  if (p.contains("iae") && p["iae"].is_number())
    all->iae_points[pair].emplace_back(group_index, p["iae"].get<double>());
  const std::string stem = p.value("observer", "") + "+" + p.value("solver", "");
  const std::vector<double> st = ReadSolveTimes((fs::path(r.dir) / "closed_loop" / (stem + ".csv")).string());
  auto& dst = all->solve_times[{group_index, pair}];
  dst.insert(dst.end(), st.begin(), st.end());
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
      summary = ReadJson(sp);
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
    for (const auto& p : summary["closed_loop"]["pairs"]) GatherPair(p, r, group_index, g, gt, all);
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
    sj["cases"].push_back(CaseJson(r, rel));
  }
  return sj;
}

/// aggregate.{csv,md} (deterministic) and aggregate_timing.{csv,md} (wall clock).
void WriteAggregates(const Gathered& all, const json& first, const SweepOutcome& out, const std::string& out_dir) {
  const std::string name = first["scenario"].get<std::string>();
  std::string intro =
      std::to_string(out.cases_total) + " cases: " + std::to_string(out.cases_run) + " run, " +
      std::to_string(out.cases_failed) + " failed, " + std::to_string(out.cases_missing) +
      " missing. Statistics over the seeds (std: sample standard deviation, 0 for one value), grouped by " +
      (all.group_keys.empty() ? std::string("nothing (one group)") : "the swept keys") +
      " and the closed loop's observer/solver pair; 'failed' counts failed cases plus, per pair, "
      "cases in which the pair did not run. Axes:";
  for (const auto& a : first["axes"]) intro += " " + a["key"].get<std::string>() + " = " + a["values"].dump() + ";";
  WriteFileAtomic((fs::path(out_dir) / "aggregate.csv").string(), AggregateCsv(all.det));
  WriteFileAtomic((fs::path(out_dir) / "aggregate.md").string(),
                  AggregateMd(all.det, "Sweep " + name + ": aggregate", intro,
                              {"fit_test_percent", "certificate.delta_iss", "certificate.max_residual",
                               "certificate.r1", "certificate.r2", "rho_w.value"},
                              {"iae", "ise", "rmse", "max_abs_offset", "estimation_rmse", "failures", "fallbacks",
                               "iterations_median"}));
  WriteFileAtomic((fs::path(out_dir) / "aggregate_timing.csv").string(), AggregateCsv(all.timing));
  WriteFileAtomic((fs::path(out_dir) / "aggregate_timing.md").string(),
                  AggregateMd(all.timing, "Sweep " + name + ": wall-clock timing (not reproducible)", intro, {},
                              {"timing.closed_loop.solve_time_median_s", "timing.closed_loop.solve_time_p95_s",
                               "timing.closed_loop.wall_time_s"}));
}

const char* const kSweepColors[] = {"#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e",
                                    "#8c564b", "#e377c2", "#17becf", "#7f7f7f", "#bcbd22"};

/// The index of `value` among the values of grouping key `k` (their count when it is not one of them).
std::size_t ValueIndex(const Gathered& all, std::size_t k, const std::string& value) {
  const auto& values = all.group_values[k];
  return static_cast<std::size_t>(std::find(values.begin(), values.end(), value) - values.begin());
}

/// Group `gi`'s values of the grouping keys from `first_key` on, as short labels: "key = label"
/// joined by "; " (a panel's title), or the labels alone joined by ", " (a tick); "all" when none.
std::string GroupLabel(const Gathered& all, int gi, std::size_t first_key, bool with_keys) {
  const auto& kv = all.det.groups[static_cast<std::size_t>(gi)].key_values;
  std::string label;
  for (std::size_t k = first_key; k < kv.size(); ++k) {
    const std::size_t i = ValueIndex(all, k, kv[k]);
    const std::string& text = i < all.group_labels[k].size() ? all.group_labels[k][i] : kv[k];
    if (!label.empty()) label += with_keys ? "; " : ", ";
    label += with_keys ? all.group_keys[k] + " = " + text : text;
  }
  return label.empty() ? std::string("all") : label;
}

const char* PairColor(const Gathered& all, const std::string& pair) {
  const auto i = static_cast<std::size_t>(std::find(all.pairs.begin(), all.pairs.end(), pair) - all.pairs.begin());
  return kSweepColors[i % (sizeof(kSweepColors) / sizeof(kSweepColors[0]))];
}

/// A series' key entry: its title the first time it is drawn, none after (one key for all panels).
std::string KeyTitleOnce(const std::string& title, std::set<std::string>* titled) {
  return titled->insert(title).second ? title : std::string();
}

/// figures/solve_time_cdf.png: one panel per group, in it the empirical CDF of each pair's solve times
/// (all steps of all seeds); a pair has the same colour in every panel.
void DrawSolveTimeCdf(const Gathered& all, const std::string& name, const std::string& out_dir,
                      const FigureOutput& figures) {
  if (all.solve_times.empty()) return;
  Figure f;
  f.title = name + ": MPC solve time per pair (empirical CDF over all steps of all seeds)";
  f.xlabel = "solve time [s]";
  f.log_x = true;
  f.x_margin = true;
  f.y_min = 0.0;
  f.y_max = 1.0;
  std::set<std::string> titled;
  for (std::size_t gi = 0; gi < all.det.groups.size(); ++gi) {
    const std::string title = all.group_keys.empty() ? std::string() : GroupLabel(all, static_cast<int>(gi), 0, true);
    PlotPanel panel{"fraction of solves", {}, title};
    for (const auto& pair : all.pairs) {
      const auto it = all.solve_times.find({static_cast<int>(gi), pair});
      if (it == all.solve_times.end() || it->second.empty()) continue;
      std::vector<double> v = it->second;
      std::sort(v.begin(), v.end());
      const auto n = static_cast<Eigen::Index>(v.size());
      Eigen::VectorXd x(n), y(n);
      for (Eigen::Index k = 0; k < n; ++k) {
        x[k] = std::max(v[static_cast<std::size_t>(k)], 1e-9);
        y[k] = static_cast<double>(k + 1) / static_cast<double>(n);
      }
      panel.series.push_back({KeyTitleOnce(pair, &titled), x, y, "steps", PairColor(all, pair), 1.5});
    }
    if (!panel.series.empty()) f.panels.push_back(panel);
  }
  if (f.panels.empty()) return;
  // One x range for all panels (a factor 1.5 of margin on the log axis), so the groups compare by eye.
  f.x_min = std::numeric_limits<double>::infinity();
  f.x_max = 0.0;
  for (const auto& p : f.panels) {
    for (const auto& s : p.series) {
      f.x_min = std::min(f.x_min, s.x.minCoeff() / 1.5);
      f.x_max = std::max(f.x_max, s.x.maxCoeff() * 1.5);
    }
  }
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

/// Where each group's IAE goes: its x slot and its panel (IAE figure, below).
struct IaeLayout {
  std::vector<int> slot, panel_of;
  std::vector<std::string> panel_titles;
};

IaeLayout LayOutIae(const Gathered& all, Figure* f) {
  const bool split = all.group_keys.size() >= 2;
  IaeLayout l;
  l.slot.resize(all.det.groups.size());
  l.panel_of.resize(all.det.groups.size());
  for (std::size_t gi = 0; gi < all.det.groups.size(); ++gi) {
    const int g = static_cast<int>(gi);
    if (!split) {
      l.slot[gi] = g;
      f->xtics.emplace_back(static_cast<double>(gi), GroupLabel(all, g, 0, false));
      continue;
    }
    l.slot[gi] = static_cast<int>(ValueIndex(all, 0, all.det.groups[gi].key_values[0]));
    const std::string title = GroupLabel(all, g, 1, true);
    const auto it = std::find(l.panel_titles.begin(), l.panel_titles.end(), title);
    l.panel_of[gi] = static_cast<int>(it - l.panel_titles.begin());
    if (it == l.panel_titles.end()) l.panel_titles.push_back(title);
  }
  if (split) {
    for (std::size_t i = 0; i < all.group_labels[0].size(); ++i) {
      f->xtics.emplace_back(static_cast<double>(i), all.group_labels[0][i]);
    }
  } else {
    l.panel_titles.emplace_back();
  }
  return l;
}

/// figures/iae.png: the tracking IAE, a point per seed and a marker at the mean, the pairs side by side
/// in each category. The categories along x are the values of the first grouping key; with more
/// grouping keys, one panel per value of the others (e.g. the model classes along x, a panel per data
/// set). Nothing joins the categories: they are not ordered.
void DrawIae(const Gathered& all, const std::string& name, const std::string& out_dir, const FigureOutput& figures) {
  if (all.iae_points.empty()) return;
  Figure f;
  f.title = name + ": tracking IAE (small points: seeds; diamond: mean)";
  f.xlabel = all.group_keys.empty() ? std::string("all cases") : all.group_keys[0];
  const IaeLayout l = LayOutIae(all, &f);
  std::set<std::string> titled;
  const double width = 0.4;
  const std::size_t np = all.pairs.size();
  for (std::size_t pn = 0; pn < l.panel_titles.size(); ++pn) {
    PlotPanel panel{"IAE [pH s]", {}, l.panel_titles[pn]};
    for (std::size_t pi = 0; pi < np; ++pi) {
      const auto it = all.iae_points.find(all.pairs[pi]);
      if (it == all.iae_points.end()) continue;
      const double shift = np > 1 ? -width / 2 + width * static_cast<double>(pi) / static_cast<double>(np - 1) : 0.0;
      std::vector<std::pair<double, double>> pts;
      for (const auto& [gi, iae] : it->second) {
        const auto g = static_cast<std::size_t>(gi);
        if (l.panel_of[g] == static_cast<int>(pn)) pts.emplace_back(l.slot[g] + shift, iae);
      }
      if (!pts.empty()) AddIaeSeries(all.pairs[pi], pts, PairColor(all, all.pairs[pi]), &titled, &panel);
    }
    f.panels.push_back(panel);
  }
  f.panel_height_px = f.panels.size() <= 1 ? 520 : 360;
  RenderFigure(f, (fs::path(out_dir) / "figures" / "iae.png").string(), figures);
}

/// The base scenario's output.figures / output.figure_formats, from the shard record (records of
/// older versions have none: PNG).
FigureOutput FiguresOf(const json& first) {
  FigureOutput figures;
  if (first.contains("figures")) {
    figures.enabled = first["figures"].value("enabled", true);
    figures.formats = first["figures"].value("formats", figures.formats);
  }
  return figures;
}

/// The figures show wall-clock times, so they are not part of the reproducible aggregate: a figure
/// that cannot be drawn is a note in the message, not a failed merge.
std::string DrawSweepFigures(const Gathered& all, const json& first, const std::string& out_dir) {
  const FigureOutput figures = FiguresOf(first);
  if (!figures.enabled) return "";
  const std::string name = first["scenario"].get<std::string>();
  try {
    MakeDirectories((fs::path(out_dir) / "figures").string());
    DrawSolveTimeCdf(all, name, out_dir, figures);
    DrawIae(all, name, out_dir, figures);
  } catch (const std::exception& e) {
    return " (figures not drawn: " + std::string(e.what()) + ")";
  }
  return "";
}

}  // namespace

SweepOutcome MergeSweeps(const std::vector<std::string>& dirs, const std::string& out_dir_arg) {
  if (dirs.empty()) throw InputError("merge: give at least one sweep folder");
  json first;  // the first shard record: axes and scenario every other must match
  std::vector<CaseRecord> records = ReadShards(dirs, &first);
  const std::string out_dir = out_dir_arg.empty() ? dirs.front() : out_dir_arg;
  MakeDirectories(out_dir);
  // sweep.json marks a final aggregate: it goes first and comes back last.
  const std::string sweep_json = (fs::path(out_dir) / "sweep.json").string();
  if (std::remove(sweep_json.c_str()) != 0 && errno != ENOENT) {
    throw std::runtime_error("cannot replace " + sweep_json + ": " + std::strerror(errno));
  }
  Gathered all = StartGathering(first["axes"]);
  SweepOutcome out;
  out.sweep_dir = out_dir;
  out.cases_total = static_cast<int>(records.size());
  for (auto& r : records) GatherCase(r, &all, &out);
  const json sj = SweepJson(first, all.group_keys, out, records, out_dir);
  WriteAggregates(all, first, out, out_dir);
  const std::string figure_note = DrawSweepFigures(all, first, out_dir);
  WriteFileAtomic(sweep_json, sj.dump(2) + "\n");  // last: the aggregate is final
  out.message = std::to_string(out.cases_run) + " of " + std::to_string(out.cases_total) + " cases, " +
                std::to_string(out.cases_failed) + " failed" +
                (out.cases_missing ? ", " + std::to_string(out.cases_missing) + " missing" : std::string()) +
                ": aggregate in " + (fs::path(out_dir) / "aggregate.md").string() + figure_note;
  return out;
}

}  // namespace issmpc

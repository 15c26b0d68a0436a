// Stage "control", its outputs: per pair the closed-loop series (physical units; the file's columns
// are closed_loop_csv.h's) and the figures of the paper's Figs. 4–5, all pairs overlaid, the
// summary's closed_loop section (deterministic numbers), the timing (wall clock) and the
// side-by-side table in the log.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "closed_loop_csv.h"
#include "control_stage.h"
#include "issmpc/plot.h"

namespace issmpc::internal {
namespace {

/// The plant's inputs and outputs, named for columns, axes and summary keys.
struct Names {
  std::vector<std::string> u_names, y_names, u_labels, y_labels;
  explicit Names(const PlantInfo& info, int nu, int ny) {
    // Axis labels "q3 [mL/s]", and just "pH" where the name is its own unit.
    auto label = [](const std::string& name, const std::string& unit) {
      return unit.empty() || unit == name ? name : name + " [" + unit + "]";
    };
    auto fill = [&](const std::vector<std::string>& names, const std::vector<std::string>& units, int n,
                    const std::string& fallback, std::vector<std::string>* out_names,
                    std::vector<std::string>* labels) {
      for (int j = 0; j < n; ++j) {
        const auto i = static_cast<std::size_t>(j);
        out_names->push_back(i < names.size() ? names[i] : fallback + (n > 1 ? std::to_string(j + 1) : ""));
        labels->push_back(label(out_names->back(), i < units.size() ? units[i] : ""));
      }
    };
    fill(info.input_names, info.input_units, nu, "u", &u_names, &u_labels);
    fill(info.output_names, info.output_units, ny, "y", &y_names, &y_labels);
  }
  int nu() const { return static_cast<int>(u_names.size()); }
  int ny() const { return static_cast<int>(y_names.size()); }
};

/// The overlay of every pair (the figure closed_loop_all.png): a panel per input, per output, per
/// output's estimate error and, with offset-free MPC, per output's disturbance estimate.
struct Overlay {
  std::vector<PlotPanel> u, y, e, d;
  std::vector<PlotPanel> parameters;  // the first drawn pair's (every pair has the same schedule)
  Eigen::VectorXd t;
  Eigen::MatrixXd ref;
  explicit Overlay(const Names& nm) {
    for (int j = 0; j < nm.nu(); ++j) u.emplace_back(nm.u_labels[j]);
    for (int j = 0; j < nm.ny(); ++j) {
      const std::string& y_name = nm.y_names[j];
      y.emplace_back(nm.y_labels[j]);
      e.emplace_back("estimate error " + y_name + "_hat - " + y_name);
      d.emplace_back("disturbance estimate d_hat [" + y_name + "]");
    }
  }
};

/// The disturbed parameters over time, one panel each (empty without disturbances).
std::vector<PlotPanel> ParameterPanels(const ClosedLoopTrace& tr, const Eigen::VectorXd& t) {
  std::vector<PlotPanel> panels;
  const int n = static_cast<int>(t.size());
  for (std::size_t c = 0; c < tr.parameter_names.size(); ++c) {
    panels.push_back(PlotPanel{"plant " + tr.parameter_names[c],
                               {{tr.parameter_names[c], t, tr.parameters.col(static_cast<Eigen::Index>(c)).head(n),
                                 "steps", "#8c564b", 1.5}}});
  }
  return panels;
}

/// Output j's panel of Fig. 4b: the plant output, the reference and the output bounds (the MPC's,
/// tightened, when they differ).
PlotPanel OutputPanel(const ControlSetup& s, const ClosedLoopTrace& tr, const Names& nm, int j,
                      const Eigen::VectorXd& t) {
  const int n = static_cast<int>(t.size());
  PlotPanel panel{nm.y_labels[j],
                  {{"plant output", t, tr.y.col(j).head(n), "lines", "#d62728", 1.5},
                   {"reference", t, tr.setpoint.col(j).head(n), "dotted", "#000000", 1.5}}};
  const double shift = s.output_shift_at(j);
  if (s.loop.output_max.size() > 0) {
    panel.series.push_back(
        {"output bound", t, Eigen::VectorXd::Constant(n, s.loop.output_max[j]), "dashed", "#555555", 1.0});
    if (shift > 0) {
      panel.series.push_back({"MPC bound (tightened)", t, Eigen::VectorXd::Constant(n, s.loop.output_max[j] - shift),
                              "dotted", "#2ca02c", 1.2});
    }
  }
  if (s.loop.output_min.size() > 0) {
    panel.series.push_back(
        {"output bound", t, Eigen::VectorXd::Constant(n, s.loop.output_min[j]), "dashed", "#555555", 1.0});
    if (shift > 0) {
      panel.series.push_back({"MPC bound (tightened)", t, Eigen::VectorXd::Constant(n, s.loop.output_min[j] + shift),
                              "dotted", "#2ca02c", 1.2});
    }
  }
  return panel;
}

/// Fig. 4 of one pair: a panel per input (with its bounds), per output (with the reference), per
/// output's disturbance estimate (offset-free MPC) and per disturbed parameter.
Figure PairFigure(const ControlSetup& s, const std::string& title, const ClosedLoopTrace& tr, const Names& nm,
                  const Eigen::VectorXd& t) {
  const int n = static_cast<int>(t.size());
  Figure f4;
  f4.title = title;
  for (int j = 0; j < nm.nu(); ++j) {
    f4.panels.push_back(
        PlotPanel{nm.u_labels[j],
                  {{"input", t, tr.u.col(j).head(n), "steps", "#d62728", 1.5},
                   {"lower bound", t, Eigen::VectorXd::Constant(n, s.plant_u_min[j]), "dashed", "#555555", 1.0},
                   {"upper bound", t, Eigen::VectorXd::Constant(n, s.plant_u_max[j]), "dashed", "#555555", 1.0}}});
  }
  for (int j = 0; j < nm.ny(); ++j) f4.panels.push_back(OutputPanel(s, tr, nm, j, t));
  if (s.loop.offset_free.enabled) {
    for (int j = 0; j < nm.ny(); ++j) {
      f4.panels.push_back(
          PlotPanel{"d_hat [" + nm.y_names[j] + "]",
                    {{"disturbance estimate", t, tr.disturbance_estimate.col(j).head(n), "lines", "#2ca02c", 1.5}}});
    }
  }
  for (PlotPanel& panel : ParameterPanels(tr, t)) f4.panels.push_back(std::move(panel));
  return f4;
}

/// Fig. 4 (inputs with their bounds; outputs with the reference) and Fig. 5 (ŷ vs plant output, a
/// panel per output) of one pair; its curves join the overlay.
void DrawPair(RunContext& ctx, const ControlSetup& s, int i, const ClosedLoopTrace& tr, const Names& nm, Overlay* ov) {
  static const char* kColors[] = {"#d62728", "#1f77b4", "#2ca02c", "#9467bd",
                                  "#ff7f0e", "#8c564b", "#e377c2", "#17becf"};
  const Pair& p = s.pairs[static_cast<std::size_t>(i)];
  const Scenario& sc = ctx.scenario;
  const int n = tr.samples_completed;
  const Eigen::VectorXd t = tr.time_s.head(n);
  ctx.DrawFigure(PairFigure(s, sc.name() + ": " + p.label() + " (paper Fig. 4)", tr, nm, t),
                 "closed_loop_" + p.file_stem());
  Figure f5;
  f5.title = sc.name() + ": " + p.label() + ", output estimate (paper Fig. 5)";
  for (int j = 0; j < nm.ny(); ++j) {
    f5.panels.push_back(PlotPanel{nm.y_labels[j],
                                  {{"observer estimate", t, tr.y_hat.col(j).head(n), "lines", "#d62728", 1.5},
                                   {"plant output", t, tr.y.col(j).head(n), "dotted", "#1f77b4", 1.8}}});
  }
  f5.panel_height_px = nm.ny() == 1 ? 420 : 330;
  ctx.DrawFigure(f5, "estimate_" + p.file_stem());
  const char* color = kColors[i % 8];
  for (int j = 0; j < nm.nu(); ++j) ov->u[j].series.push_back({p.label(), t, tr.u.col(j).head(n), "steps", color, 1.2});
  for (int j = 0; j < nm.ny(); ++j) {
    const Eigen::VectorXd y = tr.y.col(j).head(n);
    ov->y[j].series.push_back({p.label(), t, y, "lines", color, 1.2});
    ov->e[j].series.push_back({p.label(), t, tr.y_hat.col(j).head(n) - y, "lines", color, 1.2});
    if (s.loop.offset_free.enabled)
      ov->d[j].series.push_back({p.label(), t, tr.disturbance_estimate.col(j).head(n), "lines", color, 1.2});
  }
  if (ov->t.size() == 0) {
    ov->parameters = ParameterPanels(tr, t);
    ov->t = t;
    ov->ref = tr.setpoint.topRows(n);
  }
}

/// A value per channel: the number itself for one channel, else a list (summary.json).
nlohmann::json PerChannel(const Eigen::VectorXd& v) {
  if (v.size() == 1) return v[0];
  return std::vector<double>(v.data(), v.data() + v.size());
}

/// A number, or null for NaN (a time that never came: settling, rejection, convergence).
nlohmann::json NumberOrNull(double v) { return std::isnan(v) ? nlohmann::json(nullptr) : nlohmann::json(v); }

/// A list of a vector's entries (NaN as null).
nlohmann::json ListOf(const Eigen::VectorXd& v) {
  nlohmann::json out = nlohmann::json::array();
  for (Eigen::Index j = 0; j < v.size(); ++j)
    out.push_back(std::isnan(v[j]) ? nlohmann::json(nullptr) : nlohmann::json(v[j]));
  return out;
}

nlohmann::json SegmentsJson(const ClosedLoopMetrics& m) {
  nlohmann::json segs = nlohmann::json::array();
  for (const auto& sg : m.segments) {
    segs.push_back({{"setpoint", PerChannel(sg.setpoint)},
                    {"start_s", sg.start_s},
                    {"end_s", sg.end_s},
                    {"iae", sg.iae},
                    {"ise", sg.ise},
                    {"rmse", sg.rmse},
                    {"offset", sg.offset},
                    {"settling_time_s",
                     std::isnan(sg.settling_time_s) ? nlohmann::json(nullptr) : nlohmann::json(sg.settling_time_s)},
                    {"iae_per_output", ListOf(sg.iae_per_output)},
                    {"rmse_per_output", ListOf(sg.rmse_per_output)},
                    {"offset_per_output", ListOf(sg.offset_per_output)}});
  }
  return segs;
}

/// The intervals between set-point changes and disturbances: offset, rejection time, worst error.
nlohmann::json IntervalsJson(const ClosedLoopMetrics& m) {
  nlohmann::json out = nlohmann::json::array();
  for (const IntervalMetrics& iv : m.intervals) {
    out.push_back({{"start_s", iv.start_s},
                   {"end_s", iv.end_s},
                   {"segment", iv.segment},
                   {"disturbance", iv.disturbance >= 0 ? nlohmann::json(iv.disturbance) : nlohmann::json(nullptr)},
                   {"offset", iv.offset},
                   {"offset_per_output", ListOf(iv.offset_per_output)},
                   {"max_abs_error", iv.max_abs_error},
                   {"rejection_time_s",
                    std::isnan(iv.rejection_time_s) ? nlohmann::json(nullptr) : nlohmann::json(iv.rejection_time_s)}});
  }
  return out;
}

/// The pair's summary entry (deterministic numbers, into *pj) and its timing entry (wall clock).
nlohmann::json PairSummary(const PairRun& run, const Names& nm, bool offset_free, bool has_band, nlohmann::json* pj) {
  const ClosedLoopTrace& tr = run.trace;
  const ClosedLoopMetrics& m = run.metrics;
  nlohmann::json design = {{"description", run.design.description}};
  nlohmann::json design_timing = nlohmann::json::object();
  for (const auto& [name, value] : run.design.values) {
    // Wall-clock figures (e.g. design_time_s) go to timing: summary numbers must repeat run after run.
    const bool is_time = name.size() >= 7 && name.compare(name.size() - 7, 7, "_time_s") == 0;
    (is_time ? design_timing : design)[name] = value;
  }
  (*pj)["complete"] = tr.complete();
  (*pj)["samples"] = tr.samples_completed;
  if (!tr.complete()) {
    (*pj)["plant_failure"] = {{"status", ToString(tr.plant_result.status)},
                              {"time_s", tr.plant_result.time_s},
                              {"message", tr.plant_result.message}};
  }
  (*pj)["observer_design"] = design;
  (*pj)["iae"] = m.iae;
  (*pj)["ise"] = m.ise;
  (*pj)["rmse"] = m.rmse;
  (*pj)["max_abs_offset"] = m.max_abs_offset;
  (*pj)["input_bound_violations"] = m.input_bound_violations;
  (*pj)["estimation_rmse"] = m.estimation_rmse;
  (*pj)["estimation_max_abs"] = m.estimation_max_abs;
  (*pj)["estimation_rmse_whole_run"] = NumberOrNull(m.estimation_rmse_whole_run);
  (*pj)["estimation_time_to_band_s"] = NumberOrNull(m.estimation_time_to_band_s);
  (*pj)["estimation_rmse_converged"] = NumberOrNull(m.estimation_rmse_converged);
  nlohmann::json per_output = nlohmann::json::object();  // each output's own, by name
  for (int j = 0; j < nm.ny(); ++j) {
    per_output[nm.y_names[j]] = {
        {"iae", m.iae_per_output[j]},
        {"rmse", m.rmse_per_output[j]},
        {"max_abs_offset", m.max_abs_offset_per_output[j]},
        {"estimation_rmse", m.estimation_rmse_per_output[j]},
        {"estimation_rmse_whole_run", NumberOrNull(m.estimation_rmse_whole_run_per_output[j])},
        {"estimation_time_to_band_s", NumberOrNull(m.estimation_time_to_band_s_per_output[j])},
        {"estimation_rmse_converged", NumberOrNull(m.estimation_rmse_converged_per_output[j])}};
  }
  (*pj)["per_output"] = per_output;
  (*pj)["solves"] = m.solves;
  (*pj)["failures"] = m.failures;
  (*pj)["fallbacks"] = m.fallbacks;
  nlohmann::json by_status = nlohmann::json::object();
  for (const auto& [name, count] : m.failures_by_status) by_status[name] = count;
  (*pj)["failures_by_status"] = by_status;
  (*pj)["observer_failures"] = m.observer_failures;
  (*pj)["input_replacements"] = m.input_replacements;
  (*pj)["iterations_median"] = m.iterations_median;
  (*pj)["iterations_max"] = m.iterations_max;
  (*pj)["segments"] = SegmentsJson(m);
  if (!m.intervals.empty()) {
    (*pj)["intervals"] = IntervalsJson(m);
    (*pj)["max_abs_offset_after_disturbance"] = m.max_abs_offset_after_disturbance;
  }
  if (has_band) {
    (*pj)["output_band_violations"] = m.output_band_violations;
    (*pj)["output_band_max_excursion"] = m.output_band_max_excursion;
  }
  if (offset_free) {
    (*pj)["target_clamps"] = m.target_clamps;
    (*pj)["disturbance_estimator"] = tr.disturbance_estimator;
  }
  (*pj)["events"] = tr.events.size() > 20
                        ? nlohmann::json(std::vector<std::string>(tr.events.begin(), tr.events.begin() + 20))
                        : nlohmann::json(tr.events);
  (*pj)["events_total"] = tr.events.size();
  return {{"solve_time_median_s", m.solve_time_median_s},
          {"solve_time_p95_s", m.solve_time_p95_s},
          {"solve_time_max_s", m.solve_time_max_s},
          {"observer_time_median_s", NumberOrNull(m.observer_time_median_s)},
          {"observer_time_p95_s", NumberOrNull(m.observer_time_p95_s)},
          {"observer_time_max_s", NumberOrNull(m.observer_time_max_s)},
          {"wall_time_s", run.wall_time_s},
          {"observer_design", design_timing}};
}

/// The pair's faults and an incomplete run, in the log.
void LogPairFaults(RunContext& ctx, const Pair& p, const ClosedLoopTrace& tr, const ClosedLoopMetrics& m, int T) {
  if (m.failures > 0 || m.observer_failures > 0 || m.input_replacements > 0) {
    std::string kinds;
    for (const auto& [name, count] : m.failures_by_status)
      kinds += (kinds.empty() ? "" : ", ") + name + " " + std::to_string(count);
    ctx.Log("control: " + p.label() + ": " + std::to_string(m.failures) + " unusable solve(s)" +
            (kinds.empty() ? "" : " (" + kinds + ")") + ", " + std::to_string(m.fallbacks) + " fallback(s), " +
            std::to_string(m.observer_failures) + " observer failure(s) recovered, " +
            std::to_string(m.input_replacements) + " input replacement(s)");
  }
  if (!tr.complete()) {
    ctx.Log("control: " + p.label() + ": INCOMPLETE: the plant failed at t = " + Num(tr.plant_result.time_s, 8) +
            " s (" + ToString(tr.plant_result.status) + ": " + tr.plant_result.message + "); " +
            std::to_string(tr.samples_completed) + " of " + std::to_string(T) + " samples kept in " +
            ClosedLoopCsvName(p.observer, p.solver));
  }
}

/// summary.closed_loop: the settings, the terminal weight, the equilibria and every pair.
nlohmann::json ClosedLoopSummary(const ControlResults& r, const nlohmann::json& pairs_json) {
  const ControlSetup& s = r.setup;
  const Normalization& norm = r.normalization;
  const std::vector<ModelEquilibrium>& eq = r.equilibria;
  nlohmann::json incomplete = nlohmann::json::array();
  for (std::size_t i = 0; i < r.runs.size(); ++i) {
    const PairRun& run = r.runs[i];
    if (!run.error.empty() || !run.trace.complete()) incomplete.push_back(s.pairs[i].label());
  }
  // A class's own terminal weight (the LSTM: the paper's P on Δ, docs/paper-notes.md#terminal-weight)
  // is target-independent and reports its own figures; the default ingredient is the linearisation's
  // at each target.
  const TerminalWeight own = ComputeModelTerminalWeight(r.model, s.mpc.Q, nullptr);
  const bool class_weight = !own.depends_on_target;
  nlohmann::json eq_json = nlohmann::json::array();
  for (std::size_t i = 0; i < eq.size(); ++i) {
    Eigen::VectorXd ub;
    norm.DenormalizeU(eq[i].u, &ub);
    eq_json.push_back({{"setpoint", PerChannel(s.loop.setpoints.row(static_cast<Eigen::Index>(i)).transpose())},
                       {"u_bar", PerChannel(ub)},
                       {"u_bar_normalized", PerChannel(eq[i].u)}});
    if (!class_weight) {
      const TerminalWeight w = ComputeModelTerminalWeight(r.model, s.mpc.Q, &eq[i]);
      eq_json.back()["terminal_weight_kind"] = w.kind;
      eq_json.back()["terminal_lyapunov_max_eigenvalue"] = w.lyapunov_max_eigenvalue;
    }
  }
  nlohmann::json out = {
      {"horizon_steps", s.mpc.horizon_steps}, {"start_time_s", s.loop.start_time_s}, {"samples", r.samples}};
  if (class_weight && !own.figures_json.empty()) {  // the class reports its own weight's figures
    out.update(nlohmann::json::parse(own.figures_json));
  } else {
    out["model_class"] = r.model.class_name();
    if (class_weight) {
      out["terminal_weight_kind"] = own.kind;
      out["terminal_lyapunov_max_eigenvalue"] = own.lyapunov_max_eigenvalue;
    } else {
      out["terminal_weight_kind"] =
          eq.empty() ? std::string("none") : eq_json.front()["terminal_weight_kind"].get<std::string>();
    }
    out["exact_hessian"] = r.model.MakeHorizonKernel(1)->has_second_order();
  }
  out["equilibria"] = eq_json;
  out["estimation_band"] = s.loop.estimation_band;
  if (s.loop.offset_free.enabled) out["offset_free"] = {{"filter_gain", s.loop.offset_free.filter_gain}};
  if (s.has_output_bounds()) {
    auto list = [&s](const Eigen::VectorXd& v, double sign) {
      std::vector<double> out;
      for (Eigen::Index j = 0; j < v.size(); ++j) out.push_back(v[j] + sign * s.output_shift_at(static_cast<int>(j)));
      return out;
    };
    out["output_bounds"] = {{"min", list(s.loop.output_min, 0.0)},
                            {"max", list(s.loop.output_max, 0.0)},
                            {"tightening", s.tighten_by_rho_w ? "rho_w" : "none"},
                            {"shift", PerChannel(s.output_shift)},
                            {"mpc_min", list(s.loop.output_min, 1.0)},
                            {"mpc_max", list(s.loop.output_max, -1.0)}};
  }
  if (!s.loop.disturbances.empty()) {
    nlohmann::json d = nlohmann::json::array();
    for (const PlantDisturbance& x : s.loop.disturbances) {
      d.push_back({{"parameter", x.parameter}, {"value", x.value}, {"at_s", x.at_s}, {"ramp_s", x.ramp_s}});
    }
    out["disturbances"] = d;
  }
  if (!s.plant_parameters.empty()) {
    nlohmann::json mm = nlohmann::json::object();
    for (const auto& [name, value] : s.plant_parameters) mm[name] = value;
    out["plant_parameters"] = mm;
  }
  out["complete"] = incomplete.empty();
  out["incomplete_pairs"] = incomplete;
  out["pairs"] = pairs_json;
  return out;
}

/// With disturbances: per pair the offset of each interval (set-point change or disturbance) and the
/// worst after the first disturbance.
void LogIntervals(RunContext& ctx, const ControlResults& r) {
  if (r.setup.loop.disturbances.empty()) return;
  ctx.Log(
      "control: offset per interval (mean y - setpoint over its last control.offset_window_s; * = starts with a "
      "disturbance)");
  for (std::size_t i = 0; i < r.runs.size(); ++i) {
    const PairRun& run = r.runs[i];
    if (!run.error.empty()) continue;
    std::string text;
    for (const IntervalMetrics& iv : run.metrics.intervals) {
      text += " " + Num(iv.start_s) + (iv.disturbance >= 0 ? "*" : "") + ": " + Num(iv.offset, 2);
    }
    ctx.Log("  " + r.setup.pairs[i].label() + ": max |offset| after a disturbance " +
            Num(run.metrics.max_abs_offset_after_disturbance, 3) + ";" + text);
  }
}

/// With several outputs: per pair each output's IAE and largest segment offset.
void LogPerOutput(RunContext& ctx, const ControlResults& r, const Names& nm) {
  if (nm.ny() == 1) return;
  ctx.Log("control: per output (IAE; max |offset| over the segments)");
  for (std::size_t i = 0; i < r.runs.size(); ++i) {
    const PairRun& run = r.runs[i];
    if (!run.error.empty()) continue;
    std::string text;
    for (int j = 0; j < nm.ny(); ++j) {
      text += (j ? "; " : " ") + nm.y_names[j] + ": " + Num(run.metrics.iae_per_output[j], 4) + ", " +
              Num(run.metrics.max_abs_offset_per_output[j], 3);
    }
    ctx.Log("  " + r.setup.pairs[i].label() + ":" + text);
  }
}

/// `format` of v, or `nan_text` for NaN (a time that never came).
std::string FormatOr(const char* format, double v, const char* nan_text) {
  if (std::isnan(v)) return nan_text;
  char buf[40];
  std::snprintf(buf, sizeof(buf), format, v);
  return buf;
}

/// The estimate of each pair (docs/paper-notes.md#estimation-metrics) and its observer's update times.
void LogEstimation(RunContext& ctx, const ControlResults& r, int label_width) {
  const ClosedLoopSettings& loop = r.setup.loop;
  ctx.Log(
      "control: estimation (e = y_hat - y on the noise-free plant output from t = 0; converged once |e| stays "
      "within control.estimation_band = " +
      Num(loop.estimation_band) + " for control.estimation_dwell_s = " + Num(loop.estimation_dwell_s) +
      " s; RMSE conv. from then to the end; observer update times in us)");
  char line[512];
  std::snprintf(line, sizeof(line), "  %-*s %10s %10s %10s %9s %8s %8s", label_width, "pair", "RMSE all", "to band s",
                "RMSE conv", "est.RMSE", "med us", "p95 us");
  ctx.Log(line);
  for (std::size_t i = 0; i < r.runs.size(); ++i) {
    const PairRun& run = r.runs[i];
    if (!run.error.empty()) continue;
    const ClosedLoopMetrics& m = run.metrics;
    std::snprintf(line, sizeof(line), "  %-*s %10.4f %10s %10s %9.4f %8.2f %8.2f", label_width,
                  r.setup.pairs[i].label().c_str(), m.estimation_rmse_whole_run,
                  FormatOr("%.0f", m.estimation_time_to_band_s, "never").c_str(),
                  FormatOr("%.4f", m.estimation_rmse_converged, "-").c_str(), m.estimation_rmse,
                  1e6 * m.observer_time_median_s, 1e6 * m.observer_time_p95_s);
    ctx.Log(line);
  }
}

/// The side-by-side table in the log.
void LogTable(RunContext& ctx, const ControlResults& r, const Names& nm) {
  const ControlSetup& s = r.setup;
  ctx.Log("control: side by side (" + Join(nm.y_names) +
          " tracking error on the noise-free plant output, summed over the outputs; solve times in ms)");
  char line[512];
  int label_width = 26;  // wide enough for the longest pair label
  for (const auto& pair : s.pairs) label_width = std::max(label_width, static_cast<int>(pair.label().size()));
  std::snprintf(line, sizeof(line), "  %-*s %9s %7s %10s %9s %7s %7s %7s %6s %5s %5s %5s", label_width, "pair", "IAE",
                "RMSE", "max|off|", "est.RMSE", "med ms", "p95 ms", "max ms", "iters", "fail", "fallb", "obsf");
  ctx.Log(line);
  for (std::size_t i = 0; i < r.runs.size(); ++i) {
    const PairRun& run = r.runs[i];
    if (!run.error.empty()) continue;
    const ClosedLoopMetrics& m = run.metrics;
    std::snprintf(line, sizeof(line), "  %-*s %9.1f %7.3f %10.3f %9.3f %7.2f %7.2f %7.2f %6.0f %5d %5d %5d%s",
                  label_width, s.pairs[i].label().c_str(), m.iae, m.rmse, m.max_abs_offset, m.estimation_rmse,
                  1e3 * m.solve_time_median_s, 1e3 * m.solve_time_p95_s, 1e3 * m.solve_time_max_s, m.iterations_median,
                  m.failures, m.fallbacks, m.observer_failures, run.trace.complete() ? "" : "  INCOMPLETE");
    ctx.Log(line);
  }
  LogEstimation(ctx, r, label_width);
  LogPerOutput(ctx, r, nm);
  LogIntervals(ctx, r);
}

}  // namespace

bool WriteControlOutputs(RunContext& ctx, const ControlResults& r) {
  const ControlSetup& s = r.setup;
  const Names nm(r.plant_info, static_cast<int>(s.plant_u_min.size()), static_cast<int>(s.loop.setpoints.cols()));
  nlohmann::json pairs_json = nlohmann::json::array();
  nlohmann::json timing_json = nlohmann::json::object();
  Figure overlay;
  overlay.title = ctx.scenario.name() + ": closed loop, all pairs";
  Overlay ov(nm);
  bool any_failed = false;
  for (std::size_t i = 0; i < r.runs.size(); ++i) {
    const Pair& p = s.pairs[i];
    const PairRun& run = r.runs[i];
    nlohmann::json pj = {{"pair", p.label()},
                         {"observer", p.observer},
                         {"solver", p.solver},
                         {"observer_plugin", p.observer_plugin},
                         {"solver_plugin", p.solver_plugin}};
    if (!run.error.empty()) {
      any_failed = true;
      pj["error"] = run.error;
      pairs_json.push_back(pj);
      ctx.Log("control: " + p.label() + ": " + run.error);
      continue;
    }
    WriteClosedLoopCsv(ctx.Path(ClosedLoopCsvName(p.observer, p.solver)), run.trace, nm.u_names, nm.y_names,
                       s.loop.offset_free.enabled);
    DrawPair(ctx, s, static_cast<int>(i), run.trace, nm, &ov);
    timing_json[p.label()] = PairSummary(run, nm, s.loop.offset_free.enabled, s.has_output_bounds(), &pj);
    pairs_json.push_back(pj);
    LogPairFaults(ctx, p, run.trace, run.metrics, r.samples);
    if (!run.trace.complete()) any_failed = true;
  }
  if (ov.t.size() > 0) {
    for (int j = 0; j < nm.ny(); ++j)
      ov.y[j].series.push_back({"reference", ov.t, ov.ref.col(j), "dotted", "#000000", 1.5});
    overlay.panels = ov.u;
    overlay.panels.insert(overlay.panels.end(), ov.y.begin(), ov.y.end());
    overlay.panels.insert(overlay.panels.end(), ov.e.begin(), ov.e.end());
    if (s.loop.offset_free.enabled) overlay.panels.insert(overlay.panels.end(), ov.d.begin(), ov.d.end());
    for (PlotPanel& panel : ov.parameters) overlay.panels.push_back(std::move(panel));
    ctx.DrawFigure(overlay, "closed_loop_all");
  }
  ctx.summary["closed_loop"] = ClosedLoopSummary(r, pairs_json);
  ctx.timing["closed_loop"] = timing_json;
  LogTable(ctx, r, nm);
  return any_failed;
}

}  // namespace issmpc::internal

// Stage "control": the paper's closed-loop experiment (Section "Control", ERRATA.md item 13) for
// several (observer, MPC solver) pairs side by side on the same plant, set-points and measurement
// noise, with the tracking, estimation and solve-time metrics of each and the figures of the paper's
// Figs. 4–5.
//
// Faults (issue 6; closed_loop.h says what the loop does with each): every solver failure, fallback,
// observer failure and input replacement is counted per pair in summary.json
// (closed_loop.pairs[i].failures, .fallbacks, .failures_by_status, .observer_failures,
// .input_replacements; the first 20 events verbatim, events_total). A pair whose plant fails stops
// there: its CSV keeps the samples up to the failing one, whose plant_failed column is 1, and the
// summary says complete = false with plant_failure {status, time_s, message}; the other pairs run
// on. Such a run is still a finished run: summary.json is written (closed_loop.complete = false,
// closed_loop.incomplete_pairs lists the pairs) and `issmpc run` exits 0 — the exit status says
// whether the run finished, the summary says what it found. A pair that cannot run at all (the
// observer refuses the model, a plugin throws) is recorded with its error and is incomplete too.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <memory>
#include <set>
#include <string>

#include "issmpc/closed_loop.h"
#include "issmpc/error.h"
#include "issmpc/mpc.h"
#include "issmpc/observer.h"
#include "issmpc/parallel.h"
#include "issmpc/plot.h"
#include "issmpc/rng.h"
#include "issmpc/signal_io.h"
#include "run_context.h"

namespace issmpc::internal {
namespace {

constexpr std::uint64_t kControlNoiseStream = 0x50000;

struct Pair {
  std::string observer, solver;
  std::string label() const { return observer + "/" + solver; }
  std::string file_stem() const { return observer + "+" + solver; }
};

std::vector<Pair> ParsePairs(const Scenario& sc, const PluginRegistry& registry) {
  std::vector<Pair> pairs;
  std::set<std::string> seen;
  for (const auto& text : sc.values().GetStringList("control.pairs")) {
    const auto slash = text.find('/');
    if (slash == std::string::npos || slash == 0 || slash + 1 == text.size() ||
        text.find('/', slash + 1) != std::string::npos) {
      sc.Fail("control.pairs", "item '" + text + "' must be 'observer/solver', e.g. 'lstm_observer/ipopt'");
    }
    Pair p{text.substr(0, slash), text.substr(slash + 1)};
    try {
      registry.Descriptor(PluginCategory::kObserver, p.observer);
      registry.Descriptor(PluginCategory::kMpcSolver, p.solver);
    } catch (const InputError& e) {
      sc.Fail("control.pairs", "item '" + text + "': " + e.what());
    }
    if (!seen.insert(p.label()).second) sc.Fail("control.pairs", "lists '" + text + "' twice");
    pairs.push_back(p);
  }
  return pairs;
}

// One value for all, or one per item.
Eigen::VectorXd Expand(const Scenario& sc, const std::string& key, int n, bool positive) {
  const auto& v = sc.values().GetDoubleList(key);
  if (v.size() != 1 && static_cast<int>(v.size()) != n) {
    sc.Fail(key, "has " + std::to_string(v.size()) + " value(s); give one for all or " + std::to_string(n));
  }
  Eigen::VectorXd out(n);
  for (int i = 0; i < n; ++i) {
    out[i] = v.size() == 1 ? v[0] : v[static_cast<std::size_t>(i)];
    if (positive && !(out[i] > 0)) sc.Fail(key, "values must be > 0 (got " + Num(out[i]) + ")");
  }
  return out;
}

std::string Unit(const std::vector<std::string>& units, std::size_t i) {
  return i < units.size() && !units[i].empty() ? " " + units[i] : "";
}

// Everything the stage derives from the scenario and the plant, checked before any work.
struct ControlSetup {
  ClosedLoopSettings loop;
  MpcSettings mpc;
  MpcSolverBudget budget;
  std::vector<Pair> pairs;
  Eigen::VectorXd plant_u_min, plant_u_max;
};

ControlSetup MakeSetup(const Scenario& sc, const PluginRegistry& registry, int nx) {
  const auto& v = sc.values();
  ControlSetup s;
  s.pairs = ParsePairs(sc, registry);
  auto plant = registry.Create<Plant>(sc.plugin_name("plant"), sc.plugin_options("plant"));
  const int nu = plant->num_inputs(), ny = plant->num_outputs();
  s.plant_u_min = plant->info().input_min;
  s.plant_u_max = plant->info().input_max;
  const auto& sp = v.GetDoubleList("control.setpoints");
  if (sp.empty() || sp.size() % static_cast<std::size_t>(ny) != 0) {
    sc.Fail("control.setpoints", "needs at least one set-point of " + std::to_string(ny) + " value(s) each");
  }
  const int n_seg = static_cast<int>(sp.size()) / ny;
  s.loop.setpoints.resize(n_seg, ny);
  const auto ny_size = static_cast<std::size_t>(ny);
  for (int i = 0; i < n_seg; ++i)
    for (int j = 0; j < ny; ++j)
      s.loop.setpoints(i, j) = sp[static_cast<std::size_t>(i) * ny_size + static_cast<std::size_t>(j)];
  s.loop.sample_time_s = v.GetDouble("plant.sample_time_s");
  s.loop.start_time_s = v.GetDouble("control.start_time_s");
  s.loop.hold_times_s = Expand(sc, "control.hold_time_s", n_seg, true);
  for (int i = 0; i < n_seg; ++i) {
    if (s.loop.hold_times_s[i] < s.loop.sample_time_s) {
      sc.Fail("control.hold_time_s", "= " + Num(s.loop.hold_times_s[i]) + " s is shorter than one sample (" +
                                         Num(s.loop.sample_time_s) + " s)");
    }
  }
  const auto& u0 = v.GetDoubleList("control.initial_input");
  if (u0.empty()) {
    s.loop.initial_input = 0.5 * (s.plant_u_min + s.plant_u_max);
  } else {
    if (static_cast<int>(u0.size()) != nu) {
      sc.Fail("control.initial_input", "has " + std::to_string(u0.size()) + " value(s); the plant has " +
                                           std::to_string(nu) + " input(s)");
    }
    s.loop.initial_input = Eigen::Map<const Eigen::VectorXd>(u0.data(), nu);
    for (int j = 0; j < nu; ++j) {
      if (u0[j] < s.plant_u_min[j] || u0[j] > s.plant_u_max[j]) {
        sc.Fail("control.initial_input", "= " + Num(u0[j]) + " is outside the plant's input range [" +
                                             Num(s.plant_u_min[j]) + ", " + Num(s.plant_u_max[j]) + "]");
      }
    }
  }
  s.loop.settling_band = v.GetDouble("control.settling_band");
  s.loop.offset_window_s = v.GetDouble("control.offset_window_s");
  const std::string problem = s.loop.Validate(nu, ny);
  if (!problem.empty()) sc.Fail("control", problem);

  s.mpc.horizon_steps = static_cast<int>(v.GetInt("mpc.horizon_steps"));
  s.mpc.Q = Expand(sc, "mpc.q_diagonal", 2 * nx, true).asDiagonal();
  s.mpc.R = Expand(sc, "mpc.r_diagonal", nu, true).asDiagonal();
  s.budget.max_iterations = static_cast<int>(v.GetInt("mpc.max_iterations"));
  s.budget.max_time_s = v.GetDouble("mpc.max_solve_time_s");
  s.budget.tolerance = v.GetDouble("mpc.tolerance");
  return s;
}

// The LSTM's steady-state output over a grid of constant inputs (SISO): the reachable set-points.
struct SteadyStateMap {
  Eigen::VectorXd u, y;  // physical
};
SteadyStateMap MapSteadyStates(const LstmModelFile& mf, double u_lo, double u_hi, int n) {
  SteadyStateMap m;
  m.u = Eigen::VectorXd::LinSpaced(n, u_lo, u_hi);
  m.y.resize(n);
  const LstmModel& model = mf.model;
  for (int i = 0; i < n; ++i) {
    Eigen::MatrixXd u_phys(1, 1);
    u_phys(0, 0) = m.u[i];
    const Eigen::VectorXd un = mf.normalization.NormalizeU(u_phys).row(0).transpose();
    const Eigen::VectorXd chi = LstmSteadyState(model, un);
    Eigen::VectorXd yn(model.ny());
    model.Output(chi.tail(model.nx()), yn);
    Eigen::MatrixXd yn_m(1, model.ny());
    yn_m.row(0) = yn.transpose();
    m.y[i] = mf.normalization.DenormalizeY(yn_m)(0, 0);
  }
  return m;
}

// Every set-point must be an equilibrium output of the LSTM with the input inside the plant's range.
std::vector<LstmEquilibrium> Equilibria(const Scenario& sc, const LstmModelFile& mf, const ControlSetup& s,
                                        const PlantInfo& info) {
  const Normalization& norm = mf.normalization;
  Eigen::VectorXd u_min_n, u_max_n;
  norm.NormalizeU(s.plant_u_min, &u_min_n);
  norm.NormalizeU(s.plant_u_max, &u_max_n);
  std::vector<LstmEquilibrium> eq;
  for (int i = 0; i < s.loop.setpoints.rows(); ++i) {
    const Eigen::MatrixXd y_phys = s.loop.setpoints.row(i);
    const Eigen::VectorXd y_n = norm.NormalizeY(y_phys).row(0).transpose();
    try {
      eq.push_back(ComputeEquilibrium(mf.model, y_n, u_min_n, u_max_n));
    } catch (const InputError& e) {
      std::string range;
      if (mf.model.nu() == 1 && mf.model.ny() == 1) {
        const SteadyStateMap m = MapSteadyStates(mf, s.plant_u_min[0], s.plant_u_max[0], 201);
        range = "; with " + (info.input_names.empty() ? std::string("u") : info.input_names[0]) + " in [" +
                Num(s.plant_u_min[0]) + ", " + Num(s.plant_u_max[0]) + "]" + Unit(info.input_units, 0) +
                " the LSTM's steady-state output spans [" + Num(m.y.minCoeff()) + ", " + Num(m.y.maxCoeff()) + "]" +
                Unit(info.output_units, 0);
      }
      sc.Fail("control.setpoints", "set-point " + std::to_string(i) + " = " + Num(y_phys(0, 0)) +
                                       Unit(info.output_units, 0) + " is not reachable by the model" + range + " (" +
                                       e.what() + ")");
    }
  }
  return eq;
}

}  // namespace

void ValidateControlStage(const Scenario& sc, const PluginRegistry& registry, const std::optional<LstmModelFile>& model) {
  if (!sc.HasStage("identification")) {
    sc.Fail("stages", "lists 'control' without 'identification': the MPC needs a model (use identification.model_file to load one)");
  }
  const int nx = model ? model->model.nx() : static_cast<int>(sc.values().GetInt("identification.nx"));
  const ControlSetup s = MakeSetup(sc, registry, nx);
  if (model) {  // a loaded model can be checked now, before the run folder exists
    const LstmCertificate cert = Certify(model->model, 1.0);
    if (!cert.delta_iss) {
      sc.Fail("identification.model_file", "= " + sc.values().GetString("identification.model_file") +
                                               ": the model is not δISS (r1 = " + Num(cert.r1) + ", r2 = " +
                                               Num(cert.r2) +
                                               "): the MPC's terminal weight (ERRATA.md item 12) and the observer "
                                               "theory need ρ(A_δ) < 1; train it with the δISS penalty");
    }
    auto plant = registry.Create<Plant>(sc.plugin_name("plant"), sc.plugin_options("plant"));
    Equilibria(sc, *model, s, plant->info());
  }
}

void RunControlStage(RunContext& ctx) {
  const auto t0 = std::chrono::steady_clock::now();
  const Scenario& sc = ctx.scenario;
  const auto& v = sc.values();
  const LstmModelFile& mf = *ctx.model;
  const LstmModel& model = mf.model;
  const Normalization& norm = mf.normalization;
  const LstmCertificate cert = Certify(model, 1.0);
  if (!cert.delta_iss) {
    throw InputError("control: the model is not δISS (r1 = " + Num(cert.r1) + ", r2 = " + Num(cert.r2) +
                     "): the MPC's terminal weight (ERRATA.md item 12) and the observer theory need ρ(A_δ) < 1");
  }
  ControlSetup s = MakeSetup(sc, ctx.registry, model.nx());
  auto proto = ctx.MakePlant();
  const PlantInfo& info = proto->info();
  const std::vector<LstmEquilibrium> eq = Equilibria(sc, mf, s, info);
  norm.NormalizeU(s.plant_u_min, &s.mpc.u_min);
  norm.NormalizeU(s.plant_u_max, &s.mpc.u_max);
  const int T = s.loop.num_samples();
  const int ny = proto->num_outputs();

  // One noise realisation for every pair.
  Eigen::MatrixXd noise = Eigen::MatrixXd::Zero(T, ny);
  if (v.GetBool("control.noise")) {
    const auto& std_list = v.GetDoubleList("plant.output_noise_std");
    Rng rng(static_cast<std::uint64_t>(sc.seed()), kControlNoiseStream);
    for (int k = 0; k < T; ++k)
      for (int j = 0; j < ny; ++j) {
        const double sd = std_list.empty() ? 0.0 : std_list[std_list.size() == 1 ? 0 : static_cast<std::size_t>(j)];
        noise(k, j) = rng.Normal(0.0, sd);
      }
  }
  // The plant starts at the steady state of the initial input; the observer from χ̂(0).
  Eigen::VectorXd x0;
  const PlantResult ss = proto->SteadyState(s.loop.initial_input, &x0);
  if (!ss.ok()) throw StageError("control: no steady state of the plant under the initial input: " + ss.message);
  Eigen::VectorXd chi0 = Eigen::VectorXd::Zero(model.state_dim());
  if (v.GetString("control.initial_estimate") == "model_steady_state") {
    Eigen::VectorXd u0_n;
    norm.NormalizeU(s.loop.initial_input, &u0_n);
    chi0 = LstmSteadyState(model, u0_n);
  }

  const int n_pairs = static_cast<int>(s.pairs.size());
  ctx.Log("control: " + std::to_string(n_pairs) + " (observer, solver) pair(s), " + std::to_string(T) +
          " samples (controller on at " + Num(s.loop.start_time_s) + " s, " +
          std::to_string(s.loop.setpoints.rows()) + " set-points), N = " + std::to_string(s.mpc.horizon_steps) +
          (v.GetBool("control.parallel_pairs") ? ", pairs in parallel" : ", pairs one after the other"));

  struct PairRun {
    std::string error;  // the pair could not run (observer refused, …)
    ObserverDesign design;
    TerminalWeight terminal;
    ClosedLoopTrace trace;
    ClosedLoopMetrics metrics;
    double wall_time_s = 0;
  };
  std::vector<PairRun> runs(static_cast<std::size_t>(n_pairs));
  Progress progress("control", n_pairs, ctx.progress_enabled());
  std::atomic<int> done{0};
  auto run_pair = [&](int i) {
    const auto tp = std::chrono::steady_clock::now();
    const Pair& p = s.pairs[static_cast<std::size_t>(i)];
    PairRun& run = runs[static_cast<std::size_t>(i)];
    auto plant = ctx.MakePlant();
    const PlantResult rr = plant->Reset(x0, 0.0);
    if (!rr.ok()) {
      run.error = "plant reset failed: " + rr.message;
      progress.Tick(++done);
      return;
    }
    auto observer = ctx.registry.Create<Observer>(p.observer, sc.plugin_set_options("observers", p.observer));
    const ObserverResult orr = observer->Initialize(model, chi0);
    if (!orr.ok()) {
      run.error = "observer '" + p.observer + "' refused the model (" + ToString(orr.status) + "): " + orr.message;
      progress.Tick(++done);
      return;
    }
    run.design = observer->design();
    auto solver = ctx.registry.Create<MpcSolver>(p.solver, sc.plugin_set_options("mpc_solvers", p.solver));
    MpcController controller(model, cert, s.mpc, solver.get(), s.budget);
    run.terminal = controller.terminal_weight();
    run.trace = RunClosedLoop(plant.get(), observer.get(), &controller, norm, s.loop, noise);
    run.metrics = ComputeClosedLoopMetrics(run.trace, s.loop, s.plant_u_min, s.plant_u_max);
    run.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - tp).count();
    progress.Tick(++done);
  };
  ParallelFor(n_pairs, v.GetBool("control.parallel_pairs") ? ctx.jobs() : 1, [&](int i) {
    // One pair's failure (a plugin that throws where no status is promised) must not stop the others.
    try {
      run_pair(i);
    } catch (const std::exception& e) {
      PairRun& run = runs[static_cast<std::size_t>(i)];
      run.error = std::string("the pair stopped: ") + e.what();
      run.trace = ClosedLoopTrace();
      progress.Tick(++done);
    }
  });
  progress.Finish();

  // ---- outputs: series, figures, summary, table ---------------------------------------------------
  const std::string u_name = info.input_names.empty() ? "u" : info.input_names[0];
  const std::string y_name = info.output_names.empty() ? "y" : info.output_names[0];
  const std::string u_unit = info.input_units.empty() ? "" : info.input_units[0];
  const std::string y_unit = info.output_units.empty() ? "" : info.output_units[0];
  nlohmann::json pairs_json = nlohmann::json::array();
  nlohmann::json timing_json = nlohmann::json::object();
  static const char* kColors[] = {"#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf"};
  Figure overlay;
  overlay.title = sc.name() + ": closed loop, all pairs";
  // Axis labels "q3 [mL/s]", and just "pH" where the name is its own unit.
  auto label = [](const std::string& name, const std::string& unit) {
    return unit.empty() || unit == name ? name : name + " [" + unit + "]";
  };
  const std::string u_label = label(u_name, u_unit), y_label = label(y_name, y_unit);
  PlotPanel ov_u{u_label, {}}, ov_y{y_label, {}}, ov_e{"estimate error " + y_name + "_hat - " + y_name, {}};
  Eigen::VectorXd ov_t, ov_ref;
  bool any_failed = false;
  for (int i = 0; i < n_pairs; ++i) {
    const Pair& p = s.pairs[static_cast<std::size_t>(i)];
    const PairRun& run = runs[static_cast<std::size_t>(i)];
    nlohmann::json pj = {{"pair", p.label()}, {"observer", p.observer}, {"solver", p.solver}};
    if (!run.error.empty()) {
      any_failed = true;
      pj["error"] = run.error;
      pairs_json.push_back(pj);
      ctx.Log("control: " + p.label() + ": " + run.error);
      continue;
    }
    const ClosedLoopTrace& tr = run.trace;
    const ClosedLoopMetrics& m = run.metrics;
    // Series (physical units).
    const int n = tr.samples_completed;
    // plant_failed = 1 marks the sample during which the plant failed: the last row of an incomplete series.
    Eigen::MatrixXd data(n, 12);
    for (int k = 0; k < n; ++k) {
      data.row(k) << tr.time_s[k], tr.setpoint(k, 0), tr.u(k, 0), tr.y(k, 0), tr.y_measured(k, 0), tr.y_hat(k, 0),
          tr.solve_time_s[k], tr.iterations[k],
          std::isnan(tr.solve_time_s[k]) ? -1.0 : static_cast<double>(tr.status[k]),
          static_cast<double>(tr.fallback[k]), static_cast<double>(tr.observer_failed[k]),
          (!tr.complete() && k == n - 1) ? 1.0 : 0.0;
    }
    WriteCsv(ctx.Path("closed_loop/" + p.file_stem() + ".csv"),
             {"time_s", "setpoint_" + y_name, u_name, y_name, y_name + "_measured", y_name + "_hat", "solve_time_s",
              "iterations", "solve_status", "fallback", "observer_failed", "plant_failed"},
             data);
    // Fig. 4 (a: input with its bounds; b: output with the reference) and Fig. 5 (ŷ vs plant output).
    const Eigen::VectorXd t = tr.time_s.head(n);
    const Eigen::VectorXd u = tr.u.col(0).head(n), y = tr.y.col(0).head(n), yh = tr.y_hat.col(0).head(n);
    const Eigen::VectorXd ref = tr.setpoint.col(0).head(n);
    Figure f4;
    f4.title = sc.name() + ": " + p.label() + " (paper Fig. 4)";
    f4.panels = {PlotPanel{u_label,
                           {{"input", t, u, "steps", "#d62728", 1.5},
                            {"lower bound", t, Eigen::VectorXd::Constant(n, s.plant_u_min[0]), "dashed", "#555555", 1.0},
                            {"upper bound", t, Eigen::VectorXd::Constant(n, s.plant_u_max[0]), "dashed", "#555555", 1.0}}},
                 PlotPanel{y_label,
                           {{"plant output", t, y, "lines", "#d62728", 1.5}, {"reference", t, ref, "dotted", "#000000", 1.5}}}};
    RenderFigure(f4, ctx.Path("figures/closed_loop_" + p.file_stem() + ".png"));
    Figure f5;
    f5.title = sc.name() + ": " + p.label() + ", output estimate (paper Fig. 5)";
    f5.panels = {PlotPanel{y_label,
                           {{"observer estimate", t, yh, "lines", "#d62728", 1.5},
                            {"plant output", t, y, "dotted", "#1f77b4", 1.8}}}};
    f5.panel_height_px = 420;
    RenderFigure(f5, ctx.Path("figures/estimate_" + p.file_stem() + ".png"));
    const char* color = kColors[i % 8];
    ov_u.series.push_back({p.label(), t, u, "steps", color, 1.2});
    ov_y.series.push_back({p.label(), t, y, "lines", color, 1.2});
    ov_e.series.push_back({p.label(), t, yh - y, "lines", color, 1.2});
    if (ov_t.size() == 0) {
      ov_t = t;
      ov_ref = ref;
    }
    // Summary (deterministic numbers) and timing (wall-clock).
    nlohmann::json segs = nlohmann::json::array();
    for (const auto& sg : m.segments) {
      segs.push_back({{"setpoint", sg.setpoint[0]},
                      {"start_s", sg.start_s},
                      {"end_s", sg.end_s},
                      {"iae", sg.iae},
                      {"ise", sg.ise},
                      {"rmse", sg.rmse},
                      {"offset", sg.offset},
                      {"settling_time_s", std::isnan(sg.settling_time_s) ? nlohmann::json(nullptr)
                                                                          : nlohmann::json(sg.settling_time_s)}});
    }
    nlohmann::json design = {{"description", run.design.description}};
    nlohmann::json design_timing = nlohmann::json::object();
    for (const auto& [name, value] : run.design.values) {
      // Wall-clock figures (e.g. design_time_s) go to timing: summary numbers must repeat run after run.
      const bool is_time = name.size() >= 7 && name.compare(name.size() - 7, 7, "_time_s") == 0;
      (is_time ? design_timing : design)[name] = value;
    }
    pj["complete"] = tr.complete();
    pj["samples"] = tr.samples_completed;
    if (!tr.complete()) {
      pj["plant_failure"] = {{"status", ToString(tr.plant_result.status)},
                             {"time_s", tr.plant_result.time_s},
                             {"message", tr.plant_result.message}};
    }
    pj["observer_design"] = design;
    pj["iae"] = m.iae;
    pj["ise"] = m.ise;
    pj["rmse"] = m.rmse;
    pj["max_abs_offset"] = m.max_abs_offset;
    pj["input_bound_violations"] = m.input_bound_violations;
    pj["estimation_rmse"] = m.estimation_rmse;
    pj["estimation_max_abs"] = m.estimation_max_abs;
    pj["solves"] = m.solves;
    pj["failures"] = m.failures;
    pj["fallbacks"] = m.fallbacks;
    nlohmann::json by_status = nlohmann::json::object();
    for (const auto& [name, count] : m.failures_by_status) by_status[name] = count;
    pj["failures_by_status"] = by_status;
    pj["observer_failures"] = m.observer_failures;
    pj["input_replacements"] = m.input_replacements;
    pj["iterations_median"] = m.iterations_median;
    pj["iterations_max"] = m.iterations_max;
    pj["segments"] = segs;
    pj["events"] = tr.events.size() > 20 ? nlohmann::json(std::vector<std::string>(tr.events.begin(), tr.events.begin() + 20))
                                        : nlohmann::json(tr.events);
    pj["events_total"] = tr.events.size();
    pairs_json.push_back(pj);
    timing_json[p.label()] = {{"solve_time_median_s", m.solve_time_median_s},
                              {"solve_time_p95_s", m.solve_time_p95_s},
                              {"solve_time_max_s", m.solve_time_max_s},
                              {"wall_time_s", run.wall_time_s},
                              {"observer_design", design_timing}};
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
      any_failed = true;
      ctx.Log("control: " + p.label() + ": INCOMPLETE: the plant failed at t = " + Num(tr.plant_result.time_s, 8) +
              " s (" + ToString(tr.plant_result.status) + ": " + tr.plant_result.message + "); " + std::to_string(n) +
              " of " + std::to_string(T) + " samples kept in closed_loop/" + p.file_stem() + ".csv");
    }
  }
  nlohmann::json incomplete = nlohmann::json::array();
  for (int i = 0; i < n_pairs; ++i) {
    const PairRun& run = runs[static_cast<std::size_t>(i)];
    if (!run.error.empty() || !run.trace.complete()) incomplete.push_back(s.pairs[static_cast<std::size_t>(i)].label());
  }
  if (!ov_y.series.empty()) {
    ov_y.series.push_back({"reference", ov_t, ov_ref, "dotted", "#000000", 1.5});
    overlay.panels = {ov_u, ov_y, ov_e};
    RenderFigure(overlay, ctx.Path("figures/closed_loop_all.png"));
  }
  nlohmann::json eq_json = nlohmann::json::array();
  for (std::size_t i = 0; i < eq.size(); ++i) {
    Eigen::MatrixXd ub(1, eq[i].u.size());
    ub.row(0) = eq[i].u.transpose();
    eq_json.push_back({{"setpoint", s.loop.setpoints(static_cast<Eigen::Index>(i), 0)},
                       {"u_bar", norm.DenormalizeU(ub)(0, 0)},
                       {"u_bar_normalized", eq[i].u[0]}});
  }
  const TerminalWeight tw = ComputeTerminalWeight(cert.A_delta, s.mpc.Q.diagonal().maxCoeff());
  ctx.summary["closed_loop"] = {{"horizon_steps", s.mpc.horizon_steps},
                                {"start_time_s", s.loop.start_time_s},
                                {"samples", T},
                                {"terminal_weight_P", {{tw.P(0, 0), tw.P(0, 1)}, {tw.P(1, 0), tw.P(1, 1)}}},
                                {"terminal_lyapunov_max_eigenvalue", tw.lyapunov_max_eigenvalue},
                                {"equilibria", eq_json},
                                {"complete", incomplete.empty()},
                                {"incomplete_pairs", incomplete},
                                {"pairs", pairs_json}};
  ctx.timing["closed_loop"] = timing_json;

  // The side-by-side table.
  ctx.Log("control: side by side (" + y_name + " tracking error on the noise-free plant output; solve times in ms)");
  char line[512];
  int label_width = 26;  // wide enough for the longest pair label
  for (const auto& pair : s.pairs) label_width = std::max(label_width, static_cast<int>(pair.label().size()));
  std::snprintf(line, sizeof(line), "  %-*s %9s %7s %10s %9s %7s %7s %7s %6s %5s %5s %5s", label_width, "pair", "IAE", "RMSE",
                "max|off|", "est.RMSE", "med ms", "p95 ms", "max ms", "iters", "fail", "fallb", "obsf");
  ctx.Log(line);
  for (int i = 0; i < n_pairs; ++i) {
    const PairRun& run = runs[static_cast<std::size_t>(i)];
    if (!run.error.empty()) continue;
    const ClosedLoopMetrics& m = run.metrics;
    std::snprintf(line, sizeof(line), "  %-*s %9.1f %7.3f %10.3f %9.3f %7.2f %7.2f %7.2f %6.0f %5d %5d %5d%s",
                  label_width, s.pairs[static_cast<std::size_t>(i)].label().c_str(), m.iae, m.rmse, m.max_abs_offset,
                  m.estimation_rmse, 1e3 * m.solve_time_median_s, 1e3 * m.solve_time_p95_s, 1e3 * m.solve_time_max_s,
                  m.iterations_median, m.failures, m.fallbacks, m.observer_failures,
                  run.trace.complete() ? "" : "  INCOMPLETE");
    ctx.Log(line);
  }
  ctx.timing["control_s"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ctx.Log("control: done in " + Num(ctx.timing["control_s"].get<double>(), 3) + " s" +
          (any_failed ? " (some pairs did not complete: see above and summary.json)" : ""));
}

}  // namespace issmpc::internal

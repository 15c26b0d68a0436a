// Stage "control": the paper's closed-loop experiment (Section "Control", docs/paper-notes.md#mpc-paper-test) for
// several (observer, MPC solver) pairs side by side on the same plant, set-points and measurement
// noise, with the tracking, estimation and solve-time metrics of each and the figures of the paper's
// Figs. 4–5.
//
// Faults (closed_loop.h says what the loop does with each): every solver failure, fallback,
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
#include <map>
#include <memory>
#include <set>
#include <stdexcept>
#include <string>

#include "issmpc/closed_loop.h"
#include "issmpc/error.h"
#include "issmpc/mpc.h"
#include "issmpc/observer.h"
#include "issmpc/parallel.h"
#include "issmpc/rng.h"
#include "control_stage.h"
#include "run_context.h"

namespace issmpc::internal {
namespace {

constexpr std::uint64_t kControlNoiseStream = 0x50000;

/// The plugin behind instance `name` of `section` (a plugin's own name, or an entry with `plugin:`);
/// an unknown name fails with the registry's message (known plugins, closest name) and the instances.
std::string InstancePlugin(const Scenario& sc, const PluginRegistry& registry, const std::string& section,
                           PluginCategory category, const std::string& name, const std::string& item) {
  if (sc.has_plugin_set_instance(section, name)) return sc.plugin_set_plugin(section, name);
  std::vector<std::string> instances;
  for (const auto& [n, inst] : sc.plugin_set_instances(section)) {
    if (n != inst.plugin) instances.push_back(n);
  }
  try {
    registry.Descriptor(category, name);
  } catch (const InputError& e) {
    sc.Fail("control.pairs", "item '" + item + "': " + e.what() +
                                 (instances.empty() ? "; or define an instance: " + section + ": {" + name +
                                                          ": {plugin: <plugin>, <option>: <value>}}"
                                                    : "; instances defined in " + section + ": " + Join(instances)));
  }
  return name;
}

std::vector<Pair> ParsePairs(const Scenario& sc, const PluginRegistry& registry) {
  std::vector<Pair> pairs;
  std::set<std::string> seen;
  for (const auto& text : sc.values().GetStringList("control.pairs")) {
    const auto slash = text.find('/');
    if (slash == std::string::npos || slash == 0 || slash + 1 == text.size() ||
        text.find('/', slash + 1) != std::string::npos) {
      sc.Fail("control.pairs", "item '" + text + "' must be 'observer/solver', e.g. 'lstm_observer/ipopt'");
    }
    Pair p{text.substr(0, slash), text.substr(slash + 1), "", ""};
    p.observer_plugin = InstancePlugin(sc, registry, "observers", PluginCategory::kObserver, p.observer, text);
    p.solver_plugin = InstancePlugin(sc, registry, "mpc_solvers", PluginCategory::kMpcSolver, p.solver, text);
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

ControlSetup MakeSetup(const Scenario& sc, const PluginRegistry& registry, int state_dim) {
  const auto& v = sc.values();
  ControlSetup s;
  s.pairs = ParsePairs(sc, registry);
  auto plant = registry.Create<Plant>(sc.plugin_name("plant"), sc.plugin_options("plant"));
  const int nu = plant->num_inputs(), ny = plant->num_outputs();
  s.plant_u_min = plant->info().input_min;
  s.plant_u_max = plant->info().input_max;
  const auto& sp = v.GetDoubleList("control.setpoints");
  if (sp.empty() || sp.size() % static_cast<std::size_t>(ny) != 0) {
    const auto& names = plant->info().output_names;
    sc.Fail("control.setpoints",
            "has " + std::to_string(sp.size()) + " value(s); it needs at least one set-point of " + std::to_string(ny) +
                " value(s) each" + (ny > 1 ? " (" + Join(names) + ", one set-point after the other)" : std::string()));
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
      sc.Fail("control.initial_input",
              "has " + std::to_string(u0.size()) + " value(s); the plant has " + std::to_string(nu) + " input(s)");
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
  s.loop.estimation_band = v.GetDouble("control.estimation_band");
  s.loop.estimation_dwell_s = v.GetDouble("control.estimation_dwell_s");
  ReadDisturbanceKeys(sc, &s);
  ReadOutputBoundKeys(sc, ny, &s);
  const std::string problem = s.loop.Validate(nu, ny);
  if (!problem.empty()) sc.Fail("control", problem);

  s.mpc.horizon_steps = static_cast<int>(v.GetInt("mpc.horizon_steps"));
  s.mpc.Q = Expand(sc, "mpc.q_diagonal", state_dim, true).asDiagonal();
  s.mpc.R = Expand(sc, "mpc.r_diagonal", nu, true).asDiagonal();
  s.budget.max_iterations = static_cast<int>(v.GetInt("mpc.max_iterations"));
  s.budget.max_time_s = v.GetDouble("mpc.max_solve_time_s");
  s.budget.tolerance = v.GetDouble("mpc.tolerance");
  s.budget.check_optimality = v.GetBool("mpc.check_optimality");
  s.budget.optimality_tolerance = v.GetDouble("mpc.optimality_tolerance");
  return s;
}

/// How messages name the model: its class's label ("LSTM", "gru model", …).
std::string ClassLabel(const RecurrentModel& model) { return model.Description().label; }

// The model's steady-state outputs over a grid of constant inputs, `n` points per input (one or
// two inputs): the reachable set-points.
struct SteadyStateMap {
  Eigen::MatrixXd u, y;  // physical, a row per grid point
};
SteadyStateMap MapSteadyStates(const ModelFile& mf, const Eigen::VectorXd& u_lo, const Eigen::VectorXd& u_hi, int n) {
  const RecurrentModel& model = *mf.model;
  const int nu = model.nu(), points = nu == 1 ? n : n * n;
  SteadyStateMap m;
  m.u.resize(points, nu);
  m.y.resize(points, model.ny());
  const Eigen::VectorXd g1 = Eigen::VectorXd::LinSpaced(n, u_lo[0], u_hi[0]);
  const Eigen::VectorXd g2 = nu == 2 ? Eigen::VectorXd::LinSpaced(n, u_lo[1], u_hi[1]) : g1;
  Eigen::VectorXd u_phys(nu), un, yn(model.ny()), y;
  for (int i = 0; i < points; ++i) {
    u_phys[0] = g1[nu == 1 ? i : i / n];
    if (nu == 2) u_phys[1] = g2[i % n];
    mf.normalization.NormalizeU(u_phys, &un);
    model.Output(SteadyState(model, un), yn);
    mf.normalization.DenormalizeY(yn, &y);
    m.u.row(i) = u_phys.transpose();
    m.y.row(i) = y.transpose();
  }
  return m;
}

/// "[7, 8.5]": a vector in physical units.
std::string VectorText(const Eigen::VectorXd& v) {
  std::string text = "[";
  for (Eigen::Index j = 0; j < v.size(); ++j) text += (j ? ", " : "") + Num(v[j]);
  return text + "]";
}

std::string ChannelName(const std::vector<std::string>& names, int j, const char* fallback) {
  return static_cast<std::size_t>(j) < names.size() ? names[static_cast<std::size_t>(j)]
                                                    : fallback + std::to_string(j + 1);
}

/// What the model reaches with the inputs in their bounds, for a message: "with q3 in [12.5, 17] mL/s
/// the LSTM's steady-state output spans [4.6, 9.8] pH" (one or two inputs; more: empty).
std::string ReachableText(const ModelFile& mf, const ControlSetup& s, const PlantInfo& info) {
  const RecurrentModel& model = *mf.model;
  if (model.nu() > 2) return "";
  const SteadyStateMap m = MapSteadyStates(mf, s.plant_u_min, s.plant_u_max, model.nu() == 1 ? 201 : 21);
  std::string text = "; with ";
  for (int j = 0; j < model.nu(); ++j) {
    text += (j ? ", " : "") + ChannelName(info.input_names, j, "u") + " in [" + Num(s.plant_u_min[j]) + ", " +
            Num(s.plant_u_max[j]) + "]" + Unit(info.input_units, static_cast<std::size_t>(j));
  }
  text += " the " + ClassLabel(model) + "'s steady-state output" + (model.nu() == 1 ? "" : "s over a 21 × 21 grid");
  for (int j = 0; j < model.ny(); ++j) {
    text += std::string(j ? "," : "") + (model.ny() == 1 ? "" : " " + ChannelName(info.output_names, j, "y")) +
            " span" + (model.ny() == 1 ? "s" : "") + " [" + Num(m.y.col(j).minCoeff()) + ", " +
            Num(m.y.col(j).maxCoeff()) + "]" + Unit(info.output_units, static_cast<std::size_t>(j));
  }
  return text;
}

// Every set-point must be an equilibrium output of the model with the input inside the plant's range.
std::vector<ModelEquilibrium> Equilibria(const Scenario& sc, const ModelFile& mf, const ControlSetup& s,
                                         const PlantInfo& info) {
  const Normalization& norm = mf.normalization;
  Eigen::VectorXd u_min_n, u_max_n;
  norm.NormalizeU(s.plant_u_min, &u_min_n);
  norm.NormalizeU(s.plant_u_max, &u_max_n);
  std::vector<ModelEquilibrium> eq;
  for (int i = 0; i < s.loop.setpoints.rows(); ++i) {
    const Eigen::MatrixXd y_phys = s.loop.setpoints.row(i);
    const Eigen::VectorXd y_n = norm.NormalizeY(y_phys).row(0).transpose();
    std::string problem;
    try {
      const EquilibriumResult r = FindEquilibrium(*mf.model, y_n, u_min_n, u_max_n);
      if (r.ok()) {
        eq.push_back(r.equilibrium);
        continue;
      }
      problem = r.message;
    } catch (const std::invalid_argument& e) {  // a model that does not fit the plant's outputs (n_u ≠ n_y)
      problem = e.what();
    }
    const std::string value =
        y_phys.cols() == 1 ? Num(y_phys(0, 0)) + Unit(info.output_units, 0) : VectorText(y_phys.row(0).transpose());
    sc.Fail("control.setpoints", "set-point " + std::to_string(i) + " = " + value + " is not reachable by the model" +
                                     ReachableText(mf, s, info) + " (" + problem + ")");
  }
  return eq;
}

/// Two inputs and two outputs: the model's steady-state outputs over a grid of the inputs in their
/// bounds (the reachable set-points, a region of the output plane) with the run's set-points on it.
void DrawReachableSetpoints(const RunContext& ctx, const ModelFile& mf, const ControlSetup& s, const PlantInfo& info) {
  if (mf.model->nu() != 2 || mf.model->ny() != 2) return;
  const SteadyStateMap m = MapSteadyStates(mf, s.plant_u_min, s.plant_u_max, 41);
  auto label = [&](int j) {
    const std::string name = ChannelName(info.output_names, j, "y");
    const std::string unit = Unit(info.output_units, static_cast<std::size_t>(j));
    return unit.empty() ? name : name + " [" + unit.substr(1) + "]";
  };
  Figure fig;
  fig.title = ctx.scenario.name() + ": set-points the " + ClassLabel(*mf.model) +
              " reaches at steady state (41 × 41 grid of the inputs in their bounds)";
  fig.xlabel = label(0);
  fig.x_margin = true;
  fig.panel_height_px = 700;
  fig.width_px = 800;
  fig.panels = {
      PlotPanel{label(1),
                {{"steady state of a grid input", m.y.col(0), m.y.col(1), "points", "#1f77b4", 1.0},
                 {"set-points", s.loop.setpoints.col(0), s.loop.setpoints.col(1), "markers", "#d62728", 2.0}}}};
  ctx.DrawFigure(fig, "reachable_setpoints");
}

/// Most samples of a closed loop: 1.8 · 10^4 times the paper's 550 (one MPC solve each, about three hours
/// per pair at 1 ms a solve; each pair's trace holds about 15 numbers per sample).
constexpr long double kMaxClosedLoopSamples = 1e7L;

// The closed loop's length (start_time_s + Σ hold_time_s) / Ts in long double: with a long hold and a
// short sample time the int count would overflow and the loop run with a negative length.
void CheckClosedLoopLength(const Scenario& sc, const ClosedLoopSettings& loop, int num_pairs) {
  const long double hold = loop.hold_times_s.cast<long double>().sum();
  const long double samples = std::ceil((loop.start_time_s + hold) / static_cast<long double>(loop.sample_time_s));
  const long double bytes = samples * 15.0L * 8.0L * num_pairs;
  CheckDerivedCount(sc, {"control.hold_time_s", "control.start_time_s", "plant.sample_time_s"}, samples,
                    kMaxClosedLoopSamples, "samples",
                    "(control.start_time_s = " + Num(loop.start_time_s) +
                        " s + Σ control.hold_time_s = " + Num(static_cast<double>(hold)) +
                        " s) / plant.sample_time_s = " + Num(loop.sample_time_s) + " s",
                    "of a closed loop (one MPC solve per sample; the traces of the " + std::to_string(num_pairs) +
                        " pair(s) alone would take " + Num(static_cast<double>(bytes / 1e9L)) + " GB)");
}

// Pairs run in threads with control.parallel_pairs: two pairs must not use the same plugin that says
// it is not thread-safe (PluginDescriptor::thread_safe; e.g. Ipopt, whose MUMPS keeps global state), directly
// or inside an observer (Observer::InnerPlugins: an mhe solving with Ipopt).
void CheckParallelPairs(const Scenario& sc, const PluginRegistry& registry, const std::vector<Pair>& pairs) {
  if (!sc.values().GetBool("control.parallel_pairs")) return;
  std::map<std::string, std::vector<std::string>> users;  // "<category> <name>" → pairs using it
  for (const Pair& p : pairs) {
    if (!registry.Descriptor(PluginCategory::kObserver, p.observer_plugin).thread_safe) {
      users["observer '" + p.observer_plugin + "'"].push_back(p.label());
    }
    if (!registry.Descriptor(PluginCategory::kMpcSolver, p.solver_plugin).thread_safe) {
      users["mpc_solver '" + p.solver_plugin + "'"].push_back(p.label());
    }
    // The plugins an observer makes for itself (the mhe's solver): shared with the pair's own, once.
    const auto observer = registry.Create<Observer>(p.observer_plugin, sc.plugin_set_options("observers", p.observer));
    for (const auto& [category, name] : observer->InnerPlugins()) {
      if (registry.Descriptor(category, name).thread_safe) continue;
      std::vector<std::string>& list = users[std::string(ToString(category)) + " '" + name + "'"];
      if (list.empty() || list.back() != p.label()) list.push_back(p.label());
    }
  }
  for (const auto& [plugin, labels] : users) {
    if (labels.size() < 2) continue;
    std::string list;
    for (const auto& l : labels) list += (list.empty() ? "" : ", ") + l;
    sc.Fail("control.parallel_pairs", "= true runs the pairs in threads, but " + std::to_string(labels.size()) +
                                          " pairs (" + list + ") use the " + plugin +
                                          " plugin, which is not thread-safe: set control.parallel_pairs: false, "
                                          "or keep one pair per such plugin");
  }
}

/// "" when the model's certificate holds (δISS), else its residuals "name = value, …".
std::string UncertifiedResiduals(const RecurrentModel& model) {
  const ModelCertificate c = model.Certify(1.0);
  if (c.delta_iss) return "";
  std::string text;
  for (std::size_t i = 0; i < c.residual_names.size(); ++i) {
    text += (i ? ", " : "") + c.residual_names[i] + " = " + Num(c.residuals[static_cast<Eigen::Index>(i)]);
  }
  return text;
}

/// Why a δISS certificate is needed, in the class's words.
std::string CertificateNeed(const RecurrentModel& model) { return model.Description().certificate_use; }

/// Every pair's observer must take the model's class and its solver the model's MPC (an exact Hessian
/// or Gauss–Newton only): refused here, before the run folder exists.
void CheckPairsForModel(const Scenario& sc, const PluginRegistry& registry, const std::vector<Pair>& pairs,
                        const RecurrentModel& model) {
  const std::string cls = model.class_name();
  const bool exact_hessian = model.MakeHorizonKernel(1)->has_second_order();
  for (const Pair& p : pairs) {
    const auto observer = registry.Create<Observer>(p.observer_plugin, sc.plugin_set_options("observers", p.observer));
    const std::string refusal = observer->CheckModelClass(cls);
    if (!refusal.empty()) {
      std::vector<std::string> takers;
      for (const std::string& name : registry.Names(PluginCategory::kObserver)) {
        if (registry.CreateWithDefaults<Observer>(name)->CheckModelClass(cls).empty()) takers.push_back(name);
      }
      sc.Fail("control.pairs", "item '" + p.label() + "': " + refusal + "; the observers that take a '" + cls +
                                   "' model: " + (takers.empty() ? std::string("none") : Join(takers)));
    }
    const auto solver = registry.Create<MpcSolver>(p.solver_plugin, sc.plugin_set_options("mpc_solvers", p.solver));
    const std::string unsupported = solver->CheckHessianSupport(exact_hessian);
    if (!unsupported.empty())
      sc.Fail("control.pairs", "item '" + p.label() + "' with a '" + cls + "' model: " + unsupported);
    const auto& v = sc.values();
    if (!v.GetDoubleList("mpc.output_min").empty() || !v.GetDoubleList("mpc.output_max").empty()) {
      const std::string refused = solver->CheckConstraintSupport(1);
      if (!refused.empty()) sc.Fail("control.pairs", "item '" + p.label() + "' with mpc.output_min/max: " + refused);
    }
  }
}

}  // namespace

void ValidateControlStage(const Scenario& sc, const PluginRegistry& registry, const std::optional<ModelFile>& loaded) {
  if (!sc.HasStage("identification")) {
    sc.Fail(
        "stages",
        "lists 'control' without 'identification': the MPC needs a model (use identification.model_file to load one)");
  }
  const std::unique_ptr<RecurrentModel> model = ModelForChecks(sc, registry, loaded);
  RequireCapability(sc, loaded ? "identification.model_file" : "identification.model", *model,
                    ModelCapability::kCertificate, "the control stage (its δISS check of the model)");
  const ControlSetup s = MakeSetup(sc, registry, model->state_dim());
  auto plant = registry.Create<Plant>(sc.plugin_name("plant"), sc.plugin_options("plant"));
  CheckSampleTime(sc, *plant);
  CheckClosedLoopLength(sc, s.loop, static_cast<int>(s.pairs.size()));
  CheckParallelPairs(sc, registry, s.pairs);
  CheckPairsForModel(sc, registry, s.pairs, *model);
  if (loaded) {  // a loaded model can be checked now, before the run folder exists
    const std::string residuals = UncertifiedResiduals(*loaded->model);
    if (!residuals.empty()) {
      sc.Fail("identification.model_file",
              "= " + sc.values().GetString("identification.model_file") + ": the model is not δISS (" + residuals +
                  "): " + CertificateNeed(*loaded->model) + "; train it with the δISS penalty");
    }
    Equilibria(sc, *loaded, s, plant->info());
  }
  CheckDisturbancesOnPlant(sc, s, registry.Create<Plant>(sc.plugin_name("plant"), sc.plugin_options("plant")).get());
}

namespace {

/// One noise realisation for every pair.
Eigen::MatrixXd ControlNoise(const Scenario& sc, int T, int ny) {
  const auto& v = sc.values();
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
  return noise;
}

/// What every pair's closed loop starts from and runs against.
struct LoopInputs {
  const ControlSetup& setup;
  const RecurrentModel& model;
  const Normalization& norm;
  Eigen::MatrixXd noise;
  Eigen::VectorXd x0, chi0;  // the plant's and the observer's initial states
};

/// One pair's closed loop: its plant, observer and controller (a refusal is recorded in run.error).
void RunPair(RunContext& ctx, const LoopInputs& in, const Pair& p, PairRun* run) {
  const auto tp = std::chrono::steady_clock::now();
  const Scenario& sc = ctx.scenario;
  const ControlSetup& s = in.setup;
  auto plant = ctx.MakePlant();
  ApplyPlantParameters(s, plant.get());
  const PlantResult rr = plant->Reset(in.x0, 0.0);
  if (!rr.ok()) {
    run->error = "plant reset failed: " + rr.message;
    return;
  }
  auto observer = ctx.registry.Create<Observer>(p.observer_plugin, sc.plugin_set_options("observers", p.observer));
  const ObserverResult orr = observer->Initialize(in.model, in.chi0);
  if (!orr.ok()) {
    run->error = "observer '" + p.observer + "' refused the model (" + ToString(orr.status) + "): " + orr.message;
    return;
  }
  run->design = observer->design();
  auto solver = ctx.registry.Create<MpcSolver>(p.solver_plugin, sc.plugin_set_options("mpc_solvers", p.solver));
  MpcController controller(in.model, s.mpc, solver.get(), s.budget);
  run->terminal = controller.terminal_weight();
  run->trace = RunClosedLoop(plant.get(), observer.get(), &controller, in.norm, s.loop, in.noise);
  run->metrics = ComputeClosedLoopMetrics(run->trace, s.loop, s.plant_u_min, s.plant_u_max);
  run->wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - tp).count();
}

/// Every pair, in parallel when control.parallel_pairs says so.
std::vector<PairRun> RunPairs(RunContext& ctx, const LoopInputs& in) {
  const ControlSetup& s = in.setup;
  const int n_pairs = static_cast<int>(s.pairs.size());
  std::vector<PairRun> runs(static_cast<std::size_t>(n_pairs));
  Progress progress("control", n_pairs, ctx.progress_enabled());
  std::atomic<int> done{0};
  ParallelFor(n_pairs, ctx.scenario.values().GetBool("control.parallel_pairs") ? ctx.jobs() : 1, [&](int i) {
    PairRun& run = runs[static_cast<std::size_t>(i)];
    // One pair's failure (a plugin that throws where no status is promised) must not stop the others.
    try {
      RunPair(ctx, in, s.pairs[static_cast<std::size_t>(i)], &run);
    } catch (const std::exception& e) {
      run.error = std::string("the pair stopped: ") + e.what();
      run.trace = ClosedLoopTrace();
    }
    progress.Tick(++done);
  });
  progress.Finish();
  return runs;
}

/// For a class other than the paper's LSTM: its terminal ingredient and MPC Hessian, once.
void LogModelControl(RunContext& ctx, const RecurrentModel& model, const ControlSetup& s,
                     const std::vector<ModelEquilibrium>& eq) {
  const TerminalWeight w = ComputeModelTerminalWeight(model, s.mpc.Q, eq.empty() ? nullptr : &eq.front());
  if (!w.depends_on_target) return;  // the class's own weight (the LSTM: the paper's P, in summary.json)
  ctx.Log("control: the " + ClassLabel(model) + "'s terminal ingredient (" + w.kind +
          ", at the first set-point): " + w.description);
  if (!model.MakeHorizonKernel(1)->has_second_order()) {
    ctx.Log("control: the " + ClassLabel(model) +
            "'s MPC is Gauss-Newton only (no second-order kernel): every solver uses its Gauss-Newton or "
            "quasi-Newton Hessian (docs/models.md#control)");
  }
}

}  // namespace

void RunControlStage(RunContext& ctx) {
  const auto t0 = std::chrono::steady_clock::now();
  const Scenario& sc = ctx.scenario;
  const auto& v = sc.values();
  const ModelFile& mf = *ctx.model;
  const RecurrentModel& model = *mf.model;
  const Normalization& norm = mf.normalization;
  const std::string residuals = UncertifiedResiduals(model);
  if (!residuals.empty())
    throw InputError("control: the model is not δISS (" + residuals + "): " + CertificateNeed(model));
  ControlSetup s = MakeSetup(sc, ctx.registry, model.state_dim());
  auto proto = ctx.MakePlant();
  ApplyPlantParameters(s, proto.get());  // the closed loop's plant (control.plant_parameters)
  const PlantInfo& info = proto->info();
  DrawReachableSetpoints(ctx, mf, s, info);  // first: it shows where a set-point out of reach lies
  const std::vector<ModelEquilibrium> eq = Equilibria(sc, mf, s, info);
  norm.NormalizeU(s.plant_u_min, &s.mpc.u_min);
  norm.NormalizeU(s.plant_u_max, &s.mpc.u_max);
  if (s.has_output_bounds()) {
    Eigen::VectorXd rho = Eigen::VectorXd::Zero(proto->num_outputs());
    if (s.tighten_by_rho_w) {  // each output's ρ_w (physical) from the mismatch stage
      const auto per_output = ctx.summary["rho_w"]["value_physical_per_output"].get<std::vector<double>>();
      rho = Eigen::Map<const Eigen::VectorXd>(per_output.data(), static_cast<Eigen::Index>(per_output.size()));
    }
    SetMpcOutputBounds(norm, rho, &s);
  }
  const int T = s.loop.num_samples();
  LoopInputs in{s, model, norm, ControlNoise(sc, T, proto->num_outputs()), {}, {}};
  // The plant starts at the steady state of the initial input; the observer from χ̂(0).
  const PlantResult ss = proto->SteadyState(s.loop.initial_input, &in.x0);
  if (!ss.ok()) throw StageError("control: no steady state of the plant under the initial input: " + ss.message);
  in.chi0 = Eigen::VectorXd::Zero(model.state_dim());
  if (v.GetString("control.initial_estimate") == "model_steady_state") {
    Eigen::VectorXd u0_n;
    norm.NormalizeU(s.loop.initial_input, &u0_n);
    in.chi0 = SteadyState(model, u0_n);
  }
  LogModelControl(ctx, model, s, eq);
  ctx.Log("control: " + std::to_string(s.pairs.size()) + " (observer, solver) pair(s), " + std::to_string(T) +
          " samples (controller on at " + Num(s.loop.start_time_s) + " s, " + std::to_string(s.loop.setpoints.rows()) +
          " set-points), N = " + std::to_string(s.mpc.horizon_steps) +
          (v.GetBool("control.parallel_pairs") ? ", pairs in parallel" : ", pairs one after the other"));
  const std::vector<PairRun> runs = RunPairs(ctx, in);
  const bool any_failed = WriteControlOutputs(ctx, {s, runs, eq, model, norm, info, T});
  ctx.timing["control_s"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ctx.Log("control: done in " + Num(ctx.timing["control_s"].get<double>(), 3) + " s" +
          (any_failed ? " (some pairs did not complete: see above and summary.json)" : ""));
}

}  // namespace issmpc::internal

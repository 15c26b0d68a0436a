// The scenario schema: every key a scenario file may hold, with its type, default, range and
// meaning. docs/scenario-format.md documents the same keys; `issmpc schema` prints this table.
// A key that feeds a field of a library struct takes its default from that struct, so a library user
// and a scenario user get the same behaviour (tests/defaults_test.cpp compares every such pair).
#include "issmpc/closed_loop.h"
#include "issmpc/dataset.h"
#include "issmpc/mpc.h"
#include "issmpc/plot.h"
#include "issmpc/scenario.h"
#include "issmpc/signals.h"
#include "issmpc/trainer.h"

namespace issmpc {
namespace {

using S = OptionSpec;

/// The top-level keys: the run's name, seed and stages.
void AddTopLevelKeys(ScenarioSchema* s) {
  const TrainingOptions training;
  auto& k = s->keys;
  k.push_back(S::String(
      "name", "", "Scenario name; results go to results/<name>/<run id>/. Default: the file name without extension."));
  k.push_back(S::String("description", "", "Free text, copied to summary.json."));
  k.push_back(S::Int(
      "seed", static_cast<std::int64_t>(training.seed),
      "Seed of every random choice of the run (excitation, noise, initial states). Same seed, same numbers.", 0));
  k.push_back(S::StringList("stages", {"dataset"},
                            "Stages to run, in pipeline order: dataset → identification (training, certificate, FIT) "
                            "→ mismatch (ρ_w) → control (observer + MPC in closed loop on the plant).",
                            {"dataset", "identification", "mismatch", "control"}, 1));
}

/// The plant section: the plant plugin, its sample time and measurement noise.
void AddPlantKeys(ScenarioSchema* s) {
  const ClosedLoopSettings loop;
  auto& k = s->keys;
  k.push_back(S::String("plant.name", "ph_reactor", "Plant plugin (see `issmpc plugins`)."));
  k.push_back(S::Double(
      "plant.sample_time_s", loop.sample_time_s,
      "Sampling time Ts in seconds; inputs are held constant over each sample (zero-order hold). Paper: 10 s.", 0.0,
      1.0e6, true));
  k.push_back(S::DoubleList("plant.input_noise_std", {0.02},
                            "Std of the Gaussian noise added to the recorded input, physical units, one per input or "
                            "one for all (docs/paper-notes.md#noise-variance: 0.02).",
                            0.0));
  k.push_back(S::DoubleList("plant.output_noise_std", {0.02},
                            "Std of the Gaussian noise added to the measured output, physical units, one per output "
                            "or one for all (docs/paper-notes.md#noise-variance: 0.02 pH).",
                            0.0));
  s->plugin_sections.push_back({"plant", PluginCategory::kPlant, "ph_reactor", {}, ""});
}

/// The dataset section: a generated or loaded data set, its excitation and figure.
void AddDatasetKeys(ScenarioSchema* s) {
  const MprsOptions mprs;
  auto& k = s->keys;
  k.push_back(S::String("dataset.source", "generate",
                        "'generate': excite the plant and record; 'file': load a .mat or .csv data set (e.g. a "
                        "previous run's dataset.mat).",
                        {"generate", "file"}));
  k.push_back(S::String("dataset.file", "",
                        "Data set file for source 'file' (.mat with U_train, Y_train, U_val, Y_val, U_test, Y_test; "
                        "or issmpc .csv). Relative paths are taken from the working directory."));
  k.push_back(S::Int("dataset.train_experiments", 15, "Number of training experiments (paper: 15).", 1, 10000));
  k.push_back(S::Int("dataset.validation_experiments", 4, "Number of validation experiments (paper: 4).", 1, 10000));
  k.push_back(S::Int("dataset.test_experiments", 1, "Number of test experiments (paper: 1).", 1, 10000));
  k.push_back(S::Int("dataset.samples_per_experiment", 2000, "Samples N_s per experiment (paper: 2000).", 2, 10000000));
  k.push_back(S::String("dataset.excitation", "mprs",
                        "Input signal: 'mprs' multilevel pseudo-random signal; 'steps' a random level every "
                        "hold_max_samples; 'constant' the middle of the range.",
                        {"mprs", "steps", "constant"}));
  k.push_back(S::Int("dataset.hold_min_samples", mprs.hold_min_samples,
                     "MPRS: shortest hold of a level, samples (docs/paper-notes.md#mprs-holds: 30).", 1, 1e9));
  k.push_back(S::Int("dataset.hold_max_samples", mprs.hold_max_samples,
                     "MPRS: longest hold of a level, samples (docs/paper-notes.md#mprs-holds: 100).", 1, 1e9));
  k.push_back(S::DoubleList("dataset.input_min", {},
                            "Lowest excitation level per input, physical units; empty: the plant's input range."));
  k.push_back(S::DoubleList("dataset.input_max", {},
                            "Highest excitation level per input, physical units; empty: the plant's input range."));
  k.push_back(S::String("dataset.initial_state", "random_steady_state",
                        "Initial state of each experiment: 'random_steady_state' (steady state of a uniformly drawn "
                        "input, as the paper) or 'first_input_steady_state'.",
                        {"random_steady_state", "first_input_steady_state"}));
  k.push_back(S::StringList("dataset.save", {"mat", "csv"},
                            "Formats in which the data set is written to the run folder.", {"mat", "csv"}));
  k.push_back(S::String("dataset.figure_split", "test", "Split of the experiment shown in the data set figure.",
                        {"train", "validation", "test"}));
  k.push_back(
      S::Int("dataset.figure_experiment", 0, "Index (from 0) of the experiment shown in the data set figure.", 0, 1e9));
}

/// The identification section and the trainer plugin.
void AddIdentificationKeys(ScenarioSchema* s) {
  const TrainingOptions training;
  auto& k = s->keys;
  k.push_back(S::String("identification.model_file", "",
                        "Load a trained model (an issmpc-model JSON file of any model class, e.g. a previous run's "
                        "model.json, or an older issmpc-lstm file) instead of training: the file decides the class "
                        "and the layers (identification.model, .nx or .layers, when written, must agree); empty: "
                        "train."));
  k.push_back(S::String("identification.model", training.model_class,
                        "Model class trained: a model plugin (see `issmpc plugins`, category model): lstm (the "
                        "paper's), gru (docs/models.md), ..."));
  k.push_back(S::Int("identification.nx", training.nx,
                     "State size n_x of a one-layer model (paper: 7); shorthand for identification.layers: [n_x].", 1,
                     256));
  k.push_back(S::DoubleList(
      "identification.layers", {},
      "State size of each layer (whole numbers, e.g. [8] or [8, 8] for a stack, docs/models.md#deep-networks); "
      "empty: one layer of identification.nx. Writing both with different sizes is an error.",
      1, 1000));
  k.push_back(S::Int(
      "identification.washout_steps", training.washout_steps,
      "Initial samples of each experiment left out of the MSE and of FIT (the initial state is forgotten).", 0, 1e9));
  k.push_back(S::Double(
      "identification.rho_plus", training.rho_plus,
      "ρ⁺: weight of a violated δISS residual in the loss (paper: 4e-3; docs/paper-notes.md#loss-sign).", 0.0));
  k.push_back(S::Double("identification.rho_minus", training.rho_minus,
                        "ρ⁻: weight of an over-fulfilled δISS residual (paper: 2e-5; docs/paper-notes.md#loss-sign).",
                        0.0));
  k.push_back(S::Double(
      "identification.clearance", training.clearance,
      "ε: the δISS penalty is minimal at r = −ε (docs/paper-notes.md#loss-sign; the paper's r1 = −0.049 fits 0.05).",
      0.0, 1.0));
  k.push_back(S::Int("identification.max_iterations", training.max_iterations,
                     "Iterations (ceres) or epochs (rmsprop) per restart.", 1, 1e9));
  k.push_back(S::Double(
      "identification.max_wall_time_s", training.max_wall_time_s,
      "Wall-clock budget of the whole training, seconds. A run that hits it is no longer reproducible bit for bit.",
      0.0, 1e7, true));
  k.push_back(S::Int("identification.restarts", training.restarts,
                     "Independent initialisations; the best certified model on validation is kept.", 1, 1000));
  k.push_back(S::String("identification.fit_initial_state", "random",
                        "Initial LSTM state of the FIT free run on the test split: 'random' (seeded, in the "
                        "invariant set, as the paper) or 'zero'.",
                        {"random", "zero"}));
  k.push_back(S::String("trainer.name", "ceres",
                        "Trainer plugin (see `issmpc plugins`): ceres (Levenberg–Marquardt / L-BFGS) or rmsprop (the "
                        "paper's); or a named configuration of one, an instance of the trainers section."));
  s->plugin_sections.push_back({"trainer", PluginCategory::kTrainer, "ceres", {"identification"}, "trainers"});
}

/// The mismatch section (Section "Model-plant mismatch and robustness").
void AddMismatchKeys(ScenarioSchema* s) {
  const MprsOptions mprs;
  auto& k = s->keys;
  k.push_back(S::Double("mismatch.epsilon", 0.01, "ε of the scenario approach: P{‖w‖∞ > ρ_w} ≤ ε.", 0.0, 1.0, true));
  k.push_back(S::Double("mismatch.beta", 1e-6, "β: the bound holds with confidence 1 − β.", 0.0, 1.0, true));
  k.push_back(S::Int("mismatch.scenarios", 0,
                     "Number K of scenarios; 0: the smallest K ≥ (2/ε)(ln(1/β) + 1) "
                     "(docs/paper-notes.md#scenario-count: 2964 for ε = 0.01, β = 1e-6).",
                     0, 1e8));
  k.push_back(S::Int("mismatch.horizon_steps", 300, "Length τ of each scenario's input sequence, samples.", 2, 1e7));
  k.push_back(S::Int("mismatch.washout_steps", 50,
                     "Initial samples of each scenario left out of ‖w‖∞: the LSTM starts from a random state of its "
                     "invariant set and the plant from a random steady state, so the first samples measure the "
                     "initial-state mismatch, not the model's.",
                     0, 1e9));
  k.push_back(S::Int("mismatch.hold_min_samples", mprs.hold_min_samples,
                     "MPRS shortest hold of the scenario inputs, samples.", 1, 1e9));
  k.push_back(S::Int("mismatch.hold_max_samples", mprs.hold_max_samples,
                     "MPRS longest hold of the scenario inputs, samples.", 1, 1e9));
  k.push_back(S::Bool("mismatch.noise", true,
                      "Plant output with its measurement noise (plant.output_noise_std), as the paper's y_m."));
}

/// The control section (Sections "Observer design", "Control"): the pairs, the set-point test and its
/// tracking metrics.
void AddControlKeys(ScenarioSchema* s) {
  const ClosedLoopSettings loop;
  auto& k = s->keys;
  k.push_back(S::StringList("control.pairs", {"lstm_observer/ipopt"},
                            "The (observer, MPC solver) pairs run side by side on the same plant, set-points and "
                            "noise realisation, each 'observer/solver' by plugin name (see `issmpc plugins`); their "
                            "options are under observers.<name> and mpc_solvers.<name>.",
                            {}, 1));
  k.push_back(S::Double("control.start_time_s", loop.start_time_s,
                        "The controller is switched on at this time; before it the plant gets control.initial_input "
                        "and the observer runs (paper: 500 s).",
                        0.0, 1e9));
  k.push_back(S::DoubleList(
      "control.setpoints", {7, 8, 6.5, 6, 7.5},
      "Output set-points ȳ, physical units, one segment each, in order (docs/paper-notes.md#mpc-paper-test: 7, 8, "
      "6.5, 6, 7.5 pH); with several outputs n_y values per set-point, one set-point after the other (the "
      "quadruple tank: [7.0, 6.4, 7.0, 7.2] is (y1, y2) = (7.0, 6.4) V, then (7.0, 7.2) V). Each must be reachable "
      "by the model with the inputs in their bounds (the run stops before it starts otherwise, naming the "
      "reachable range; two inputs and two outputs: figures/reachable_setpoints.png maps it)."));
  k.push_back(S::DoubleList("control.hold_time_s", {1000},
                            "How long each set-point is held, s: one value for all or one per set-point "
                            "(docs/paper-notes.md#mpc-paper-test: 1000 s).",
                            0.0));
  k.push_back(S::DoubleList("control.initial_input", {},
                            "Input applied before start_time_s, physical units, one per input; the plant starts at "
                            "its steady state. Empty: the middle of the plant's input range."));
  k.push_back(S::String("control.initial_estimate", "zero",
                        "Observer's initial estimate χ̂(0): 'zero' (a wrong guess the observer must correct) or "
                        "'model_steady_state' (the model's steady state under the initial input). With the model "
                        "itself as the plant (plant lstm on the model's own file, which starts at the same fixed "
                        "point of χ ← f(χ, u) to 1e-12) that is the plant's true state, a correct estimate; with "
                        "any other plant it is the model's guess of a plant at rest, off by the model's "
                        "steady-state error (docs/paper-notes.md#estimation-metrics).",
                        {"zero", "model_steady_state"}));
  k.push_back(S::Bool("control.noise", true,
                      "Measured output with the plant's measurement noise (plant.output_noise_std); the same "
                      "realisation for every pair."));
  k.push_back(S::Double("control.settling_band", loop.settling_band,
                        "Settling time of a segment: time until |y − ȳ| stays within this band, output units.", 0.0,
                        1e9, true));
  k.push_back(S::Double("control.offset_window_s", loop.offset_window_s,
                        "Steady-state offset of a segment: mean of y − ȳ over its last this-many seconds.", 0.0, 1e9,
                        true));
}

/// The control section's disturbances, mismatch and offset-free MPC (docs/disturbances.md), the
/// estimate's convergence (docs/paper-notes.md#estimation-metrics) and how the pairs run.
void AddControlDisturbanceKeys(ScenarioSchema* s) {
  const ClosedLoopSettings loop;
  auto& k = s->keys;
  k.push_back(S::StringList(
      "control.disturbances", {},
      "Scheduled changes of the plant's parameters during the closed loop (unmeasured disturbances), in time order, "
      "each '<parameter> = <value> at <t> s' (a step) or '<parameter> = <value> at <t> s over <ramp> s' (a linear "
      "ramp), e.g. 'q2_mL_s = 0.4 at 2500 s', or the same as a mapping {parameter: q2_mL_s, value: 0.4, at_s: "
      "2500, ramp_s: 300} (ramp_s optional); applied at the sample boundaries. The parameters are the plant's "
      "(`issmpc plugins --json`, plant parameter_names; ph_reactor: q1_mL_s, q2_mL_s, wa1_M … wb3_M, pk1, pk2); a "
      "value the plant refuses (e.g. an inflow that empties the tank) is an error before the run."));
  k.push_back(S::StringList("control.plant_parameters", {},
                            "Model–plant mismatch: '<parameter> = <value>' items set on the closed loop's plant "
                            "before it starts from its steady state (the data set and ρ_w are recorded with the "
                            "plant as `plant` configures it), e.g. 'pk2 = 10.4' or {parameter: pk2, value: 10.4}."));
  k.push_back(
      S::Bool("control.offset_free", loop.offset_free.enabled,
              "Offset-free MPC (docs/paper-notes.md#offset-free): an output disturbance d (y = g(χ) + d, d⁺ "
              "= d) estimated by the observer (one with a disturbance model of its own estimates [χ; d], as the ekf "
              "and the ukf do; any other is fed y_m − d̂ with d̂⁺ = d̂ + L_d "
              "(y_m − ŷ − d̂)), and the MPC's target recomputed every sample so that the model's output plus "
              "d̂ equals the set-point (the nearest reachable target when it cannot)."));
  k.push_back(
      S::Double("control.disturbance_filter_gain", loop.offset_free.filter_gain,
                "L_d of control.offset_free (observers without a disturbance model of their own), per sample, in (0, "
                "1]: larger follows a disturbance faster and passes more measurement noise into the target.",
                0.0, 1.0, true));
  k.push_back(S::Double("control.rejection_band", loop.rejection_band,
                        "Time to reject a disturbance: from its start until |y − ȳ| stays within this band, output "
                        "units (the intervals of closed_loop.pairs[*].intervals).",
                        0.0, 1e9, true));
  k.push_back(S::Double("control.estimation_band", loop.estimation_band,
                        "Convergence of the observer's estimate (docs/paper-notes.md#estimation-metrics): the "
                        "time from t = 0 until |ŷ − y| (y the noise-free plant output) enters this band and "
                        "stays in it for control.estimation_dwell_s, output units: "
                        "closed_loop.pairs[*].estimation_time_to_band_s (null: never) and "
                        "estimation_rmse_converged, the RMS of ŷ − y from then to the end of the run.",
                        0.0, 1e9, true));
  k.push_back(S::Double("control.estimation_dwell_s", loop.estimation_dwell_s,
                        "How long |ŷ − y| must stay within control.estimation_band for the estimate to count as "
                        "converged, s (round(dwell / Ts) samples, at least one; when fewer are left before the "
                        "end of the run, every one left; longer than the run: it must stay to the end).",
                        0.0, 1e9, true));
  k.push_back(S::Bool("control.parallel_pairs", false,
                      "Run the pairs on all cores (--jobs). Faster, but solve times are then measured on shared "
                      "cores; false gives cleaner timing."));
}

/// The mpc section (Section "Model Predictive Control design"): horizon, weights, output bounds, budget.
void AddMpcKeys(ScenarioSchema* s) {
  const MpcSolverBudget budget;
  const MpcSettings mpc;
  auto& k = s->keys;
  k.push_back(S::Int("mpc.horizon_steps", mpc.horizon_steps, "Prediction horizon N, samples (paper: 10).", 1, 10000));
  k.push_back(S::DoubleList(
      "mpc.q_diagonal", {MpcSettings::kDefaultStateWeight},
      "Diagonal of Q (2n_x values, or one for all): weight of χ − χ̄ in eq. (mpc:costfunction); paper: Q = I.", 0.0));
  k.push_back(S::DoubleList(
      "mpc.r_diagonal", {MpcSettings::kDefaultInputWeight},
      "Diagonal of R (n_u values, or one for all): weight of u − ū, normalised units; paper: R = 5.", 0.0));
  k.push_back(S::DoubleList("mpc.output_min", {},
                            "Lower bounds on the predicted outputs y(k+i), i = 1..N, physical units, one per output "
                            "(empty: none): hard constraints of the MPC, which only solvers with general constraints "
                            "take (ipopt; nlopt with LD_SLSQP, LD_MMA or LD_CCSAQ). The band's violations by the "
                            "noise-free plant output are counted (closed_loop.pairs[*].output_band_violations)."));
  k.push_back(
      S::DoubleList("mpc.output_max", {}, "Upper bounds on the predicted outputs, as mpc.output_min (e.g. [7.8] pH)."));
  k.push_back(S::String(
      "mpc.output_tightening", "none",
      "'rho_w': the MPC's output bounds are moved inward by the mismatch stage's ρ_w (rho_w.value_physical of the "
      "same run), so that the plant's output meets the untightened band with the scenario approach's confidence "
      "(docs/paper-notes.md#output-constraints); needs the mismatch stage. 'none': the bounds as written.",
      {"none", "rho_w"}));
  k.push_back(S::Int("mpc.max_iterations", budget.max_iterations,
                     "Iteration budget of one solve (each solver's own notion; see its options).", 1, 1e9));
  k.push_back(S::Double("mpc.max_solve_time_s", budget.max_time_s,
                        "Wall-clock budget of one solve, s; a solve that exceeds it is a recorded failure and the "
                        "controller falls back on its previous plan.",
                        0.0, 1e6, true));
  k.push_back(S::Double("mpc.tolerance", budget.tolerance,
                        "Convergence tolerance handed to every solver (Ipopt tol, NLopt ftol_rel/xtol_rel, Ceres "
                        "function/gradient tolerance).",
                        0.0, 1.0, true));
  k.push_back(S::Bool(
      "mpc.check_optimality", budget.check_optimality,
      "Check every point a solver calls solved: its projected-gradient residual ‖Π(z − ∇f(z)) − z‖∞ must be <= "
      "mpc.optimality_tolerance, else the solve counts as a numerical_failure event and the controller falls back "
      "(one gradient evaluation per solve). Catches a solver plugin that stops early and reports success."));
  k.push_back(S::Double("mpc.optimality_tolerance", budget.optimality_tolerance,
                        "Largest projected-gradient residual of a point accepted as optimal when "
                        "mpc.check_optimality is true, in units of the MPC cost's gradient (normalised inputs).",
                        0.0, 1e6, true));
}

/// The output section: the figures.
void AddOutputKeys(ScenarioSchema* s) {
  const FigureOutput figures;
  auto& k = s->keys;
  k.push_back(S::Bool("output.figures", figures.enabled,
                      "Draw the figures into figures/ (gnuplot). false: no figure is drawn and gnuplot is not run; "
                      "every other output is the same (in a sweep, gnuplot dominates a short case's wall time)."));
  k.push_back(S::StringList("output.figure_formats", figures.formats,
                            "Files of each figure: png (pngcairo), pdf (pdfcairo, vector, for papers), svg. Each "
                            "figure also leaves its data (.dat) and gnuplot script (.gp) next to them.",
                            {"png", "pdf", "svg"}, 1));
  k.push_back(S::Bool(
      "output.case_figures", true,
      "Sweeps: the cases draw their figures as output.figures says; false: no case draws any (the sweep sets each "
      "case's output.figures to false), while the sweep's aggregate figures still follow output.figures."));
  k.push_back(S::Bool("output.report", true,
                      "Write report.html at the end of a run (and of a sweep, after its aggregate): the summary's "
                      "tables, the figures as inline SVG, the scenario as run and the plugins in one self-contained "
                      "page (`issmpc report FOLDER` writes it later). false: none."));
}

/// The plugin sets: named configurations of trainers, observers and MPC solvers.
void AddPluginSets(ScenarioSchema* s) {
  s->plugin_sets.push_back({"trainers",
                            PluginCategory::kTrainer,
                            "Trainer instances for trainer.name: trainers: {<instance>: {plugin: <plugin>, <option>: "
                            "<value>}} adds a named configuration of a trainer plugin, which trainer.name can select "
                            "(a sweep over trainer.name then compares configurations).",
                            {"identification"},
                            "trainer.name",
                            -1});
  s->plugin_sets.push_back(
      {"observers",
       PluginCategory::kObserver,
       "Observer instances for control.pairs: observers: {<plugin>: {<option>: <value>}} configures a plugin; "
       "observers: {<instance>: {plugin: <plugin>, <option>: <value>}} adds a named configuration of it.",
       {"control"},
       "control.pairs",
       0});
  s->plugin_sets.push_back({"mpc_solvers",
                            PluginCategory::kMpcSolver,
                            "MPC solver instances for control.pairs: mpc_solvers: {<plugin>: {<option>: <value>}} "
                            "configures a plugin; mpc_solvers: {<instance>: {plugin: <plugin>, <option>: <value>}} "
                            "adds a named configuration of it (e.g. ipopt_lbfgs: {plugin: ipopt, hessian: lbfgs}).",
                            {"control"},
                            "control.pairs",
                            1});
}

}  // namespace

const ScenarioSchema& GetScenarioSchema() {
  static const ScenarioSchema schema = [] {
    ScenarioSchema s;
    // In the order of docs/scenario-format.md and of `issmpc schema`.
    AddTopLevelKeys(&s);
    AddPlantKeys(&s);
    AddDatasetKeys(&s);
    AddIdentificationKeys(&s);
    AddMismatchKeys(&s);
    AddControlKeys(&s);
    AddControlDisturbanceKeys(&s);
    AddMpcKeys(&s);
    AddOutputKeys(&s);
    AddPluginSets(&s);
    return s;
  }();
  return schema;
}

}  // namespace issmpc

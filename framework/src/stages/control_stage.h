#pragma once
// Internal to the stages layer: what stage_control.cpp (setup and the closed loops) hands to
// control_outputs.cpp (series, figures, summary and the side-by-side table).
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "issmpc/closed_loop.h"
#include "issmpc/mpc.h"
#include "issmpc/observer.h"
#include "run_context.h"

namespace issmpc::internal {

/// One (observer, MPC solver) pair of control.pairs: instance names (observers.<name>,
/// mpc_solvers.<name>; a plugin's own name is its default instance) and the plugins behind them.
struct Pair {
  std::string observer, solver;
  std::string observer_plugin, solver_plugin;
  std::string label() const { return observer + "/" + solver; }
  std::string file_stem() const { return observer + "+" + solver; }
};

// Everything the stage derives from the scenario and the plant, checked before any work.
struct ControlSetup {
  ClosedLoopSettings loop;
  MpcSettings mpc;
  MpcSolverBudget budget;
  std::vector<Pair> pairs;
  Eigen::VectorXd plant_u_min, plant_u_max;
  std::vector<std::pair<std::string, double>> plant_parameters;  // control.plant_parameters (mismatch)
  bool tighten_by_rho_w = false;  // mpc.output_tightening: rho_w (the bounds in loop.output_* are the untightened ones)
  // How far the MPC's output bounds lie inside loop.output_* (each output's ρ_w, or empty: 0), physical.
  Eigen::VectorXd output_shift;
  double output_shift_at(int j) const { return j < output_shift.size() ? output_shift[j] : 0.0; }
  bool has_output_bounds() const { return loop.output_min.size() > 0 || loop.output_max.size() > 0; }
};

/// mpc.output_min, mpc.output_max (physical) into setup->loop.output_min/max and
/// mpc.output_tightening; InputError for a wrong count, min >= max, or tightening without bounds or
/// without the mismatch stage.
void ReadOutputBoundKeys(const Scenario& sc, int ny, ControlSetup* setup);
/// The MPC's normalised output bounds from setup.loop.output_*, tightened when asked by each output's
/// rho_w_physical (n_y entries; StageError when a tightened band is empty).
void SetMpcOutputBounds(const Normalization& norm, const Eigen::VectorXd& rho_w_physical, ControlSetup* setup);

/// control.disturbances into setup->loop.disturbances, control.plant_parameters into
/// setup->plant_parameters, control.offset_free, control.disturbance_filter_gain and
/// control.rejection_band into setup->loop; InputError naming the item and the format otherwise.
void ReadDisturbanceKeys(const Scenario& sc, ControlSetup* setup);
/// Checks the parameters against `plant` (a fresh one): every name is one of its parameters and
/// every value one it accepts, applied in order (the mismatch first, then each change's final value;
/// a ramp of one parameter passes between two accepted values, but overlapping ramps of two
/// parameters can pass through a combination the plant refuses: that is an event of the run, the
/// parameter keeping its value). InputError naming the item and the plant's reason.
void CheckDisturbancesOnPlant(const Scenario& sc, const ControlSetup& setup, Plant* plant);
/// Sets control.plant_parameters on `plant` (checked before the run: a refusal here is a StageError).
void ApplyPlantParameters(const ControlSetup& setup, Plant* plant);

/// What one pair's closed loop produced.
struct PairRun {
  std::string error;  // the pair could not run (observer refused, …)
  ObserverDesign design;
  TerminalWeight terminal;
  ClosedLoopTrace trace;
  ClosedLoopMetrics metrics;
  double wall_time_s = 0;
};

/// What the outputs are made of besides the runs.
struct ControlResults {
  const ControlSetup& setup;
  const std::vector<PairRun>& runs;
  const std::vector<ModelEquilibrium>& equilibria;
  const RecurrentModel& model;
  const Normalization& normalization;
  const PlantInfo& plant_info;
  int samples = 0;
};

/// closed_loop/<pair>.csv, the figures of the paper's Figs. 4–5 per pair and all pairs overlaid,
/// summary.closed_loop, timing.closed_loop, and the side-by-side table in the log. Returns whether
/// any pair did not complete.
bool WriteControlOutputs(RunContext& ctx, const ControlResults& results);

}  // namespace issmpc::internal

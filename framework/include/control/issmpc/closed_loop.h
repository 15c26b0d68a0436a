#pragma once
// The closed loop of the paper's Fig. "Control architecture" (Section "Control"): plant (with its
// measurement noise) → observer → MPC on the LSTM → plant, all at the sample time Ts; the controller
// is switched on at start_time_s and tracks a schedule of set-points.
//
// Per sample k (t = k·Ts), the same convention as simulation.h and observer.h:
//   y(k) = plant output (noise-free), y_m(k) = y(k) + v(k);   ŷ(k) from χ̂(k)
//   u(k) = MPC(χ̂(k)) if t ≥ start_time_s, else the initial input
//   χ̂(k+1) = observer(χ̂(k), u(k), y_m(k));   plant advances over [t, t + Ts] with u(k) held.
// Inputs and outputs in the trace are physical; the observer and the MPC work normalised.
//
// Faults are events, never a crash and never a non-finite or out-of-range input:
//   - solver: a solve that is not usable (failed, non-finite point, over its time budget, threw)
//     → the controller applies the next move of its previous plan (MpcController, "fallback");
//   - observer: an update that fails (the seam refuses a non-finite estimate and keeps χ̂(k)) →
//     recovery χ̂(k+1) = f(χ̂(k), u(k)), the model's one-step prediction from the last finite
//     estimate (the open-loop observer's step, which converges for a δISS model, Thm 2), and the
//     observer is Reset() there so that it continues from a finite estimate;
//   - input: the applied input is clamped to the plant's input range (rounding of the normalisation)
//     and, were it ever non-finite, replaced by the previous input (an event; cannot happen with
//     MpcController, whose moves are finite and within the bounds by construction);
//   - plant: a failed Advance() ends the run; the samples up to and including the failing one are
//     kept (samples_completed) and plant_result says when and why (complete() == false).
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "issmpc/dataset.h"
#include "issmpc/mpc.h"
#include "issmpc/observer.h"
#include "issmpc/plant.h"

namespace issmpc {

/// A scheduled change of one plant parameter (PlantInfo::parameter_names, e.g. the buffer flow
/// "q2_mL_s"): from at_s on the parameter moves linearly from the value it has then to `value` over
/// ramp_s (0: a step). Applied at the sample boundaries (the plant holds a value over each sample):
/// the first boundary at or after at_s, and every boundary of the ramp (a ramp shorter than a sample
/// is a step at the next boundary).
struct PlantDisturbance {
  std::string parameter;
  double value = 0;
  double at_s = 0;    ///< ≥ 0, at or before the last sample boundary of the run
  double ramp_s = 0;  ///< ≥ 0; changes of one parameter must not overlap (at_s ≥ the previous at_s + ramp_s)
  /// The parameter's value at time t_s given its value `start` when the change began.
  double ValueAt(double t_s, double start) const;
};

/// Offset-free tracking (docs/paper-notes.md#offset-free): the output disturbance model
/// y = g(χ) + d, d⁺ = d, and the MPC's target the equilibrium of ȳ − d̂
/// (MpcController::SetOutputDisturbance). An observer with a disturbance model of its own
/// (Observer::EnableOutputDisturbance: the EKF on [χ; d]) estimates d̂; any other is fed y_m − d̂
/// and d̂ is updated by the innovation e = y_m − g(χ̂) − d̂ as d̂⁺ = d̂ + L_d e.
struct OffsetFreeSettings {
  bool enabled = false;
  double filter_gain = 0.2;  ///< L_d ∈ (0, 1] (per sample; 1: d̂ is the last innovation)
};

/// The first sample k (t = k·Ts) at or after t_s: where a set-point segment or a disturbance begins.
int FirstSampleAtOrAfter(double t_s, double sample_time_s);

struct ClosedLoopSettings {
  double sample_time_s = 10.0;    ///< Ts, > 0 (paper: 10 s)
  double start_time_s = 500.0;    ///< the controller is switched on at this time, ≥ 0 (paper: 500 s)
  Eigen::MatrixXd setpoints;      ///< one row per segment, n_y columns, physical units (paper: 7, 8, 6.5, 6, 7.5 pH)
  Eigen::VectorXd hold_times_s;   ///< duration of each segment, s, > 0 (docs/paper-notes.md#mpc-paper-test: 1000 s)
  Eigen::VectorXd initial_input;  ///< physical input applied before start_time_s
  double settling_band = 0.1;     ///< |y − ȳ| band of the settling time, output units, > 0
  double offset_window_s =
      200.0;  ///< the steady-state offset is the mean of y − ȳ over the last window of a segment, s, > 0
  std::vector<PlantDisturbance> disturbances;  ///< in time order; empty: the plant's parameters never change
  OffsetFreeSettings offset_free;
  double rejection_band = 0.02;  ///< |y − ȳ| band of the time to reject a disturbance, output units, > 0
  /// The estimate's convergence (docs/paper-notes.md#estimation-metrics): it has converged at the
  /// first sample from which max_j |ŷ_j − y_j| stays within estimation_band (output units, finite,
  /// > 0) for estimation_dwell_s (s, finite, > 0; round(dwell / Ts) samples, at least one; near the
  /// end of the run: to its end).
  double estimation_band = 0.05;
  double estimation_dwell_s = 100.0;
  /// The output band whose violations by the noise-free plant output are counted (physical, n_y
  /// entries each, ±inf: none; empty: no band) — the MPC's bounds before any tightening.
  Eigen::VectorXd output_min, output_max;
  /// Total simulated samples: ceil((start + Σ hold) / Ts).
  int num_samples() const;
  /// Empty when valid for n_u inputs and n_y outputs, else what is wrong.
  std::string Validate(int nu, int ny) const;
  /// The disturbances' part of Validate (the parameter names are the plant's to check).
  std::string ValidateDisturbances() const;
};

/// Everything recorded in one closed-loop run (one row per sample).
struct ClosedLoopTrace {
  Eigen::VectorXd time_s;        ///< k·Ts
  Eigen::MatrixXd u;             ///< applied input, physical
  Eigen::MatrixXd y;             ///< plant output, noise-free, physical
  Eigen::MatrixXd y_measured;    ///< y + measurement noise
  Eigen::MatrixXd y_hat;         ///< observer's ŷ(k), physical
  Eigen::MatrixXd setpoint;      ///< ȳ of the segment (NaN before the start)
  Eigen::VectorXi segment;       ///< segment index, −1 before the start
  Eigen::VectorXd solve_time_s;  ///< NaN where the MPC did not run
  /// Wall time of the observer's Update at k (steady clock), s; NaN where it was not timed (e.g. a
  /// hand-made trace; empty: none).
  Eigen::VectorXd observer_time_s;
  Eigen::VectorXi iterations;  ///< solver iterations (0 where it did not run)
  Eigen::VectorXd objective;   ///< MPC objective (NaN where it did not run)
  std::vector<MpcSolveStatus> status;
  std::vector<char> fallback;         ///< 1: the solve was not usable and the fallback move was applied
  std::vector<char> observer_failed;  ///< 1: the observer's update failed; χ̂(k+1) is the recovery prediction
  std::vector<char> input_replaced;   ///< 1: the controller's input was not finite and the previous one was applied
  std::vector<std::string> parameter_names;  ///< the parameters the disturbances change (each once)
  Eigen::MatrixXd parameters;                ///< their values over each sample (T × parameter_names.size())
  Eigen::MatrixXd disturbance_estimate;  ///< d̂(k) of the offset-free controller, physical (T × n_y; zeros when off)
  std::vector<char> target_clamped;      ///< 1: ȳ − d̂ was out of reach and the target is the nearest reachable one
  /// Offset-free: who estimated d̂ — "observer" (its own disturbance model, e.g. the EKF on [χ; d]) or
  /// "filter" (the fixed-gain filter, the observer fed y_m − d̂); empty when off.
  std::string disturbance_estimator;
  std::vector<std::string> events;  ///< "t = 1230 s: solver failure (…) → fallback", plant failures, observer failures
  int samples_completed = 0;        ///< < num_samples() when the plant failed (the run stops there)
  PlantResult plant_result;         ///< the plant's first failure, if any
  bool complete() const { return plant_result.ok(); }
};

/// Runs the loop. `plant` must be at its initial state (Reset), `observer` initialised, `controller`
/// built for the observer's model; `normalization` maps physical ↔ normalised; `output_noise` is
/// num_samples() × n_y (physical; zeros for none), the same realisation for every (observer, solver)
/// pair compared. Never throws for solver or observer failures (they are events); a plant failure
/// ends the run early with plant_result set.
ClosedLoopTrace RunClosedLoop(Plant* plant, Observer* observer, MpcController* controller,
                              const Normalization& normalization, const ClosedLoopSettings& settings,
                              const Eigen::MatrixXd& output_noise);

/// Tracking metrics of one set-point segment (physical units; e = y − ȳ on the noise-free output).
/// The totals sum over the outputs (IAE, ISE; the RMSE is over every output's samples); the
/// `*_per_output` vectors hold each output's own (n_y entries; for one output they equal the totals).
struct SegmentMetrics {
  Eigen::VectorXd setpoint;
  double start_s = 0, end_s = 0;
  double iae = 0;  ///< Σ_k Σ_j |e_j| Ts, output-unit·s
  double ise = 0;  ///< Σ_k Σ_j e_j² Ts
  double rmse = 0;
  /// The offset of largest magnitude over the outputs, signed (one output: its mean e over the last
  /// offset_window_s of the segment).
  double offset = 0;
  double settling_time_s = 0;  ///< from the segment start until max_j |e_j| stays ≤ settling_band; NaN: never
  Eigen::VectorXd iae_per_output, rmse_per_output;
  Eigen::VectorXd offset_per_output;  ///< each output's mean e over the last offset_window_s
};

/// Metrics of one interval between events: set-point changes and the start of each disturbance.
struct IntervalMetrics {
  double start_s = 0, end_s = 0;
  int segment = 0;       ///< the set-point segment it lies in
  int disturbance = -1;  ///< the disturbance that starts it (index in the settings), −1: a set-point change
  /// mean e over the last offset_window_s of the interval (or all of it, if shorter); several outputs:
  /// the one of largest magnitude, signed (each output's in offset_per_output)
  double offset = 0;
  Eigen::VectorXd offset_per_output;
  double rejection_time_s = 0;  ///< from the start until |e| stays ≤ rejection_band; NaN: never
  double max_abs_error = 0;     ///< the largest |e| in the interval
};

struct ClosedLoopMetrics {
  std::vector<SegmentMetrics> segments;
  std::vector<IntervalMetrics> intervals;       ///< only when there are disturbances
  double max_abs_offset_after_disturbance = 0;  ///< max |offset| over the intervals from the first disturbance on
  int target_clamps = 0;                        ///< samples whose offset-free target was the nearest reachable one
  int output_band_violations = 0;        ///< control-period samples with the plant output outside the output band
  double output_band_max_excursion = 0;  ///< the largest distance outside the band (output units; 0: none)
  double iae = 0, ise = 0, rmse = 0;     ///< over the whole control period, summed over the outputs
  double max_abs_offset = 0;             ///< max over segments and outputs of |offset|
  Eigen::VectorXd iae_per_output, rmse_per_output;  ///< each output's over the control period (n_y entries)
  Eigen::VectorXd max_abs_offset_per_output;        ///< each output's max over segments of |offset|
  Eigen::VectorXd estimation_rmse_per_output;       ///< each output's RMS of ŷ − y
  int input_bound_violations = 0;  ///< samples with u outside [u_min, u_max] (by more than 1e-9 relative)
  double estimation_rmse = 0;      ///< RMS of ŷ − y over the control period
  double estimation_max_abs = 0;
  /// The estimate over the whole run, from sample 0 (docs/paper-notes.md#estimation-metrics; e = ŷ − y
  /// on the noise-free plant output, output units). The totals are over every output (the time: that
  /// of max_j |e_j|); `*_per_output` each output's own.
  double estimation_rmse_whole_run = 0;  ///< RMS of e over every completed sample
  /// t of the first sample from which |e| stays within estimation_band for estimation_dwell_s, s
  /// (the observer starts at t = 0); NaN: never converged.
  double estimation_time_to_band_s = 0;
  double estimation_rmse_converged = 0;  ///< RMS of e from that sample to the end of the run; NaN: never converged
  Eigen::VectorXd estimation_rmse_whole_run_per_output, estimation_time_to_band_s_per_output,
      estimation_rmse_converged_per_output;
  /// Nearest-rank quantiles and the largest of the observer's Update times over every timed sample
  /// (wall clock, s; NaN when none was timed).
  double observer_time_median_s = 0, observer_time_p95_s = 0, observer_time_max_s = 0;
  int solves = 0, failures = 0, fallbacks = 0;
  /// Solves that were not usable, by status name ("failed", "time_limit", …), only the kinds that occurred.
  std::vector<std::pair<std::string, int>> failures_by_status;
  int observer_failures = 0;   ///< observer updates that failed (recovered by the model's prediction)
  int input_replacements = 0;  ///< samples whose input had to be replaced (see input_replaced)
  double solve_time_median_s = 0, solve_time_p95_s = 0, solve_time_max_s = 0;
  double iterations_median = 0;
  int iterations_max = 0;
};

ClosedLoopMetrics ComputeClosedLoopMetrics(const ClosedLoopTrace& trace, const ClosedLoopSettings& settings,
                                           const Eigen::VectorXd& u_min, const Eigen::VectorXd& u_max);

}  // namespace issmpc

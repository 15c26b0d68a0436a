# The estimation benchmark: every observer on the paper's closed loop (as scenarios/paper_ph.yaml: N = 10,
# Q = I, R = 5, controller on at 500 s, set-points 7, 8, 6.5, 6, 7.5 pH for 1000 s each;
# docs/paper-notes.md#mpc-paper-test), on the trained model scenarios/models/ph_lstm_nx7.json, with
# projected_newton as the MPC solver of every pair (the instance `mpc` below; all four solvers reach the
# same optimum, README), in 12 conditions × 10 seeds of measurement noise = 120 cases:
#   - plant: the model itself (plant lstm on the model's file: no mismatch), the pH reactor (the model's
#     own mismatch), and the pH reactor under an unmeasured disturbance — the buffer flow q2 (the paper's
#     disturbance d, eq. processEq1) at 0.5 mL/s instead of the 0.55 mL/s of the model's data, all
#     through the run (a plant option: a step during the run, control.disturbances, would be refused by
#     the lstm plant, which has no parameters, and a sweep axis applies to every plant);
#   - initial estimate: model_steady_state — correct: with the lstm plant it is the plant's true state
#     (docs/paper-notes.md#estimation-metrics), with the reactor the model's steady state under the
#     initial input, the best a model can know of a plant at rest (under the disturbance it misses the
#     disturbance) — and zero, a wrong one;
#   - measurement noise: std 0.02 pH (the paper's) and 0.1 pH (five times it; the ekf and the ukf keep
#     the covariance tuned for 0.02, docs/paper-notes.md#ekf-measurement-noise).
# Per pair (= observer): the estimate's RMSE over the whole run and after convergence, the time to
# enter the band of control.estimation_band for control.estimation_dwell_s, the observer's update time
# (median, p95) and the closed-loop IAE; docs/observers.md has the table and what it shows.
#
#   scripts/run scenarios/observer_comparison.yaml      # about 3 min on 2 cores once built
#
# Results: results/observer_comparison/<sweep id>/aggregate.md (and .csv), aggregate_timing.md,
# figures/estimation_error.png (|y_hat - y| of every observer over time, a panel per condition, the
# first seed), figures/iae.png, figures/solve_time_cdf.png; one run folder per case under cases/.
name: observer_comparison
description: Every observer on the paper's closed loop, from a correct and a wrong initial estimate, at two noise levels, without and with model-plant mismatch and a disturbance
seed: 1
stages: [dataset, identification, control]
plant:
  name: ph_reactor
  sample_time_s: 10
  input_noise_std: [0.02]
  output_noise_std: [0.02]
dataset:
  source: generate
  train_experiments: 1
  validation_experiments: 1
  test_experiments: 1
  samples_per_experiment: 2000
  save: []
identification:
  model_file: scenarios/models/ph_lstm_nx7.json
  washout_steps: 50
control:
  pairs:
    - open_loop/mpc
    - lstm_observer/mpc
    - ekf/mpc
    - ukf/mpc
    - mhe/mpc                  # moving-horizon estimation, M = 10, the process noise as decisions
    - mhe_x0/mpc               # the same with the window's initial state as the only decision
  start_time_s: 500
  setpoints: [7, 8, 6.5, 6, 7.5]
  hold_time_s: [1000]
  initial_input: [15.6]      # the nominal alkaline flow (pH 7.03); the plant starts at its steady state
  initial_estimate: zero
  estimation_band: 0.05
  estimation_dwell_s: 100
mpc:
  horizon_steps: 10
  q_diagonal: [1]
  r_diagonal: [5]
observers:
  mhe_x0: {plugin: mhe, decision_variables: initial_state}
mpc_solvers:
  mpc: {plugin: projected_newton}   # a short name for the figures' keys: every pair's solver
output:
  case_figures: false        # the aggregate's figures stay (output.figures)
sweep:
  plant:
    - {name: lstm, options: {model_file: scenarios/models/ph_lstm_nx7.json}}
    - {name: ph_reactor}
    - {name: ph_reactor, options: {q2_mL_s: 0.5}}
  control.initial_estimate: [model_steady_state, zero]
  plant.output_noise_std: [[0.02], [0.1]]
  seed: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]

# Disturbances and model–plant mismatch, nominal against offset-free MPC (docs/paper-notes.md#offset-free,
# docs/scenario-format.md#disturbances-and-mismatch). The paper's closed loop (N = 10, Q = I, R = 5, on at
# 500 s; the trained model scenarios/models/ph_lstm_nx7.json) tracks 7, 8, 6.5, 7.5 pH for 1500 s each
# while the plant changes under it, in three cases:
#   - q2 step: the buffer flow drops from 0.55 to 0.4 mL/s at 1000 s (during the first set-point);
#   - acid feed: the acid flow ramps from 16.6 to 16.9 mL/s (+1.8 %) over 300 s from 1000 s (a larger rise,
#     e.g. to 17.2 mL/s, puts 8 pH out of the plant's reach with q3 <= 17 mL/s);
#   - pK2 mismatch: the plant's pK2 is 10.4 instead of the nominal 10.25 (which the data were recorded
#     with) from the start.
# Each case runs the nominal and the offset-free controller, every observer with projected_newton and the
# paper's observer with every solver, over 10 seeds of measurement noise: 3 × 2 × 10 = 60 cases (about a minute on 2 cores).
#
#   scripts/run scenarios/disturbance_rejection.yaml
#
# Results: results/disturbance_rejection/<sweep id>/aggregate.md — per case, pair and controller
# closed_loop.pairs[*].max_abs_offset_after_disturbance (the largest |offset| of the intervals from the
# first disturbance on), .max_abs_offset (per set-point segment), .iae; figures/iae.png. The data set
# is small (the model is loaded; the test FIT is only a check that it fits this plant).
name: disturbance_rejection
description: The paper's closed loop under a buffer-flow step, an acid-feed ramp and a pK2 mismatch, nominal vs offset-free MPC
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
  pairs: [lstm_observer/projected_newton, ekf/projected_newton, open_loop/projected_newton,
          lstm_observer/ipopt, lstm_observer/nlopt, lstm_observer/ceres]
  start_time_s: 500
  setpoints: [7, 8, 6.5, 7.5]
  hold_time_s: [1500]
  initial_input: [15.6]      # the nominal alkaline flow (pH 7.03); the plant starts at its steady state
  initial_estimate: zero
  disturbance_filter_gain: 0.2
mpc:
  horizon_steps: 10
  q_diagonal: [1]
  r_diagonal: [5]
mpc_solvers:
  nlopt:
    algorithm: LD_SLSQP
output:
  case_figures: false        # the aggregate's figures stay (output.figures)
sweep:
  control:
    - {disturbances: ['q2_mL_s = 0.4 at 1000 s'], plant_parameters: []}
    - {disturbances: ['q1_mL_s = 16.9 at 1000 s over 300 s'], plant_parameters: []}
    - {disturbances: [], plant_parameters: ['pk2 = 10.4']}
  control.offset_free: [false, true]
  seed: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]

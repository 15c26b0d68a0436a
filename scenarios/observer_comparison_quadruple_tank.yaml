# The estimation benchmark on a MIMO plant: every observer on the quadruple tank's closed loop (as
# scenarios/quadruple_tank.yaml, P−: two pumps, two measured levels, N = 10, Q = I, R = 5, controller on at
# 250 s, four set-point pairs for 1000 s each; without offset-free MPC, as scenarios/observer_comparison.yaml
# on the pH loop), on the trained model scenarios/models/quadruple_tank_lstm_nx7.json, with projected_newton
# as the MPC solver of every pair, in 12 conditions × 5 seeds of measurement noise = 60 cases:
#   - plant: the model itself (plant lstm on the model's file: no mismatch), the quadruple tank (the model's
#     own mismatch), and the tank with the valve splits γ = (0.65, 0.55) instead of P−'s (0.70, 0.60): an
#     unmeasured change of where the pumps' flows go, all through the run;
#   - initial estimate: model_steady_state (with the lstm plant its true state) and zero (a wrong one);
#   - measurement noise: std 0.01 V (the data's) and 0.05 V.
# Per pair (= observer): the estimate's RMSE over the whole run and after convergence, the time to enter
# the band (0.05 V for 100 s), the observers' update times and the closed-loop IAE (both outputs summed);
# docs/observers.md#quadruple-tank has the table and what it shows.
#
#   scripts/run scenarios/observer_comparison_quadruple_tank.yaml      # about 3 min on 2 cores once built
name: observer_comparison_quadruple_tank
description: Every observer on the quadruple tank's closed loop, from a correct and a wrong initial estimate, at two noise levels, without and with model-plant mismatch and a disturbance
seed: 1
stages: [dataset, identification, control]
plant:
  name: quadruple_tank
  sample_time_s: 5
  input_noise_std: [0.01]
  output_noise_std: [0.01]
dataset:
  source: generate
  train_experiments: 1
  validation_experiments: 1
  test_experiments: 1
  samples_per_experiment: 2000
  save: []
identification:
  model_file: scenarios/models/quadruple_tank_lstm_nx7.json
  washout_steps: 50
control:
  pairs:
    - open_loop/mpc
    - lstm_observer/mpc
    - ekf/mpc
    - ukf/mpc
    - mhe/mpc                  # moving-horizon estimation, M = 10, the process noise as decisions
    - mhe_x0/mpc               # the same with the window's initial state as the only decision
  start_time_s: 250
  # n_y = 2 values per set-point (y1, y2) [V]; at rest at v = (3, 3) V the levels give (6.13, 6.39) V.
  setpoints: [7.0, 6.4, 7.0, 7.2, 5.6, 5.8, 6.2, 6.4]
  hold_time_s: [1000]
  initial_input: [3.0, 3.0]  # P−'s operating point; the plant starts at its steady state
  initial_estimate: zero
  estimation_band: 0.05      # V
  estimation_dwell_s: 100
mpc:
  horizon_steps: 10
  q_diagonal: [1]
  r_diagonal: [5]
observers:
  mhe_x0: {plugin: mhe, decision_variables: initial_state}
mpc_solvers:
  mpc: {plugin: projected_newton}
output:
  case_figures: false
sweep:
  plant:
    - {name: lstm, options: {model_file: scenarios/models/quadruple_tank_lstm_nx7.json}}
    - {name: quadruple_tank}
    - {name: quadruple_tank, options: {valve_splits: [0.65, 0.55]}}
  control.initial_estimate: [model_steady_state, zero]
  plant.output_noise_std: [[0.01], [0.05]]
  seed: [1, 2, 3, 4, 5]

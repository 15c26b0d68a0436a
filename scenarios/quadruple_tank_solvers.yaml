# The closed loop of scenarios/quadruple_tank_nmp.yaml (the quadruple tank at its non-minimum-phase
# operating point P+, two inputs and two outputs, offset-free MPC) solved by the four NLP solvers
# side by side, swept over 10 seeds of measurement noise and the horizon N ∈ {10, 20, 40}: 30 cases,
# one trained model (scenarios/models/quadruple_tank_nmp_lstm_nx7.json, trained by
# scenarios/quadruple_tank_nmp.yaml). The four solvers run as four control.pairs of each case, so they
# see the same noise realisation; the aggregate groups by N and by pair (= solver). What the table
# shows: docs/performance.md#quadruple-tank-solvers.
#
#   scripts/run scenarios/quadruple_tank_solvers.yaml      # about 3 minutes on 2 cores
#
# Results: results/quadruple_tank_solvers/<sweep id>/aggregate.md (and .csv), aggregate_timing.md,
# figures/solve_time_cdf.png, figures/iae.png; one run folder per case under cases/.
name: quadruple_tank_solvers
description: The quadruple tank at P+ with ipopt, nlopt (SLSQP), ceres and projected_newton, over 10 noise seeds and N = 10, 20, 40
seed: 1
stages: [dataset, identification, control]
plant:
  name: quadruple_tank
  options: {operating_point: nonminimum_phase}
  sample_time_s: 5
  input_noise_std: [0.01]
  output_noise_std: [0.01]
dataset:
  source: generate
  train_experiments: 15
  validation_experiments: 4
  test_experiments: 1
  samples_per_experiment: 2000
  save: []
identification:
  model_file: scenarios/models/quadruple_tank_nmp_lstm_nx7.json
  washout_steps: 50
control:
  pairs: [lstm_observer/ipopt, lstm_observer/nlopt, lstm_observer/ceres, lstm_observer/projected_newton]
  start_time_s: 250
  setpoints: [6.8, 6.6,   6.8, 7.2,   5.6, 6.0,   6.2, 6.6]   # as scenarios/quadruple_tank_nmp.yaml
  hold_time_s: [1500]
  initial_input: [3.15, 3.15]
  initial_estimate: zero
  offset_free: true
  settling_band: 0.05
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
  seed: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]
  mpc.horizon_steps: [10, 20, 40]

# Two configurations of each of two solvers side by side in the paper's closed loop (as
# scenarios/paper_ph.yaml: N = 10, Q = I, R = 5, controller on at 500 s, set-points 7, 8, 6.5, 6,
# 7.5 pH for 1000 s each; docs/paper-notes.md#mpc-paper-test), on the certified model of
# scenarios/models/ph_lstm_nx7.json: Ipopt with the exact Hessian (its default) against Ipopt with
# L-BFGS, NLopt's SLSQP against its MMA. A configuration is a named instance of a plugin
# (mpc_solvers: {<name>: {plugin: <plugin>, <option>: <value>}}); the pairs, the table, the CSV files
# and the figures use the instance names. Every solve's optimality is checked
# (mpc.check_optimality): a point reported solved that is not a first-order point is an event.
#
#   scripts/run scenarios/solver_configurations.yaml
name: solver_configurations
description: Ipopt (exact Hessian vs L-BFGS) and NLopt (SLSQP vs MMA) side by side in the paper's closed loop
seed: 1
stages: [dataset, identification, control]
plant:
  name: ph_reactor
  sample_time_s: 10
  input_noise_std: [0.02]
  output_noise_std: [0.02]
dataset:
  source: generate
  train_experiments: 15
  validation_experiments: 4
  test_experiments: 1
  samples_per_experiment: 2000
  save: []
identification:
  model_file: scenarios/models/ph_lstm_nx7.json
  washout_steps: 50
control:
  pairs: [lstm_observer/ipopt, lstm_observer/ipopt_lbfgs, lstm_observer/nlopt_slsqp, lstm_observer/nlopt_mma]
  start_time_s: 500
  setpoints: [7, 8, 6.5, 6, 7.5]
  hold_time_s: [1000]
  initial_input: [15.6]      # the nominal alkaline flow (pH 7.03); the plant starts at its steady state
  initial_estimate: zero
mpc:
  horizon_steps: 10
  q_diagonal: [1]
  r_diagonal: [5]
  check_optimality: true   # docs/paper-notes.md#optimality-check
mpc_solvers:
  ipopt_lbfgs:
    plugin: ipopt
    hessian: lbfgs
  nlopt_slsqp:
    plugin: nlopt
    algorithm: LD_SLSQP
  nlopt_mma:
    plugin: nlopt
    algorithm: LD_MMA

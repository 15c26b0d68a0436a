# The paper's closed loop (as scenarios/paper_ph.yaml: N = 10, Q = I, R = 5, controller on at 500 s,
# set-points 7, 8, 6.5, 6, 7.5 pH for 1000 s each; docs/paper-notes.md#mpc-paper-test) solved by four NLP solvers (the
# wrapped libraries ipopt, nlopt (SLSQP) and ceres; projected_newton is this project's own bound-constrained Newton),
# swept over 10 seeds of measurement noise and the horizon N ∈ {5, 10, 20}: 30 cases, one trained
# model (scenarios/models/ph_lstm_nx7.json, see the README there). The four solvers run as four
# control.pairs of each case, so they see the same noise realisation and are compared within one
# run; the aggregate groups by N and by pair (= solver). The seed also draws the data set on which
# the model's test FIT is reported.
#
#   scripts/run scenarios/solver_comparison.yaml                       # all cases, all cores
#   scripts/run scenarios/solver_comparison.yaml --run-id cmp --shard 1/3   # one of three shards ...
#   build/bin/issmpc merge results/solver_comparison/cmp               # ... then the aggregate
#
# Results: results/solver_comparison/<sweep id>/aggregate.md (and .csv), aggregate_timing.md,
# figures/solve_time_cdf.png, figures/iae.png; one run folder per case under cases/, without figures
# (output.case_figures: false; gnuplot took most of a case's wall time).
name: solver_comparison
description: The paper's closed loop with ipopt, nlopt (SLSQP), ceres and projected_newton, over 10 noise seeds and N = 5, 10, 20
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
  pairs: [lstm_observer/ipopt, lstm_observer/nlopt, lstm_observer/ceres, lstm_observer/projected_newton]
  start_time_s: 500
  setpoints: [7, 8, 6.5, 6, 7.5]
  hold_time_s: [1000]
  initial_input: [15.6]      # the nominal alkaline flow (pH 7.03); the plant starts at its steady state
  initial_estimate: zero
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
  mpc.horizon_steps: [5, 10, 20]

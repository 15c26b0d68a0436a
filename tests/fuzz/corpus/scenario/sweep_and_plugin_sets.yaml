name: sweep_case
stages: [dataset, identification, control]
dataset: {samples_per_experiment: 300, train_experiments: 2, validation_experiments: 1, test_experiments: 1}
identification: {model_file: scenarios/models/ph_lstm_nx7.json}
control:
  pairs: [lstm_observer/ipopt, ekf/nlopt, open_loop/ceres]
  setpoints: [7, 8]
  hold_time_s: [100]
  initial_input: [15.6]
mpc: {horizon_steps: 5, q_diagonal: [1], r_diagonal: [5]}
observers:
  ekf: {}
mpc_solvers:
  nlopt: {algorithm: LD_SLSQP}
sweep:
  seed: [1, 2]
  mpc.horizon_steps: [5, 10]
  control.pairs: [[ekf/ipopt], [open_loop/nlopt]]

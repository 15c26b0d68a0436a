# The Elman network (docs/models.md#rnn) trained with its δISS penalty (docs/models.md#rnn-penalty) on
# the authors' external data set ../shared/data/Dataset_6000.mat (its own train / validation / test
# splits), certified (ν = ‖U‖∞ − 1 < 0) and scored by its test FIT, then run in the paper's closed
# loop on the pH plant (N = 10, Q = I, R = 5, set-points 7, 8, 6.5, 6, 7.5 pH for 1000 s each;
# docs/paper-notes.md#mpc-paper-test) with every solver and the two observers that take every class.
# Run from the project root:
#   scripts/run scenarios/rnn_dataset_6000.yaml
# What it reached and how long it took: docs/models.md#rnn-training.
name: rnn_dataset_6000
description: Elman network (rnn) n_x = 8 trained on Dataset_6000.mat with the deltaISS penalty, certified, in the paper's closed loop
seed: 1
stages: [dataset, identification, control]
plant:
  name: ph_reactor
  sample_time_s: 10
  input_noise_std: [0.02]
  output_noise_std: [0.02]
dataset:
  source: file
  file: ../shared/data/Dataset_6000.mat
  save: []
identification:
  model: rnn
  layers: [8]              # n_x = 4, 8, 16, 32 tried: 96.52, 97.32, 97.34, 97.34 % test FIT (docs/models.md#rnn-training)
  washout_steps: 50
  max_iterations: 3000     # an iteration budget, so that the run is reproducible bit for bit
  max_wall_time_s: 900     # a safety net only
  fit_initial_state: random
trainer:
  name: ceres
  options:
    # The smoothed δISS penalty: a smooth upper bound of ν = ‖U‖∞ − 1 (docs/models.md#rnn-penalty), so
    # every accepted iterate is still certified; with the exact one L-BFGS stalls on the kink of the norm.
    smoothing: 0.001
control:
  pairs: [ekf/ipopt, ekf/nlopt, ekf/ceres, ekf/projected_newton, open_loop/ipopt, open_loop/nlopt, open_loop/ceres, open_loop/projected_newton]
  start_time_s: 500
  setpoints: [7, 8, 6.5, 6, 7.5]
  hold_time_s: [1000]
  initial_input: [15.6]      # the nominal alkaline flow (pH 7.03); the plant starts at its steady state
  initial_estimate: zero
mpc:
  horizon_steps: 10
  q_diagonal: [1]
  r_diagonal: [5]

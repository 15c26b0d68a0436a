# Which recurrent model class gives the best certified model and the best closed loop? Five classes —
# the paper's LSTM (n_x = 7), the GRU (n_x = 8, docs/models.md), two-layer stacks of each and the Elman
# network rnn (n_x = 8, docs/models.md#rnn) — are each trained with the smoothed δISS penalty (ceres, 3000 iterations) from 5 seeds on two data sets: the authors' external
# ../shared/data/Dataset_6000.mat (6000 / 2500 / 2500 samples) and the paper's generated one (15 / 4 / 1
# experiments of 2000 samples, drawn from the seed). Each model then runs the paper's closed loop on the
# pH plant (N = 10, Q = I, R = 5, set-points 7, 8, 6.5, 6, 7.5 pH for 1000 s each;
# docs/paper-notes.md#mpc-paper-test) with the EKF and every solver, and with the open-loop observer:
# the observers that take every class (lstm_observer is the paper's LSTM observer only).
# 5 classes × 2 data sets × 5 seeds = 50 cases. Run from the project root:
#
#   scripts/run scenarios/model_comparison.yaml                       # every case, all cores
#   scripts/run scenarios/model_comparison.yaml --set sweep.seed=[1]  # one seed: 10 cases
#   scripts/run scenarios/model_comparison.yaml --set sweep.seed=[1] \
#     --set 'sweep.identification=[{model: rnn, layers: [8]}]' \
#     --set 'sweep.dataset=[{source: file, file: ../shared/data/Dataset_6000.mat}]'  # one case
#
# Results: results/model_comparison/<sweep id>/aggregate.md (and .csv), grouped by class and data set:
# test FIT mean ± std, certificate.delta_iss (mean = the fraction certified), the certificate's
# residuals, the closed loop's IAE and offsets per (observer, solver) pair, its failures and fallbacks;
# aggregate_timing.md: training time, median solve time; figures/iae.png, figures/solve_time_cdf.png.
name: model_comparison
description: LSTM, GRU, deep LSTM, deep GRU and RNN, certified, 5 seeds on Dataset_6000 and on the paper's data set, in the paper's closed loop
seed: 1
stages: [dataset, identification, control]
plant:
  name: ph_reactor
  sample_time_s: 10
  input_noise_std: [0.02]
  output_noise_std: [0.02]
dataset:
  train_experiments: 15
  validation_experiments: 4
  test_experiments: 1
  samples_per_experiment: 2000
  save: []
identification:
  washout_steps: 50
  max_iterations: 3000     # the same budget for every class, in iterations so that a case is reproducible
  max_wall_time_s: 900     # a safety net only
trainer:
  name: ceres
  options:
    # The smoothed δISS penalty (a smooth upper bound of the residuals, so every iterate it accepts is
    # certified): with the exact one L-BFGS stalls where the certificate binds (docs/models.md#training-a-gru).
    smoothing: 0.001
control:
  pairs: [ekf/ipopt, ekf/nlopt, ekf/ceres, ekf/projected_newton, open_loop/ipopt]
  start_time_s: 500
  setpoints: [7, 8, 6.5, 6, 7.5]
  hold_time_s: [1000]
  initial_input: [15.6]      # the nominal alkaline flow (pH 7.03); the plant starts at its steady state
  initial_estimate: zero
mpc:
  horizon_steps: 10
  q_diagonal: [1]
  r_diagonal: [5]
output:
  case_figures: false        # the aggregate draws its own; gnuplot would take most of a case's time
sweep:
  identification:
    - {model: lstm, layers: [7]}
    - {model: gru, layers: [8]}
    - {model: deep_lstm, layers: [7, 7]}
    - {model: deep_gru, layers: [8, 8]}
    - {model: rnn, layers: [8]}
  dataset:
    - {source: file, file: ../shared/data/Dataset_6000.mat}
    - {source: generate}
  seed: [1, 2, 3, 4, 5]

# The paper's whole pipeline (the main job of `scripts/run`): the pH data set, LSTM training with the
# δISS penalty (ceres), the certificate, test FIT (Fig. 3), the mismatch bound ρ_w, and the closed
# loop of Figs. 4–5: the paper's observer and MPC (N = 10, Q = I, R = 5, on at 500 s, set-points
# 7, 8, 6.5, 6, 7.5 pH for 1000 s each; docs/paper-notes.md#mpc-paper-test) with three NLP solvers side by side, and
# the EKF and the open-loop observer with Ipopt, all on the same measurement noise.
# Reuse a trained model instead of retraining with
#   --set identification.model_file=results/paper_ph/<run id>/model.json
name: paper_ph
description: Learning MPC with LSTM networks - the paper's pH reactor pipeline
seed: 1
stages: [dataset, identification, mismatch, control]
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
  save: [mat]
identification:
  nx: 7
  washout_steps: 50
  max_iterations: 100000   # ceres (exact δISS penalty, the default) stops on its own convergence test after about 1000-1500 iterations (20-45 s), reproducibly; rmsprop runs to its early stop or the wall-clock budget
  max_wall_time_s: 600      # a safety net only
trainer:
  name: ceres
mismatch:
  epsilon: 0.01
  beta: 0.000001
  horizon_steps: 300
control:
  pairs: [lstm_observer/ipopt, lstm_observer/nlopt, lstm_observer/ceres, lstm_observer/projected_newton, ekf/ipopt, open_loop/ipopt]
  start_time_s: 500
  setpoints: [7, 8, 6.5, 6, 7.5]
  hold_time_s: [1000]
  initial_input: [15.6]      # the nominal alkaline flow (pH 7.03); the plant starts at its steady state
  initial_estimate: zero
mpc:
  horizon_steps: 10
  q_diagonal: [1]
  r_diagonal: [5]

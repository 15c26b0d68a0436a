# The paper's whole pipeline (the main job of `scripts/run`): the pH data set, LSTM training with the
# δISS penalty (ceres), the certificate, test FIT (Fig. 3), the mismatch bound ρ_w, and — once the
# control stage exists (issue 4) — the observer, the MPC and the closed loop of Figs. 4–5.
# Reuse a trained model instead of retraining with
#   --set identification.model_file=results/paper_ph/<run id>/model.json
name: paper_ph
description: Learning MPC with LSTM networks - the paper's pH reactor pipeline
seed: 1
stages: [dataset, identification, mismatch]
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
  max_iterations: 100000   # ceres stops on its own convergence test (about 1000-5000 iterations); rmsprop runs to the wall-clock budget
  max_wall_time_s: 600
trainer:
  name: ceres
mismatch:
  epsilon: 0.01
  beta: 0.000001
  horizon_steps: 300

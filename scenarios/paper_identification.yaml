# Identification as in the paper (Sections "LSTM networks" and "Identification"):
# the paper's data set (see ph_dataset.yaml), an n_x = 7 LSTM trained with the paper's loss
# (MSE + δISS penalty, ρ⁺ = 4e-3, ρ⁻ = 2e-5, docs/paper-notes.md#loss-sign with clearance ε = 0.05),
# certified by Props. 1–2, FIT on the test experiment (eq. example:fit) from a random initial state,
# and the model–plant mismatch bound ρ_w by the scenario approach (ε = 0.01, β = 1e-6, K = 2964).
# Swap the trainer with --set trainer.name=rmsprop (the paper's algorithm).
name: paper_identification
description: Paper identification - LSTM n_x = 7 on the pH data set, certificate, FIT, rho_w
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
  hold_min_samples: 30
  hold_max_samples: 100
  save: [mat]
identification:
  nx: 7
  washout_steps: 50
  rho_plus: 0.004
  rho_minus: 0.00002
  clearance: 0.05
  max_iterations: 100000   # ceres (exact δISS penalty, the default) stops on its own convergence test after about 1000-1500 iterations (20-45 s), reproducibly; rmsprop runs to its early stop or the wall-clock budget
  max_wall_time_s: 600      # a safety net only
  restarts: 1
  fit_initial_state: random
trainer:
  name: ceres
mismatch:
  epsilon: 0.01
  beta: 0.000001
  horizon_steps: 300
  washout_steps: 50

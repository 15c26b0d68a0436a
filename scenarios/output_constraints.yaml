# Output constraints tightened by the mismatch bound ρ_w (docs/paper-notes.md#output-constraints). The
# paper's closed loop (N = 10, Q = I, R = 5, the model scenarios/models/ph_lstm_nx7.json) is asked for
# 8 pH while the pH must stay at or below 7.8: the MPC's predicted outputs are bounded (hard
# constraints; solvers with general constraints only), either at 7.8 itself ('none') or at 7.8 − ρ_w
# ('rho_w', ρ_w from the mismatch stage of the same run), and the noise-free plant output's
# violations of pH ≤ 7.8 are counted. Set-points 7, 8, 7 pH for 1500 s each; 10 noise seeds.
#
#   scripts/run scenarios/output_constraints.yaml
#
# Results: results/output_constraints/<sweep id>/aggregate.md — closed_loop.pairs[*].output_band_violations,
# .output_band_max_excursion and .iae per tightening and pair.
name: output_constraints
description: The paper's closed loop with pH <= 7.8 while asking for 8 pH, the MPC's bound untightened or tightened by rho_w
seed: 1
stages: [dataset, identification, mismatch, control]
plant:
  name: ph_reactor
  sample_time_s: 10
  input_noise_std: [0.02]
  output_noise_std: [0.02]
dataset:
  source: generate
  train_experiments: 1
  validation_experiments: 1
  test_experiments: 1
  samples_per_experiment: 2000
  save: []
identification:
  model_file: scenarios/models/ph_lstm_nx7.json
  washout_steps: 50
mismatch:
  epsilon: 0.01
  beta: 0.000001
  horizon_steps: 300
control:
  pairs: [lstm_observer/ipopt, ekf/ipopt, lstm_observer/nlopt]
  start_time_s: 500
  setpoints: [7, 8, 7]
  hold_time_s: [1500]
  initial_input: [15.6]
  initial_estimate: zero
mpc:
  horizon_steps: 10
  q_diagonal: [1]
  r_diagonal: [5]
  output_max: [7.8]
mpc_solvers:
  nlopt:
    algorithm: LD_SLSQP
output:
  case_figures: false
sweep:
  mpc.output_tightening: [none, rho_w]
  seed: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]

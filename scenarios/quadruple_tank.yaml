# Johansson's quadruple-tank process at its minimum-phase operating point P− (docs/plants.md): two
# pumps v1, v2 [V], two measured levels y = k_c (h1, h2) [V]. The whole pipeline on a plant of two
# inputs and two outputs: the data set (an independent MPRS per pump), LSTM training with the δISS
# penalty, the certificate, FIT per output, ρ_w per output, and offset-free MPC tracking set-point
# changes of one level at a time and of both together, for the paper scenario's six (observer,
# solver) pairs.
# Noise: 0.01 V on each pump's recorded voltage and on each level's measurement (0.02 cm of level),
# about 0.5 % of the levels' range over the data set.
# Reuse a trained model instead of retraining with
#   --set identification.model_file=scenarios/models/quadruple_tank_lstm_nx7.json
name: quadruple_tank
description: The paper's pipeline on the quadruple-tank process (P-, minimum phase), two inputs and two outputs
seed: 1
stages: [dataset, identification, mismatch, control]
plant:
  name: quadruple_tank
  sample_time_s: 5           # the lower tanks' time constants are 60-90 s at P-
  input_noise_std: [0.01]
  output_noise_std: [0.01]
dataset:
  source: generate
  train_experiments: 15
  validation_experiments: 4
  test_experiments: 1
  samples_per_experiment: 2000   # 10000 s each; MPRS holds of 30-100 samples (150-500 s) per pump
  save: [mat, csv]
identification:
  nx: 7                     # the paper's state size
  washout_steps: 50
  max_iterations: 100000    # ceres stops on its own convergence test (about 1300 iterations, 40 s)
  max_wall_time_s: 900      # a safety net only
trainer:
  name: ceres
mismatch:
  epsilon: 0.01
  beta: 0.000001            # two outputs: K = 3164 scenarios (docs/paper-notes.md#scenario-count)
  horizon_steps: 400
  washout_steps: 150        # 750 s: each scenario starts the plant at rest and the model at a random state;
                            # the upper tanks need that long to forget the start (50 samples leave 4x larger peaks)
control:
  pairs: [lstm_observer/ipopt, lstm_observer/nlopt, lstm_observer/ceres, lstm_observer/projected_newton, ekf/ipopt, open_loop/ipopt]
  start_time_s: 250
  # n_y = 2 values per set-point (y1, y2) [V]; at rest at v = (3, 3) V the levels give (6.13, 6.39) V.
  setpoints: [7.0, 6.4,     # y1 up alone
              7.0, 7.2,     # y2 up alone
              5.6, 5.8,     # both down together
              6.2, 6.4]     # both back up together
  hold_time_s: [1000]
  initial_input: [3.0, 3.0]  # P-'s operating point; the plant starts at its steady state
  initial_estimate: zero
  offset_free: true
  settling_band: 0.05
mpc:
  horizon_steps: 10
  q_diagonal: [1]
  r_diagonal: [5]

# YAML features the loader must handle or reject cleanly: anchors, aliases, merge keys, flow maps.
name: anchors
seed: &s 3
stages: [dataset, identification]
plant: {name: ph_reactor, sample_time_s: 10, input_noise_std: [0.0], output_noise_std: [0.0]}
dataset: &d
  source: generate
  train_experiments: *s
  validation_experiments: 1
  test_experiments: 1
  samples_per_experiment: 200
identification:
  nx: 3
  max_iterations: 5
trainer:
  name: rmsprop
  options: {}

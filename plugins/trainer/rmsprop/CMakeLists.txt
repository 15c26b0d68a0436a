# trainer/rmsprop: the paper's training algorithm (Section "Identification"): RMSProp on
# one randomly picked training experiment per mini-batch, early stopping on the validation MSE.
# Depends only on the framework (Eigen); no third-party optimiser.
issmpc_add_plugin(trainer rmsprop
  SOURCES rmsprop.cpp)
target_compile_options(issmpc_plugin_trainer_rmsprop PRIVATE -Wall -Wextra)

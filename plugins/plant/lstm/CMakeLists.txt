# plant/lstm: a trained LSTM model file used as the plant (physical units through the file's
# normalisation), so the observer and MPC theory can be tested without model-plant mismatch.
issmpc_add_plugin(plant lstm
  SOURCES lstm_plant.cpp)
target_compile_options(issmpc_plugin_plant_lstm PRIVATE -Wall -Wextra)

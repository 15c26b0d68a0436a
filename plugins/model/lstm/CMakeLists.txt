# model/lstm: the paper's LSTM (eq. model:lstm) behind the model seam (issmpc/model.h).
# The class library issmpc_model_lstm holds the class: the network (issmpc/lstm.h) and its sequence
# evaluator, its certificate (Props. 1-2) and bounds, its model file's weights, its horizon kernel, the
# paper's terminal weight (issmpc/lstm_control.h) and the class behind the seam (issmpc/model_lstm.h).
# The plugin module registers it; the paper's observer (observer/lstm_observer) and the ceres trainer's
# epigraph form of the penalty link the library too.
issmpc_add_class_library(model_lstm
  SOURCES lstm.cpp certificate.cpp lstm_io.cpp model_lstm.cpp lstm_recurrent_model.cpp lstm_horizon.cpp
          lstm_control.cpp
  LIBRARIES nlohmann_json::nlohmann_json)
issmpc_add_plugin(model lstm
  SOURCES lstm_plugin.cpp
  LIBRARIES issmpc_model_lstm)
target_compile_options(issmpc_plugin_model_lstm PRIVATE -Wall -Wextra)

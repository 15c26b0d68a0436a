# model/lstm: the paper's LSTM (eq. model:lstm) behind the model seam (issmpc/model.h).
issmpc_add_plugin(model lstm
  SOURCES lstm_model.cpp lstm_horizon.cpp)
target_compile_options(issmpc_plugin_model_lstm PRIVATE -Wall -Wextra)

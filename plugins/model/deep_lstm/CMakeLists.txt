# model/deep_lstm: stacks of the `lstm` model plugin's layers (issmpc/stacked_model.h, docs/models.md).
issmpc_add_plugin(model deep_lstm
  SOURCES deep_lstm_model.cpp
  LIBRARIES issmpc_model_stacked)
target_compile_options(issmpc_plugin_model_deep_lstm PRIVATE -Wall -Wextra)

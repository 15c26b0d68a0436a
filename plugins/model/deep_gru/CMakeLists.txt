# model/deep_gru: stacks of the `gru` model plugin's layers (issmpc/stacked_model.h, docs/models.md).
issmpc_add_plugin(model deep_gru
  SOURCES deep_gru_model.cpp
  LIBRARIES issmpc_model_stacked)
target_compile_options(issmpc_plugin_model_deep_gru PRIVATE -Wall -Wextra)

# model/gru: the state-space GRU (docs/models.md) behind the model seam (issmpc/model.h).
issmpc_add_plugin(model gru
  SOURCES gru_model.cpp
  LIBRARIES nlohmann_json::nlohmann_json)
target_compile_options(issmpc_plugin_model_gru PRIVATE -Wall -Wextra)

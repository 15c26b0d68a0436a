# model/gru: the state-space GRU (docs/models.md) behind the model seam (issmpc/model.h).
# The class library issmpc_model_gru holds the class (issmpc/gru.h, its certificate and its sequence
# evaluator); the plugin module registers it.
issmpc_add_class_library(model_gru
  SOURCES gru.cpp gru_certificate.cpp gru_sequence.cpp)
issmpc_add_plugin(model gru
  SOURCES gru_model.cpp
  LIBRARIES issmpc_model_gru nlohmann_json::nlohmann_json)
target_compile_options(issmpc_plugin_model_gru PRIVATE -Wall -Wextra)

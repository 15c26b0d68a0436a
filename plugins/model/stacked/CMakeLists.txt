# model/stacked: no plugin of its own, the class library of the deep networks (docs/models.md#deep-networks):
# issmpc_model_stacked (issmpc/stacked_model.h), a stack of layers of any class that offers the stacking
# hooks, which the deep_lstm and deep_gru plugins register.
issmpc_add_class_library(model_stacked
  SOURCES stacked_model.cpp stacked_sequence.cpp
  LIBRARIES nlohmann_json::nlohmann_json)

# observer/lstm_observer: the paper's observer, eq. (obsv:model), with gains tuned by Prop. 3 (NLopt).
# NLopt is linked privately; nlopt.hpp is used only in lstm_observer.cpp (docs/architecture.md).
# Declared dependency: the LSTM's class library (plugins/model/lstm), for the LSTM's own weights.
find_package(NLopt REQUIRED)
issmpc_add_plugin(observer lstm_observer
  SOURCES lstm_observer.cpp
  LIBRARIES NLopt::nlopt issmpc_model_lstm)
target_compile_options(issmpc_plugin_observer_lstm_observer PRIVATE -Wall -Wextra)

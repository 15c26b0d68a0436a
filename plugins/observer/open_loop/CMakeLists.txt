# observer/open_loop: the model simulated alongside the plant (L = 0 in eq. (obsv:model)).
# Declared dependency: the LSTM's class library (plugins/model/lstm), for the figures of Thm 2 it
# reports on an LSTM (any other class: its certificate's verdict and residuals).
issmpc_add_plugin(observer open_loop
  SOURCES open_loop.cpp
  LIBRARIES issmpc_model_lstm)
target_compile_options(issmpc_plugin_observer_open_loop PRIVATE -Wall -Wextra)

# observer/ekf: extended Kalman filter on the LSTM state χ = [x; ξ] with exact step Jacobians.
issmpc_add_plugin(observer ekf
  SOURCES ekf.cpp)
target_compile_options(issmpc_plugin_observer_ekf PRIVATE -Wall -Wextra)

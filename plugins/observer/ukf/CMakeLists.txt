# observer/ukf: unscented Kalman filter on the model state χ (scaled sigma points through the model's step).
issmpc_add_plugin(observer ukf
  SOURCES ukf.cpp)
target_compile_options(issmpc_plugin_observer_ukf PRIVATE -Wall -Wextra)

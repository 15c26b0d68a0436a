# observer/open_loop: the model simulated alongside the plant (L = 0 in eq. (obsv:model)).
issmpc_add_plugin(observer open_loop
  SOURCES open_loop.cpp)
target_compile_options(issmpc_plugin_observer_open_loop PRIVATE -Wall -Wextra)

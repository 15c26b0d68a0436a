# plant/quadruple_tank: Johansson's quadruple-tank process (quadruple_tank_model.h holds its physics,
# header-only, which the tests read too); no third-party library.
issmpc_add_plugin(plant quadruple_tank
  SOURCES quadruple_tank.cpp)
target_compile_options(issmpc_plugin_plant_quadruple_tank PRIVATE -Wall -Wextra)

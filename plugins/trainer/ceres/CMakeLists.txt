# trainer/ceres: training of any model class with Ceres Solver (Levenberg–Marquardt on the simulation
# residuals, or L-BFGS on the full loss). Ceres is linked privately; its headers are used only in this
# folder (docs/architecture.md: third-party headers only inside the plugin that wraps them).
# Declared dependency: the LSTM's class library (plugins/model/lstm), for the epigraph form of the
# LSTM's δISS penalty (option lifted).
find_package(Ceres 2.1 REQUIRED)
issmpc_add_plugin(trainer ceres
  SOURCES ceres_trainer.cpp
  LIBRARIES Ceres::ceres issmpc_model_lstm)
target_compile_options(issmpc_plugin_trainer_ceres PRIVATE -Wall -Wextra)

# Measurement driver for tuning the defaults on a real data set (not installed, not a test):
#   build/tools/issmpc_trainer_ceres_bench <dataset.mat|csv> [key=value ...]
add_executable(issmpc_trainer_ceres_bench tools/trainer_ceres_bench.cpp)
target_link_libraries(issmpc_trainer_ceres_bench PRIVATE issmpc issmpc_model_lstm)
target_compile_definitions(issmpc_trainer_ceres_bench PRIVATE
  ISSMPC_BUILD_PLUGIN_DIR="${ISSMPC_BUILD_PLUGIN_DIR}")
set_target_properties(issmpc_trainer_ceres_bench PROPERTIES
  RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tools)
add_dependencies(issmpc_trainer_ceres_bench issmpc_plugin_trainer_ceres)

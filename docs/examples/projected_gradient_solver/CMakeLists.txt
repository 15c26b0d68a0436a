# projected_gradient_solver: an out-of-tree issmpc mpc_solver plugin, the solver walk-through of
# docs/writing-a-plugin.md.
#
#   cmake -S docs/examples/projected_gradient_solver -B /tmp/pg-build -DCMAKE_PREFIX_PATH=<issmpc prefix>
#   cmake --build /tmp/pg-build
#   ISSMPC_PLUGIN_PATH=/tmp/pg-build <issmpc prefix>/bin/issmpc conformance mpc_solver projected_gradient
#
# PROJECTED_GRADIENT_DEFECT builds a deliberately wrong variant that the conformance checks must catch
# (tests/install_plugin_test.sh): solved_early ("solved" after three iterations, off the optimum) or
# out_of_bounds (the steps are not projected onto the bounds).
cmake_minimum_required(VERSION 3.20)
project(projected_gradient_solver LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(PROJECTED_GRADIENT_DEFECT "" CACHE STRING "Build a wrong variant: solved_early or out_of_bounds (empty: none)")

# The installed package: issmpc::issmpc (headers, libissmpc.so, Eigen) and issmpc_add_plugin().
find_package(issmpc REQUIRED)

# The module goes straight into this build folder, so ISSMPC_PLUGIN_PATH=<build folder> finds it.
set(ISSMPC_PLUGIN_OUTPUT_DIR ${PROJECT_BINARY_DIR})
issmpc_add_plugin(mpc_solver projected_gradient SOURCES projected_gradient_solver.cpp)
target_compile_options(issmpc_plugin_mpc_solver_projected_gradient PRIVATE -Wall -Wextra)
if(PROJECTED_GRADIENT_DEFECT STREQUAL "solved_early")
  target_compile_definitions(issmpc_plugin_mpc_solver_projected_gradient PRIVATE WRONG_SOLVED_EARLY)
elseif(PROJECTED_GRADIENT_DEFECT STREQUAL "out_of_bounds")
  target_compile_definitions(issmpc_plugin_mpc_solver_projected_gradient PRIVATE WRONG_OUT_OF_BOUNDS)
elseif(NOT PROJECTED_GRADIENT_DEFECT STREQUAL "")
  message(FATAL_ERROR "PROJECTED_GRADIENT_DEFECT must be empty, solved_early or out_of_bounds, not '${PROJECTED_GRADIENT_DEFECT}'")
endif()

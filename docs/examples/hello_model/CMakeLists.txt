# hello_model: an out-of-tree model class (tanh_rnn), the worked example of docs/writing-a-plugin.md.
#
#   cmake -S docs/examples/hello_model -B /tmp/hello-model-build -DCMAKE_PREFIX_PATH=<issmpc prefix>
#   cmake --build /tmp/hello-model-build
#   ISSMPC_PLUGIN_PATH=/tmp/hello-model-build <issmpc prefix>/bin/issmpc conformance model tanh_rnn
#
# -DTANH_RNN_DEFECT=gradient builds a deliberately wrong variant (tanh' left out of the back-propagation
# through time) that the conformance checks must catch (tests/install_plugin_test.sh).
cmake_minimum_required(VERSION 3.20)
project(hello_model LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# The installed package: the target issmpc::issmpc (headers, libissmpc.so, Eigen) and the helper
# issmpc_add_plugin(). The weights JSON is read through issmpc/model_weights.h: no JSON library here.
find_package(issmpc REQUIRED)

set(TANH_RNN_DEFECT "" CACHE STRING "Build a wrong variant: gradient (empty: none)")

set(ISSMPC_PLUGIN_OUTPUT_DIR ${PROJECT_BINARY_DIR})
# Builds issmpc_plugin_model_tanh_rnn.so (category model, name tanh_rnn).
issmpc_add_plugin(model tanh_rnn SOURCES hello_model.cpp)
target_compile_options(issmpc_plugin_model_tanh_rnn PRIVATE -Wall -Wextra)
if(TANH_RNN_DEFECT STREQUAL "gradient")
  target_compile_definitions(issmpc_plugin_model_tanh_rnn PRIVATE WRONG_GRADIENT)
elseif(NOT TANH_RNN_DEFECT STREQUAL "")
  message(FATAL_ERROR "TANH_RNN_DEFECT must be empty or gradient, not '${TANH_RNN_DEFECT}'")
endif()

# hello_plant: an out-of-tree issmpc plugin, the worked example of docs/writing-a-plugin.md.
#
#   cmake -S docs/examples/hello_plant -B /tmp/hello-build -DCMAKE_PREFIX_PATH=<issmpc prefix>
#   cmake --build /tmp/hello-build
#   ISSMPC_PLUGIN_PATH=/tmp/hello-build <issmpc prefix>/bin/issmpc plugins
cmake_minimum_required(VERSION 3.20)
project(hello_plant LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# The installed package: the target issmpc::issmpc (headers, libissmpc.so, Eigen) and the helper
# issmpc_add_plugin(). ExactVersion: a plugin is built for one framework version.
find_package(issmpc REQUIRED)

# Put the module straight into this build folder, so ISSMPC_PLUGIN_PATH=<build folder> finds it.
set(ISSMPC_PLUGIN_OUTPUT_DIR ${PROJECT_BINARY_DIR})
# Builds issmpc_plugin_plant_hello_plant.so (category plant, name hello_plant).
issmpc_add_plugin(plant hello_plant SOURCES hello_plant.cpp)
target_compile_options(issmpc_plugin_plant_hello_plant PRIVATE -Wall -Wextra)

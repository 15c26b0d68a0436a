cmake_minimum_required(VERSION 3.20)
project(issmpc VERSION 0.1.0 LANGUAGES CXX)

# Plugin ABI: a fingerprint of the public headers, computed here (cmake/issmpcAbi.cmake) and written
# into the generated issmpc/version.h; ISSMPC_PLUGIN_ENTRY compiles it into every module and the
# loader refuses a module of another fingerprint. An edit of any public header reconfigures (the
# headers are configure dependencies) and changes it: no number to remember to bump.
include(cmake/issmpcAbi.cmake)
issmpc_plugin_abi_inputs(ISSMPC_ABI_INPUTS ${PROJECT_SOURCE_DIR})
# A header added to or removed from the seam reconfigures too.
file(GLOB ISSMPC_PUBLIC_HEADERS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/framework/include/*/issmpc/*.h)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${ISSMPC_ABI_INPUTS})
issmpc_plugin_abi_fingerprint(ISSMPC_PLUGIN_ABI ${PROJECT_VERSION} ${ISSMPC_ABI_INPUTS})
message(STATUS "issmpc ${PROJECT_VERSION}, plugin ABI fingerprint ${ISSMPC_PLUGIN_ABI}")

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(ISSMPC_BUILD_TESTS "Build the GoogleTest suite" ON)
option(ISSMPC_BUILD_BENCHMARKS "Build the Google Benchmark suite" ON)
option(ISSMPC_SANITIZE "Build with -fsanitize=address,undefined" OFF)
if(ISSMPC_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
# libFuzzer targets in tests/fuzz/ (scripts/fuzz). Everything is compiled with coverage instrumentation
# and the address/undefined sanitizers (undefined behaviour aborts, so the fuzzer sees it as a crash);
# only the targets link the libFuzzer driver. Use with -DISSMPC_BUILD_TESTS=OFF -DISSMPC_BUILD_BENCHMARKS=OFF.
option(ISSMPC_FUZZ "Build the libFuzzer targets of tests/fuzz (clang only)" OFF)
if(ISSMPC_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "ISSMPC_FUZZ needs clang (libFuzzer); configure with -DCMAKE_CXX_COMPILER=clang++ "
                        "(scripts/fuzz does), got ${CMAKE_CXX_COMPILER_ID}")
  endif()
  if(ISSMPC_SANITIZE)
    message(FATAL_ERROR "ISSMPC_FUZZ already enables the address/undefined sanitizers: drop ISSMPC_SANITIZE")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

include(GNUInstallDirs)
# Build-tree layout mirrors the install layout: bin/issmpc, lib/libissmpc.so, lib/issmpc/plugins/*.so
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib)
set(ISSMPC_PLUGIN_SUBDIR ${CMAKE_INSTALL_LIBDIR}/issmpc/plugins)
set(ISSMPC_BUILD_PLUGIN_DIR ${PROJECT_BINARY_DIR}/lib/issmpc/plugins)
set(CMAKE_INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
find_package(SUNDIALS REQUIRED COMPONENTS cvode nvecserial)
find_package(PkgConfig REQUIRED)
pkg_check_modules(MATIO REQUIRED IMPORTED_TARGET matio)

include(cmake/issmpcPlugin.cmake)

add_subdirectory(framework)
add_subdirectory(cli)

# Every folder plugins/<category>/<name>/ with a CMakeLists.txt is a plugin: adding a plugin is
# adding its folder, no file here changes.
file(GLOB ISSMPC_PLUGIN_DIRS LIST_DIRECTORIES true ${PROJECT_SOURCE_DIR}/plugins/*/*)
list(SORT ISSMPC_PLUGIN_DIRS)
foreach(dir ${ISSMPC_PLUGIN_DIRS})
  if(EXISTS ${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()

# What the main job needs (scripts/run, scripts/setup --main): the CLI and every plugin.
get_property(ISSMPC_MAIN_PLUGIN_TARGETS GLOBAL PROPERTY ISSMPC_PLUGIN_TARGETS)
add_custom_target(issmpc_main)
add_dependencies(issmpc_main issmpc_cli ${ISSMPC_MAIN_PLUGIN_TARGETS})

# The Python module (python/, docs/python.md); not in sanitizer or fuzz builds, whose runtime a
# Python interpreter does not load.
option(ISSMPC_BUILD_PYTHON "Build the Python module issmpc (pybind11)" ON)
if(ISSMPC_BUILD_PYTHON AND NOT ISSMPC_SANITIZE AND NOT ISSMPC_FUZZ)
  add_subdirectory(python)
endif()

if(ISSMPC_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(ISSMPC_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
if(ISSMPC_BUILD_BENCHMARKS AND EXISTS ${PROJECT_SOURCE_DIR}/benchmarks/CMakeLists.txt)
  add_subdirectory(benchmarks)
endif()

# --- install: the framework library, headers, CLI, plugins and a CMake package config -----------
include(CMakePackageConfigHelpers)
install(EXPORT issmpcTargets NAMESPACE issmpc:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/issmpc)
configure_package_config_file(cmake/issmpcConfig.cmake.in
  ${PROJECT_BINARY_DIR}/issmpcConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/issmpc)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/issmpcConfigVersion.cmake
  COMPATIBILITY ExactVersion)
install(FILES ${PROJECT_BINARY_DIR}/issmpcConfig.cmake ${PROJECT_BINARY_DIR}/issmpcConfigVersion.cmake
  cmake/issmpcPlugin.cmake cmake/issmpcAbi.cmake DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/issmpc)

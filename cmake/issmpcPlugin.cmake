# issmpc_add_plugin(<category> <name> SOURCES src... [LIBRARIES lib...])
#
# Builds a plugin module (a shared module loaded at run time) named
# issmpc_plugin_<category>_<name>.so into the plugin folder. Works in the source tree and, after
# find_package(issmpc), for out-of-tree plugins (set ISSMPC_PLUGIN_OUTPUT_DIR to choose the folder).
# The headers of the precompiled header (framework/CMakeLists.txt, option ISSMPC_PCH); the CLI's own adds
# its command-line and JSON libraries to them.
set(ISSMPC_PCH_HEADERS <Eigen/Core> <algorithm> <cmath> <cstdio> <functional> <limits> <map> <memory>
    <sstream> <stdexcept> <string> <utility> <vector>)
# What a target that builds a precompiled header adds: clang records the headers' modification times in
# it and refuses it when they differ, as they do for one that ccache restores into a new build folder
# (ccache's manual asks for -fno-pch-timestamp with clang).
set(ISSMPC_PCH_OPTIONS "$<$<CXX_COMPILER_ID:Clang>:SHELL:-Xclang -fno-pch-timestamp>")

# issmpc_use_pch(<target>): <target> reuses the framework's precompiled header when the build has one
# (in the source tree with ISSMPC_PCH on; not for out-of-tree plugins): the hidden-visibility one when
# <target> is compiled with hidden visibility (call it after setting CXX_VISIBILITY_PRESET). Reuse
# needs the same code generation flags: libraries and modules only (an executable is compiled with -fpie).
function(issmpc_use_pch target)
  if(TARGET issmpc_pch)
    get_target_property(visibility ${target} CXX_VISIBILITY_PRESET)
    set(pch issmpc_pch)
    if(visibility STREQUAL "hidden")
      set(pch issmpc_pch_hidden)
    endif()
    target_precompile_headers(${target} REUSE_FROM ${pch})
    target_compile_options(${target} PRIVATE -Winvalid-pch)
  endif()
endfunction()

function(issmpc_add_plugin category name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBRARIES" ${ARGN})
  set(allowed plant trainer observer mpc_solver model)
  if(NOT category IN_LIST allowed)
    message(FATAL_ERROR "issmpc_add_plugin: unknown category '${category}' (allowed: ${allowed})")
  endif()
  set(target issmpc_plugin_${category}_${name})
  add_library(${target} MODULE ${ARG_SOURCES})
  if(TARGET issmpc::issmpc)
    target_link_libraries(${target} PRIVATE issmpc::issmpc ${ARG_LIBRARIES})
  else()
    target_link_libraries(${target} PRIVATE issmpc ${ARG_LIBRARIES})
  endif()
  set_target_properties(${target} PROPERTIES PREFIX "" CXX_VISIBILITY_PRESET hidden)
  issmpc_use_pch(${target})
  if(DEFINED ISSMPC_BUILD_PLUGIN_DIR)
    set_target_properties(${target} PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${ISSMPC_BUILD_PLUGIN_DIR}
      INSTALL_RPATH "$ORIGIN/../..")
    install(TARGETS ${target} LIBRARY DESTINATION ${ISSMPC_PLUGIN_SUBDIR})
    set_property(GLOBAL APPEND PROPERTY ISSMPC_PLUGIN_TARGETS ${target})  # what the Python module loads
  elseif(DEFINED ISSMPC_PLUGIN_OUTPUT_DIR)
    set_target_properties(${target} PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${ISSMPC_PLUGIN_OUTPUT_DIR})
  endif()
endfunction()

# issmpc_add_class_library(<name> SOURCES src... [LIBRARIES lib...])
#
# A model class's own code as a shared library that a plugin folder exports: libissmpc_<name>.so
# (target issmpc_<name>) with the public headers of the folder's include/ (spelled "issmpc/<x>.h").
# The folder's plugin module links it, and so may another plugin that declares the dependency (the
# paper's observer needs the LSTM's weights): the one way a plugin uses another plugin's code. The
# framework never links it, and its headers are not part of the plugin ABI fingerprint
# (issmpcAbi.cmake), so editing a class's internals refuses no module that does not link it. Its own
# ABI is in its soname: libissmpc_<name>.so.<fingerprint of the seam and of its include/*.h>, so a
# module built against other headers of the class asks for another soname and is refused when it
# loads. The tests, the benchmarks and the fuzz targets link every class library (global property
# ISSMPC_CLASS_LIBRARIES).
function(issmpc_add_class_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBRARIES" ${ARGN})
  set(target issmpc_${name})
  add_library(${target} SHARED ${ARG_SOURCES})
  target_include_directories(${target} PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
  if(TARGET issmpc::issmpc)
    target_link_libraries(${target} PUBLIC issmpc::issmpc PRIVATE ${ARG_LIBRARIES})
  else()
    target_link_libraries(${target} PUBLIC issmpc PRIVATE ${ARG_LIBRARIES})
  endif()
  target_compile_options(${target} PRIVATE -Wall -Wextra)
  issmpc_use_pch(${target})
  file(GLOB class_headers CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/include/issmpc/*.h)
  issmpc_plugin_abi_fingerprint(class_abi "${ISSMPC_PLUGIN_ABI}" ${class_headers})
  set_target_properties(${target} PROPERTIES SOVERSION ${class_abi})
  if(DEFINED ISSMPC_BUILD_PLUGIN_DIR)
    set_target_properties(${target} PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib
      INSTALL_RPATH "$ORIGIN")
    install(TARGETS ${target} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
    install(DIRECTORY include/issmpc DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.h")
  endif()
  set_property(GLOBAL APPEND PROPERTY ISSMPC_CLASS_LIBRARIES ${target})
endfunction()

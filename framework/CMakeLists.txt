# The framework: one shared library, libissmpc.so, built from eight layers. Each layer is an object
# library with its own public headers (include/<layer>/issmpc/*.h, spelled "issmpc/<name>.h") and
# sources (src/<layer>/); it sees its own headers and those of the layers below it, never those
# above, so an include that climbs a layer fails to build (tests/layers_test.cmake proves it).
# docs/architecture.md draws the same layers.
#
#   core      error, options, plugin registry, rng, parallel, files, plots, text formatting
#   data      the plant seam, sampled simulation, signals, data sets and their .mat/CSV files
#   model     the LSTM, its certificate, its file format, the training problem and trainer seam
#   control   the observer seam, the MPC problem, solver seam and controller, the closed loop
#   conformance  what every plugin of a category must do, as checks any loaded plugin can run
#   scenario  the scenario file: YAML → typed, checked Scenario
#   stages    dataset → identification → mismatch → control, on one run folder
#   run       the runner, sweeps and run folders (markers, listing, cleaning)
set(ISSMPC_LAYERS core data model control conformance scenario stages run)
set(ISSMPC_LAYERS ${ISSMPC_LAYERS} PARENT_SCOPE)

configure_file(include/core/issmpc/version.h.in ${PROJECT_BINARY_DIR}/generated/issmpc/version.h @ONLY)

# Third-party libraries each layer uses privately (Eigen is public everywhere: it is the vocabulary
# of the numerical interfaces).
set(ISSMPC_LAYER_DEPS_core ${CMAKE_DL_LIBS} pthread)
set(ISSMPC_LAYER_DEPS_data PkgConfig::MATIO)
set(ISSMPC_LAYER_DEPS_model nlohmann_json::nlohmann_json)
set(ISSMPC_LAYER_DEPS_control)
set(ISSMPC_LAYER_DEPS_conformance)
set(ISSMPC_LAYER_DEPS_scenario yaml-cpp)
set(ISSMPC_LAYER_DEPS_stages nlohmann_json::nlohmann_json)
set(ISSMPC_LAYER_DEPS_run nlohmann_json::nlohmann_json yaml-cpp)

# Precompiled headers (ISSMPC_PCH): Eigen/Core and the standard headers that nearly every unit of the
# framework and the plugins includes are parsed once, into one precompiled header that the layers, the
# class libraries and the plugins reuse (issmpc_use_pch, cmake/issmpcPlugin.cmake). Headers a unit
# includes itself still come through its own #include; the precompiled ones are only the common base.
# nlohmann/json is not in it: loading its larger precompiled header cost every unit more than parsing
# it cost the units that use it. docs/testing.md#build-time has the measurement.
option(ISSMPC_PCH "Precompile Eigen/Core and the common standard headers" ON)
# Two of them, because the plugins are compiled with hidden visibility and a precompiled header must be
# built with the visibility of the units that use it (clang refuses another; GCC would give the
# plugins' Eigen code default visibility): issmpc_pch_hidden is the plugins'.
if(ISSMPC_PCH)
  foreach(pch issmpc_pch issmpc_pch_hidden)
    add_library(${pch} OBJECT ${CMAKE_CURRENT_SOURCE_DIR}/src/pch.cpp)
    target_link_libraries(${pch} PRIVATE Eigen3::Eigen)
    target_compile_options(${pch} PRIVATE -Wall -Wextra)
    target_precompile_headers(${pch} PRIVATE ${ISSMPC_PCH_HEADERS})
    target_compile_options(${pch} PRIVATE ${ISSMPC_PCH_OPTIONS})
  endforeach()
  set_target_properties(issmpc_pch_hidden PROPERTIES CXX_VISIBILITY_PRESET hidden)
endif()

add_library(issmpc SHARED)
add_library(issmpc::issmpc ALIAS issmpc)
set(below "")
foreach(layer ${ISSMPC_LAYERS})
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/${layer}/*.cpp)
  add_library(issmpc_${layer} OBJECT ${sources})
  target_include_directories(issmpc_${layer}
    PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include/${layer}>
    PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src/${layer})
  # The layer below, and through it every lower one (include paths only: the objects all go into
  # libissmpc.so below).
  if(below)
    target_link_libraries(issmpc_${layer} PUBLIC issmpc_${below})
  else()
    target_include_directories(issmpc_${layer} PUBLIC $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/generated>)
    target_link_libraries(issmpc_${layer} PUBLIC Eigen3::Eigen)
  endif()
  target_link_libraries(issmpc_${layer} PRIVATE ${ISSMPC_LAYER_DEPS_${layer}})
  target_compile_options(issmpc_${layer} PRIVATE -Wall -Wextra)
  issmpc_use_pch(issmpc_${layer})
  target_sources(issmpc PRIVATE $<TARGET_OBJECTS:issmpc_${layer}>)
  target_include_directories(issmpc PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include/${layer}>)
  install(DIRECTORY include/${layer}/issmpc DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.h")
  set(below ${layer})
endforeach()
# The conformance checks run on the certified pH model, compiled in (no data file to install or find).
set(fixture_json ${PROJECT_SOURCE_DIR}/scenarios/models/ph_lstm_nx7.json)
file(READ ${fixture_json} ISSMPC_FIXTURE_JSON)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${fixture_json})
configure_file(src/conformance/fixture_model.cpp.in ${PROJECT_BINARY_DIR}/generated/conformance/fixture_model.cpp @ONLY)
target_sources(issmpc_conformance PRIVATE ${PROJECT_BINARY_DIR}/generated/conformance/fixture_model.cpp)
# The trainer checks make a training loss non-finite through the model layer's internal hook
# (training_testing.h), as the robustness tests do; the header stays uninstalled.
target_include_directories(issmpc_conformance PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src/model)
# The stages' internal header (run_context.h) is seen by the runner above them, never installed.
target_include_directories(issmpc_run PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src/stages)
target_compile_definitions(issmpc_core PRIVATE ISSMPC_PLUGIN_SUBDIR="${ISSMPC_PLUGIN_SUBDIR}")

target_include_directories(issmpc PUBLIC
  $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/generated>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
set(all_deps "")
foreach(layer ${ISSMPC_LAYERS})
  list(APPEND all_deps ${ISSMPC_LAYER_DEPS_${layer}})
endforeach()
list(REMOVE_DUPLICATES all_deps)
target_link_libraries(issmpc PUBLIC Eigen3::Eigen PRIVATE ${all_deps})
# The soname follows the framework version (0.x: every minor version may break); plugin modules are
# checked against the finer ABI fingerprint when they are loaded.
set_target_properties(issmpc PROPERTIES VERSION ${PROJECT_VERSION}
  SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})

install(TARGETS issmpc EXPORT issmpcTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(FILES ${PROJECT_BINARY_DIR}/generated/issmpc/version.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/issmpc)

# Every public header compiles on its own with only its layer's include path (and the layers below):
# a header that includes one from a higher layer fails here, even if no source of its layer uses it.
if(ISSMPC_BUILD_TESTS)
  foreach(layer ${ISSMPC_LAYERS})
    file(GLOB headers CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/include/${layer}/issmpc/*.h)
    set(checks "")
    foreach(h ${headers})
      get_filename_component(name ${h} NAME_WE)
      set(check ${CMAKE_CURRENT_BINARY_DIR}/header_check/${layer}/${name}.cpp)
      file(CONFIGURE OUTPUT ${check} CONTENT "#include \"issmpc/${name}.h\"  // compiles alone in layer ${layer}\n")
      list(APPEND checks ${check})
    endforeach()
    add_library(issmpc_${layer}_header_check OBJECT ${checks})
    target_link_libraries(issmpc_${layer}_header_check PRIVATE issmpc_${layer})
  endforeach()
endif()

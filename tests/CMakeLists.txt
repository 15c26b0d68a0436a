# One GoogleTest executable per tests/*_test.cpp (and tests/<sub>/*_test.cpp); every test is
# registered with ctest. Tests that need ../shared/data skip with a message when it is absent.
find_package(GTest REQUIRED)
include(GoogleTest)
file(GLOB_RECURSE ISSMPC_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
list(FILTER ISSMPC_TEST_SOURCES EXCLUDE REGEX "/fixtures/")
set(ISSMPC_SHARED_DATA_DIR ${PROJECT_SOURCE_DIR}/../shared/data CACHE PATH "Folder of the external data sets")
# Test-only plugins (tests/plugins/): built into ${PROJECT_BINARY_DIR}/test-plugins, which the tests
# know as ISSMPC_TEST_PLUGIN_DIR; every test executable depends on them.
add_subdirectory(plugins)
# The model classes' own libraries (issmpc_add_class_library): tests of a class call it directly.
get_property(ISSMPC_CLASS_LIBRARIES GLOBAL PROPERTY ISSMPC_CLASS_LIBRARIES)
foreach(src ${ISSMPC_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE issmpc ${ISSMPC_CLASS_LIBRARIES} GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE
    ISSMPC_BUILD_PLUGIN_DIR="${ISSMPC_BUILD_PLUGIN_DIR}"
    ISSMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    ISSMPC_BINARY_DIR="${PROJECT_BINARY_DIR}"
    ISSMPC_CLI="${PROJECT_BINARY_DIR}/bin/issmpc"
    ISSMPC_SHARED_DATA_DIR="${ISSMPC_SHARED_DATA_DIR}"
    ISSMPC_TEST_PLUGIN_DIR="${ISSMPC_TEST_PLUGIN_DIR}"
    ISSMPC_REFUSED_PLUGIN_DIR="${ISSMPC_REFUSED_PLUGIN_DIR}")
  add_dependencies(${name} issmpc_test_plugins)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
  gtest_discover_tests(${name} WORKING_DIRECTORY ${PROJECT_BINARY_DIR} DISCOVERY_TIMEOUT 60 TEST_PREFIX "${name}.")
endforeach()
# Tests of framework-internal code (the training problem's fault injection) include its header from
# framework/src/model; plugins never see that folder.
foreach(name divergence_test)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/framework/src/model)
endforeach()
# The data layer's internal units: the .mat inspector (whose test writes compressed elements with
# zlib), the MATIO wrapper and the data set's two file formats (framework/src/data).
foreach(name mat_inspect_test matio_file_test dataset_mat_test dataset_csv_test)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/framework/src/data)
endforeach()
target_link_libraries(mat_inspect_test PRIVATE z)
# The mpc_solver conformance suite solves the library checks' own problems in its seam tests and
# measurements (framework/src/conformance/solver_problems.h).
target_include_directories(mpc_solver_conformance_test PRIVATE ${PROJECT_SOURCE_DIR}/framework/src/conformance)
# The control stage's validation on a model of another class (framework/src/stages/run_context.h).
target_include_directories(control_model_classes_test PRIVATE ${PROJECT_SOURCE_DIR}/framework/src/stages)
# The closed-loop CSV (framework/src/stages/closed_loop_csv.h) and the run layer's sweep units
# (framework/src/run/sweep_*.h).
foreach(name closed_loop_csv_test sweep_merge_test)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/framework/src/stages)
endforeach()
foreach(name sweep_figures_test sweep_merge_test sweep_record_test sweep_tables_test)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/framework/src/run)
endforeach()
# The mhe's window NLP (plugins/observer/mhe/mhe_problem.h) is checked directly: its derivatives against
# finite differences. The plugin's own source is compiled in (a plugin module exports no symbols).
target_sources(mhe_test PRIVATE ${PROJECT_SOURCE_DIR}/plugins/observer/mhe/mhe_problem.cpp)
target_include_directories(mhe_test PRIVATE ${PROJECT_SOURCE_DIR}/plugins/observer/mhe)
# Extra test definitions (script tests, fixtures) live in tests/*.cmake.
file(GLOB ISSMPC_TEST_CMAKE CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(f ${ISSMPC_TEST_CMAKE})
  include(${f})
endforeach()

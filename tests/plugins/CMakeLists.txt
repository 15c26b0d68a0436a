# Test-only plugins (injected faults): an mpc_solver, an observer and a plant, each named
# "fault", that misbehave on purpose. They are built into ${PROJECT_BINARY_DIR}/test-plugins, never
# into the plugin folder (lib/issmpc/plugins) that `issmpc plugins` and an installation see, and are
# not installed. Tests load them with PluginRegistry::LoadFolder(ISSMPC_TEST_PLUGIN_DIR); CLI runs
# with ISSMPC_PLUGIN_PATH=<build>/test-plugins.
set(ISSMPC_TEST_PLUGIN_DIR ${PROJECT_BINARY_DIR}/test-plugins)
set(ISSMPC_TEST_PLUGIN_DIR ${ISSMPC_TEST_PLUGIN_DIR} PARENT_SCOPE)
# issmpc_add_plugin sends a plugin to the build's plugin folder (and installs it) when
# ISSMPC_BUILD_PLUGIN_DIR is defined; this directory scope drops it and names its own folder instead.
unset(ISSMPC_BUILD_PLUGIN_DIR)
set(ISSMPC_PLUGIN_OUTPUT_DIR ${ISSMPC_TEST_PLUGIN_DIR})

find_package(SUNDIALS REQUIRED COMPONENTS cvode nvecserial)
issmpc_add_plugin(mpc_solver fault SOURCES mpc_solver/fault/fault_solver.cpp)
issmpc_add_plugin(observer fault SOURCES observer/fault/fault_observer.cpp)
issmpc_add_plugin(plant fault SOURCES plant/fault/fault_plant.cpp LIBRARIES SUNDIALS::cvode SUNDIALS::nvecserial)
# The fault plant is plant ph_reactor's physics (its header-only ph_model.h) with a failing right-hand side.
target_include_directories(issmpc_plugin_plant_fault PRIVATE ${PROJECT_SOURCE_DIR}/plugins/plant/ph_reactor)
set(ISSMPC_TEST_PLUGIN_TARGETS issmpc_plugin_mpc_solver_fault issmpc_plugin_observer_fault issmpc_plugin_plant_fault)
foreach(t ${ISSMPC_TEST_PLUGIN_TARGETS})
  target_compile_options(${t} PRIVATE -Wall -Wextra)
endforeach()
add_custom_target(issmpc_test_plugins DEPENDS ${ISSMPC_TEST_PLUGIN_TARGETS})

# Modules the loader must refuse (tests/fixtures/wrong_abi_plugin.cpp; plugin_registry_test): one of
# another plugin ABI fingerprint, one with only the integer ABI entry of an older issmpc. Their own
# folder, so LoadFolder(test-plugins) stays free of load errors.
set(ISSMPC_REFUSED_PLUGIN_DIR ${PROJECT_BINARY_DIR}/test-plugins-refused)
set(ISSMPC_REFUSED_PLUGIN_DIR ${ISSMPC_REFUSED_PLUGIN_DIR} PARENT_SCOPE)
set(ISSMPC_PLUGIN_OUTPUT_DIR ${ISSMPC_REFUSED_PLUGIN_DIR})
issmpc_add_plugin(plant other_fingerprint SOURCES ${PROJECT_SOURCE_DIR}/tests/fixtures/wrong_abi_plugin.cpp)
issmpc_add_plugin(plant integer_abi SOURCES ${PROJECT_SOURCE_DIR}/tests/fixtures/wrong_abi_plugin.cpp)
target_compile_definitions(issmpc_plugin_plant_integer_abi PRIVATE ISSMPC_FIXTURE_INTEGER_ABI)
add_dependencies(issmpc_test_plugins issmpc_plugin_plant_other_fingerprint issmpc_plugin_plant_integer_abi)

# Refused for what they declare (plugin_registry_test, plugin_loader_cli_test): a module of another
# framework version with this framework's fingerprint (tests/fixtures/other_version_plugin.cpp); a
# schema whose default is outside its own range, or not one of its own choices
# (tests/fixtures/bad_default_plugin.cpp).
issmpc_add_plugin(plant other_version SOURCES ${PROJECT_SOURCE_DIR}/tests/fixtures/other_version_plugin.cpp)
issmpc_add_plugin(plant bad_default SOURCES ${PROJECT_SOURCE_DIR}/tests/fixtures/bad_default_plugin.cpp)
issmpc_add_plugin(plant bad_choice SOURCES ${PROJECT_SOURCE_DIR}/tests/fixtures/bad_default_plugin.cpp)
target_compile_definitions(issmpc_plugin_plant_bad_choice PRIVATE ISSMPC_FIXTURE_BAD_CHOICE)
add_dependencies(issmpc_test_plugins issmpc_plugin_plant_other_version issmpc_plugin_plant_bad_default
                 issmpc_plugin_plant_bad_choice)

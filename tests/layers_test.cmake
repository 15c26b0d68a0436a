# The framework's layers (framework/CMakeLists.txt): an include that climbs from a lower layer to a
# higher one fails to build. Two probes of the core layer, built on demand by ctest: one includes a
# model header (must fail, with the compiler's "No such file"), one a core header (must build).
foreach(probe upward_include same_layer_include)
  add_library(issmpc_layer_probe_${probe} OBJECT EXCLUDE_FROM_ALL ${CMAKE_CURRENT_SOURCE_DIR}/layers/${probe}.cpp)
  target_link_libraries(issmpc_layer_probe_${probe} PRIVATE issmpc_core)
endforeach()
add_test(NAME layers.upward_include_fails
  COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR} -DTARGET=issmpc_layer_probe_upward_include
          -DEXPECT=fail "-DMESSAGE=issmpc/model.h: No such file"
          -P ${CMAKE_CURRENT_SOURCE_DIR}/layers/check_probe.cmake)
add_test(NAME layers.same_layer_include_builds
  COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR} -DTARGET=issmpc_layer_probe_same_layer_include
          -DEXPECT=pass -P ${CMAKE_CURRENT_SOURCE_DIR}/layers/check_probe.cmake)
set_tests_properties(layers.upward_include_fails layers.same_layer_include_builds PROPERTIES RESOURCE_LOCK build_tree)

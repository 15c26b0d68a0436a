# issmpc_add_plugin(<category> <name> SOURCES src... [LIBRARIES lib...])
#
# Builds a plugin module (a shared module loaded at run time) named
# issmpc_plugin_<category>_<name>.so into the plugin folder. Works in the source tree and, after
# find_package(issmpc), for out-of-tree plugins (set ISSMPC_PLUGIN_OUTPUT_DIR to choose the folder).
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
  if(DEFINED ISSMPC_BUILD_PLUGIN_DIR)
    set_target_properties(${target} PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${ISSMPC_BUILD_PLUGIN_DIR}
      INSTALL_RPATH "$ORIGIN/../..")
    install(TARGETS ${target} LIBRARY DESTINATION ${ISSMPC_PLUGIN_SUBDIR})
    set_property(GLOBAL APPEND PROPERTY ISSMPC_PLUGIN_TARGETS ${target})  # what the Python module loads
  elseif(DEFINED ISSMPC_PLUGIN_OUTPUT_DIR)
    set_target_properties(${target} PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${ISSMPC_PLUGIN_OUTPUT_DIR})
  endif()
endfunction()

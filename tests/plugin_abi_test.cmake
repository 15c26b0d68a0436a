# The plugin ABI fingerprint covers the seam headers only (tests/abi/check_fingerprint.cmake): a class
# library's change keeps it, a seam header's change moves it. That a module of another fingerprint is
# refused is plugin_loader_cli_test's (the other_fingerprint module) and install_plugin_test's step 6
# (a module really built against a changed seam header).
add_test(NAME plugin_abi
         COMMAND ${CMAKE_COMMAND} -DSOURCE=${PROJECT_SOURCE_DIR} -DBUILD_ABI=${ISSMPC_PLUGIN_ABI}
                 -DVERSION=${PROJECT_VERSION} -DWORK=${PROJECT_BINARY_DIR}/plugin_abi_work
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/abi/check_fingerprint.cmake)

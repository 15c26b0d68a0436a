# install_plugin: installs this build into a temporary prefix, builds the out-of-tree example
# docs/examples/hello_plant against it with find_package(issmpc) + issmpc_add_plugin, and checks the
# installed CLI: plugins found next to it and through ISSMPC_PLUGIN_PATH, a steady state computed by the
# out-of-tree plugin, and a module of another plugin ABI refused with a message. Runs on the already
# built tree (ctest runs after `cmake --build`); its files live in <build>/tests/install_plugin_test/.
add_test(NAME install_plugin
  COMMAND bash ${CMAKE_CURRENT_LIST_DIR}/install_plugin_test.sh
          ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/install_plugin_test
          ${CMAKE_COMMAND})
set_tests_properties(install_plugin PROPERTIES
  TIMEOUT 600
  LABELS "install;integration")

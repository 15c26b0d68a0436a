# pip_install: `pip install --no-build-isolation .` into a fresh virtual environment, then `import
# issmpc` from outside the repository (tests/python/pip_install_test.sh, docs/python.md).
if(ISSMPC_PYTHON_BUILT)
  add_test(NAME pip_install
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/python/pip_install_test.sh ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}
                   ${ISSMPC_PYTHON_EXECUTABLE})
  set_tests_properties(pip_install PROPERTIES TIMEOUT 600 LABELS "python;integration" RESOURCE_LOCK build_tree)
endif()

# pytest: the Python module's suite (python/tests, docs/python.md) against this build's module, with
# Debian's python3. scripts/test prints its summary line.
if(ISSMPC_PYTHON_BUILT)
  add_test(NAME pytest
           COMMAND ${CMAKE_COMMAND} -E env PYTHONPATH=${PROJECT_BINARY_DIR}/python
                   ISSMPC_SOURCE_DIR=${PROJECT_SOURCE_DIR} ISSMPC_BUILD_DIR=${PROJECT_BINARY_DIR}
                   ${ISSMPC_PYTHON_EXECUTABLE} -m pytest -p no:cacheprovider -ra ${PROJECT_SOURCE_DIR}/python/tests
           WORKING_DIRECTORY ${PROJECT_BINARY_DIR})
  set_tests_properties(pytest PROPERTIES TIMEOUT 900 LABELS "python;integration")
endif()

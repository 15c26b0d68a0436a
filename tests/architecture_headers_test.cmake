# docs/architecture.md's layer box names every public header of framework/include and no header that
# does not exist (scripts/architecture-headers), so the picture cannot drift from the tree.
find_package(Python3 COMPONENTS Interpreter QUIET)
if(Python3_FOUND)
  add_test(NAME architecture_headers
           COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/architecture-headers
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
else()
  message(WARNING "python3 not found: the architecture_headers test is not registered (scripts/setup installs python3)")
endif()

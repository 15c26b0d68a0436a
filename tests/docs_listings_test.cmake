# docs_listings: the console listings of docs/writing-a-plugin.md are what their commands print today.
# scripts/docs-listings --check installs this build into a temporary prefix, runs every listing's
# commands (building the out-of-tree examples against the install) and compares with the page, numbers
# and ABI fingerprints masked; a stale listing fails with a diff (scripts/update-docs regenerates them).
# Not in sanitizer builds: the page shows a Release install, and the examples built against an
# instrumented library would need its flags.
if(NOT ISSMPC_SANITIZE)
  find_package(Python3 COMPONENTS Interpreter QUIET)
  if(Python3_FOUND)
    add_test(NAME docs_listings
             COMMAND ${CMAKE_COMMAND} -E env BUILD_DIR=${PROJECT_BINARY_DIR}
                     ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/docs-listings --check
             WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
    set_tests_properties(docs_listings PROPERTIES TIMEOUT 600 LABELS "docs;install;integration")
  else()
    message(WARNING "python3 not found: the docs_listings test is not registered (scripts/setup installs python3)")
  endif()
endif()

# No function in framework/, plugins/ or cli/ is longer than 120 lines (scripts/function-lengths,
# measured by universal-ctags from a function's name to its closing brace). Skipped, with the
# script's message, where universal-ctags is not installed (scripts/setup installs it).
add_test(NAME function_lengths
         COMMAND ${PROJECT_SOURCE_DIR}/scripts/function-lengths --max 120
         WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(function_lengths PROPERTIES SKIP_RETURN_CODE 3)

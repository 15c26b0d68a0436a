# No function in framework/, plugins/, cli/ or python/src/ is longer than 80 lines, a screen
# (scripts/function-lengths, measured by universal-ctags from a function's name to its closing brace).
# Skipped, with the script's message, where universal-ctags is not installed (scripts/setup installs it).
add_test(NAME function_lengths
         COMMAND ${PROJECT_SOURCE_DIR}/scripts/function-lengths --max 80 framework plugins cli python/src
         WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(function_lengths PROPERTIES SKIP_RETURN_CODE 3)

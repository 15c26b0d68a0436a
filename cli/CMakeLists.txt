add_executable(issmpc_cli main.cpp runs.cpp submit.cpp tools.cpp conformance.cpp malloc_counter.cpp)
set_target_properties(issmpc_cli PROPERTIES OUTPUT_NAME issmpc)
target_link_libraries(issmpc_cli PRIVATE issmpc CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_options(issmpc_cli PRIVATE -Wall -Wextra)
# Its own precompiled header (an executable's code generation differs from the libraries'), with the
# command-line and JSON libraries that every unit of the CLI includes.
if(ISSMPC_PCH)
  target_precompile_headers(issmpc_cli PRIVATE ${ISSMPC_PCH_HEADERS} <iostream> <CLI/CLI.hpp> <nlohmann/json.hpp>)
  target_compile_options(issmpc_cli PRIVATE -Winvalid-pch ${ISSMPC_PCH_OPTIONS})
endif()
install(TARGETS issmpc_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# Google Benchmark suite: one executable per benchmarks/*_benchmark.cpp. ctest runs each once with a
# minimal filter and a tiny min_time so they cannot rot; scripts/bench runs them for real.
find_package(benchmark REQUIRED)
file(GLOB ISSMPC_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_benchmark.cpp)
foreach(src ${ISSMPC_BENCH_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE issmpc benchmark::benchmark)
  target_compile_definitions(${name} PRIVATE ISSMPC_BUILD_PLUGIN_DIR="${ISSMPC_BUILD_PLUGIN_DIR}"
                             ISSMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/benchmarks)
  if(ISSMPC_BUILD_TESTS)
    add_test(NAME bench_smoke_${name}
      COMMAND ${name} --benchmark_min_time=0.001 --benchmark_filter=.)
    set_tests_properties(bench_smoke_${name} PROPERTIES TIMEOUT 300 LABELS benchmark)
  endif()
endforeach()
# The sequence evaluators are framework-internal (framework/src/model/lstm_sequence.h, gru_sequence.h).
foreach(name lstm_benchmark gru_benchmark)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/framework/src/model)
endforeach()

# Google Benchmark suite: one executable per benchmarks/*_benchmark.cpp. ctest runs each once with a
# minimal filter and a tiny min_time so they cannot rot; scripts/bench runs them for real. A binary
# whose grid is too large to smoke whole names its smoke filter in ISSMPC_BENCH_SMOKE_FILTER_<name>.
# The smoke runs start in an empty temporary folder (in_temp_folder.sh), not in the build or source
# tree, so a benchmark that finds its data relative to the working folder fails here as it would under
# scripts/bench. Data is found through ISSMPC_SOURCE_DIR (bench_util.h: SourcePath) only.
find_package(benchmark REQUIRED)
get_property(ISSMPC_CLASS_LIBRARIES GLOBAL PROPERTY ISSMPC_CLASS_LIBRARIES)  # the model classes' own code
# The MPC growth grid (4 classes × 4 solvers × 12 sizes): its smallest size per class and solver.
set(ISSMPC_BENCH_SMOKE_FILTER_model_class_mpc_benchmark "ModelMpc/|MpcGrowth/.*/nx:7/N:10$")
file(GLOB ISSMPC_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_benchmark.cpp)
foreach(src ${ISSMPC_BENCH_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE issmpc ${ISSMPC_CLASS_LIBRARIES} benchmark::benchmark)
  target_compile_definitions(${name} PRIVATE ISSMPC_BUILD_PLUGIN_DIR="${ISSMPC_BUILD_PLUGIN_DIR}"
                             ISSMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/benchmarks)
  if(ISSMPC_BUILD_TESTS)
    set(smoke_filter ".")
    if(DEFINED ISSMPC_BENCH_SMOKE_FILTER_${name})
      set(smoke_filter "${ISSMPC_BENCH_SMOKE_FILTER_${name}}")
    endif()
    add_test(NAME bench_smoke_${name}
      COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/in_temp_folder.sh $<TARGET_FILE:${name}> --benchmark_min_time=0.001
              "--benchmark_filter=${smoke_filter}")
    set_tests_properties(bench_smoke_${name} PROPERTIES TIMEOUT 300 LABELS benchmark)
  endif()
endforeach()

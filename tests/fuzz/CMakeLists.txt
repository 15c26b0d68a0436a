# libFuzzer targets (ISSMPC_FUZZ=ON, clang only; scripts/fuzz configures build-fuzz/ and runs them).
# The whole build is compiled with -fsanitize=fuzzer-no-link,address,undefined (top-level CMakeLists.txt),
# so the framework library and the plugins carry coverage instrumentation; the targets add the libFuzzer
# driver. fuzz_inputs.h holds what each target does with an input; tests/fuzz_regression_test.cpp (the
# normal g++ build) replays the checked-in corpus and every saved crash through the same functions.
set(ISSMPC_FUZZ_TARGETS scenario model_file dataset_mat dataset_csv)
# The model file target reads through the LSTM's class library (issmpc/lstm_io.h: the one parser).
get_property(ISSMPC_CLASS_LIBRARIES GLOBAL PROPERTY ISSMPC_CLASS_LIBRARIES)
foreach(target ${ISSMPC_FUZZ_TARGETS})
  add_executable(fuzz_${target} fuzz_${target}.cpp)
  target_link_libraries(fuzz_${target} PRIVATE issmpc ${ISSMPC_CLASS_LIBRARIES})
  target_compile_options(fuzz_${target} PRIVATE -Wall -Wextra -fsanitize=fuzzer)
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  target_compile_definitions(fuzz_${target} PRIVATE ISSMPC_BUILD_PLUGIN_DIR="${ISSMPC_BUILD_PLUGIN_DIR}")
  set_target_properties(fuzz_${target} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/fuzz/bin)
endforeach()

# The generated part of the seed corpus: small data sets and signals written by the framework's own
# writers, and a small model file (scripts/fuzz runs it into <build>/fuzz/seeds/<target>/).
add_executable(make_fuzz_corpus make_fuzz_corpus.cpp)
target_link_libraries(make_fuzz_corpus PRIVATE issmpc ${ISSMPC_CLASS_LIBRARIES})
target_compile_options(make_fuzz_corpus PRIVATE -Wall -Wextra)
set_target_properties(make_fuzz_corpus PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/fuzz/bin)

# model/rnn: the Elman network x⁺ = tanh(W u + U x + b), y = C x + b_y (docs/models.md#rnn) behind the
# model seam (issmpc/model.h). The class's mathematics is the static library issmpc_rnn (network,
# certificate, sequence evaluator, weights file), linked into the plugin module and into
# tests/rnn_test.cpp (tests/rnn_test.cmake); rnn_model.cpp is the seam's wiring only.
add_library(issmpc_rnn STATIC rnn_network.cpp rnn_certificate.cpp rnn_sequence.cpp rnn_weights.cpp)
target_link_libraries(issmpc_rnn PUBLIC issmpc)
target_include_directories(issmpc_rnn PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
# Linked into a module: position-independent, and hidden like the module's own symbols.
set_target_properties(issmpc_rnn PROPERTIES POSITION_INDEPENDENT_CODE ON CXX_VISIBILITY_PRESET hidden)
target_compile_options(issmpc_rnn PRIVATE -Wall -Wextra)

issmpc_add_plugin(model rnn
  SOURCES rnn_model.cpp
  LIBRARIES issmpc_rnn)
target_compile_options(issmpc_plugin_model_rnn PRIVATE -Wall -Wextra)

# rnn_test tests the rnn model class's mathematics directly (the static library issmpc_rnn of
# plugins/model/rnn: network, certificate, sequence evaluator, weights object), besides the plugin
# through the model seam.
if(TARGET rnn_test AND TARGET issmpc_rnn)
  target_link_libraries(rnn_test PRIVATE issmpc_rnn)
endif()

#pragma once
// The `rnn` class's "weights" object in a model file (issmpc/model_file.h, docs/models.md#rnn-file):
//     {"W": n_x rows of n_u, "U": n_x rows of n_x, "b": n_x numbers, "C": n_y rows of n_x,
//      "b_y": n_y numbers}
// read and written through the framework's WeightsReader / WeightsWriter (issmpc/model_weights.h),
// which locate every error: "<source>: model file field 'weights.U' must be a list of 8 rows of 8".
#include <string>

#include "rnn_network.h"

namespace issmpc_rnn {

/// The network of a "weights" object for n_x states, n_u inputs and n_y outputs; InputError naming
/// `source` and the field that is missing, of the wrong size or not finite.
RnnNetwork RnnFromWeightsJson(const std::string& weights_json, int nx, int nu, int ny, const std::string& source);
/// The "weights" object; RnnFromWeightsJson of it gives the same numbers, bit for bit.
std::string RnnWeightsJson(const RnnNetwork& network);

}  // namespace issmpc_rnn

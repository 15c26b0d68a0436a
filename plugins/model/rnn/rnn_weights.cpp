// The `rnn` class's "weights" object (rnn_weights.h, docs/models.md#rnn-file).
#include "rnn_weights.h"

#include "issmpc/model_weights.h"

namespace issmpc_rnn {

RnnNetwork RnnFromWeightsJson(const std::string& weights_json, int nx, int nu, int ny, const std::string& source) {
  const issmpc::WeightsReader w(weights_json, source);
  RnnNetwork n(nx, nu, ny);
  n.W = w.Matrix("W", nx, nu);
  n.U = w.Matrix("U", nx, nx);
  n.b = w.Vector("b", nx);
  n.C = w.Matrix("C", ny, nx);
  n.b_y = w.Vector("b_y", ny);
  return n;
}

std::string RnnWeightsJson(const RnnNetwork& network) {
  issmpc::WeightsWriter w;
  w.Matrix("W", network.W);
  w.Matrix("U", network.U);
  w.Vector("b", network.b);
  w.Matrix("C", network.C);
  w.Vector("b_y", network.b_y);
  return w.Json();
}

}  // namespace issmpc_rnn

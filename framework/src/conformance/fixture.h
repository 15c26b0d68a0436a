#pragma once
// The model the conformance checks run on: the certified pH LSTM of scenarios/models/ph_lstm_nx7.json
// (n_x = 7, n_u = n_y = 1, ρ(A_δ) = 0.95; see scenarios/models/README.md), compiled into the library
// so that `issmpc conformance` needs no data files wherever it is installed.
#include "issmpc/lstm_io.h"

namespace issmpc::conformance {

/// Parsed once, on first use.
const LstmModelFile& FixtureModel();

}  // namespace issmpc::conformance

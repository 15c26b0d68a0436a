#pragma once
// The certified pH model of the tests, tests/fixtures/ph_lstm_nx7.json (n_x = 7, n_u = n_y = 1,
// ρ(A_δ) = 0.95), with its normalisation; loaded once per test executable.
#include "issmpc/lstm_io.h"
#include "test_util.h"

namespace issmpc::test {

inline const LstmModelFile& PhLstmFixture() {
  static const LstmModelFile f = LoadModelFile(SourceDir() + "/tests/fixtures/ph_lstm_nx7.json");
  return f;
}

/// pH → the fixture's normalised output.
inline double NormalizedPh(double ph) {
  Eigen::MatrixXd y(1, 1);
  y(0, 0) = ph;
  return PhLstmFixture().normalization.NormalizeY(y)(0, 0);
}

}  // namespace issmpc::test

#pragma once
// The δISS residuals r1, r2 as functions of the eight scalar bounds they are made of (paper, Thm 2,
// Prop. 2, Section "Identification"; docs/paper-notes.md#sigma-bar-norms, docs/paper-notes.md#test-vector), with exact partial derivatives — for the
// epigraph form of the δISS penalty used by the Levenberg–Marquardt trainer (ceres_trainer.cpp).
#include <Eigen/Core>

namespace issmpc_ceres {

/// Order of the bounds: σ̄_g^f, σ̄_g^i, σ̄_g^o, σ̄_c^c, ‖U_f‖, ‖U_i‖, ‖U_o‖, ‖U_c‖.
constexpr int kNumBounds = 8;

/// r1, r2 of the bounds and, if given, ∂(r1, r2)/∂(bounds) (row 0: r1, row 1: r2). Same formulas as
/// issmpc::CertifyBounds. Both are nondecreasing in every bound wherever ¼·σ̄_c^x·‖U_o‖ ≤ 1.
void ResidualsFromBounds(const double bounds[kNumBounds], double* r1, double* r2,
                         Eigen::Matrix<double, 2, kNumBounds>* partials);

}  // namespace issmpc_ceres

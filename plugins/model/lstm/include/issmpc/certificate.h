#pragma once
// ISS / δISS certificate of an LSTM from its weights (paper, Section "LSTM networks";
// docs/paper-notes.md#sigma-bar-norms, docs/paper-notes.md#test-vector). All quantities are for inputs bounded by u_max
// (= 1 after normalisation, eq. (model:bound_u)).
#include <Eigen/Core>

#include "issmpc/lstm.h"

namespace issmpc {

/// The scalar bounds the certificate is made of.
struct LstmBounds {
  double sigma_g_f = 0, sigma_g_i = 0, sigma_g_o = 0;  ///< σ̄_g^•, eqs. (model:bound:sigma_g_f)–(model:bound:sigma_g_o)
  double sigma_c_c = 0;                                ///< σ̄_c^c, eq. (model:bound:sigma_c_c)
  double norm_U_f = 0, norm_U_i = 0, norm_U_o = 0,
         norm_U_c = 0;  ///< induced 2-norms ‖U_•‖ (docs/paper-notes.md#sigma-bar-norms)
  /// 1 − σ̄_g^f computed without cancellation as σ(−s_f) (σ̄_g^f rounds to 1 for s_f ≳ 37, which would
  /// make x_bound and r1 infinite for finite weights); < 0: use 1 − sigma_g_f (bounds given by hand).
  double one_minus_sigma_g_f = -1;
};

struct LstmCertificate {
  double u_max = 1.0;
  LstmBounds bounds;
  double sigma_c_x = 0;  ///< σ̄_c^x = σ_c(σ̄_g^i σ̄_c^c / (1 − σ̄_g^f)), eq. (model:bound:sigma_c_x)
  double x_bound = 0;  ///< invariant set of each x_j: |x_j| ≤ σ̄_g^i σ̄_c^c / (1 − σ̄_g^f), eq. (model:bound_x)
  Eigen::Matrix2d A;        ///< Thm 1, eq. (iss:A)
  double rho_A = 0;         ///< spectral radius of A
  double iss_residual = 0;  ///< σ̄_g^f + σ̄_g^o σ̄_g^i ‖U_c‖ − 1 (< 0: Prop 1 holds)
  bool iss = false;         ///< Prop 1, eq. (iss:condition)
  double alpha = 0;         ///< Thm 2
  Eigen::Matrix2d A_delta;  ///< Thm 2, eq. (deltaiss:A)
  double rho_A_delta = 0;   ///< spectral radius of A_δ
  double r1 = 0, r2 = 0;    ///< residuals of eq. (deltaiss:condition), as in Section "Identification"
  bool delta_iss = false;   ///< Prop 2: r1 < 0 and r2 < 0
};

/// ‖[W_• u_max, U_•, b_•]‖_∞ of one gate (largest row sum of absolute values, docs/paper-notes.md#sigma-bar-norms).
double GateInfNorm(const LstmModel& model, LstmGate gate, double u_max);
/// The bounds of a network.
LstmBounds ComputeBounds(const LstmModel& model, double u_max = 1.0);
/// Everything derived from the bounds (used directly by the test vector of docs/paper-notes.md#test-vector).
LstmCertificate CertifyBounds(const LstmBounds& bounds, double u_max = 1.0);
/// Certificate of a network.
LstmCertificate Certify(const LstmModel& model, double u_max = 1.0);

/// r1, r2 and their (sub)gradients with respect to θ (LstmModel parameter layout), for the δISS
/// penalty of the training loss (docs/paper-notes.md#loss-sign). At a tie between rows of the ∞-norm, or between
/// singular values, one branch is taken: the gradient is then a subgradient.
void DeltaIssResidualGradients(const LstmModel& model, double u_max, double* r1, double* r2, Eigen::VectorXd* grad_r1,
                               Eigen::VectorXd* grad_r2);

/// Smooth UPPER bounds r̃1 ≥ r1, r̃2 ≥ r2 of the δISS residuals and their exact gradients, for
/// gradient-based training away from the kinks of the exact r (|a| at a = 0 in the ∞-norm rows, the
/// maximum over rows, the top singular value at ties or at U = 0). With smoothing δ > 0:
///   |a|              → √(a² + δ²)                              (≥ |a|, error ≤ δ)
///   max_j s_j        → δ·log Σ_j exp(s_j/δ)                     (≥ max, error ≤ δ·log n_x)
///   ‖U‖₂ = √λmax(UᵀU) → √(δ²·log Σ_k exp(λ_k/δ²) + δ²)           (≥ ‖U‖₂, error ≤ δ·√(1 + log n_x))
/// Every bound σ̄_g^•, σ̄_c^c, ‖U_•‖ is then an upper bound of the exact one, and r1, r2 are
/// nondecreasing in every bound wherever ¼·σ̄_c^x·‖U_o‖ ≤ 1 (always when ‖U_o‖ ≤ 4), so r̃_j ≥ r_j
/// there: r̃_j < 0 certifies δISS (Prop. 2). r̃ → r as δ → 0; δ = 0 gives the exact r and the
/// subgradients of DeltaIssResidualGradients. Throws std::invalid_argument if δ < 0 or not finite.
void SmoothDeltaIssResidualGradients(const LstmModel& model, double u_max, double smoothing, double* r1, double* r2,
                                     Eigen::VectorXd* grad_r1, Eigen::VectorXd* grad_r2);

/// Spectral radius of a 2 × 2 matrix.
double SpectralRadius2(const Eigen::Matrix2d& m);

}  // namespace issmpc

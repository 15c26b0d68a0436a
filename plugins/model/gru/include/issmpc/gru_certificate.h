#pragma once
// ISS / δISS certificate of the state-space GRU (gru.h) from its weights (Bonassi, Farina, Scattolini,
// "On the stability properties of Gated Recurrent Units neural networks", Systems & Control Letters
// 157, 2021; docs/models.md#gru-certificate). All quantities are for inputs bounded by u_max (= 1
// after normalisation) and states in the invariant unit box ‖x‖∞ ≤ 1.
#include <Eigen/Core>

#include "issmpc/gru.h"

namespace issmpc {

/// The scalar bounds the certificate is made of (docs/models.md#gru-certificate). For a gate with
/// weights (W_g, U_g, b_g), s_g = ‖[W_g u_max, U_g, b_g]‖∞ (largest absolute row sum) bounds its
/// argument over the invariant set.
struct GruBounds {
  double sigma_z = 0;                               ///< σ̄_z = σ(s_z), bound of the update gate
  double sigma_f = 0;                               ///< σ̄_f = σ(s_f), bound of the reset gate
  double phi_r = 0;                                 ///< φ̄_r = tanh(s_r), bound of the candidate
  double norm_U_z = 0, norm_U_f = 0, norm_U_r = 0;  ///< induced ∞-norms ‖U_z‖∞, ‖U_f‖∞, ‖U_r‖∞
  /// 1 − σ̄_z computed without cancellation as σ(−s_z) (σ̄_z rounds to 1 for s_z ≳ 37, which would make
  /// ν_δISS infinite for finite weights); < 0: use 1 − sigma_z (bounds given by hand).
  double one_minus_sigma_z = -1;
};

struct GruCertificate {
  double u_max = 1.0;
  GruBounds bounds;
  double x_bound = 1.0;     ///< invariant set ‖x‖∞ ≤ 1 (x⁺ is a convex combination of x and r ∈ (−1, 1))
  double iss_residual = 0;  ///< ν_ISS = ‖U_r‖∞ σ̄_f − 1
  double delta_iss_residual = 0;  ///< ν_δISS = ‖U_r‖∞ (¼‖U_f‖∞ + σ̄_f) + ¼ (1 + φ̄_r)/(1 − σ̄_z) ‖U_z‖∞ − 1
  bool iss = false;        ///< ν_ISS < 0
  bool delta_iss = false;  ///< ν_δISS < 0
};

/// ν_ISS and ν_δISS of a GRU.
template <typename T>
struct GruResiduals {
  T iss;
  T delta_iss;
};

/// The residuals from the bounds, written once on a generic scalar type (double for the values, a dual
/// number for their exact partials, gru_certificate.cpp; any type with +, −, ·, / and construction from
/// double works, e.g. ceres::Jet). σ̄_z enters only through 1 − σ̄_z, an argument of its own so that a
/// caller can pass it without cancellation (σ(−s_z)); it must be > 0. Both residuals are nondecreasing
/// in every bound (all bounds are ≥ 0 and 1 − σ̄_z decreases with σ̄_z; docs/models.md#gru-certificate).
template <typename T>
GruResiduals<T> GruResidualsFromBounds(const T& one_minus_sigma_z, const T& sigma_f, const T& phi_r, const T& norm_U_z,
                                       const T& norm_U_f, const T& norm_U_r) {
  GruResiduals<T> out;
  out.iss = norm_U_r * sigma_f - T(1.0);
  const T update_term = T(0.25) * (T(1.0) + phi_r) * norm_U_z / one_minus_sigma_z;
  out.delta_iss = norm_U_r * (T(0.25) * norm_U_f + sigma_f) + update_term - T(1.0);
  return out;
}

/// s_g = ‖[W_g u_max, U_g, b_g]‖∞ of one gate (largest absolute row sum). Throws std::invalid_argument
/// for a model whose weights do not have the shapes of gru.h, n_x < 1, or u_max < 0 or not finite.
double GruGateInfNorm(const GruModel& model, GruGate gate, double u_max = 1.0);
/// The bounds of a network (same arguments and exceptions as GruGateInfNorm).
GruBounds ComputeGruBounds(const GruModel& model, double u_max = 1.0);
/// Everything derived from the bounds (used directly for bounds given by hand).
GruCertificate CertifyGruBounds(const GruBounds& bounds, double u_max = 1.0);
/// Certificate of a network.
GruCertificate CertifyGru(const GruModel& model, double u_max = 1.0);

/// ν_ISS, ν_δISS and their (sub)gradients with respect to θ (GruModel parameter layout, size
/// offset_by() + n_y; the C and b_y entries are 0), for the stability penalty of the training loss
/// (docs/models.md#gru-penalty). At a tie between rows of an ∞-norm, the first row is taken, and an entry
/// equal to 0 contributes sign(0) = 0: the gradient is then a subgradient. Any pointer may be null (that
/// output is not computed). For finite weights nothing is NaN: a residual beyond the double range is
/// +∞ (e.g. s_z ≳ 745 with U_z ≠ 0), and the gradients are finite wherever the residuals are.
/// Throws as GruGateInfNorm.
void GruResidualGradients(const GruModel& model, double u_max, double* nu_iss, double* nu_delta_iss,
                          Eigen::VectorXd* grad_iss, Eigen::VectorXd* grad_delta_iss);

/// Smooth UPPER bounds ν̃_ISS ≥ ν_ISS, ν̃_δISS ≥ ν_δISS and their exact gradients, for gradient-based
/// training away from the kinks of the exact ν (|a| at a = 0, the maximum over the rows of an
/// ∞-norm). With smoothing δ > 0, as SmoothDeltaIssResidualGradients does for the LSTM:
///   |a|          → √(a² + δ²)              (≥ |a|, error ≤ δ per entry)
///   max_j s_j    → δ·log Σ_j exp(s_j/δ)     (≥ max, error ≤ δ·log n_x)
/// so every smoothed ∞-norm is ≥ the exact one, by at most δ·(m + log n_x) for rows of m entries
/// (m = n_u + n_x + 1 for a gate, n_x for ‖U_g‖∞). σ, tanh are increasing and 1 − σ̄_z = σ(−s_z) is
/// decreasing, so every smoothed bound lies on the unfavourable side of the exact one, and both
/// residuals are nondecreasing in every bound for ALL weights (GruResidualsFromBounds): ν̃ ≥ ν
/// everywhere, with no condition, and ν̃ < 0 certifies. ν̃ → ν as δ → 0; δ = 0 gives the exact ν and
/// the subgradients of GruResidualGradients. Throws std::invalid_argument if δ < 0 or not finite, and
/// as GruGateInfNorm.
void SmoothGruResidualGradients(const GruModel& model, double u_max, double smoothing, double* nu_iss,
                                double* nu_delta_iss, Eigen::VectorXd* grad_iss, Eigen::VectorXd* grad_delta_iss);

}  // namespace issmpc

#pragma once
// The certificate of the Elman network (docs/models.md#rnn-certificate) and its training penalty's
// residual (docs/models.md#rnn-penalty). tanh is 1-Lipschitz entry by entry, so two runs satisfy
//     ‖x₁⁺ − x₂⁺‖∞ ≤ ‖U‖∞ ‖x₁ − x₂‖∞ + ‖W‖∞ ‖u₁ − u₂‖∞,
// a contraction when ‖U‖∞ < 1 (‖·‖∞: the largest absolute row sum): the network is then δISS, and
// ISS, for any input. The residual is ν = ‖U‖∞ − 1; it depends on U only, and not on u_max.
#include <string>

#include <Eigen/Core>

#include "rnn_network.h"

namespace issmpc_rnn {

struct RnnCertificate {
  double norm_U_inf = 0;   ///< ‖U‖∞: the contraction factor λ of the δISS bound
  double norm_W_inf = 0;   ///< ‖W‖∞: the one-step gain of an input difference
  double residual = 0;     ///< ν = ‖U‖∞ − 1 (name "nu_delta_iss"); < 0 certifies
  bool delta_iss = false;  ///< ν < 0
  bool iss = false;        ///< ν < 0 (δISS implies ISS here, docs/models.md#rnn-certificate)
  /// ‖W‖∞ / (1 − ‖U‖∞): the asymptotic gain of the δISS bound, ‖Δx(k)‖∞ ≤ λᵏ‖Δx(0)‖∞ + gain·max‖Δu‖∞;
  /// +inf when not certified.
  double delta_iss_gain = 0;
};

RnnCertificate CertifyRnn(const RnnNetwork& network);

/// The certificate as the JSON object `issmpc certify --json` prints (non-finite numbers as null).
std::string RnnCertificateJson(const RnnCertificate& c, double u_max);

/// The penalty's residual and its gradient in U (n_x × n_x, if `d_U` is given).
/// smoothing δ = 0: ν = ‖U‖∞ − 1 exactly, the same bits as CertifyRnn's, with the subgradient
///   sign(U_i*j) on the first largest row i* (sign(0) = 0);
/// smoothing δ > 0: the smooth upper bound ν̃ = δ log Σᵢ exp(sᵢ/δ) − 1, sᵢ = Σⱼ √(U_ij² + δ²), with
///   its exact gradient; ν ≤ ν̃ ≤ ν + δ (n_x + log n_x), so ν̃ < 0 certifies.
/// std::invalid_argument for a negative or non-finite smoothing.
double RnnResidual(const Eigen::MatrixXd& U, double smoothing, Eigen::MatrixXd* d_U);

}  // namespace issmpc_rnn

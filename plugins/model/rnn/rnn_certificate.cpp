// The Elman network's certificate and its penalty's residual (rnn_certificate.h,
// docs/models.md#rnn-certificate, docs/models.md#rnn-penalty).
#include "rnn_certificate.h"

#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace issmpc_rnn {
namespace {

double InfNorm(const Eigen::MatrixXd& m) { return m.rows() == 0 ? 0.0 : m.cwiseAbs().rowwise().sum().maxCoeff(); }

/// ∂‖U‖∞/∂U: sign(U_i*j) on the first largest row i* (a subgradient where rows tie or an entry is 0).
void ExactGradient(const Eigen::MatrixXd& U, Eigen::MatrixXd* d_U) {
  Eigen::Index top = 0;
  U.cwiseAbs().rowwise().sum().maxCoeff(&top);
  d_U->setZero(U.rows(), U.cols());
  for (Eigen::Index j = 0; j < U.cols(); ++j) {
    const double a = U(top, j);
    (*d_U)(top, j) = a > 0 ? 1.0 : (a < 0 ? -1.0 : 0.0);
  }
}

/// δ log Σᵢ exp(sᵢ/δ), sᵢ = Σⱼ √(U_ij² + δ²), and its gradient: ∂/∂U_ij = pᵢ U_ij / √(U_ij² + δ²)
/// with p the softmax of s/δ (formed around max s, so no exp overflows).
double SmoothInfNorm(const Eigen::MatrixXd& U, double delta, Eigen::MatrixXd* d_U) {
  const Eigen::ArrayXXd abs_smooth = (U.array().square() + delta * delta).sqrt();
  const Eigen::ArrayXd s = abs_smooth.rowwise().sum();
  const double s_max = s.maxCoeff();
  Eigen::ArrayXd p = ((s - s_max) / delta).exp();
  const double sum = p.sum();
  if (d_U != nullptr) {
    p /= sum;
    *d_U = ((U.array() / abs_smooth).colwise() * p).matrix();
  }
  return s_max + delta * std::log(sum);
}

/// A number as JSON: 17 significant digits, null when not finite.
std::string JsonNumber(double v) {
  if (!std::isfinite(v)) return "null";
  std::ostringstream s;
  s.precision(17);
  s << v;
  return s.str();
}

}  // namespace

double RnnResidual(const Eigen::MatrixXd& U, double smoothing, Eigen::MatrixXd* d_U) {
  if (!(smoothing >= 0) || !std::isfinite(smoothing)) {
    throw std::invalid_argument("RnnResidual: the smoothing must be a finite number >= 0");
  }
  if (smoothing == 0) {
    if (d_U != nullptr) ExactGradient(U, d_U);
    return InfNorm(U) - 1.0;
  }
  return SmoothInfNorm(U, smoothing, d_U) - 1.0;
}

RnnCertificate CertifyRnn(const RnnNetwork& network) {
  RnnCertificate c;
  c.norm_U_inf = InfNorm(network.U);
  c.residual = RnnResidual(network.U, 0.0, nullptr);  // ‖U‖∞ − 1, the penalty's exact residual
  c.norm_W_inf = InfNorm(network.W);
  c.delta_iss = c.iss = c.residual < 0;
  c.delta_iss_gain = c.delta_iss ? c.norm_W_inf / -c.residual : std::numeric_limits<double>::infinity();
  return c;
}

std::string RnnCertificateJson(const RnnCertificate& c, double u_max) {
  auto boolean = [](bool b) { return b ? "true" : "false"; };
  return std::string("{\"u_max\": ") + JsonNumber(u_max) + ", \"norm_U_inf\": " + JsonNumber(c.norm_U_inf) +
         ", \"norm_W_inf\": " + JsonNumber(c.norm_W_inf) + ", \"delta_iss_residual\": " + JsonNumber(c.residual) +
         ", \"delta_iss\": " + boolean(c.delta_iss) + ", \"iss\": " + boolean(c.iss) +
         ", \"delta_iss_gain\": " + JsonNumber(c.delta_iss_gain) + ", \"x_bound\": 1}";
}

}  // namespace issmpc_rnn

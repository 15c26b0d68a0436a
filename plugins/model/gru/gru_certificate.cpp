#include "issmpc/gru_certificate.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "issmpc/text.h"

namespace issmpc {
namespace {

// The six norms the bounds are made of, in this order: the gate ∞-norms s_z, s_f, s_r
// (GruGate order), then ‖U_z‖∞, ‖U_f‖∞, ‖U_r‖∞.
constexpr int kNumGruNorms = 6;
constexpr int kNumGates = 3;

// Forward-mode dual number v + Σ_i d_i ε_i over the six norms (ε_i ε_j = 0). Unlike BoundsDual the
// derivatives are taken with respect to the norms, not the bounds σ̄ = σ(s): ∂ν_δISS/∂σ̄_z grows as
// 1/(1 − σ̄_z)² and would overflow long before ∂ν_δISS/∂s_z ≈ ν_δISS does. A zero partial stays zero
// (0·∞ = 0: a norm that does not influence an operand contributes nothing, even when the other operand
// has overflowed), and a quotient's partials are (a' − q·b')/b, never a'b/b², so nothing is NaN for
// finite norms.
struct NormDual {
  using Gradient = Eigen::Matrix<double, kNumGruNorms, 1>;
  double v = 0;
  Gradient d = Gradient::Zero();
  NormDual() = default;
  NormDual(double value) : v(value) {}  // NOLINT: constants convert implicitly
  static NormDual Of(double v, const Gradient& d) {
    NormDual r(v);
    r.d = d;
    return r;
  }
  static NormDual Slot(double v, int i, double slope) {
    NormDual r(v);
    r.d[i] = slope;
    return r;
  }
  static Gradient Scale(const Gradient& d, double k) {
    return d.unaryExpr([k](double x) { return x == 0 ? 0.0 : x * k; });
  }
  static Gradient Divide(const Gradient& d, double k) {
    return d.unaryExpr([k](double x) { return x == 0 ? 0.0 : x / k; });
  }
  friend NormDual operator+(const NormDual& a, const NormDual& b) { return Of(a.v + b.v, a.d + b.d); }
  friend NormDual operator-(const NormDual& a, const NormDual& b) { return Of(a.v - b.v, a.d - b.d); }
  friend NormDual operator*(const NormDual& a, const NormDual& b) {
    return Of(a.v * b.v, Scale(a.d, b.v) + Scale(b.d, a.v));
  }
  friend NormDual operator/(const NormDual& a, const NormDual& b) {
    const double q = a.v / b.v;
    return Of(q, Divide(a.d - Scale(b.d, q), b.v));
  }
};

double Sigmoid(double v) { return 1.0 / (1.0 + std::exp(-v)); }

// 1 − σ(s) = σ(−s) without cancellation, kept > 0 (it is a divisor of ν_δISS): for s ≳ 745 σ(−s)
// underflows, and the smallest positive double takes its place (ν_δISS is then +∞ unless U_z = 0).
double OneMinusSigmoid(double s) { return std::max(Sigmoid(-s), std::numeric_limits<double>::denorm_min()); }

// A row sum of finite entries can exceed the double range; it saturates at the largest double so that
// products with a zero norm stay 0 (the residuals are then +∞ or exact, never NaN).
double Saturate(double v) { return std::min(v, std::numeric_limits<double>::max()); }

double Sign(double v) { return v > 0 ? 1.0 : (v < 0 ? -1.0 : 0.0); }

void CheckArguments(const GruModel& m, double u_max, const char* who) {
  const long nx = m.nx(), nu = m.nu(), ny = m.ny();
  if (nx < 1) throw std::invalid_argument(std::string(who) + ": the GRU has no state (n_x = 0)");
  if (m.W.rows() != 3 * nx || m.W.cols() != nu || m.U.rows() != 3 * nx || m.U.cols() != nx || m.b.size() != 3 * nx ||
      m.C.rows() != ny || m.C.cols() != nx || m.b_y.size() != ny) {
    throw std::invalid_argument(std::string(who) + ": the weights do not have the shapes of a GRU with n_x = " +
                                std::to_string(nx) + ", n_u = " + std::to_string(nu) + ", n_y = " + std::to_string(ny));
  }
  if (!(u_max >= 0) || !std::isfinite(u_max)) {
    throw std::invalid_argument(std::string(who) + ": u_max must be finite and >= 0, got " + Num(u_max));
  }
}

// [W_g u_max, U_g, b_g] of one gate (n_x × (n_u + n_x + 1)); W_g u_max saturates at ±the largest
// double (finite weights stay finite).
Eigen::MatrixXd GateBlock(const GruModel& m, GruGate g, double u_max) {
  const double big = std::numeric_limits<double>::max();
  Eigen::MatrixXd a(m.nx(), m.nu() + m.nx() + 1);
  a << (m.Wg(g) * u_max).cwiseMax(-big).cwiseMin(big), m.Ug(g), m.bg(g);
  return a;
}

// Row sums of h ≥ 0, saturated, each summed left to right: the exact and the smoothed norms add their
// entries in the same order, so √(a² + δ²) ≥ |a| entrywise gives smoothed ≥ exact after rounding too.
Eigen::VectorXd RowSums(const Eigen::ArrayXXd& h) {
  Eigen::VectorXd rows(h.rows());
  for (Eigen::Index j = 0; j < h.rows(); ++j) {
    double sum = 0;
    for (Eigen::Index k = 0; k < h.cols(); ++k) sum += h(j, k);
    rows[j] = Saturate(sum);
  }
  return rows;
}

// ‖a‖∞ (largest absolute row sum) and, if slope is given, its (sub)gradient ∂‖a‖∞/∂a: the first row
// of largest sum, with sign(a) (sign(0) = 0).
double ExactRowNorm(const Eigen::MatrixXd& a, Eigen::MatrixXd* slope) {
  const Eigen::VectorXd rows = RowSums(a.array().abs());
  Eigen::Index top = 0;
  for (Eigen::Index j = 1; j < rows.size(); ++j) {
    if (rows[j] > rows[top]) top = j;
  }
  if (slope) {
    slope->setZero(a.rows(), a.cols());
    slope->row(top) = a.row(top).unaryExpr([](double x) { return Sign(x); });
  }
  return rows[top];
}

// The smooth upper bound of ‖a‖∞ (gru_certificate.h): δ·log Σ_j exp(S_j/δ), S_j = Σ_k √(a_jk² + δ²)
// (hypot: no overflow or underflow of a², δ²), shifted by the largest S_j; and its gradient
// ∂/∂a_jk = w_j · a_jk / √(a_jk² + δ²), w the softmax weights of the rows.
double SmoothRowNorm(const Eigen::MatrixXd& a, double delta, Eigen::MatrixXd* slope) {
  const Eigen::ArrayXXd h = a.array().unaryExpr([delta](double x) { return std::hypot(x, delta); });
  const Eigen::ArrayXd rows = RowSums(h).array();
  const double top = rows.maxCoeff();
  Eigen::ArrayXd w = ((rows - top) / delta).exp();
  const double sum = w.sum();
  w /= sum;
  if (slope) *slope = ((a.array() / h).colwise() * w).matrix();
  return Saturate(top + delta * std::log(sum));
}

double RowNorm(const Eigen::MatrixXd& a, double delta, Eigen::MatrixXd* slope) {
  return delta == 0 ? ExactRowNorm(a, slope) : SmoothRowNorm(a, delta, slope);
}

// The six norms (exact for δ = 0, smoothed otherwise) and their slopes: ∂s_g/∂[W_g u_max, U_g, b_g]
// for the gates, ∂‖U_g‖∞/∂U_g for the norms.
struct GruNorms {
  double value[kNumGruNorms] = {};
  Eigen::MatrixXd slope[kNumGruNorms];
};

GruNorms ComputeNorms(const GruModel& m, double u_max, double delta, bool with_slopes) {
  GruNorms n;
  for (int g = 0; g < kNumGates; ++g) {
    const auto gate = static_cast<GruGate>(g);
    n.value[g] = RowNorm(GateBlock(m, gate, u_max), delta, with_slopes ? &n.slope[g] : nullptr);
    n.value[kNumGates + g] = RowNorm(m.Ug(gate), delta, with_slopes ? &n.slope[kNumGates + g] : nullptr);
  }
  return n;
}

// The residuals as dual numbers over the six norms: the bounds seeded with their slopes in the norms
// (σ' = σ(s)σ(−s), d(1 − σ)/ds = −σ(s)σ(−s), tanh' = 1/cosh²).
GruResiduals<NormDual> ResidualsOfNorms(const double s[kNumGruNorms]) {
  const double omz = OneMinusSigmoid(s[kGruGateZ]);
  const double sf = Sigmoid(s[kGruGateF]);
  const double cosh_r = std::cosh(s[kGruGateR]);
  return GruResidualsFromBounds(NormDual::Slot(omz, kGruGateZ, -Sigmoid(s[kGruGateZ]) * omz),
                                NormDual::Slot(sf, kGruGateF, sf * Sigmoid(-s[kGruGateF])),
                                NormDual::Slot(std::tanh(s[kGruGateR]), kGruGateR, 1.0 / (cosh_r * cosh_r)),
                                NormDual::Slot(s[kNumGates + kGruGateZ], kNumGates + kGruGateZ, 1.0),
                                NormDual::Slot(s[kNumGates + kGruGateF], kNumGates + kGruGateF, 1.0),
                                NormDual::Slot(s[kNumGates + kGruGateR], kNumGates + kGruGateR, 1.0));
}

// grad[i] += k·factor, where a zero factor contributes nothing even for k = ∞.
void Accumulate(Eigen::VectorXd* grad, int i, double k, double factor) {
  if (factor != 0) (*grad)[i] += k * factor;
}

// ∂ν/∂θ from ∂ν/∂(norms) (dnu) and the norms' slopes (GruModel parameter layout, column-major vec).
void ChainToTheta(const GruModel& m, double u_max, const GruNorms& n, const NormDual::Gradient& dnu,
                  Eigen::VectorXd* grad) {
  const int nx = m.nx(), nu = m.nu(), rows = 3 * nx;
  grad->setZero(m.offset_by() + m.ny());
  for (int g = 0; g < kNumGates; ++g) {
    const Eigen::MatrixXd& gate = n.slope[g];              // over [W_g u_max, U_g, b_g]
    const Eigen::MatrixXd& norm = n.slope[kNumGates + g];  // over U_g
    const double k_gate = dnu[g], k_norm = dnu[kNumGates + g];
    for (int j = 0; j < nx; ++j) {
      const int r = g * nx + j;  // row in the stacked weights
      for (int c = 0; c < nu; ++c) Accumulate(grad, m.offset_W() + c * rows + r, k_gate, gate(j, c) * u_max);
      for (int c = 0; c < nx; ++c) {
        Accumulate(grad, m.offset_U() + c * rows + r, k_gate, gate(j, nu + c));
        Accumulate(grad, m.offset_U() + c * rows + r, k_norm, norm(j, c));
      }
      Accumulate(grad, m.offset_b() + r, k_gate, gate(j, nu + nx));
    }
  }
}

void ResidualsAndGradients(const GruModel& m, double u_max, double delta, double* nu_iss, double* nu_diss,
                           Eigen::VectorXd* g_iss, Eigen::VectorXd* g_diss) {
  const GruNorms n = ComputeNorms(m, u_max, delta, g_iss || g_diss);
  const GruResiduals<NormDual> r = ResidualsOfNorms(n.value);
  if (nu_iss) *nu_iss = r.iss.v;
  if (nu_diss) *nu_diss = r.delta_iss.v;
  if (g_iss) ChainToTheta(m, u_max, n, r.iss.d, g_iss);
  if (g_diss) ChainToTheta(m, u_max, n, r.delta_iss.d, g_diss);
}

}  // namespace

double GruGateInfNorm(const GruModel& model, GruGate gate, double u_max) {
  CheckArguments(model, u_max, "GruGateInfNorm");
  return ExactRowNorm(GateBlock(model, gate, u_max), nullptr);
}

GruBounds ComputeGruBounds(const GruModel& m, double u_max) {
  CheckArguments(m, u_max, "ComputeGruBounds");
  const GruNorms n = ComputeNorms(m, u_max, 0.0, false);
  GruBounds b;
  b.sigma_z = Sigmoid(n.value[kGruGateZ]);
  b.one_minus_sigma_z = OneMinusSigmoid(n.value[kGruGateZ]);
  b.sigma_f = Sigmoid(n.value[kGruGateF]);
  b.phi_r = std::tanh(n.value[kGruGateR]);
  b.norm_U_z = n.value[kNumGates + kGruGateZ];
  b.norm_U_f = n.value[kNumGates + kGruGateF];
  b.norm_U_r = n.value[kNumGates + kGruGateR];
  return b;
}

GruCertificate CertifyGruBounds(const GruBounds& b, double u_max) {
  GruCertificate c;
  c.u_max = u_max;
  c.bounds = b;
  const double omz = b.one_minus_sigma_z >= 0 ? b.one_minus_sigma_z : 1.0 - b.sigma_z;
  const GruResiduals<double> r = GruResidualsFromBounds(omz, b.sigma_f, b.phi_r, b.norm_U_z, b.norm_U_f, b.norm_U_r);
  c.iss_residual = r.iss;
  c.delta_iss_residual = r.delta_iss;
  c.iss = r.iss < 0;
  c.delta_iss = r.delta_iss < 0;
  return c;
}

GruCertificate CertifyGru(const GruModel& model, double u_max) {
  return CertifyGruBounds(ComputeGruBounds(model, u_max), u_max);
}

void GruResidualGradients(const GruModel& m, double u_max, double* nu_iss, double* nu_diss, Eigen::VectorXd* g_iss,
                          Eigen::VectorXd* g_diss) {
  CheckArguments(m, u_max, "GruResidualGradients");
  ResidualsAndGradients(m, u_max, 0.0, nu_iss, nu_diss, g_iss, g_diss);
}

void SmoothGruResidualGradients(const GruModel& m, double u_max, double delta, double* nu_iss, double* nu_diss,
                                Eigen::VectorXd* g_iss, Eigen::VectorXd* g_diss) {
  if (!(delta >= 0) || !std::isfinite(delta)) {
    throw std::invalid_argument("SmoothGruResidualGradients: smoothing must be finite and >= 0, got " + Num(delta));
  }
  CheckArguments(m, u_max, "SmoothGruResidualGradients");
  ResidualsAndGradients(m, u_max, delta, nu_iss, nu_diss, g_iss, g_diss);
}

}  // namespace issmpc

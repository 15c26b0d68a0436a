#include "issmpc/certificate.h"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <Eigen/SVD>
#include <cmath>
#include <complex>
#include <stdexcept>
#include <string>

#include "issmpc/certificate_bounds.h"

namespace issmpc {
namespace {

double Sigmoid(double v) { return 1.0 / (1.0 + std::exp(-v)); }

// r1, r2 and their partials with respect to the 8 bounds, from the gate ∞-norms s_g and the norms
// ‖U_g‖ (gate order f, i, o, c): bound of gate g is dual slot g, ‖U_g‖ is slot 4 + g.
DeltaIssTerms<BoundsDual> DeriveFromNorms(const double s[4], const double norms[4]) {
  const double sf = Sigmoid(s[kGateF]), si = Sigmoid(s[kGateI]), so = Sigmoid(s[kGateO]), scc = std::tanh(s[kGateC]);
  BoundsDual one_minus_sf(Sigmoid(-s[kGateF]));
  one_minus_sf.d[0] = -1.0;  // d(1 − σ̄f)/dσ̄f
  return DeltaIssFromBounds(BoundsDual::Var(sf, 0), one_minus_sf, BoundsDual::Var(si, 1), BoundsDual::Var(so, 2),
                            BoundsDual::Var(scc, 3), BoundsDual::Var(norms[kGateF], 4),
                            BoundsDual::Var(norms[kGateI], 5), BoundsDual::Var(norms[kGateO], 6),
                            BoundsDual::Var(norms[kGateC], 7));
}

// ∂(bound)/∂(gate ∞-norm): σ' for the logistic gates, tanh' for the cell gate.
void BoundSlopes(const double s[4], double ds[4]) {
  for (int g = 0; g < 4; ++g) {
    if (g == kGateC) {
      const double t = std::tanh(s[g]);
      ds[g] = 1 - t * t;
    } else {
      const double sg = Sigmoid(s[g]);
      ds[g] = sg * (1 - sg);
    }
  }
}

// r1, r2 from the gate ∞-norms and the norms ‖U_g‖ and, for each gradient asked for (zeroed first),
// chain(∂r/∂bounds, ∂bound/∂(gate ∞-norm), grad) carries the partials onto θ.
template <class Chain>
void ResidualsAndGradients(const LstmModel& m, const double s[4], const double norms[4], double* r1, double* r2,
                           Eigen::VectorXd* g1, Eigen::VectorXd* g2, const Chain& chain) {
  const DeltaIssTerms<BoundsDual> d = DeriveFromNorms(s, norms);
  *r1 = d.r1.v;
  *r2 = d.r2.v;
  if (!g1 && !g2) return;
  double ds[4];
  BoundSlopes(s, ds);
  for (int which = 0; which < 2; ++which) {
    Eigen::VectorXd* grad = which == 0 ? g1 : g2;
    if (!grad) continue;
    grad->setZero(m.num_params());
    chain(which == 0 ? d.r1.d : d.r2.d, ds, grad);
  }
}

// Row of the ∞-norm maximum, and the norm.
double GateNormRow(const LstmModel& m, LstmGate g, double u_max, int* row) {
  double best = -1;
  for (int j = 0; j < m.nx(); ++j) {
    const double s = m.Wg(g).row(j).cwiseAbs().sum() * u_max + m.Ug(g).row(j).cwiseAbs().sum() + std::abs(m.bg(g)[j]);
    if (s > best) {
      best = s;
      *row = j;
    }
  }
  return best;
}

double Sign(double v) { return v > 0 ? 1.0 : (v < 0 ? -1.0 : 0.0); }

// δ·log Σ exp(v_j/δ) and its gradient (the softmax weights), shifted by the maximum (no overflow).
double LogSumExp(const Eigen::VectorXd& v, double delta, Eigen::VectorXd* weights) {
  const double top = v.maxCoeff();
  *weights = ((v.array() - top) / delta).exp().matrix();
  const double sum = weights->sum();
  *weights /= sum;
  return top + delta * std::log(sum);
}

}  // namespace

double SpectralRadius2(const Eigen::Matrix2d& m) {
  const double tr = m.trace(), det = m.determinant();
  const std::complex<double> disc = std::sqrt(std::complex<double>(tr * tr / 4 - det, 0.0));
  return std::max(std::abs(tr / 2 + disc), std::abs(tr / 2 - disc));
}

double GateInfNorm(const LstmModel& model, LstmGate gate, double u_max) {
  int row = 0;
  return GateNormRow(model, gate, u_max, &row);
}

LstmBounds ComputeBounds(const LstmModel& m, double u_max) {
  LstmBounds b;
  const double s_f = GateInfNorm(m, kGateF, u_max);
  b.sigma_g_f = Sigmoid(s_f);
  b.one_minus_sigma_g_f = Sigmoid(-s_f);
  b.sigma_g_i = Sigmoid(GateInfNorm(m, kGateI, u_max));
  b.sigma_g_o = Sigmoid(GateInfNorm(m, kGateO, u_max));
  b.sigma_c_c = std::tanh(GateInfNorm(m, kGateC, u_max));
  auto norm2 = [](const auto& M) { return Eigen::JacobiSVD<Eigen::MatrixXd>(M).singularValues()[0]; };
  b.norm_U_f = norm2(m.Ug(kGateF));
  b.norm_U_i = norm2(m.Ug(kGateI));
  b.norm_U_o = norm2(m.Ug(kGateO));
  b.norm_U_c = norm2(m.Ug(kGateC));
  return b;
}

LstmCertificate CertifyBounds(const LstmBounds& b, double u_max) {
  LstmCertificate c;
  c.u_max = u_max;
  c.bounds = b;
  const double one_minus_sf = b.one_minus_sigma_g_f >= 0 ? b.one_minus_sigma_g_f : 1.0 - b.sigma_g_f;
  const DeltaIssTerms<double> d = DeltaIssFromBounds(b.sigma_g_f, one_minus_sf, b.sigma_g_i, b.sigma_g_o, b.sigma_c_c,
                                                     b.norm_U_f, b.norm_U_i, b.norm_U_o, b.norm_U_c);
  c.sigma_c_x = d.sigma_c_x;
  c.x_bound = d.x_bound;
  // Thm 1 and Prop 1.
  c.A << b.sigma_g_f, b.sigma_g_i * b.norm_U_c, b.sigma_g_o * b.sigma_g_f, b.sigma_g_o * b.sigma_g_i * b.norm_U_c;
  c.rho_A = SpectralRadius2(c.A);
  c.iss_residual = b.sigma_g_f + b.sigma_g_o * b.sigma_g_i * b.norm_U_c - 1.0;
  c.iss = c.iss_residual < 0;
  // Thm 2 and Prop 2.
  c.alpha = d.alpha;
  c.A_delta << b.sigma_g_f, c.alpha, b.sigma_g_o * b.sigma_g_f, c.alpha * b.sigma_g_o + 0.25 * c.sigma_c_x * b.norm_U_o;
  c.rho_A_delta = SpectralRadius2(c.A_delta);
  c.r1 = d.r1;
  c.r2 = d.r2;
  c.delta_iss = c.r1 < 0 && c.r2 < 0;
  return c;
}

LstmCertificate Certify(const LstmModel& model, double u_max) {
  return CertifyBounds(ComputeBounds(model, u_max), u_max);
}

void DeltaIssResidualGradients(const LstmModel& m, double u_max, double* r1, double* r2, Eigen::VectorXd* g1,
                               Eigen::VectorXd* g2) {
  const int n = m.nx(), nu = m.nu();
  int rows[4];
  double s[4];
  for (int g = 0; g < 4; ++g) s[g] = GateNormRow(m, static_cast<LstmGate>(g), u_max, &rows[g]);
  Eigen::JacobiSVD<Eigen::MatrixXd> svd[4];
  double norms[4];
  for (int g = 0; g < 4; ++g) {
    svd[g].compute(m.Ug(static_cast<LstmGate>(g)), Eigen::ComputeFullU | Eigen::ComputeFullV);
    norms[g] = svd[g].singularValues()[0];
  }
  // Dual slots: bound of gate g (LstmGate order f, i, o, c) is slot g, ‖U_g‖ is slot 4 + g.
  ResidualsAndGradients(m, s, norms, r1, r2, g1, g2,
                        [&](const BoundsDual::Gradient& dr, const double* ds, Eigen::VectorXd* grad) {
                          for (int g = 0; g < 4; ++g) {
                            const double k_inf = dr[g] * ds[g];
                            const int j = rows[g];
                            const int r = g * n + j;  // row in the stacked weights
                            for (int c = 0; c < nu; ++c)
                              (*grad)[m.offset_W() + c * 4 * n + r] += k_inf * u_max * Sign(m.W(r, c));
                            for (int c = 0; c < n; ++c)
                              (*grad)[m.offset_U() + c * 4 * n + r] += k_inf * Sign(m.U(r, c));
                            (*grad)[m.offset_b() + r] += k_inf * Sign(m.b[r]);
                            // ∂‖U_g‖₂/∂U_g = u₁ v₁ᵀ (top singular vectors).
                            const double k_norm = dr[4 + g];
                            const Eigen::VectorXd u1 = svd[g].matrixU().col(0), v1 = svd[g].matrixV().col(0);
                            for (int c = 0; c < n; ++c)
                              for (int jj = 0; jj < n; ++jj)
                                (*grad)[m.offset_U() + c * 4 * n + g * n + jj] += k_norm * u1[jj] * v1[c];
                          }
                        });
}

void SmoothDeltaIssResidualGradients(const LstmModel& m, double u_max, double delta, double* r1, double* r2,
                                     Eigen::VectorXd* g1, Eigen::VectorXd* g2) {
  if (!(delta >= 0) || !std::isfinite(delta)) {
    throw std::invalid_argument("SmoothDeltaIssResidualGradients: smoothing must be finite and >= 0, got " +
                                std::to_string(delta));
  }
  if (delta == 0) {
    DeltaIssResidualGradients(m, u_max, r1, r2, g1, g2);
    return;
  }
  const int n = m.nx(), nu = m.nu();
  const double d2 = delta * delta;
  // Smooth ∞-norm of gate g: S̃_g = LSE_δ over rows j of Σ_k √(a_jk² + δ²), a = [W_g u_max, U_g, b_g].
  // dS̃_g/da_jk = w_j · a_jk / √(a_jk² + δ²) (w = softmax weights of the rows).
  double s[4], norms[4];
  Eigen::VectorXd row_w[4];
  Eigen::MatrixXd dnorm[4];  // ∂‖U_g‖~/∂U_g
  for (int g = 0; g < 4; ++g) {
    const auto gate = static_cast<LstmGate>(g);
    const Eigen::ArrayXXd aw = m.Wg(gate).array() * u_max, au = m.Ug(gate).array(), ab = m.bg(gate).array();
    const Eigen::VectorXd rows = ((aw.square() + d2).sqrt().rowwise().sum() +
                                  (au.square() + d2).sqrt().rowwise().sum() + (ab.square() + d2).sqrt())
                                     .matrix();
    s[g] = LogSumExp(rows, delta, &row_w[g]);
    // ‖U_g‖~ = √(L + δ²), L = δ²·log Σ_k exp(λ_k/δ²), λ_k eigenvalues of M = U_gᵀU_g.
    // ∂L/∂M = V diag(softmax) Vᵀ (a smooth spectral function), ∂L/∂U_g = 2 U_g ∂L/∂M.
    const Eigen::MatrixXd M = m.Ug(gate).transpose() * m.Ug(gate);
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(M);
    Eigen::VectorXd lw;
    const double L = LogSumExp(eig.eigenvalues(), d2, &lw);
    norms[g] = std::sqrt(std::max(L, 0.0) + d2);
    if (g1 || g2) {
      dnorm[g] = (2.0 / (2.0 * norms[g])) * m.Ug(gate) *
                 (eig.eigenvectors() * lw.asDiagonal() * eig.eigenvectors().transpose());
    }
  }
  ResidualsAndGradients(
      m, s, norms, r1, r2, g1, g2, [&](const BoundsDual::Gradient& dr, const double* ds, Eigen::VectorXd* grad) {
        for (int g = 0; g < 4; ++g) {
          const double k_inf = dr[g] * ds[g];
          const double k_norm = dr[4 + g];
          for (int j = 0; j < n; ++j) {
            const int r = g * n + j;  // row in the stacked weights
            const double kw = k_inf * row_w[g][j];
            for (int c = 0; c < nu; ++c) {
              const double a = m.W(r, c) * u_max;
              (*grad)[m.offset_W() + c * 4 * n + r] += kw * u_max * a / std::sqrt(a * a + d2);
            }
            for (int c = 0; c < n; ++c) {
              const double a = m.U(r, c);
              (*grad)[m.offset_U() + c * 4 * n + r] += kw * a / std::sqrt(a * a + d2) + k_norm * dnorm[g](j, c);
            }
            (*grad)[m.offset_b() + r] += kw * m.b[r] / std::sqrt(m.b[r] * m.b[r] + d2);
          }
        }
      });
}

}  // namespace issmpc

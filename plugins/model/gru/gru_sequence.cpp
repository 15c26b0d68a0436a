// GruSequenceEvaluator (gru_sequence.h): the free run of the GRU of gru.h, its MSE with the gradient by
// back-propagation through time, and its residuals with the Jacobian by forward sensitivities. Notation
// of one transition x → x⁺ at input u:
//   a_z = W_z u + U_z x + b_z, z = σ(a_z);  a_f = W_f u + U_f x + b_f, f = σ(a_f);  h = f ∘ x;
//   a_r = W_r u + U_r h + b_r, r = tanh(a_r);  x⁺ = z ∘ x + (1 − z) ∘ r,
// so that ∂x⁺/∂a_z = α = (x − r) ∘ z(1−z), ∂x⁺/∂a_r = β = (1−z)(1−r²), ∂h/∂a_f = γ = x ∘ f(1−f).
#include <cmath>
#include <stdexcept>
#include <string>

#include "issmpc/gru_sequence.h"

namespace issmpc {
namespace {

inline double Sigmoid(double v) { return 1.0 / (1.0 + std::exp(-v)); }

void RequireDims(const char* what, const char* name, Eigen::Index rows, Eigen::Index cols, Eigen::Index want_rows,
                 Eigen::Index want_cols) {
  if (rows != want_rows || cols != want_cols) {
    throw std::invalid_argument(std::string(what) + ": " + name + " is " + std::to_string(rows) + " x " +
                                std::to_string(cols) + ", expected " + std::to_string(want_rows) + " x " +
                                std::to_string(want_cols));
  }
}

}  // namespace

void GruSequenceEvaluator::Prepare(const GruModel& m, const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target,
                                   int washout, const Eigen::VectorXd& x0, const char* what) {
  if (m.nx() < 1) {
    throw std::invalid_argument(std::string(what) + ": the model is empty (n_x = 0)");
  }
  RequireGruWeightShapes(m, what);
  const int T = static_cast<int>(u.rows());
  if (washout < 0 || washout >= T) {
    throw std::invalid_argument("washout (" + std::to_string(washout) +
                                ") must be >= 0 and shorter than the experiment (" + std::to_string(T) + " samples)");
  }
  RequireDims(what, "u", u.rows(), u.cols(), T, m.nu());
  RequireDims(what, "y_target", y_target.rows(), y_target.cols(), T, m.ny());
  RequireDims(what, "x0", x0.rows(), x0.cols(), m.nx(), 1);
  const int n = m.nx();
  if (T <= cap_T_ && n == cap_nx_ && m.nu() == cap_nu_ && m.ny() == cap_ny_) return;
  x_.resize(n, T + 1);
  gates_.resize(3 * n, T);
  lambda_.resize(n);
  lambda_h_.resize(n);
  delta_.resize(3 * n);
  h_.resize(n);
  ey_.resize(m.ny());
  cap_T_ = T;
  cap_nx_ = n;
  cap_nu_ = m.nu();
  cap_ny_ = m.ny();
}

void GruSequenceEvaluator::Forward(const GruModel& m, const Eigen::MatrixXd& u, int k,
                                   const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Ref<Eigen::VectorXd> gates,
                                   Eigen::Ref<Eigen::VectorXd> x_next) {
  const int n = m.nx(), nu = m.nu();
  auto zf = gates.head(2 * n);
  zf.noalias() = m.U.topRows(2 * n) * x;
  zf += m.b.head(2 * n);
  for (int c = 0; c < nu; ++c) zf += m.W.col(c).head(2 * n) * u(k, c);
  for (int j = 0; j < n; ++j) {
    const double f = Sigmoid(gates[n + j]);
    gates[n + j] = f;
    h_[j] = f * x[j];
  }
  auto ar = gates.tail(n);
  ar.noalias() = m.Ug(kGruGateR) * h_;
  ar += m.bg(kGruGateR);
  for (int c = 0; c < nu; ++c) ar += m.W.col(c).tail(n) * u(k, c);
  for (int j = 0; j < n; ++j) {
    const double z = Sigmoid(gates[j]), r = std::tanh(gates[2 * n + j]);
    gates[j] = z;
    gates[2 * n + j] = r;
    x_next[j] = z * x[j] + (1.0 - z) * r;
  }
}

double GruSequenceEvaluator::Mse(const GruModel& m, const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target,
                                 int washout, const Eigen::VectorXd& x0, Eigen::VectorXd* gradient) {
  Prepare(m, u, y_target, washout, x0, "GruSequenceEvaluator::Mse");
  if (gradient) {
    RequireDims("GruSequenceEvaluator::Mse", "gradient", gradient->rows(), gradient->cols(), m.num_params(), 1);
  }
  const int T = static_cast<int>(u.rows());
  const int n = m.nx(), ny = m.ny();
  const double c = 1.0 / (static_cast<double>(ny) * (T - washout));
  x_.col(0) = x0;
  double loss = 0.0;
  // Forward pass, keeping x(k) and the gates for the backward pass. y(k) is read from x(k).
  for (int k = 0; k < T; ++k) {
    if (k >= washout) {
      ey_.noalias() = m.C * x_.col(k);
      ey_ += m.b_y - y_target.row(k).transpose();
      loss += ey_.squaredNorm();
    }
    if (k + 1 == T) break;
    Forward(m, u, k, x_.col(k), gates_.col(k), x_.col(k + 1));
  }
  loss *= c;
  if (!gradient) return loss;

  // Backward pass: lambda_ = ∂L/∂x(k).
  Eigen::Map<Eigen::MatrixXd> gC(gradient->data() + m.offset_C(), ny, n);
  Eigen::Map<Eigen::VectorXd> gby(gradient->data() + m.offset_by(), ny);
  lambda_.setZero();
  for (int k = T - 1; k >= 0; --k) {
    if (k < T - 1) Backward(m, u, k, gradient);
    if (k >= washout) {
      ey_.noalias() = m.C * x_.col(k);
      ey_ += m.b_y - y_target.row(k).transpose();
      ey_ *= 2.0 * c;
      gC.noalias() += ey_ * x_.col(k).transpose();
      gby += ey_;
      lambda_.noalias() += m.C.transpose() * ey_;
    }
  }
  return loss;
}

void GruSequenceEvaluator::Backward(const GruModel& m, const Eigen::MatrixXd& u, int k, Eigen::VectorXd* gradient) {
  // Transition k: x(k) → x(k+1); on entry lambda_ = ∂L/∂x(k+1), on exit the part of ∂L/∂x(k) that
  // flows through this transition. delta_ = ∂L/∂[a_z; a_f; a_r].
  const int n = m.nx(), nu = m.nu();
  const auto g = gates_.col(k);
  const auto x = x_.col(k);
  for (int j = 0; j < n; ++j) {
    const double z = g[j], r = g[2 * n + j];
    delta_[j] = lambda_[j] * (x[j] - r) * z * (1.0 - z);
    delta_[2 * n + j] = lambda_[j] * (1.0 - z) * (1.0 - r * r);
  }
  lambda_h_.noalias() = m.Ug(kGruGateR).transpose() * delta_.tail(n);  // ∂L/∂h
  for (int j = 0; j < n; ++j) {
    const double f = g[n + j];
    delta_[n + j] = lambda_h_[j] * x[j] * f * (1.0 - f);
    h_[j] = f * x[j];
  }
  double* const theta = gradient->data();
  Eigen::Map<Eigen::MatrixXd> gW(theta + m.offset_W(), 3 * n, nu);
  Eigen::Map<Eigen::MatrixXd> gU(theta + m.offset_U(), 3 * n, n);
  Eigen::Map<Eigen::VectorXd> gb(theta + m.offset_b(), 3 * n);
  for (int c = 0; c < nu; ++c) gW.col(c) += delta_ * u(k, c);
  gU.topRows(2 * n).noalias() += delta_.head(2 * n) * x.transpose();
  gU.bottomRows(n).noalias() += delta_.tail(n) * h_.transpose();
  gb += delta_;
  // ∂L/∂x(k) = λ ∘ z + (∂L/∂h) ∘ f + U_zᵀ δ_z + U_fᵀ δ_f.
  for (int j = 0; j < n; ++j) lambda_[j] = lambda_[j] * g[j] + lambda_h_[j] * g[n + j];
  lambda_.noalias() += m.U.topRows(2 * n).transpose() * delta_.head(2 * n);
}

void GruSequenceEvaluator::Residuals(const GruModel& m, const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target,
                                     int washout, const Eigen::VectorXd& x0, double* residuals,
                                     double* jacobian_row_major) {
  Prepare(m, u, y_target, washout, x0, "GruSequenceEvaluator::Residuals");
  const int T = static_cast<int>(u.rows());
  const int n = m.nx(), ny = m.ny();
  const int P = m.num_params(), pd = m.offset_C();
  if (jacobian_row_major) {
    if (s_.rows() != n || s_.cols() != pd) {
      s_.resize(n, pd);
      sa_.resize(3 * n, pd);
      sh_.resize(n, pd);
    }
    s_.setZero();
  }
  x_.col(0) = x0;
  int row = 0;
  for (int k = 0; k < T; ++k) {
    const auto x = x_.col(k);
    if (k >= washout) {
      for (int r = 0; r < ny; ++r, ++row) {
        residuals[row] = m.C.row(r).dot(x) + m.b_y[r] - y_target(k, r);
        if (!jacobian_row_major) continue;
        Eigen::Map<Eigen::RowVectorXd> J(jacobian_row_major + static_cast<std::ptrdiff_t>(row) * P, P);
        J.head(pd).noalias() = m.C.row(r) * s_;
        J.tail(P - pd).setZero();
        for (int j = 0; j < n; ++j) J[m.offset_C() + j * ny + r] = x[j];
        J[m.offset_by() + r] = 1.0;
      }
    }
    if (k + 1 == T) break;
    Forward(m, u, k, x, gates_.col(k), x_.col(k + 1));
    if (jacobian_row_major) PropagateSensitivities(m, u, k);
  }
}

void GruSequenceEvaluator::PropagateSensitivities(const GruModel& m, const Eigen::MatrixXd& u, int k) {
  // s_ = ∂x(k)/∂θ_d on entry, ∂x(k+1)/∂θ_d on exit (θ_d = [vec(W); vec(U); b]); Forward(k) has filled
  // gates_.col(k) and h_ = f ∘ x(k). The direct terms: ∂a_g(r)/∂W(r, c) = u_c, ∂a_g(r)/∂U(r, c) = x_c
  // (h_c for the candidate), ∂a_g(r)/∂b(r) = 1, at θ index offset + c·3n + r (column-major vec).
  const int n = m.nx(), nu = m.nu(), n3 = 3 * n;
  const int oW = m.offset_W(), oU = m.offset_U(), ob = m.offset_b();
  const auto g = gates_.col(k);
  const auto x = x_.col(k);
  sa_.topRows(2 * n).noalias() = m.U.topRows(2 * n) * s_;
  for (int c = 0; c < nu; ++c)
    for (int r = 0; r < 2 * n; ++r) sa_(r, oW + c * n3 + r) += u(k, c);
  for (int c = 0; c < n; ++c)
    for (int r = 0; r < 2 * n; ++r) sa_(r, oU + c * n3 + r) += x[c];
  for (int r = 0; r < 2 * n; ++r) sa_(r, ob + r) += 1.0;
  // ∂h/∂θ = γ ∘ ∂a_f/∂θ + f ∘ ∂x/∂θ (delta_ is scratch here: f, then γ).
  auto f = delta_.head(n);
  auto gamma = delta_.segment(n, n);
  for (int j = 0; j < n; ++j) {
    f[j] = g[n + j];
    gamma[j] = x[j] * f[j] * (1.0 - f[j]);
  }
  sh_.noalias() = gamma.asDiagonal() * sa_.middleRows(n, n);
  sh_.noalias() += f.asDiagonal() * s_;
  sa_.bottomRows(n).noalias() = m.Ug(kGruGateR) * sh_;
  for (int c = 0; c < nu; ++c)
    for (int r = 2 * n; r < n3; ++r) sa_(r, oW + c * n3 + r) += u(k, c);
  for (int c = 0; c < n; ++c)
    for (int r = 2 * n; r < n3; ++r) sa_(r, oU + c * n3 + r) += h_[c];
  for (int r = 2 * n; r < n3; ++r) sa_(r, ob + r) += 1.0;
  // ∂x⁺/∂θ = z ∘ ∂x/∂θ + α ∘ ∂a_z/∂θ + β ∘ ∂a_r/∂θ (delta_ now holds z, α, β).
  auto z = delta_.head(n);
  auto alpha = delta_.segment(n, n);
  auto beta = delta_.tail(n);
  for (int j = 0; j < n; ++j) {
    const double zj = g[j], r = g[2 * n + j];
    z[j] = zj;
    alpha[j] = (x[j] - r) * zj * (1.0 - zj);
    beta[j] = (1.0 - zj) * (1.0 - r * r);
  }
  s_ = z.asDiagonal() * s_ + alpha.asDiagonal() * sa_.topRows(n) + beta.asDiagonal() * sa_.bottomRows(n);
}

}  // namespace issmpc

#include "issmpc/lstm.h"

#include <cmath>
#include <stdexcept>

#include "issmpc/rng.h"
#include "issmpc/lstm_sequence.h"
#include "issmpc/work_buffer.h"

namespace issmpc {
namespace {
inline double Sigmoid(double v) { return 1.0 / (1.0 + std::exp(-v)); }
}  // namespace

LstmModel::LstmModel(int nx, int nu, int ny) : nx_(nx), nu_(nu), ny_(ny) {
  if (nx < 1 || nu < 1 || ny < 1) {
    throw std::invalid_argument("an LSTM needs n_x, n_u, n_y >= 1, got n_x = " + std::to_string(nx) +
                                ", n_u = " + std::to_string(nu) + ", n_y = " + std::to_string(ny));
  }
  W.setZero(4 * nx, nu);
  U.setZero(4 * nx, nx);
  b.setZero(4 * nx);
  C.setZero(ny, nx);
  b_y.setZero(ny);
}

int LstmModel::num_params() const { return offset_by() + ny_; }

void LstmModel::GetParams(double* theta) const {
  Eigen::Map<Eigen::MatrixXd>(theta + offset_W(), 4 * nx_, nu_) = W;
  Eigen::Map<Eigen::MatrixXd>(theta + offset_U(), 4 * nx_, nx_) = U;
  Eigen::Map<Eigen::VectorXd>(theta + offset_b(), 4 * nx_) = b;
  Eigen::Map<Eigen::MatrixXd>(theta + offset_C(), ny_, nx_) = C;
  Eigen::Map<Eigen::VectorXd>(theta + offset_by(), ny_) = b_y;
}

void LstmModel::SetParams(const double* theta) {
  W = Eigen::Map<const Eigen::MatrixXd>(theta + offset_W(), 4 * nx_, nu_);
  U = Eigen::Map<const Eigen::MatrixXd>(theta + offset_U(), 4 * nx_, nx_);
  b = Eigen::Map<const Eigen::VectorXd>(theta + offset_b(), 4 * nx_);
  C = Eigen::Map<const Eigen::MatrixXd>(theta + offset_C(), ny_, nx_);
  b_y = Eigen::Map<const Eigen::VectorXd>(theta + offset_by(), ny_);
}

Eigen::VectorXd LstmModel::params() const {
  Eigen::VectorXd t(num_params());
  GetParams(t.data());
  return t;
}

bool LstmModel::AllFinite() const {
  return W.allFinite() && U.allFinite() && b.allFinite() && C.allFinite() && b_y.allFinite();
}

void LstmModel::Step(const Eigen::Ref<const Eigen::VectorXd>& x, const Eigen::Ref<const Eigen::VectorXd>& xi,
                     const Eigen::Ref<const Eigen::VectorXd>& u, Eigen::Ref<Eigen::VectorXd> x_next,
                     Eigen::Ref<Eigen::VectorXd> xi_next) const {
  // Pre-activations first (into a stack buffer), so that x_next/xi_next may alias x/xi.
  const int n = nx_;
  // Pass 1: pre-activations into a small stack buffer (n_x is small; fall back to heap only if large).
  constexpr int kStack = 64;
  double stack_buf[4 * kStack];
  Eigen::VectorXd heap_buf;
  double* z = stack_buf;
  if (n > kStack) {
    heap_buf.resize(4 * n);
    z = heap_buf.data();
  }
  Eigen::Map<Eigen::VectorXd> zv(z, 4 * n);
  zv.noalias() = U * xi;
  zv += b;
  zv.noalias() += W * u;
  for (int j = 0; j < n; ++j) {
    const double f = Sigmoid(z[j]), i = Sigmoid(z[n + j]), o = Sigmoid(z[2 * n + j]), g = std::tanh(z[3 * n + j]);
    const double xn = f * x[j] + i * g;  // eq. (model:lstm_x)
    x_next[j] = xn;
    xi_next[j] = o * std::tanh(xn);  // eq. (model:lstm_xi)
  }
}

void LstmModel::StepState(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::Ref<const Eigen::VectorXd>& u,
                          Eigen::Ref<Eigen::VectorXd> chi_next) const {
  Step(chi.head(nx_), chi.tail(nx_), u, chi_next.head(nx_), chi_next.tail(nx_));
}

void LstmModel::StepJacobians(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::Ref<const Eigen::VectorXd>& u,
                              Eigen::Ref<Eigen::VectorXd> chi_next, Eigen::Ref<Eigen::MatrixXd> d_chi,
                              Eigen::Ref<Eigen::MatrixXd> d_u) const {
  const int n = nx_;
  const auto x = chi.head(n);
  const auto xi = chi.tail(n);
  // Work vectors on the stack (observers and the MPC call this every sample: no heap allocation);
  // chi_next is written last, so it may alias chi.
  constexpr int kStack = 64;
  double stack_buf[6 * kStack];
  Eigen::VectorXd heap_buf;
  double* buf = stack_buf;
  if (n > kStack) {
    heap_buf.resize(6 * n);
    buf = heap_buf.data();
  }
  Eigen::Map<Eigen::VectorXd> z(buf, 4 * n), xn(buf + 4 * n, n), xin(buf + 5 * n, n);
  z.noalias() = U * xi;
  z += b;
  z.noalias() += W * u;
  d_chi.setZero();
  d_u.setZero();
  for (int j = 0; j < n; ++j) {
    const double f = Sigmoid(z[j]), i = Sigmoid(z[n + j]), o = Sigmoid(z[2 * n + j]), g = std::tanh(z[3 * n + j]);
    const double x_next = f * x[j] + i * g;
    const double t = std::tanh(x_next);
    xn[j] = x_next;
    xin[j] = o * t;
    // ∂x⁺_j/∂z for the f, i, c gates; ∂ξ⁺_j/∂z_o and ∂ξ⁺_j/∂x⁺_j.
    const double dxf = x[j] * f * (1 - f), dxi = g * i * (1 - i), dxc = i * (1 - g * g);
    const double dxio = t * o * (1 - o), dxix = o * (1 - t * t);
    d_chi(j, j) = f;
    for (int c = 0; c < n; ++c) {
      const double v = dxf * U(j, c) + dxi * U(n + j, c) + dxc * U(3 * n + j, c);
      d_chi(j, n + c) = v;
      d_chi(n + j, n + c) = dxio * U(2 * n + j, c) + dxix * v;
    }
    d_chi(n + j, j) = dxix * f;
    for (int c = 0; c < nu_; ++c) {
      const double v = dxf * W(j, c) + dxi * W(n + j, c) + dxc * W(3 * n + j, c);
      d_u(j, c) = v;
      d_u(n + j, c) = dxio * W(2 * n + j, c) + dxix * v;
    }
  }
  chi_next.head(n) = xn;
  chi_next.tail(n) = xin;
}

void LstmModel::Output(const Eigen::Ref<const Eigen::VectorXd>& xi, Eigen::Ref<Eigen::VectorXd> y) const {
  y.noalias() = C * xi;
  y += b_y;
}

Eigen::MatrixXd LstmModel::Simulate(const Eigen::MatrixXd& u, const Eigen::VectorXd& x0,
                                    const Eigen::VectorXd& xi0) const {
  const int T = static_cast<int>(u.rows());
  Eigen::MatrixXd y(T, ny_);
  Eigen::VectorXd x = x0, xi = xi0, yk(ny_), uk(nu_);
  for (int k = 0; k < T; ++k) {
    Output(xi, yk);
    y.row(k) = yk.transpose();
    uk = u.row(k).transpose();
    Step(x, xi, uk, x, xi);
  }
  return y;
}

LstmModel LstmModel::Random(int nx, int nu, int ny, std::uint64_t seed, double scale) {
  LstmModel m(nx, nu, ny);
  Rng rng(seed, 0x15A1);
  const double s = scale > 0 ? scale : 1.0 / std::sqrt(static_cast<double>(nx));
  auto fill = [&](auto& M) {
    for (Eigen::Index c = 0; c < M.cols(); ++c)
      for (Eigen::Index r = 0; r < M.rows(); ++r) M(r, c) = rng.Uniform(-s, s);
  };
  fill(m.W);
  fill(m.U);
  fill(m.b);
  fill(m.C);
  m.b_y.setZero();
  return m;
}

// ---- sequence evaluator ----------------------------------------------------------------------------

void LstmSequenceEvaluator::Resize(const LstmModel& m, int T) {
  if (T <= cap_T_ && m.nx() == cap_nx_ && m.nu() == cap_nu_ && m.ny() == cap_ny_) return;
  const int n = m.nx();
  x_.resize(n, T + 1);
  xi_.resize(n, T + 1);
  gates_.resize(4 * n, T);
  tanh_x_.resize(n, T);
  const int pd = m.offset_C();
  sx_.resize(n, pd);
  sxi_.resize(n, pd);
  sz_.resize(4 * n, pd);
  ax_.resize(n);
  axi_.resize(n);
  az_.resize(4 * n);
  ey_.resize(m.ny());
  cap_T_ = T;
  cap_nx_ = n;
  cap_nu_ = m.nu();
  cap_ny_ = m.ny();
}

double LstmSequenceEvaluator::Mse(const LstmModel& m, const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target,
                                  int washout, const Eigen::VectorXd& x0, const Eigen::VectorXd& xi0,
                                  Eigen::VectorXd* gradient) {
  const int T = static_cast<int>(u.rows());
  const int ny = m.ny();
  Resize(m, T);
  if (washout < 0 || washout >= T) {
    throw std::invalid_argument("washout (" + std::to_string(washout) +
                                ") must be >= 0 and shorter than the experiment (" + std::to_string(T) + " samples)");
  }
  const double c = 1.0 / (static_cast<double>(ny) * (T - washout));
  x_.col(0) = x0;
  xi_.col(0) = xi0;
  double loss = 0.0;
  // Forward pass, keeping gates for the backward pass. Transition k uses u(k); y(k) uses ξ(k).
  for (int k = 0; k < T; ++k) {
    if (k >= washout) {
      ey_.noalias() = m.C * xi_.col(k);
      ey_ += m.b_y - y_target.row(k).transpose();
      loss += ey_.squaredNorm();
    }
    if (k + 1 == T) break;
    ForwardTransition(m, u, k);
  }
  loss *= c;
  if (gradient) Backward(m, u, y_target, washout, c, gradient);
  return loss;
}

void LstmSequenceEvaluator::ForwardTransition(const LstmModel& m, const Eigen::MatrixXd& u, int k) {
  const int n = m.nx();
  auto z = gates_.col(k);
  z.noalias() = m.U * xi_.col(k);
  z += m.b;
  z.noalias() += m.W * u.row(k).transpose();
  for (int j = 0; j < n; ++j) {
    const double f = Sigmoid(z[j]), i = Sigmoid(z[n + j]), o = Sigmoid(z[2 * n + j]), g = std::tanh(z[3 * n + j]);
    z[j] = f;
    z[n + j] = i;
    z[2 * n + j] = o;
    z[3 * n + j] = g;
    const double xn = f * x_(j, k) + i * g;
    const double t = std::tanh(xn);
    x_(j, k + 1) = xn;
    tanh_x_(j, k) = t;
    xi_(j, k + 1) = o * t;
  }
}

void LstmSequenceEvaluator::Backward(const LstmModel& m, const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target,
                                     int washout, double c, Eigen::VectorXd* gradient) {
  const int T = static_cast<int>(u.rows());
  const int n = m.nx(), ny = m.ny(), nu = m.nu();
  // Backward pass (BPTT). ax_/axi_ are ∂L/∂x(k), ∂L/∂ξ(k).
  Eigen::VectorXd& g = *gradient;
  Eigen::Map<Eigen::MatrixXd> gW(g.data() + m.offset_W(), 4 * n, nu);
  Eigen::Map<Eigen::MatrixXd> gU(g.data() + m.offset_U(), 4 * n, n);
  Eigen::Map<Eigen::VectorXd> gb(g.data() + m.offset_b(), 4 * n);
  Eigen::Map<Eigen::MatrixXd> gC(g.data() + m.offset_C(), ny, n);
  Eigen::Map<Eigen::VectorXd> gby(g.data() + m.offset_by(), ny);
  ax_.setZero();
  axi_.setZero();
  for (int k = T - 1; k >= 0; --k) {
    if (k < T - 1) {
      // Transition k: (x(k), ξ(k), u(k)) → (x(k+1), ξ(k+1)); ax_/axi_ hold the adjoints at k+1.
      const auto gate = gates_.col(k);
      for (int j = 0; j < n; ++j) {
        const double f = gate[j], i = gate[n + j], o = gate[2 * n + j], gg = gate[3 * n + j];
        const double t = tanh_x_(j, k);
        const double dxn = ax_[j] + axi_[j] * o * (1 - t * t);  // total adjoint of x(k+1)
        az_[j] = dxn * x_(j, k) * f * (1 - f);
        az_[n + j] = dxn * gg * i * (1 - i);
        az_[2 * n + j] = axi_[j] * t * o * (1 - o);
        az_[3 * n + j] = dxn * i * (1 - gg * gg);
        ax_[j] = dxn * f;
      }
      gW.noalias() += az_ * u.row(k);
      gU.noalias() += az_ * xi_.col(k).transpose();
      gb += az_;
      axi_.noalias() = m.U.transpose() * az_;
    }
    if (k >= washout) {
      ey_.noalias() = m.C * xi_.col(k);
      ey_ += m.b_y - y_target.row(k).transpose();
      ey_ *= 2.0 * c;
      gC.noalias() += ey_ * xi_.col(k).transpose();
      gby += ey_;
      axi_.noalias() += m.C.transpose() * ey_;
    }
  }
}

void LstmSequenceEvaluator::Residuals(const LstmModel& m, const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target,
                                      int washout, const Eigen::VectorXd& x0, const Eigen::VectorXd& xi0,
                                      double* residuals, double* jacobian) {
  const int T = static_cast<int>(u.rows());
  const int n = m.nx(), ny = m.ny(), nu = m.nu();
  const int P = m.num_params(), pd = m.offset_C();
  Resize(m, T);
  if (washout < 0 || washout >= T) {
    throw std::invalid_argument("washout (" + std::to_string(washout) +
                                ") must be >= 0 and shorter than the experiment (" + std::to_string(T) + " samples)");
  }
  Eigen::VectorXd x = x0, xi = xi0;
  if (jacobian) {
    sx_.setZero();
    sxi_.setZero();
  }
  int row = 0;
  for (int k = 0; k < T; ++k) {
    if (k >= washout) {
      for (int r = 0; r < ny; ++r) {
        const double e = m.C.row(r).dot(xi) + m.b_y[r] - y_target(k, r);
        residuals[row] = e;
        if (jacobian) {
          Eigen::Map<Eigen::RowVectorXd> J(jacobian + static_cast<std::ptrdiff_t>(row) * P, P);
          J.head(pd).noalias() = m.C.row(r) * sxi_;
          J.segment(pd, P - pd).setZero();
          for (int j = 0; j < n; ++j) J[m.offset_C() + j * ny + r] = xi[j];
          J[m.offset_by() + r] = 1.0;
        }
        ++row;
      }
    }
    if (k + 1 == T) break;
    // Pre-activations z and, for the Jacobian, dz/dθ = U·Sξ + direct terms.
    Eigen::VectorXd& z = az_;
    z.noalias() = m.U * xi;
    z += m.b;
    z.noalias() += m.W * u.row(k).transpose();
    if (jacobian) {
      sz_.noalias() = m.U * sxi_;
      for (int c = 0; c < nu; ++c) {
        const double uc = u(k, c);
        for (int r = 0; r < 4 * n; ++r) sz_(r, m.offset_W() + c * 4 * n + r) += uc;
      }
      for (int c = 0; c < n; ++c) {
        const double xc = xi[c];
        for (int r = 0; r < 4 * n; ++r) sz_(r, m.offset_U() + c * 4 * n + r) += xc;
      }
      for (int r = 0; r < 4 * n; ++r) sz_(r, m.offset_b() + r) += 1.0;
    }
    for (int j = 0; j < n; ++j) {
      const double f = Sigmoid(z[j]), i = Sigmoid(z[n + j]), o = Sigmoid(z[2 * n + j]), g = std::tanh(z[3 * n + j]);
      const double xn = f * x[j] + i * g;
      const double t = std::tanh(xn);
      if (jacobian) {
        // Sx⁺ = f∘Sx + (x f(1−f))∘dz_f + (g i(1−i))∘dz_i + (i (1−g²))∘dz_c
        // Sξ⁺ = (t o(1−o))∘dz_o + (o (1−t²))∘Sx⁺
        const double a = x[j] * f * (1 - f), bb = g * i * (1 - i), cc = i * (1 - g * g);
        const double d = t * o * (1 - o), e = o * (1 - t * t);
        sx_.row(j) = f * sx_.row(j) + a * sz_.row(j) + bb * sz_.row(n + j) + cc * sz_.row(3 * n + j);
        sxi_.row(j) = d * sz_.row(2 * n + j) + e * sx_.row(j);
      }
      x[j] = xn;
      xi[j] = o * t;
    }
  }
}

// ---- Stacking: one step's vector–Jacobian products (lstm.h, model.h) -------------------------------

// NOLINTBEGIN(performance-unnecessary-value-param): Eigen::Ref views, written through
void LstmModel::StepVjp(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::Ref<const Eigen::VectorXd>& u,
                        const Eigen::Ref<const Eigen::VectorXd>& lambda, Eigen::Ref<Eigen::VectorXd> grad_theta,
                        Eigen::Ref<Eigen::VectorXd> lambda_chi, Eigen::Ref<Eigen::VectorXd> lambda_u) const {
  // The transition adjoint of the BPTT in LstmSequenceEvaluator::Mse for one step: with
  // λ_x⁺, λ_ξ⁺ the halves of λ, the adjoint of x⁺ is δ = λ_x⁺ + λ_ξ⁺ ∘ o(1 − tanh²x⁺); the gates'
  // pre-activation adjoints a_z give (∂χ⁺/∂θ)ᵀλ = [a_z uᵀ; a_z ξᵀ; a_z], λ_x = δ ∘ f, λ_ξ = Uᵀ a_z,
  // λ_u = Wᵀ a_z.
  const int n = nx_;
  const auto x = chi.head(n);
  const auto xi = chi.tail(n);
  WorkBuffer<4 * 64> buf(4 * n);  // on the stack up to n_x = 64, as Step's
  Eigen::Map<Eigen::VectorXd> az(buf.data(), 4 * n);
  az.noalias() = U * xi;  // the pre-activations z first, replaced unit by unit by their adjoints
  az += b;
  az.noalias() += W * u;
  for (int j = 0; j < n; ++j) {
    const double f = Sigmoid(az[j]), i = Sigmoid(az[n + j]), o = Sigmoid(az[2 * n + j]), g = std::tanh(az[3 * n + j]);
    const double t = std::tanh(f * x[j] + i * g);
    const double lxi = lambda[n + j];
    const double dxn = lambda[j] + lxi * o * (1 - t * t);
    az[j] = dxn * x[j] * f * (1 - f);
    az[n + j] = dxn * g * i * (1 - i);
    az[2 * n + j] = lxi * t * o * (1 - o);
    az[3 * n + j] = dxn * i * (1 - g * g);
    lambda_chi[j] = dxn * f;
  }
  Eigen::Map<Eigen::MatrixXd>(grad_theta.data() + offset_W(), 4 * n, nu_).noalias() += az * u.transpose();
  Eigen::Map<Eigen::MatrixXd>(grad_theta.data() + offset_U(), 4 * n, n).noalias() += az * xi.transpose();
  Eigen::Map<Eigen::VectorXd>(grad_theta.data() + offset_b(), 4 * n) += az;
  lambda_chi.tail(n).noalias() = U.transpose() * az;
  lambda_u.noalias() = W.transpose() * az;
}
// NOLINTEND(performance-unnecessary-value-param)

}  // namespace issmpc

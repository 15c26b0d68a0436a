// The state-space GRU of gru.h (Bonassi, Farina, Scattolini 2021; docs/models.md):
//   z = σ(W_z u + U_z x + b_z),  f = σ(W_f u + U_f x + b_f),  r = tanh(W_r u + U_r (f ∘ x) + b_r),
//   x⁺ = z ∘ x + (1 − z) ∘ r,  y = C x + b_y.
// Step and StepJacobians keep their work vectors on the stack (up to kStackNx states, twice the LSTM's
// 64; beyond that one heap vector per call), so observers and the MPC can call them every sample.
#include "issmpc/gru.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include "issmpc/gru_sequence.h"
#include "issmpc/rng.h"
#include "issmpc/work_buffer.h"

namespace issmpc {
namespace {

inline double Sigmoid(double v) { return 1.0 / (1.0 + std::exp(-v)); }

/// Largest n_x whose work vectors Step and StepJacobians keep on the stack.
constexpr int kStackNx = 128;

std::string Dims(Eigen::Index rows, Eigen::Index cols) { return std::to_string(rows) + " x " + std::to_string(cols); }

void RequireSize(const char* what, const char* name, Eigen::Index got, int want) {
  if (got != want) {
    throw std::invalid_argument(std::string("GruModel::") + what + ": " + name + " has " + std::to_string(got) +
                                " entries, the model needs " + std::to_string(want));
  }
}

void RequireShape(const char* what, const char* name, Eigen::Index rows, Eigen::Index cols, int want_rows,
                  int want_cols) {
  if (rows != want_rows || cols != want_cols) {
    throw std::invalid_argument(std::string("GruModel::") + what + ": " + name + " is " + Dims(rows, cols) +
                                ", the model needs " + Dims(want_rows, want_cols));
  }
}

}  // namespace

void RequireGruWeightShapes(const GruModel& m, const char* where) {
  const int n = m.nx(), nu = m.nu(), ny = m.ny();
  auto require = [&](const char* name, Eigen::Index rows, Eigen::Index cols, int want_rows, int want_cols) {
    if (rows == want_rows && cols == want_cols) return;
    throw std::invalid_argument(std::string(where) + ": the GRU's " + name + " is " + Dims(rows, cols) +
                                ", its n_x = " + std::to_string(n) + ", n_u = " + std::to_string(nu) +
                                ", n_y = " + std::to_string(ny) + " need " + Dims(want_rows, want_cols));
  };
  require("W", m.W.rows(), m.W.cols(), 3 * n, nu);
  require("U", m.U.rows(), m.U.cols(), 3 * n, n);
  require("b", m.b.rows(), m.b.cols(), 3 * n, 1);
  require("C", m.C.rows(), m.C.cols(), ny, n);
  require("b_y", m.b_y.rows(), m.b_y.cols(), ny, 1);
}

GruModel::GruModel(int nx, int nu, int ny) : nx_(nx), nu_(nu), ny_(ny) {
  if (nx < 1 || nu < 1 || ny < 1) {
    throw std::invalid_argument("a GRU needs n_x, n_u, n_y >= 1, got n_x = " + std::to_string(nx) +
                                ", n_u = " + std::to_string(nu) + ", n_y = " + std::to_string(ny));
  }
  W.setZero(3 * nx, nu);
  U.setZero(3 * nx, nx);
  b.setZero(3 * nx);
  C.setZero(ny, nx);
  b_y.setZero(ny);
}

int GruModel::num_params() const { return offset_by() + ny_; }

void GruModel::GetParams(double* theta) const {
  Eigen::Map<Eigen::MatrixXd>(theta + offset_W(), 3 * nx_, nu_) = W;
  Eigen::Map<Eigen::MatrixXd>(theta + offset_U(), 3 * nx_, nx_) = U;
  Eigen::Map<Eigen::VectorXd>(theta + offset_b(), 3 * nx_) = b;
  Eigen::Map<Eigen::MatrixXd>(theta + offset_C(), ny_, nx_) = C;
  Eigen::Map<Eigen::VectorXd>(theta + offset_by(), ny_) = b_y;
}

void GruModel::SetParams(const double* theta) {
  W = Eigen::Map<const Eigen::MatrixXd>(theta + offset_W(), 3 * nx_, nu_);
  U = Eigen::Map<const Eigen::MatrixXd>(theta + offset_U(), 3 * nx_, nx_);
  b = Eigen::Map<const Eigen::VectorXd>(theta + offset_b(), 3 * nx_);
  C = Eigen::Map<const Eigen::MatrixXd>(theta + offset_C(), ny_, nx_);
  b_y = Eigen::Map<const Eigen::VectorXd>(theta + offset_by(), ny_);
}

Eigen::VectorXd GruModel::params() const {
  Eigen::VectorXd t(num_params());
  GetParams(t.data());
  return t;
}

bool GruModel::AllFinite() const {
  return W.allFinite() && U.allFinite() && b.allFinite() && C.allFinite() && b_y.allFinite();
}

void GruModel::Step(const Eigen::Ref<const Eigen::VectorXd>& x, const Eigen::Ref<const Eigen::VectorXd>& u,
                    Eigen::Ref<Eigen::VectorXd> x_next) const {
  RequireGruWeightShapes(*this, "GruModel::Step");
  RequireSize("Step", "x", x.size(), nx_);
  RequireSize("Step", "u", u.size(), nu_);
  RequireSize("Step", "x_next", x_next.size(), nx_);
  const int n = nx_;
  // a = [a_z; h; a_r]: the update gate's pre-activation, h = f ∘ x, the candidate's pre-activation.
  // Every read of x happens before x_next is written, so x_next may alias x.
  WorkBuffer<3 * kStackNx> buf(3 * n);
  Eigen::Map<Eigen::VectorXd> zf(buf.data(), 2 * n), h(buf.data() + n, n), ar(buf.data() + 2 * n, n);
  zf.noalias() = U.topRows(2 * n) * x;
  zf += b.head(2 * n);
  for (int c = 0; c < nu_; ++c) zf += W.col(c).head(2 * n) * u[c];
  for (int j = 0; j < n; ++j) h[j] = Sigmoid(h[j]) * x[j];  // f ∘ x
  ar.noalias() = Ug(kGruGateR) * h;
  ar += bg(kGruGateR);
  for (int c = 0; c < nu_; ++c) ar += W.col(c).tail(n) * u[c];
  for (int j = 0; j < n; ++j) {
    const double z = Sigmoid(zf[j]), r = std::tanh(ar[j]);
    x_next[j] = z * x[j] + (1.0 - z) * r;  // a convex combination of x_j and r_j ∈ (−1, 1)
  }
}

void GruModel::StepJacobians(const Eigen::Ref<const Eigen::VectorXd>& x, const Eigen::Ref<const Eigen::VectorXd>& u,
                             Eigen::Ref<Eigen::VectorXd> x_next, Eigen::Ref<Eigen::MatrixXd> d_x,
                             Eigen::Ref<Eigen::MatrixXd> d_u) const {
  RequireGruWeightShapes(*this, "GruModel::StepJacobians");
  RequireSize("StepJacobians", "x", x.size(), nx_);
  RequireSize("StepJacobians", "u", u.size(), nu_);
  RequireSize("StepJacobians", "x_next", x_next.size(), nx_);
  RequireShape("StepJacobians", "d_x", d_x.rows(), d_x.cols(), nx_, nx_);
  RequireShape("StepJacobians", "d_u", d_u.rows(), d_u.cols(), nx_, nu_);
  const int n = nx_;
  // With α = (x − r) ∘ z(1−z) = ∂x⁺/∂a_z, β = (1−z)(1−r²) = ∂x⁺/∂a_r, γ = x ∘ f(1−f) = ∂h/∂a_f:
  //   ∂x⁺/∂x = diag(z) + diag(α) U_z + diag(β) U_r (diag(f) + diag(γ) U_f)
  //   ∂x⁺/∂u = diag(α) W_z + diag(β) (W_r + U_r diag(γ) W_f)
  // Work slots (n each): z, f, α, β, γ, x⁺, and one column of diag(γ) U_f or diag(γ) W_f.
  WorkBuffer<7 * kStackNx> buf(7 * n);
  double* w = buf.data();
  Eigen::Map<Eigen::VectorXd> zf(w, 2 * n), z(w, n), f(w + n, n), alpha(w + 2 * n, n), beta(w + 3 * n, n),
      gamma(w + 4 * n, n), xn(w + 5 * n, n), col(w + 6 * n, n);
  zf.noalias() = U.topRows(2 * n) * x;
  zf += b.head(2 * n);
  for (int c = 0; c < nu_; ++c) zf += W.col(c).head(2 * n) * u[c];
  for (int j = 0; j < n; ++j) {
    f[j] = Sigmoid(f[j]);
    gamma[j] = f[j] * x[j];  // h = f ∘ x for now
  }
  alpha.noalias() = Ug(kGruGateR) * gamma;  // a_r for now
  alpha += bg(kGruGateR);
  for (int c = 0; c < nu_; ++c) alpha += W.col(c).tail(n) * u[c];
  for (int j = 0; j < n; ++j) {
    const double zj = Sigmoid(z[j]), r = std::tanh(alpha[j]);
    xn[j] = zj * x[j] + (1.0 - zj) * r;
    z[j] = zj;
    alpha[j] = (x[j] - r) * zj * (1.0 - zj);
    beta[j] = (1.0 - zj) * (1.0 - r * r);
    gamma[j] = x[j] * f[j] * (1.0 - f[j]);
  }
  x_next = xn;  // x is not read after this: x_next may alias x
  const auto Ur = Ug(kGruGateR);
  const auto Uz = Ug(kGruGateZ);
  const auto Uf = Ug(kGruGateF);
  for (int c = 0; c < n; ++c) {
    col = gamma.cwiseProduct(Uf.col(c));
    auto out = d_x.col(c);
    out.noalias() = Ur * col;
    const double fc = f[c];
    for (int j = 0; j < n; ++j) out[j] = beta[j] * (out[j] + Ur(j, c) * fc) + alpha[j] * Uz(j, c);
    out[c] += z[c];
  }
  for (int c = 0; c < nu_; ++c) {
    col = gamma.cwiseProduct(W.col(c).segment(n, n));
    auto out = d_u.col(c);
    out.noalias() = Ur * col;
    for (int j = 0; j < n; ++j) out[j] = beta[j] * (out[j] + W(2 * n + j, c)) + alpha[j] * W(j, c);
  }
}

void GruModel::Output(const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Ref<Eigen::VectorXd> y) const {
  RequireGruWeightShapes(*this, "GruModel::Output");
  RequireSize("Output", "x", x.size(), nx_);
  RequireSize("Output", "y", y.size(), ny_);
  y.noalias() = C * x;
  y += b_y;
}

Eigen::MatrixXd GruModel::Simulate(const Eigen::MatrixXd& u, const Eigen::VectorXd& x0) const {
  RequireShape("Simulate", "u", u.rows(), u.cols(), static_cast<int>(u.rows()), nu_);
  RequireSize("Simulate", "x0", x0.size(), nx_);
  const int T = static_cast<int>(u.rows());
  Eigen::MatrixXd y(T, ny_);
  Eigen::VectorXd x = x0, yk(ny_), uk(nu_);
  for (int k = 0; k < T; ++k) {
    Output(x, yk);  // y(k) from x(k), before u(k) is applied
    y.row(k) = yk.transpose();
    uk = u.row(k).transpose();
    Step(x, uk, x);
  }
  return y;
}

GruModel GruModel::Random(int nx, int nu, int ny, std::uint64_t seed, double scale) {
  GruModel m(nx, nu, ny);
  Rng rng(seed, 0x6B01);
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

// ---- Stacking: one step's vector–Jacobian products (gru.h, model.h) --------------------------------

// NOLINTBEGIN(performance-unnecessary-value-param): Eigen::Ref views, written through
void GruModel::StepVjp(const Eigen::Ref<const Eigen::VectorXd>& x, const Eigen::Ref<const Eigen::VectorXd>& u,
                       const Eigen::Ref<const Eigen::VectorXd>& lambda, Eigen::Ref<Eigen::VectorXd> grad_theta,
                       Eigen::Ref<Eigen::VectorXd> lambda_chi, Eigen::Ref<Eigen::VectorXd> lambda_u) const {
  RequireGruWeightShapes(*this, "GruModel::StepVjp");
  const int n = nx_;
  // The forward pass of Step (z, f, h = f ∘ x, r), then, with α = (x − r) ∘ z(1−z), β = (1−z)(1−r²),
  // γ = x ∘ f(1−f) as in StepJacobians: the pre-activation adjoints δ_z = λ ∘ α, δ_r = λ ∘ β,
  // λ_h = U_rᵀ δ_r, δ_f = λ_h ∘ γ; (∂x⁺/∂θ)ᵀλ = [δ uᵀ; δ_z xᵀ, δ_f xᵀ, δ_r hᵀ; δ] with δ = [δ_z; δ_f; δ_r],
  // λ_x = λ ∘ z + λ_h ∘ f + [U_z; U_f]ᵀ [δ_z; δ_f], λ_u = Wᵀ δ.
  // Work slots (n each): z, f (then the pre-activations a_z, a_f), h, r (a_r first), δ_z, δ_f, δ_r, λ_h.
  WorkBuffer<8 * kStackNx> buf(8 * n);
  double* w = buf.data();
  Eigen::Map<Eigen::VectorXd> zf(w, 2 * n), h(w + 2 * n, n), r(w + 3 * n, n), delta(w + 4 * n, 3 * n), lh(w + 7 * n, n);
  zf.noalias() = U.topRows(2 * n) * x;
  zf += b.head(2 * n);
  for (int c = 0; c < nu_; ++c) zf += W.col(c).head(2 * n) * u[c];
  for (int j = 0; j < 2 * n; ++j) zf[j] = Sigmoid(zf[j]);
  for (int j = 0; j < n; ++j) h[j] = zf[n + j] * x[j];
  r.noalias() = Ug(kGruGateR) * h;
  r += bg(kGruGateR);
  for (int c = 0; c < nu_; ++c) r += W.col(c).tail(n) * u[c];
  for (int j = 0; j < n; ++j) {
    r[j] = std::tanh(r[j]);
    const double z = zf[j];
    delta[j] = lambda[j] * (x[j] - r[j]) * z * (1.0 - z);
    delta[2 * n + j] = lambda[j] * (1.0 - z) * (1.0 - r[j] * r[j]);
  }
  lh.noalias() = Ug(kGruGateR).transpose() * delta.tail(n);
  for (int j = 0; j < n; ++j) {
    const double f = zf[n + j];
    delta[n + j] = lh[j] * x[j] * f * (1.0 - f);
  }
  Eigen::Map<Eigen::MatrixXd>(grad_theta.data() + offset_W(), 3 * n, nu_).noalias() += delta * u.transpose();
  Eigen::Map<Eigen::MatrixXd> g_u(grad_theta.data() + offset_U(), 3 * n, n);
  g_u.topRows(2 * n).noalias() += delta.head(2 * n) * x.transpose();
  g_u.bottomRows(n).noalias() += delta.tail(n) * h.transpose();
  Eigen::Map<Eigen::VectorXd>(grad_theta.data() + offset_b(), 3 * n) += delta;
  lambda_chi.noalias() = U.topRows(2 * n).transpose() * delta.head(2 * n);
  for (int j = 0; j < n; ++j) lambda_chi[j] += lambda[j] * zf[j] + lh[j] * zf[n + j];
  lambda_u.noalias() = W.transpose() * delta;
}
// NOLINTEND(performance-unnecessary-value-param)

}  // namespace issmpc

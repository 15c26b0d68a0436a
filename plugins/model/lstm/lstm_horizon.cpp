// The LSTM's MPC horizon kernel (lstm_horizon.h): one stage of eq. (model:lstm) forward, its
// Jacobians, its vector–Jacobian product, and their directional derivatives on dual numbers (the
// forward-over-adjoint exact Hessian of the MPC problem, mpc.h). Written on raw column-major arrays
// so that no per-call allocation happens; the activations are the same formulas as lstm.cpp, so the
// kernel predicts what LstmModel::StepState computes.
#include "lstm_horizon.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <type_traits>
#include <vector>

namespace issmpc_lstm_plugin {
namespace {

/// A first-order dual number v + d·ε (ε² = 0): carries one directional derivative.
struct Dual {
  double v = 0, d = 0;
  Dual() = default;
  Dual(double value) : v(value) {}  // NOLINT: implicit, so that constants mix with duals
  Dual(double value, double tangent) : v(value), d(tangent) {}
};
inline Dual operator+(const Dual& a, const Dual& b) { return {a.v + b.v, a.d + b.d}; }
inline Dual operator-(const Dual& a, const Dual& b) { return {a.v - b.v, a.d - b.d}; }
inline Dual operator*(const Dual& a, const Dual& b) { return {a.v * b.v, a.d * b.v + a.v * b.d}; }
inline Dual operator*(double a, const Dual& b) { return {a * b.v, a * b.d}; }
inline Dual& operator+=(Dual& a, const Dual& b) { return a = a + b; }

inline double Sigmoid(double z) { return 1.0 / (1.0 + std::exp(-z)); }

/// σ_g on rows [0, 3n) and σ_c = tanh on rows [3n, 4n) of the stacked pre-activations z (in place),
/// with one vectorised exp (Eigen's SIMD exp; libm's tanh was the most expensive part of a rollout):
/// σ(v) = 1/(1 + e^{−v}), tanh(v) = 2σ(2v) − 1. e^{−v} overflows to +inf for v ≪ 0, which gives
/// σ = 0 and tanh = −1 exactly, so there are no special cases; tanh has an absolute error ~1e-16.
/// The same formulas as lstm.cpp, so that MpcProblem predicts what LstmModel::Step computes.
inline void ActivateGates(double* z, int n) {
  Eigen::Map<Eigen::ArrayXd> a(z, 4 * n);
  a.head(3 * n) = -a.head(3 * n);
  a.tail(n) *= -2.0;
  a = (a.exp() + 1.0).inverse();
  a.tail(n) = 2.0 * a.tail(n) - 1.0;
}
/// out = tanh(v) elementwise (n entries), as in ActivateGates; out may alias v.
inline void TanhArray(const double* v, int n, double* out) {
  Eigen::Map<Eigen::ArrayXd>(out, n) = 2.0 / ((-2.0 * Eigen::Map<const Eigen::ArrayXd>(v, n)).exp() + 1.0) - 1.0;
}

inline Dual Sigmoid(const Dual& z) {
  const double s = Sigmoid(z.v);
  return {s, z.d * s * (1 - s)};
}
inline Dual Tanh(const Dual& z) {
  const double t = std::tanh(z.v);
  return {t, z.d * (1 - t * t)};
}

/// The LSTM weights as raw column-major arrays (W: 4n × n_u, U: 4n × n, b: 4n).
struct Net {
  int n = 0, nu = 0;
  const double *W = nullptr, *U = nullptr, *b = nullptr;
};

/// One step of eq. (model:lstm): (x, ξ, u) → (x⁺, ξ⁺), keeping the activated gates
/// act = [σ(z_f); σ(z_i); σ(z_o); tanh(z_c)] and th = tanh(x⁺) for the backward pass.
/// With `known_act`/`known_th` (the primal pass's gates at the same point, T = Dual only) the
/// activations' values are taken from there and only their tangents are computed: no exp/tanh.
template <class T>
void StageForward(const Net& w, const T* x, const T* xi, const T* u, T* act, T* th, T* x_next, T* xi_next,
                  const double* known_act = nullptr, const double* known_th = nullptr) {
  const int n = w.n, m = 4 * n;
  for (int r = 0; r < m; ++r) act[r] = T(w.b[r]);
  for (int c = 0; c < n; ++c) {
    const T v = xi[c];
    const double* col = w.U + static_cast<std::ptrdiff_t>(c) * m;
    for (int r = 0; r < m; ++r) act[r] += col[r] * v;
  }
  for (int c = 0; c < w.nu; ++c) {
    const T v = u[c];
    const double* col = w.W + static_cast<std::ptrdiff_t>(c) * m;
    for (int r = 0; r < m; ++r) act[r] += col[r] * v;
  }
  if constexpr (std::is_same_v<T, Dual>) {
    if (known_act != nullptr) {
      for (int j = 0; j < n; ++j) {
        const double f = known_act[j], i = known_act[n + j], o = known_act[2 * n + j], g = known_act[3 * n + j];
        act[j] = Dual(f, f * (1 - f) * act[j].d);
        act[n + j] = Dual(i, i * (1 - i) * act[n + j].d);
        act[2 * n + j] = Dual(o, o * (1 - o) * act[2 * n + j].d);
        act[3 * n + j] = Dual(g, (1 - g * g) * act[3 * n + j].d);
        const Dual xn = act[j] * x[j] + act[n + j] * act[3 * n + j];
        const double t = known_th[j];
        th[j] = Dual(t, (1 - t * t) * xn.d);
        x_next[j] = xn;
        xi_next[j] = act[2 * n + j] * th[j];
      }
      return;
    }
  }
  if constexpr (std::is_same_v<T, double>) {
    ActivateGates(act, n);
    for (int j = 0; j < n; ++j) x_next[j] = act[j] * x[j] + act[n + j] * act[3 * n + j];  // eq. (model:lstm_x)
    TanhArray(x_next, n, th);
    for (int j = 0; j < n; ++j) xi_next[j] = act[2 * n + j] * th[j];  // eq. (model:lstm_xi)
  } else {
    for (int j = 0; j < n; ++j) {
      const T f = Sigmoid(act[j]), i = Sigmoid(act[n + j]), o = Sigmoid(act[2 * n + j]), g = Tanh(act[3 * n + j]);
      act[j] = f;
      act[n + j] = i;
      act[2 * n + j] = o;
      act[3 * n + j] = g;
      const T xn = f * x[j] + i * g;  // eq. (model:lstm_x)
      const T t = Tanh(xn);
      th[j] = t;
      x_next[j] = xn;
      xi_next[j] = o * t;  // eq. (model:lstm_xi)
    }
  }
}

/// The vector–Jacobian product of one step: given the adjoints (a_x⁺, a_ξ⁺), returns
/// (a_x, a_ξ) = (∂f/∂χ)ᵀ a and g_u = (∂f/∂u)ᵀ a. `ax` may alias `ax_next` and `axi` may alias
/// `axi_next` (each is read before it is written).
template <class T>
void StageBackward(const Net& w, const T* x, const T* act, const T* th, const T* ax_next, const T* axi_next, T* az,
                   T* ax, T* axi, T* gu) {
  const int n = w.n, m = 4 * n;
  for (int j = 0; j < n; ++j) {
    const T f = act[j], i = act[n + j], o = act[2 * n + j], g = act[3 * n + j], t = th[j];
    const T dxn = ax_next[j] + axi_next[j] * o * (1.0 - t * t);  // total adjoint of x⁺_j
    az[j] = dxn * x[j] * f * (1.0 - f);
    az[n + j] = dxn * g * i * (1.0 - i);
    az[2 * n + j] = axi_next[j] * t * o * (1.0 - o);
    az[3 * n + j] = dxn * i * (1.0 - g * g);
    ax[j] = dxn * f;
  }
  for (int c = 0; c < n; ++c) {
    const double* col = w.U + static_cast<std::ptrdiff_t>(c) * m;
    T s = 0.0;
    for (int r = 0; r < m; ++r) s += col[r] * az[r];
    axi[c] = s;
  }
  for (int c = 0; c < w.nu; ++c) {
    const double* col = w.W + static_cast<std::ptrdiff_t>(c) * m;
    T s = 0.0;
    for (int r = 0; r < m; ++r) s += col[r] * az[r];
    gu[c] = s;
  }
}

/// One step with its Jacobians A = ∂χ⁺/∂χ (2n × 2n) and B = ∂χ⁺/∂u (2n × n_u), column-major,
/// without allocation (LstmModel::StepJacobians allocates small temporaries).
void StageJacobians(const Net& w, const double* x, const double* xi, const double* u, double* act, double* x_next,
                    double* xi_next, double* A, double* B) {
  const int n = w.n, m = 4 * n, d = 2 * n;
  for (int r = 0; r < m; ++r) act[r] = w.b[r];
  for (int c = 0; c < n; ++c) {
    const double* col = w.U + static_cast<std::ptrdiff_t>(c) * m;
    for (int r = 0; r < m; ++r) act[r] += col[r] * xi[c];
  }
  for (int c = 0; c < w.nu; ++c) {
    const double* col = w.W + static_cast<std::ptrdiff_t>(c) * m;
    for (int r = 0; r < m; ++r) act[r] += col[r] * u[c];
  }
  std::fill(A, A + static_cast<std::ptrdiff_t>(d) * d, 0.0);
  ActivateGates(act, n);
  for (int j = 0; j < n; ++j) x_next[j] = act[j] * x[j] + act[n + j] * act[3 * n + j];
  TanhArray(x_next, n, xi_next);  // tanh(x⁺) first, then ξ⁺ = σ(z_o) ∘ tanh(x⁺) in the loop
  for (int j = 0; j < n; ++j) {
    const double f = act[j], i = act[n + j], o = act[2 * n + j], g = act[3 * n + j];
    const double t = xi_next[j];
    xi_next[j] = o * t;
    // ∂x⁺_j/∂z for the f, i, c gates; ∂ξ⁺_j/∂z_o and ∂ξ⁺_j/∂x⁺_j.
    const double dxf = x[j] * f * (1 - f), dxi = g * i * (1 - i), dxc = i * (1 - g * g);
    const double dxio = t * o * (1 - o), dxix = o * (1 - t * t);
    A[j + static_cast<std::ptrdiff_t>(j) * d] = f;
    A[n + j + static_cast<std::ptrdiff_t>(j) * d] = dxix * f;
    for (int c = 0; c < n; ++c) {
      const double v = dxf * w.U[j + c * m] + dxi * w.U[n + j + c * m] + dxc * w.U[3 * n + j + c * m];
      A[j + static_cast<std::ptrdiff_t>(n + c) * d] = v;
      A[n + j + static_cast<std::ptrdiff_t>(n + c) * d] = dxio * w.U[2 * n + j + c * m] + dxix * v;
    }
    for (int c = 0; c < w.nu; ++c) {
      const double v = dxf * w.W[j + c * m] + dxi * w.W[n + j + c * m] + dxc * w.W[3 * n + j + c * m];
      B[j + static_cast<std::ptrdiff_t>(c) * d] = v;
      B[n + j + static_cast<std::ptrdiff_t>(c) * d] = dxio * w.W[2 * n + j + c * m] + dxix * v;
    }
  }
}

class LstmHorizonKernel final : public issmpc::ModelHorizonKernel {
 public:
  LstmHorizonKernel(const issmpc::LstmModel& model, int max_stages)
      : issmpc::ModelHorizonKernel(model.state_dim(), model.nu(), max_stages),
        net_{model.nx(), model.nu(), model.W.data(), model.U.data(), model.b.data()} {
    const std::size_t N = max_stages, n = net_.n, d = 2 * n, nu = net_.nu;
    act_.resize(4 * n * N);
    th_.resize(n * N);
    az_.resize(4 * n);
    x_d_.resize(n * N);
    act_d_.resize(4 * n * N);
    th_d_.resize(n * N);
    chi_d_.resize(d);
    next_d_.resize(d);
    u_d_.resize(nu);
    lam_d_.resize(d);
    az_d_.resize(4 * n);
    gu_d_.resize(nu);
  }

 private:
  double* act(int i) { return act_.data() + static_cast<std::ptrdiff_t>(i) * 4 * net_.n; }
  double* th(int i) { return th_.data() + static_cast<std::ptrdiff_t>(i) * net_.n; }

  void DoForward(int stage, const double* chi, const double* u, double* chi_next) override {
    const int n = net_.n;
    StageForward<double>(net_, chi, chi + n, u, act(stage), th(stage), chi_next, chi_next + n);
  }
  void DoForwardJacobians(int stage, const double* chi, const double* u, double* chi_next, double* A,
                          double* B) override {
    const int n = net_.n;
    // StageJacobians keeps the gates but not tanh(x⁺): the same formula again for a later Backward.
    StageJacobians(net_, chi, chi + n, u, act(stage), chi_next, chi_next + n, A, B);
    TanhArray(chi_next, n, th(stage));
  }
  void DoBackward(int stage, const double* chi, const double* /*u*/, const double* adj_next, double* adj_chi,
                  double* adj_u) override {
    const int n = net_.n;
    StageBackward<double>(net_, chi, act(stage), th(stage), adj_next, adj_next + n, az_.data(), adj_chi, adj_chi + n,
                          adj_u);
  }
  bool DoHasSecondOrder() const override { return true; }
  void DoTangentForward(int stage, const double* chi, const double* chi_dot, const double* u, const double* u_dot,
                        double* chi_next, double* chi_next_dot) override {
    const int n = net_.n, d = 2 * n;
    for (int a = 0; a < d; ++a) chi_d_[a] = Dual(chi[a], chi_dot[a]);
    for (int a = 0; a < net_.nu; ++a) u_d_[a] = Dual(u[a], u_dot[a]);
    Dual* act_d = act_d_.data() + static_cast<std::ptrdiff_t>(stage) * 4 * n;
    Dual* th_d = th_d_.data() + static_cast<std::ptrdiff_t>(stage) * n;
    // The dual pass has the primal values of the stage's Forward: take its gates (no exp/tanh).
    StageForward<Dual>(net_, chi_d_.data(), chi_d_.data() + n, u_d_.data(), act_d, th_d, next_d_.data(),
                       next_d_.data() + n, act(stage), th(stage));
    std::copy(chi_d_.begin(), chi_d_.begin() + n, x_d_.begin() + static_cast<std::ptrdiff_t>(stage) * n);
    for (int a = 0; a < d; ++a) {
      chi_next[a] = next_d_[a].v;
      chi_next_dot[a] = next_d_[a].d;
    }
  }
  void DoTangentBackward(int stage, const double* adj_next, const double* adj_next_dot, double* adj_chi,
                         double* adj_chi_dot, double* adj_u, double* adj_u_dot) override {
    const int n = net_.n, d = 2 * n;
    for (int a = 0; a < d; ++a) lam_d_[a] = Dual(adj_next[a], adj_next_dot[a]);
    Dual* lam = lam_d_.data();
    StageBackward<Dual>(net_, x_d_.data() + static_cast<std::ptrdiff_t>(stage) * n,
                        act_d_.data() + static_cast<std::ptrdiff_t>(stage) * 4 * n,
                        th_d_.data() + static_cast<std::ptrdiff_t>(stage) * n, lam, lam + n, az_d_.data(), lam, lam + n,
                        gu_d_.data());
    for (int a = 0; a < d; ++a) {
      adj_chi[a] = lam_d_[a].v;
      adj_chi_dot[a] = lam_d_[a].d;
    }
    for (int a = 0; a < net_.nu; ++a) {
      adj_u[a] = gu_d_[a].v;
      adj_u_dot[a] = gu_d_[a].d;
    }
  }

  Net net_;
  std::vector<double> act_, th_, az_;
  std::vector<Dual> x_d_, act_d_, th_d_, chi_d_, next_d_, u_d_, lam_d_, az_d_, gu_d_;
};

}  // namespace

std::unique_ptr<issmpc::ModelHorizonKernel> MakeLstmHorizonKernel(const issmpc::LstmModel& model, int max_stages) {
  return std::make_unique<LstmHorizonKernel>(model, max_stages);
}

}  // namespace issmpc_lstm_plugin

// MpcProblem (mpc.h): the single-shooting MPC problem of eqs. (mpc:fist_mpc)–(mpc:costfunction)
// over U = [u(k); …; u(k+N−1)], with exact derivatives:
//   - f and ∇f by the adjoint (backward) recursion through the horizon,
//   - r and ∂r/∂U by forward sensitivities S_i = ∂χ(k+i)/∂U,
//   - ∇²f by forward-over-adjoint: the adjoint recursion run on dual numbers, one tangent
//     direction per decision variable (Hessian column = directional derivative of ∇f).
// The stage code is one template over the scalar (double or Dual), written on raw arrays so that no
// per-call allocation happens (all work arrays are sized in the constructor).
#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include "issmpc/error.h"
#include "issmpc/mpc.h"
#include "issmpc/text.h"

namespace issmpc {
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

/// out = M v for a column-major k × k matrix M (no allocation, any scalar).
template <class T>
void MatVec(const double* M, int k, const T* v, T* out) {
  for (int r = 0; r < k; ++r) out[r] = 0.0;
  for (int c = 0; c < k; ++c) {
    const double* col = M + static_cast<std::ptrdiff_t>(c) * k;
    const T vc = v[c];
    for (int r = 0; r < k; ++r) out[r] += col[r] * vc;
  }
}

std::string Sizes(const char* what, Eigen::Index got, int want, const char* meaning) {
  return std::string(what) + " has " + std::to_string(got) + " entries; expected " + std::to_string(want) + " (" +
         meaning + ")";
}

}  // namespace

struct MpcProblem::Impl {
  LstmModel model;
  MpcSettings settings;
  TerminalWeight terminal;
  Net net;
  int N = 0, n = 0, nu = 0, d = 0;
  Eigen::MatrixXd Q, R;     // weights (column-major, symmetric)
  bool q_diagonal = false;  // Q diagonal (the paper's Q = I): Q e is 2n products instead of (2n)²
  Eigen::VectorXd q_diag;
  Eigen::MatrixXd LqT, LrT;  // Q = L_Q L_Qᵀ, R = L_R L_Rᵀ (Cholesky); residuals use L_Qᵀ, L_Rᵀ
  double p1 = 0, p2 = 0;     // P = diag(p₁, p₂)
  Eigen::VectorXd lower, upper;
  // Target (ū, χ̄) and χ(k).
  Eigen::VectorXd u_bar, chi_bar, y_bar, chi0;
  double constant = 0;
  // Work arrays (double): trajectory, gates, adjoints, sensitivities.
  std::vector<double> chi, act, th, e, qe, lam, az, gu, A, B, S, S_next;
  // Work arrays (Dual) for the Hessian.
  std::vector<Dual> chi_d, act_d, th_d, lam_d, az_d, gu_d, u_d, e_d, qe_d;

  /// out = Q e (2n_x entries, any scalar).
  template <class T>
  void QTimes(const T* e_in, T* out) const {
    if (q_diagonal) {
      for (int r = 0; r < d; ++r) out[r] = q_diag[r] * e_in[r];
    } else {
      MatVec(Q.data(), d, e_in, out);
    }
  }

  double* chi_col(int i) { return chi.data() + static_cast<std::ptrdiff_t>(i) * d; }
  double* act_col(int i) { return act.data() + static_cast<std::ptrdiff_t>(i) * 4 * n; }
  double* th_col(int i) { return th.data() + static_cast<std::ptrdiff_t>(i) * n; }

  void UpdateConstant() {
    // ‖χ(k) − χ̄‖²_Q: the i = 0 state term of eq. (mpc:costfunction), independent of U.
    for (int r = 0; r < d; ++r) e[r] = chi0[r] - chi_bar[r];
    QTimes(e.data(), qe.data());
    double s = 0;
    for (int r = 0; r < d; ++r) s += e[r] * qe[r];
    constant = s;
  }

  /// χ(k+1), …, χ(k+N) into `chi`, with gates, for the decision vector z.
  void Forward(const double* z) {
    std::copy(chi0.data(), chi0.data() + d, chi.begin());
    for (int i = 0; i < N; ++i) {
      const double* c = chi_col(i);
      double* cn = chi_col(i + 1);
      StageForward<double>(net, c, c + n, z + static_cast<std::ptrdiff_t>(i) * nu, act_col(i), th_col(i), cn, cn + n);
    }
  }
};

MpcProblem::MpcProblem(const LstmModel& model, MpcSettings settings, const TerminalWeight& terminal)
    : impl_(std::make_unique<Impl>()) {
  const std::string error = settings.Complete(model);
  if (!error.empty()) throw InputError(error);
  const Eigen::Matrix2d& P = terminal.P;
  if (!P.allFinite() || P(0, 1) != 0 || P(1, 0) != 0 || !(P(0, 0) > 0) || !(P(1, 1) > 0)) {
    throw std::invalid_argument("the terminal weight P must be diagonal and positive definite (ComputeTerminalWeight), got [[" +
                     Num(P(0, 0)) + ", " + Num(P(0, 1)) + "], [" + Num(P(1, 0)) + ", " + Num(P(1, 1)) + "]]");
  }
  Impl& m = *impl_;
  m.model = model;
  m.settings = std::move(settings);
  m.terminal = terminal;
  m.N = m.settings.horizon_steps;
  m.n = model.nx();
  m.nu = model.nu();
  m.d = 2 * m.n;
  m.net = Net{m.n, m.nu, m.model.W.data(), m.model.U.data(), m.model.b.data()};
  m.Q = 0.5 * (m.settings.Q + m.settings.Q.transpose());
  m.R = 0.5 * (m.settings.R + m.settings.R.transpose());
  m.q_diag = m.Q.diagonal();
  m.q_diagonal = (m.Q - Eigen::MatrixXd(m.q_diag.asDiagonal())).cwiseAbs().maxCoeff() == 0.0;
  m.LqT = Eigen::LLT<Eigen::MatrixXd>(m.Q).matrixU();
  m.LrT = Eigen::LLT<Eigen::MatrixXd>(m.R).matrixU();
  m.LqT.triangularView<Eigen::StrictlyLower>().setZero();
  m.LrT.triangularView<Eigen::StrictlyLower>().setZero();
  m.p1 = P(0, 0);
  m.p2 = P(1, 1);
  m.lower = m.settings.u_min.replicate(m.N, 1);
  m.upper = m.settings.u_max.replicate(m.N, 1);
  m.u_bar = Eigen::VectorXd::Zero(m.nu);
  m.chi_bar = Eigen::VectorXd::Zero(m.d);
  m.y_bar = Eigen::VectorXd::Zero(model.ny());
  m.chi0 = Eigen::VectorXd::Zero(m.d);
  const std::size_t N = m.N, n = m.n, d = m.d, nu = m.nu, nz = N * nu;
  m.chi.resize(d * (N + 1));
  m.act.resize(4 * n * N);
  m.th.resize(n * N);
  m.e.resize(d);
  m.qe.resize(d);
  m.lam.resize(d);
  m.az.resize(4 * n);
  m.gu.resize(nu);
  m.A.resize(d * d);
  m.B.resize(d * nu);
  m.S.resize(d * nz);
  m.S_next.resize(d * nz);
  m.chi_d.resize(d * (N + 1));
  m.act_d.resize(4 * n * N);
  m.th_d.resize(n * N);
  m.lam_d.resize(d);
  m.az_d.resize(4 * n);
  m.gu_d.resize(nu);
  m.u_d.resize(nu);
  m.e_d.resize(d);
  m.qe_d.resize(d);
  m.UpdateConstant();
}

MpcProblem::~MpcProblem() = default;

const LstmModel& MpcProblem::model() const { return impl_->model; }
const MpcSettings& MpcProblem::settings() const { return impl_->settings; }
int MpcProblem::horizon_steps() const { return impl_->N; }

void MpcProblem::SetTarget(const LstmEquilibrium& target) {
  Impl& m = *impl_;
  if (target.u.size() != m.nu) throw std::invalid_argument("MPC target: " + Sizes("ū", target.u.size(), m.nu, "n_u"));
  if (target.chi.size() != m.d) throw std::invalid_argument("MPC target: " + Sizes("χ̄", target.chi.size(), m.d, "2 n_x"));
  if (target.y.size() != m.model.ny()) {
    throw std::invalid_argument("MPC target: " + Sizes("ȳ", target.y.size(), m.model.ny(), "n_y"));
  }
  if (!target.u.allFinite() || !target.chi.allFinite() || !target.y.allFinite()) {
    throw std::invalid_argument("MPC target: the equilibrium (ū, χ̄, ȳ) must be finite");
  }
  m.u_bar = target.u;
  m.chi_bar = target.chi;
  m.y_bar = target.y;
  m.UpdateConstant();
}

void MpcProblem::SetInitialState(const Eigen::VectorXd& chi0) {
  Impl& m = *impl_;
  if (chi0.size() != m.d) throw std::invalid_argument("MPC initial state: " + Sizes("χ(k)", chi0.size(), m.d, "2 n_x"));
  if (!chi0.allFinite()) throw std::invalid_argument("MPC initial state: χ(k) must be finite");
  m.chi0 = chi0;  // same size: no allocation
  m.UpdateConstant();
}

const Eigen::VectorXd& MpcProblem::initial_state() const { return impl_->chi0; }

void MpcProblem::Predict(const double* z, Eigen::MatrixXd* chi) const {
  const Impl& m = *impl_;
  if (chi->rows() != m.d || chi->cols() != m.N + 1) chi->resize(m.d, m.N + 1);
  chi->col(0) = m.chi0;
  for (int i = 0; i < m.N; ++i) {
    m.model.StepState(chi->col(i), Eigen::Map<const Eigen::VectorXd>(z + static_cast<std::ptrdiff_t>(i) * m.nu, m.nu),
                      chi->col(i + 1));
  }
}

int MpcProblem::num_variables() const { return impl_->N * impl_->nu; }
int MpcProblem::num_residuals() const { return impl_->N * (impl_->nu + impl_->d); }
const Eigen::VectorXd& MpcProblem::lower() const { return impl_->lower; }
const Eigen::VectorXd& MpcProblem::upper() const { return impl_->upper; }
double MpcProblem::constant_cost() const { return impl_->constant; }

double MpcProblem::Cost(const double* z, double* gradient) {
  Impl& m = *impl_;
  const int N = m.N, n = m.n, nu = m.nu, d = m.d;
  m.Forward(z);
  // J(U) of eq. (mpc:costfunction): stage terms i = 0..N−1, then ‖Δ(k+N)‖²_P = p₁‖x − x̄‖² + p₂‖ξ − ξ̄‖².
  double cost = m.constant;
  for (int i = 0; i < N; ++i) {
    const double* ui = z + static_cast<std::ptrdiff_t>(i) * nu;
    for (int a = 0; a < nu; ++a) m.e[a] = ui[a] - m.u_bar[a];
    MatVec(m.R.data(), nu, m.e.data(), m.qe.data());
    for (int a = 0; a < nu; ++a) cost += m.e[a] * m.qe[a];
    if (i == 0) continue;  // the i = 0 state term is the constant
    const double* c = m.chi_col(i);
    for (int a = 0; a < d; ++a) m.e[a] = c[a] - m.chi_bar[a];
    m.QTimes(m.e.data(), m.qe.data());
    for (int a = 0; a < d; ++a) cost += m.e[a] * m.qe[a];
  }
  const double* cN = m.chi_col(N);
  for (int a = 0; a < d; ++a) {
    const double ea = cN[a] - m.chi_bar[a];
    cost += (a < n ? m.p1 : m.p2) * ea * ea;
  }
  if (gradient == nullptr) return cost;

  // Adjoint recursion: λ_N = ∂J/∂χ(k+N); λ_i = 2Q(χ_i − χ̄) + A_iᵀλ_{i+1} (i ≥ 1);
  // ∂J/∂u_i = 2R(u_i − ū) + B_iᵀλ_{i+1}.
  for (int a = 0; a < d; ++a) m.lam[a] = 2.0 * (a < n ? m.p1 : m.p2) * (cN[a] - m.chi_bar[a]);
  for (int i = N - 1; i >= 0; --i) {
    const double* c = m.chi_col(i);
    double* lam = m.lam.data();
    StageBackward<double>(m.net, c, m.act_col(i), m.th_col(i), lam, lam + n, m.az.data(), lam, lam + n, m.gu.data());
    const double* ui = z + static_cast<std::ptrdiff_t>(i) * nu;
    for (int a = 0; a < nu; ++a) m.e[a] = ui[a] - m.u_bar[a];
    MatVec(m.R.data(), nu, m.e.data(), m.qe.data());
    double* gi = gradient + static_cast<std::ptrdiff_t>(i) * nu;
    for (int a = 0; a < nu; ++a) gi[a] = 2.0 * m.qe[a] + m.gu[a];
    if (i == 0) break;
    for (int a = 0; a < d; ++a) m.e[a] = c[a] - m.chi_bar[a];
    m.QTimes(m.e.data(), m.qe.data());
    for (int a = 0; a < d; ++a) lam[a] += 2.0 * m.qe[a];
  }
  return cost;
}

void MpcProblem::Residuals(const double* z, double* residuals, double* jacobian_row_major) {
  Impl& m = *impl_;
  const int N = m.N, n = m.n, nu = m.nu, d = m.d, nz = N * nu;
  const double sp1 = std::sqrt(m.p1), sp2 = std::sqrt(m.p2);
  // Input residuals L_Rᵀ(u_i − ū), rows [i·n_u, (i+1)·n_u).
  for (int i = 0; i < N; ++i) {
    const double* ui = z + static_cast<std::ptrdiff_t>(i) * nu;
    for (int a = 0; a < nu; ++a) {
      double s = 0;
      for (int b = a; b < nu; ++b) s += m.LrT(a, b) * (ui[b] - m.u_bar[b]);
      residuals[static_cast<std::ptrdiff_t>(i) * nu + a] = s;
    }
  }
  const std::ptrdiff_t state_row0 = static_cast<std::ptrdiff_t>(N) * nu;
  auto state_rows = [&](int i) { return state_row0 + static_cast<std::ptrdiff_t>(i - 1) * d; };  // χ(k+i), i ≥ 1

  if (jacobian_row_major == nullptr) {
    m.Forward(z);
  } else {
    // Forward sensitivities S_{i+1} = A_i S_i + B_i E_i, S_0 = 0 (only the first i·n_u columns of
    // S_i are nonzero: χ(k+i) does not depend on later inputs).
    Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> J(jacobian_row_major,
                                                                                         num_residuals(), nz);
    J.setZero();
    for (int i = 0; i < N; ++i) {
      for (int a = 0; a < nu; ++a) {
        for (int b = a; b < nu; ++b) J(i * nu + a, i * nu + b) = m.LrT(a, b);
      }
    }
    Eigen::Map<Eigen::MatrixXd> S(m.S.data(), d, nz), Sn(m.S_next.data(), d, nz);
    Eigen::Map<const Eigen::MatrixXd> A(m.A.data(), d, d), B(m.B.data(), d, nu);
    std::copy(m.chi0.data(), m.chi0.data() + d, m.chi.begin());
    for (int i = 0; i < N; ++i) {
      const double* c = m.chi_col(i);
      double* cn = m.chi_col(i + 1);
      StageJacobians(m.net, c, c + n, z + static_cast<std::ptrdiff_t>(i) * nu, m.act_col(i), cn, cn + n, m.A.data(),
                     m.B.data());
      const int k = i * nu;  // nonzero columns of S_i
      if (k > 0) Sn.leftCols(k).noalias() = A.lazyProduct(S.leftCols(k));
      Sn.middleCols(k, nu) = B;
      S.leftCols(k + nu) = Sn.leftCols(k + nu);
      if (i + 1 < N) {
        if (m.q_diagonal) {  // L_Qᵀ = diag(√q): row scaling instead of a (2n)² product
          J.block(state_rows(i + 1), 0, d, k + nu).noalias() = m.LqT.diagonal().asDiagonal() * S.leftCols(k + nu);
        } else {
          J.block(state_rows(i + 1), 0, d, k + nu).noalias() = m.LqT.lazyProduct(S.leftCols(k + nu));
        }
      } else {
        J.block(state_rows(N), 0, n, k + nu) = sp1 * S.topLeftCorner(n, k + nu);
        J.block(state_rows(N) + n, 0, n, k + nu) = sp2 * S.bottomLeftCorner(n, k + nu);
      }
    }
  }
  // State residuals L_Qᵀ(χ(k+i) − χ̄), i = 1..N−1, then √p₁(x(k+N) − x̄), √p₂(ξ(k+N) − ξ̄).
  for (int i = 1; i < N; ++i) {
    const double* c = m.chi_col(i);
    double* r = residuals + state_rows(i);
    for (int a = 0; a < d; ++a) {
      double s = 0;
      for (int b = a; b < d; ++b) s += m.LqT(a, b) * (c[b] - m.chi_bar[b]);
      r[a] = s;
    }
  }
  const double* cN = m.chi_col(N);
  double* r = residuals + state_rows(N);
  for (int a = 0; a < d; ++a) r[a] = (a < n ? sp1 : sp2) * (cN[a] - m.chi_bar[a]);
}

void MpcProblem::Hessian(const double* z, double* hessian_row_major) {
  Impl& m = *impl_;
  const int N = m.N, n = m.n, nu = m.nu, d = m.d, nz = N * nu;
  m.Forward(z);  // primal trajectory and gates: the dual passes start from them and reuse the gates
  // Column (j, c) of ∇²J is the derivative of ∇J along u_j[c]: run forward and adjoint on duals with
  // that tangent. Inputs before stage j do not move, so the forward pass starts at χ(k+j); by
  // symmetry only the entries (i, ·) with i ≥ j are needed, so the adjoint stops at stage j. The
  // dual forward pass has the primal values of the primal pass, so it takes the gate values from it
  // (no exp/tanh per direction).
  for (int j = 0; j < N; ++j) {
    for (int c = 0; c < nu; ++c) {
      const int col = j * nu + c;
      const double* cj = m.chi_col(j);
      Dual* xd = m.chi_d.data() + static_cast<std::ptrdiff_t>(j) * d;
      for (int a = 0; a < d; ++a) xd[a] = Dual(cj[a]);
      for (int i = j; i < N; ++i) {
        const double* ui = z + static_cast<std::ptrdiff_t>(i) * nu;
        for (int a = 0; a < nu; ++a) m.u_d[a] = Dual(ui[a], i == j && a == c ? 1.0 : 0.0);
        Dual* ci = m.chi_d.data() + static_cast<std::ptrdiff_t>(i) * d;
        Dual* cn = ci + d;
        StageForward<Dual>(m.net, ci, ci + n, m.u_d.data(), m.act_d.data() + static_cast<std::ptrdiff_t>(i) * 4 * n,
                           m.th_d.data() + static_cast<std::ptrdiff_t>(i) * n, cn, cn + n, m.act_col(i), m.th_col(i));
      }
      const Dual* cN = m.chi_d.data() + static_cast<std::ptrdiff_t>(N) * d;
      for (int a = 0; a < d; ++a) m.lam_d[a] = 2.0 * (a < n ? m.p1 : m.p2) * (cN[a] - Dual(m.chi_bar[a]));
      for (int i = N - 1; i >= j; --i) {
        const Dual* ci = m.chi_d.data() + static_cast<std::ptrdiff_t>(i) * d;
        Dual* lam = m.lam_d.data();
        StageBackward<Dual>(m.net, ci, m.act_d.data() + static_cast<std::ptrdiff_t>(i) * 4 * n,
                            m.th_d.data() + static_cast<std::ptrdiff_t>(i) * n, lam, lam + n, m.az_d.data(), lam,
                            lam + n, m.gu_d.data());
        // Tangent of ∂J/∂u_i = 2R(u_i − ū) + B_iᵀλ_{i+1}: 2R e_c at i = j, plus the adjoint part.
        for (int a = 0; a < nu; ++a) {
          const int row = i * nu + a;
          if (row < col) continue;  // filled by an earlier direction
          const double h = m.gu_d[a].d + (i == j ? 2.0 * m.R(a, c) : 0.0);
          hessian_row_major[static_cast<std::ptrdiff_t>(row) * nz + col] = h;
          hessian_row_major[static_cast<std::ptrdiff_t>(col) * nz + row] = h;
        }
        if (i == j) break;
        for (int a = 0; a < d; ++a) m.e_d[a] = ci[a] - Dual(m.chi_bar[a]);
        m.QTimes(m.e_d.data(), m.qe_d.data());
        for (int a = 0; a < d; ++a) lam[a] += 2.0 * m.qe_d[a];
      }
    }
  }
}

}  // namespace issmpc

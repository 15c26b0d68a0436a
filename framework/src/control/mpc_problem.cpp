// MpcProblem (mpc.h): the single-shooting MPC problem of eqs. (mpc:fist_mpc)–(mpc:costfunction)
// over U = [u(k); …; u(k+N−1)], for any model class, with exact derivatives:
//   - f and ∇f by the adjoint (backward) recursion through the horizon,
//   - r and ∂r/∂U by forward sensitivities S_i = ∂χ(k+i)/∂U,
//   - ∇²f by forward-over-adjoint: the adjoint recursion differentiated along one tangent direction
//     per decision variable (Hessian column = directional derivative of ∇f), when the model class's
//     horizon kernel has a second-order part (the LSTM's: dual numbers); else Gauss–Newton only.
// The model's stages are the class's ModelHorizonKernel (issmpc/model.h); the cost terms are here, on
// raw arrays so that no per-call allocation happens (all work arrays are sized in the constructor).
// The values and tangents of the old dual-number Hessian are kept in separate arrays with the same
// operations, so the LSTM's numbers are those of the LSTM-only code this replaced.
#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <vector>

#include "issmpc/error.h"
#include "issmpc/mpc.h"
#include "issmpc/text.h"

namespace issmpc {
namespace {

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
  std::unique_ptr<RecurrentModel> model;
  std::unique_ptr<ModelHorizonKernel> kernel;
  MpcSettings settings;
  TerminalWeight terminal;
  int N = 0, nu = 0, d = 0;
  Eigen::MatrixXd Q, R;     // weights (column-major, symmetric)
  bool q_diagonal = false;  // Q diagonal (the paper's Q = I): Q e is d products instead of d²
  Eigen::VectorXd q_diag;
  Eigen::MatrixXd LqT, LrT;  // Q = L_Q L_Qᵀ, R = L_R L_Rᵀ (Cholesky); residuals use L_Qᵀ, L_Rᵀ
  // Terminal weight P_χ: diagonal (the paper's diag(p₁ I, p₂ I)) as p_diag, √p_diag; else full with
  // P = L_P L_Pᵀ.
  bool p_diagonal = true;
  Eigen::VectorXd p_diag, sp_diag;
  Eigen::MatrixXd P, LpT;
  Eigen::VectorXd lower, upper;
  // Output constraints: one (stage i, output j, sign) per row; C_χ, b_y of y = C_χ χ + b_y; d̂.
  struct OutputRow {
    int stage, output;
    double sign, bound;  // c = sign (y_j(k+i) + d̂_j) − sign·bound: +1 for y_max, −1 for y_min
  };
  std::vector<OutputRow> output_rows;
  Eigen::MatrixXd c_chi;
  Eigen::VectorXd b_y, output_offset;
  // Target (ū, χ̄) and χ(k).
  Eigen::VectorXd u_bar, chi_bar, y_bar, chi0;
  double constant = 0;
  // Work arrays: trajectory, adjoints, sensitivities, Jacobians; tangents (t) for the Hessian.
  std::vector<double> chi, e, qe, lam, gu, A, B, S, S_next;
  std::vector<double> chi_v, chi_t, u_t, lam_v, lam_t, gu_v, gu_t, e_t, qe_t;

  /// out = Q e (d entries).
  void QTimes(const double* e_in, double* out) const {
    if (q_diagonal) {
      for (int r = 0; r < d; ++r) out[r] = q_diag[r] * e_in[r];
    } else {
      MatVec(Q.data(), d, e_in, out);
    }
  }

  double* chi_col(int i) { return chi.data() + static_cast<std::ptrdiff_t>(i) * d; }

  void UpdateConstant() {
    // ‖χ(k) − χ̄‖²_Q: the i = 0 state term of eq. (mpc:costfunction), independent of U.
    for (int r = 0; r < d; ++r) e[r] = chi0[r] - chi_bar[r];
    QTimes(e.data(), qe.data());
    double s = 0;
    for (int r = 0; r < d; ++r) s += e[r] * qe[r];
    constant = s;
  }

  /// χ(k+1), …, χ(k+N) into `chi` for the decision vector z (the kernel keeps its stage data).
  void Forward(const double* z) {
    std::copy(chi0.data(), chi0.data() + d, chi.begin());
    for (int i = 0; i < N; ++i) kernel->Forward(i, chi_col(i), z + static_cast<std::ptrdiff_t>(i) * nu, chi_col(i + 1));
  }

  /// The trajectory and the forward sensitivities S_{i+1} = A_i S_i + B_i E_i, S_0 = 0 (only the first
  /// i·n_u columns of S_i are nonzero: χ(k+i) does not depend on later inputs); after each stage
  /// `stage(i + 1, S_{i+1}'s nonzero columns)`.
  template <class Stage>
  void SensitivitySweep(const double* z, Stage&& stage) {
    const int nz = N * nu;
    Eigen::Map<Eigen::MatrixXd> Sm(S.data(), d, nz), Sn(S_next.data(), d, nz);
    Eigen::Map<const Eigen::MatrixXd> Am(A.data(), d, d), Bm(B.data(), d, nu);
    std::copy(chi0.data(), chi0.data() + d, chi.begin());
    for (int i = 0; i < N; ++i) {
      kernel->ForwardJacobians(i, chi_col(i), z + static_cast<std::ptrdiff_t>(i) * nu, chi_col(i + 1), A.data(),
                               B.data());
      const int k = i * nu;  // nonzero columns of S_i
      if (k > 0) Sn.leftCols(k).noalias() = Am.lazyProduct(Sm.leftCols(k));
      Sn.middleCols(k, nu) = Bm;
      Sm.leftCols(k + nu) = Sn.leftCols(k + nu);
      stage(i + 1, Sm.leftCols(k + nu));
    }
  }

  void SetTerminal(const TerminalWeight& w);
  double TerminalCost(const double* cN);
  void TerminalAdjoint(const double* cN, const double* cN_t, double* lam_out, double* lam_out_t);
  void Allocate();
  void HessianColumn(const double* z, int j, int c, double* hessian_row_major);
};

void MpcProblem::Impl::SetTerminal(const TerminalWeight& w) {
  const Eigen::MatrixXd& Pc = w.P_chi;
  if (Pc.rows() != d || Pc.cols() != d || !Pc.allFinite() || (Pc - Pc.transpose()).cwiseAbs().maxCoeff() != 0.0) {
    throw std::invalid_argument("the terminal weight P_chi must be a finite symmetric " + std::to_string(d) + " × " +
                                std::to_string(d) + " matrix (the model's state_dim)");
  }
  const Eigen::VectorXd diag = Pc.diagonal();
  p_diagonal = (Pc - Eigen::MatrixXd(diag.asDiagonal())).cwiseAbs().maxCoeff() == 0.0;
  if (p_diagonal) {
    if (!(diag.array() > 0).all()) throw std::invalid_argument("the terminal weight P_chi must be positive definite");
    p_diag = diag;
  } else {
    Eigen::LLT<Eigen::MatrixXd> llt(Pc);
    if (llt.info() != Eigen::Success)
      throw std::invalid_argument("the terminal weight P_chi must be positive definite");
    P = Pc;
    LpT = llt.matrixU();
    LpT.triangularView<Eigen::StrictlyLower>().setZero();
  }
  sp_diag = p_diagonal ? Eigen::VectorXd(p_diag.array().sqrt()) : Eigen::VectorXd();
  terminal = w;
}

/// ‖χ(k+N) − χ̄‖²_P for a full P_χ (Cost sums a diagonal one into its running total itself).
double MpcProblem::Impl::TerminalCost(const double* cN) {
  double cost = 0;
  for (int a = 0; a < d; ++a) e[a] = cN[a] - chi_bar[a];
  MatVec(P.data(), d, e.data(), qe.data());
  for (int a = 0; a < d; ++a) cost += e[a] * qe[a];
  return cost;
}

/// λ_N = 2 P (χ(k+N) − χ̄) and, when cN_t is given, its tangent 2 P χ̇(k+N).
void MpcProblem::Impl::TerminalAdjoint(const double* cN, const double* cN_t, double* lam_out, double* lam_out_t) {
  if (p_diagonal) {
    for (int a = 0; a < d; ++a) lam_out[a] = 2.0 * p_diag[a] * (cN[a] - chi_bar[a]);
    if (cN_t != nullptr) {
      for (int a = 0; a < d; ++a) lam_out_t[a] = 2.0 * p_diag[a] * (cN_t[a] - 0.0);
    }
    return;
  }
  for (int a = 0; a < d; ++a) e[a] = cN[a] - chi_bar[a];
  MatVec(P.data(), d, e.data(), qe.data());
  for (int a = 0; a < d; ++a) lam_out[a] = 2.0 * qe[a];
  if (cN_t != nullptr) {
    MatVec(P.data(), d, cN_t, qe.data());
    for (int a = 0; a < d; ++a) lam_out_t[a] = 2.0 * qe[a];
  }
}

void MpcProblem::Impl::Allocate() {
  const std::size_t n_st = N, dd = d, nuu = nu, nz = n_st * nuu;
  chi.resize(dd * (n_st + 1));
  e.resize(dd);
  qe.resize(dd);
  lam.resize(dd);
  gu.resize(nuu);
  A.resize(dd * dd);
  B.resize(dd * nuu);
  S.resize(dd * nz);
  S_next.resize(dd * nz);
  chi_v.resize(dd * (n_st + 1));
  chi_t.resize(dd * (n_st + 1));
  u_t.resize(nuu);
  lam_v.resize(dd);
  lam_t.resize(dd);
  gu_v.resize(nuu);
  gu_t.resize(nuu);
  e_t.resize(dd);
  qe_t.resize(dd);
}

MpcProblem::MpcProblem(const RecurrentModel& model, MpcSettings settings, const TerminalWeight& terminal)
    : impl_(std::make_unique<Impl>()) {
  const std::string error = settings.Complete(model);
  if (!error.empty()) throw InputError(error);
  Impl& m = *impl_;
  m.model = model.Clone();
  m.settings = std::move(settings);
  m.N = m.settings.horizon_steps;
  m.nu = model.nu();
  m.d = model.state_dim();
  m.SetTerminal(terminal);
  m.kernel = m.model->MakeHorizonKernel(m.N);
  m.Q = 0.5 * (m.settings.Q + m.settings.Q.transpose());
  m.R = 0.5 * (m.settings.R + m.settings.R.transpose());
  m.q_diag = m.Q.diagonal();
  m.q_diagonal = (m.Q - Eigen::MatrixXd(m.q_diag.asDiagonal())).cwiseAbs().maxCoeff() == 0.0;
  m.LqT = Eigen::LLT<Eigen::MatrixXd>(m.Q).matrixU();
  m.LrT = Eigen::LLT<Eigen::MatrixXd>(m.R).matrixU();
  m.LqT.triangularView<Eigen::StrictlyLower>().setZero();
  m.LrT.triangularView<Eigen::StrictlyLower>().setZero();
  m.lower = m.settings.u_min.replicate(m.N, 1);
  m.upper = m.settings.u_max.replicate(m.N, 1);
  m.u_bar = Eigen::VectorXd::Zero(m.nu);
  m.chi_bar = Eigen::VectorXd::Zero(m.d);
  m.y_bar = Eigen::VectorXd::Zero(model.ny());
  m.chi0 = Eigen::VectorXd::Zero(m.d);
  m.model->OutputMap(&m.c_chi, &m.b_y);
  m.output_offset = Eigen::VectorXd::Zero(model.ny());
  for (int i = 1; i <= m.N; ++i) {
    for (int j = 0; j < model.ny(); ++j) {
      if (m.settings.y_max.size() > 0 && std::isfinite(m.settings.y_max[j])) {
        m.output_rows.push_back({i, j, 1.0, m.settings.y_max[j]});
      }
      if (m.settings.y_min.size() > 0 && std::isfinite(m.settings.y_min[j])) {
        m.output_rows.push_back({i, j, -1.0, m.settings.y_min[j]});
      }
    }
  }
  m.Allocate();
  m.UpdateConstant();
}

MpcProblem::~MpcProblem() = default;

const RecurrentModel& MpcProblem::model() const { return *impl_->model; }
const MpcSettings& MpcProblem::settings() const { return impl_->settings; }
const TerminalWeight& MpcProblem::terminal_weight() const { return impl_->terminal; }
int MpcProblem::horizon_steps() const { return impl_->N; }
bool MpcProblem::has_exact_hessian() const { return impl_->kernel->has_second_order(); }

void MpcProblem::SetTerminalWeight(const TerminalWeight& terminal) { impl_->SetTerminal(terminal); }

void MpcProblem::SetTarget(const ModelEquilibrium& target) {
  Impl& m = *impl_;
  if (target.u.size() != m.nu) throw std::invalid_argument("MPC target: " + Sizes("ū", target.u.size(), m.nu, "n_u"));
  if (target.chi.size() != m.d) {
    throw std::invalid_argument("MPC target: " + Sizes("χ̄", target.chi.size(), m.d, "the model's state_dim"));
  }
  if (target.y.size() != m.model->ny()) {
    throw std::invalid_argument("MPC target: " + Sizes("ȳ", target.y.size(), m.model->ny(), "n_y"));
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
  if (chi0.size() != m.d) {
    throw std::invalid_argument("MPC initial state: " + Sizes("χ(k)", chi0.size(), m.d, "the model's state_dim"));
  }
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
    m.model->Step(chi->col(i), Eigen::Map<const Eigen::VectorXd>(z + static_cast<std::ptrdiff_t>(i) * m.nu, m.nu),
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
  const int N = m.N, nu = m.nu, d = m.d;
  m.Forward(z);
  // J(U) of eq. (mpc:costfunction): stage terms i = 0..N−1, then the terminal ‖χ(k+N) − χ̄‖²_P.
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
  if (m.p_diagonal) {
    for (int a = 0; a < d; ++a) {  // the sum continues in `cost` (the order of the LSTM-only code)
      const double ea = cN[a] - m.chi_bar[a];
      cost += m.p_diag[a] * ea * ea;
    }
  } else {
    cost += m.TerminalCost(cN);
  }
  if (gradient == nullptr) return cost;

  // Adjoint recursion: λ_N = ∂J/∂χ(k+N); λ_i = 2Q(χ_i − χ̄) + A_iᵀλ_{i+1} (i ≥ 1);
  // ∂J/∂u_i = 2R(u_i − ū) + B_iᵀλ_{i+1}.
  m.TerminalAdjoint(cN, nullptr, m.lam.data(), nullptr);
  for (int i = N - 1; i >= 0; --i) {
    const double* c = m.chi_col(i);
    double* lam = m.lam.data();
    const double* ui = z + static_cast<std::ptrdiff_t>(i) * nu;
    m.kernel->Backward(i, c, ui, lam, lam, m.gu.data());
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

void MpcProblem::SetOutputOffset(const Eigen::VectorXd& d_hat) {
  if (d_hat.size() != impl_->output_offset.size() || !d_hat.allFinite()) {
    throw std::invalid_argument(
        "MPC output offset: " + Sizes("d̂", d_hat.size(), static_cast<int>(impl_->output_offset.size()), "n_y") +
        " and finite");
  }
  impl_->output_offset = d_hat;
}

int MpcProblem::num_constraints() const { return static_cast<int>(impl_->output_rows.size()); }

void MpcProblem::Constraints(const double* z, double* c, double* jacobian_row_major) {
  Impl& m = *impl_;
  const int nz = m.N * m.nu;
  auto value = [&](const Impl::OutputRow& row) {
    const double* x = m.chi_col(row.stage);
    double y = m.b_y[row.output] + m.output_offset[row.output];
    for (int a = 0; a < m.d; ++a) y += m.c_chi(row.output, a) * x[a];
    return row.sign * (y - row.bound);
  };
  if (jacobian_row_major == nullptr) {
    m.Forward(z);
    for (std::size_t r = 0; r < m.output_rows.size(); ++r) c[r] = value(m.output_rows[r]);
    return;
  }
  Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> J(
      jacobian_row_major, static_cast<Eigen::Index>(m.output_rows.size()), nz);
  J.setZero();
  std::size_t r = 0;  // the rows are in stage order
  m.SensitivitySweep(z, [&](int i, const auto& Si) {
    for (; r < m.output_rows.size() && m.output_rows[r].stage == i; ++r) {
      const Impl::OutputRow& row = m.output_rows[r];
      J.row(static_cast<Eigen::Index>(r)).head(Si.cols()).noalias() = row.sign * m.c_chi.row(row.output) * Si;
    }
  });
  for (std::size_t q = 0; q < m.output_rows.size(); ++q) c[q] = value(m.output_rows[q]);
}

void MpcProblem::Residuals(const double* z, double* residuals, double* jacobian_row_major) {
  Impl& m = *impl_;
  const int N = m.N, nu = m.nu, d = m.d, nz = N * nu;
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
    // The input rows, then the state rows from the forward sensitivities.
    Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> J(jacobian_row_major,
                                                                                         num_residuals(), nz);
    J.setZero();
    for (int i = 0; i < N; ++i) {
      for (int a = 0; a < nu; ++a) {
        for (int b = a; b < nu; ++b) J(i * nu + a, i * nu + b) = m.LrT(a, b);
      }
    }
    m.SensitivitySweep(z, [&](int i, const auto& Si) {
      auto rows = J.block(state_rows(i), 0, d, Si.cols());
      if (i < N) {
        if (m.q_diagonal) {  // L_Qᵀ = diag(√q): row scaling instead of a d² product
          rows.noalias() = m.LqT.diagonal().asDiagonal() * Si;
        } else {
          rows.noalias() = m.LqT.lazyProduct(Si);
        }
      } else if (m.p_diagonal) {  // the paper's √p₁, √p₂ per row
        rows.noalias() = m.sp_diag.asDiagonal() * Si;
      } else {
        rows.noalias() = m.LpT.lazyProduct(Si);
      }
    });
  }
  // State residuals L_Qᵀ(χ(k+i) − χ̄), i = 1..N−1, then L_Pᵀ(χ(k+N) − χ̄) (diagonal: √p (χ − χ̄)).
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
  if (m.p_diagonal) {
    for (int a = 0; a < d; ++a) r[a] = m.sp_diag[a] * (cN[a] - m.chi_bar[a]);
  } else {
    for (int a = 0; a < d; ++a) {
      double s = 0;
      for (int b = a; b < d; ++b) s += m.LpT(a, b) * (cN[b] - m.chi_bar[b]);
      r[a] = s;
    }
  }
}

/// Column (j, c) of ∇²J, the derivative of ∇J along u_j[c]: forward and adjoint along that tangent.
/// Inputs before stage j do not move, so the forward pass starts at χ(k+j) with a zero tangent; by
/// symmetry only the entries (i, ·) with i ≥ j are needed, so the adjoint stops at stage j.
void MpcProblem::Impl::HessianColumn(const double* z, int j, int c, double* hessian_row_major) {
  const int nz = N * nu, col = j * nu + c;
  const std::ptrdiff_t dd = d;
  std::copy(chi_col(j), chi_col(j) + d, chi_v.begin() + j * dd);
  std::fill(chi_t.begin() + j * dd, chi_t.begin() + (j + 1) * dd, 0.0);
  for (int i = j; i < N; ++i) {
    for (int a = 0; a < nu; ++a) u_t[a] = i == j && a == c ? 1.0 : 0.0;
    kernel->TangentForward(i, chi_v.data() + i * dd, chi_t.data() + i * dd, z + static_cast<std::ptrdiff_t>(i) * nu,
                           u_t.data(), chi_v.data() + (i + 1) * dd, chi_t.data() + (i + 1) * dd);
  }
  TerminalAdjoint(chi_v.data() + N * dd, chi_t.data() + N * dd, lam_v.data(), lam_t.data());
  for (int i = N - 1; i >= j; --i) {
    kernel->TangentBackward(i, lam_v.data(), lam_t.data(), lam_v.data(), lam_t.data(), gu_v.data(), gu_t.data());
    // Tangent of ∂J/∂u_i = 2R(u_i − ū) + B_iᵀλ_{i+1}: 2R e_c at i = j, plus the adjoint part.
    for (int a = 0; a < nu; ++a) {
      const int row = i * nu + a;
      if (row < col) continue;  // filled by an earlier direction
      const double h = gu_t[a] + (i == j ? 2.0 * R(a, c) : 0.0);
      hessian_row_major[static_cast<std::ptrdiff_t>(row) * nz + col] = h;
      hessian_row_major[static_cast<std::ptrdiff_t>(col) * nz + row] = h;
    }
    if (i == j) break;
    // λ_i += 2Q(χ_i − χ̄), values and tangents.
    const double* ci = chi_v.data() + i * dd;
    const double* ci_t = chi_t.data() + i * dd;
    for (int a = 0; a < d; ++a) {
      e[a] = ci[a] - chi_bar[a];
      e_t[a] = ci_t[a] - 0.0;
    }
    QTimes(e.data(), qe.data());
    QTimes(e_t.data(), qe_t.data());
    for (int a = 0; a < d; ++a) {
      lam_v[a] += 2.0 * qe[a];
      lam_t[a] += 2.0 * qe_t[a];
    }
  }
}

void MpcProblem::Hessian(const double* z, double* hessian_row_major) {
  Impl& m = *impl_;
  if (!m.kernel->has_second_order()) {
    throw std::logic_error("MpcProblem::Hessian: the '" + m.model->class_name() +
                           "' model class has no second-order kernel: this MPC problem is Gauss–Newton only "
                           "(has_exact_hessian() is false; use GaussNewtonHessian)");
  }
  m.Forward(z);  // primal trajectory: the tangent passes start from it and reuse the stages' data
  for (int j = 0; j < m.N; ++j) {
    for (int c = 0; c < m.nu; ++c) m.HessianColumn(z, j, c, hessian_row_major);
  }
}

}  // namespace issmpc

// observer/mhe: the window's NLP (mhe_problem.h). The model's step runs through its horizon kernel
// (issmpc/model.h: allocation-free, column-major A = ∂f/∂χ); the d part of s = [χ; d] is the identity.
#include "mhe_problem.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace issmpc_mhe {

using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

struct MheProblem::Impl {
  std::unique_ptr<issmpc::RecurrentModel> model;
  std::unique_ptr<issmpc::ModelHorizonKernel> kernel;
  int nx = 0;          // state_dim: the χ part of s
  int n = 0;           // n_s = nx + nd
  int ny = 0, nu = 0;  // the model's outputs and inputs
  int max_window = 0;  // M
  int length = 0;      // L
  bool process = true;
  Eigen::MatrixXd C;                    // C_s = [C_χ  I] (ny × n)
  Eigen::VectorXd b_y;                  // ny
  Eigen::MatrixXd u_win, y_win;         // the window's samples, oldest first (nu × M, ny × M)
  std::vector<Eigen::VectorXd> lo, hi;  // the bounds for L = 1..M (entry L − 1)
  // The weights as set (R^{−1/2}, Q^{−1/2}, L_P⁻¹), and times `scale` (what the residuals use).
  Eigen::VectorXd r_given, q_given, r_inv_sqrt, q_inv_sqrt, prior;
  Eigen::MatrixXd inv_given, inv_factor;  // L_P⁻¹ (lower triangular, stored full)
  double scale = 1;
  // Work: the rollout s_i (n × M), scaled output residuals (ny × M), the step's Jacobians, the χ rows of
  // the sensitivities ∂s_i/∂z (and a copy for the product A S), the adjoint, the arrival residual.
  Eigen::MatrixXd states, out_res, A, B, S, S_next, CS;
  Eigen::VectorXd lambda, adj_u, arrival, dev, e;

  int num_variables() const { return process ? n * length : n; }
  int num_residuals() const { return n + length * ny + (process ? (length - 1) * n : 0); }
  /// s_i for i = 0..L−1 into `states` through the kernel's Forward (which the adjoint's Backward needs).
  void Rollout(const double* z) {
    states.col(0) = Eigen::Map<const Eigen::VectorXd>(z, n);
    for (int i = 0; i + 1 < length; ++i) {
      kernel->Forward(i, states.col(i).data(), u_win.col(i).data(), states.col(i + 1).data());
      if (n > nx) states.col(i + 1).tail(n - nx) = states.col(i).tail(n - nx);  // d⁺ = d
      if (process) states.col(i + 1) += Eigen::Map<const Eigen::VectorXd>(z + n * (i + 1), n);
    }
  }
  /// f(z) after Rollout(z), filling `arrival` and `out_res`.
  double CostAfterRollout(const double* z) {
    dev = states.col(0) - prior;
    arrival.noalias() = inv_factor * dev;
    double f = arrival.squaredNorm();
    for (int i = 0; i < length; ++i) {
      e.noalias() = C * states.col(i);
      out_res.col(i) = r_inv_sqrt.cwiseProduct(e + b_y - y_win.col(i));
      f += out_res.col(i).squaredNorm();
    }
    if (process) {
      for (int i = 0; i + 1 < length; ++i) {
        f += q_inv_sqrt.cwiseProduct(Eigen::Map<const Eigen::VectorXd>(z + n * (i + 1), n)).squaredNorm();
      }
    }
    return f;
  }
  /// ∇f by the adjoint recursion λ_{L−1} = 2 C_sᵀ R^{−1/2} ρ_{L−1}, λ_i = 2 C_sᵀ R^{−1/2} ρ_i + ∂F/∂sᵀ λ_{i+1}:
  /// ∂f/∂w_i = λ_{i+1} + 2 Q⁻¹ w_i, ∂f/∂s₀ = λ₀ + 2 L_P⁻ᵀ L_P⁻¹ (s₀ − s̄₀). After CostAfterRollout(z).
  void Gradient(const double* z, double* gradient) {
    Eigen::Map<Eigen::VectorXd> g(gradient, num_variables());
    e = 2.0 * r_inv_sqrt.cwiseProduct(out_res.col(length - 1));
    lambda.noalias() = C.transpose() * e;
    for (int i = length - 2; i >= 0; --i) {
      if (process) {
        const Eigen::Map<const Eigen::VectorXd> w(z + n * (i + 1), n);
        g.segment(n * (i + 1), n) = lambda + 2.0 * q_inv_sqrt.cwiseAbs2().cwiseProduct(w);
      }
      kernel->Backward(i, states.col(i).data(), u_win.col(i).data(), lambda.data(), lambda.data(), adj_u.data());
      e = 2.0 * r_inv_sqrt.cwiseProduct(out_res.col(i));
      lambda.noalias() += C.transpose() * e;  // the d part of λ passes unchanged (d⁺ = d)
    }
    g.head(n) = lambda;
    g.head(n).noalias() += 2.0 * inv_factor.transpose() * arrival;
  }
  void Jacobian(const double* z, double* residuals, double* jacobian_row_major);
  /// scale = 1 / the largest weight, and the scaled weights (mhe_problem.h: the solver's tolerance then
  /// compares steps in the state's units, whatever the weights' size). Same sizes: no allocation.
  void Rescale() {
    double w = r_given.cwiseAbs().maxCoeff();
    if (process) w = std::max(w, q_given.cwiseAbs().maxCoeff());
    w = std::max(w, inv_given.diagonal().cwiseAbs().maxCoeff());
    scale = w > 0 && std::isfinite(w) ? 1.0 / w : 1.0;
    r_inv_sqrt = scale * r_given;
    q_inv_sqrt = scale * q_given;
    inv_factor = scale * inv_given;
  }
};

/// r and ∂r/∂z by forward sensitivities S_i = ∂s_i/∂z: S₀ = [I 0], S_{i+1} = diag(A_i, I) S_i + [0 … I_{w_i} … 0].
/// Only the leading n (i + 1) columns of S_i are nonzero, and only they are multiplied.
void MheProblem::Impl::Jacobian(const double* z, double* residuals, double* jacobian_row_major) {
  const int nz = num_variables(), m = num_residuals();
  Eigen::Map<Eigen::VectorXd> r(residuals, m);
  Eigen::Map<RowMatrix> J(jacobian_row_major, m, nz);
  J.setZero();
  S.leftCols(nz).setZero();
  S.leftCols(n).setIdentity();
  states.col(0) = Eigen::Map<const Eigen::VectorXd>(z, n);
  dev = states.col(0) - prior;
  arrival.noalias() = inv_factor * dev;
  r.head(n) = arrival;
  J.topLeftCorner(n, n) = inv_factor;
  int row = n;
  for (int i = 0; i < length; ++i) {
    const int cols = process ? n * (i + 1) : n;
    e.noalias() = C * states.col(i);
    r.segment(row, ny) = r_inv_sqrt.cwiseProduct(e + b_y - y_win.col(i));
    CS.leftCols(cols).noalias() = C * S.leftCols(cols);
    J.block(row, 0, ny, cols) = r_inv_sqrt.asDiagonal() * CS.leftCols(cols);
    row += ny;
    if (i + 1 == length) break;
    kernel->ForwardJacobians(i, states.col(i).data(), u_win.col(i).data(), states.col(i + 1).data(), A.data(),
                             B.data());
    if (n > nx) states.col(i + 1).tail(n - nx) = states.col(i).tail(n - nx);
    S_next.leftCols(cols).noalias() = A * S.topRows(nx).leftCols(cols);
    S.topRows(nx).leftCols(cols) = S_next.leftCols(cols);
    if (process) {
      const Eigen::Map<const Eigen::VectorXd> w(z + n * (i + 1), n);
      states.col(i + 1) += w;
      S.block(0, n * (i + 1), n, n).setIdentity();
      r.segment(row, n) = q_inv_sqrt.cwiseProduct(w);
      J.block(row, n * (i + 1), n, n) = q_inv_sqrt.asDiagonal();
      row += n;
    }
  }
}

MheProblem::MheProblem(const issmpc::RecurrentModel& model, int max_window, bool process_noise, int disturbance_outputs)
    : impl_(std::make_unique<Impl>()) {
  if (max_window < 1) throw std::invalid_argument("MheProblem: max_window must be >= 1");
  Impl& p = *impl_;
  p.model = model.Clone();
  p.kernel = p.model->MakeHorizonKernel(max_window);
  p.nx = model.state_dim();
  p.ny = model.ny();
  p.nu = model.nu();
  p.n = p.nx + disturbance_outputs;
  p.max_window = max_window;
  p.process = process_noise;
  Eigen::MatrixXd c_chi;
  model.OutputMap(&c_chi, &p.b_y);
  p.C = Eigen::MatrixXd::Zero(p.ny, p.n);
  p.C.leftCols(p.nx) = c_chi;
  if (disturbance_outputs > 0) p.C.rightCols(disturbance_outputs).setIdentity();
  p.u_win = Eigen::MatrixXd::Zero(p.nu, max_window);
  p.y_win = Eigen::MatrixXd::Zero(p.ny, max_window);
  const int nz_max = process_noise ? p.n * max_window : p.n;
  for (int length = 1; length <= max_window; ++length) {
    const int nz = process_noise ? p.n * length : p.n;
    p.lo.emplace_back(Eigen::VectorXd::Constant(nz, -1.0));
    p.hi.emplace_back(Eigen::VectorXd::Constant(nz, 1.0));
  }
  p.r_given = Eigen::VectorXd::Ones(p.ny);
  p.q_given = Eigen::VectorXd::Ones(p.n);
  p.prior = Eigen::VectorXd::Zero(p.n);
  p.inv_given = Eigen::MatrixXd::Identity(p.n, p.n);
  p.Rescale();
  p.states.resize(p.n, max_window);
  p.out_res.resize(p.ny, max_window);
  p.A.resize(p.nx, p.nx);
  p.B.resize(p.nx, p.nu);
  p.S.resize(p.n, nz_max);
  p.S_next.resize(p.nx, nz_max);
  p.CS.resize(p.ny, nz_max);
  p.lambda.resize(p.n);
  p.adj_u.resize(p.nu);
  p.arrival.resize(p.n);
  p.dev.resize(p.n);
  p.e.resize(p.ny);
}

MheProblem::~MheProblem() = default;

int MheProblem::filter_dim() const { return impl_->n; }
int MheProblem::max_window() const { return impl_->max_window; }
int MheProblem::window() const { return impl_->length; }
bool MheProblem::process_noise() const { return impl_->process; }

void MheProblem::SetWeights(const Eigen::VectorXd& r_inv_sqrt, const Eigen::VectorXd& q_inv_sqrt) {
  impl_->r_given = r_inv_sqrt;
  impl_->q_given = q_inv_sqrt;
  impl_->Rescale();
}

void MheProblem::SetBounds(const Eigen::VectorXd& s_lower, const Eigen::VectorXd& s_upper,
                           const Eigen::VectorXd& w_bound) {
  Impl& p = *impl_;
  for (int length = 1; length <= p.max_window; ++length) {
    Eigen::VectorXd& lo = p.lo[static_cast<std::size_t>(length - 1)];
    Eigen::VectorXd& hi = p.hi[static_cast<std::size_t>(length - 1)];
    lo.head(p.n) = s_lower;
    hi.head(p.n) = s_upper;
    for (int i = 1; p.process && i < length; ++i) {
      lo.segment(p.n * i, p.n) = -w_bound;
      hi.segment(p.n * i, p.n) = w_bound;
    }
  }
}

void MheProblem::SetArrival(const Eigen::Ref<const Eigen::VectorXd>& prior, const Eigen::MatrixXd& inverse_factor) {
  impl_->prior = prior;
  impl_->inv_given = inverse_factor;
  impl_->Rescale();
}

bool MheProblem::Push(const Eigen::VectorXd& u, const Eigen::VectorXd& y) {
  Impl& p = *impl_;
  const bool full = p.length == p.max_window;
  if (full) {
    for (int i = 0; i + 1 < p.max_window; ++i) {  // oldest out, in increasing order: no overlap
      p.u_win.col(i) = p.u_win.col(i + 1);
      p.y_win.col(i) = p.y_win.col(i + 1);
    }
  } else {
    ++p.length;
  }
  p.u_win.col(p.length - 1) = u;
  p.y_win.col(p.length - 1) = y;
  return full;
}

void MheProblem::Clear() { impl_->length = 0; }

const Eigen::Ref<const Eigen::VectorXd> MheProblem::oldest_input() const { return impl_->u_win.col(0); }
const Eigen::MatrixXd& MheProblem::output_matrix() const { return impl_->C; }

void MheProblem::LastState(const double* z, Eigen::Ref<Eigen::VectorXd> s_last) {
  impl_->Rollout(z);
  s_last = impl_->states.col(impl_->length - 1);
}

void MheProblem::SecondState(const double* z, Eigen::Ref<Eigen::VectorXd> s_second) {
  if (impl_->length < 2) throw std::logic_error("MheProblem::SecondState needs a window of >= 2 samples");
  impl_->Rollout(z);
  s_second = impl_->states.col(1);
}

int MheProblem::num_variables() const { return impl_->num_variables(); }
int MheProblem::num_residuals() const { return impl_->num_residuals(); }
const Eigen::VectorXd& MheProblem::lower() const { return impl_->lo[static_cast<std::size_t>(impl_->length - 1)]; }
const Eigen::VectorXd& MheProblem::upper() const { return impl_->hi[static_cast<std::size_t>(impl_->length - 1)]; }

double MheProblem::Cost(const double* z, double* gradient) {
  impl_->Rollout(z);
  const double f = impl_->CostAfterRollout(z);
  if (gradient != nullptr) impl_->Gradient(z, gradient);
  return f;
}

void MheProblem::Residuals(const double* z, double* residuals, double* jacobian_row_major) {
  Impl& p = *impl_;
  if (jacobian_row_major != nullptr) {
    p.Jacobian(z, residuals, jacobian_row_major);
    return;
  }
  p.Rollout(z);
  p.CostAfterRollout(z);
  Eigen::Map<Eigen::VectorXd> r(residuals, p.num_residuals());
  r.head(p.n) = p.arrival;
  int row = p.n;
  for (int i = 0; i < p.length; ++i) {
    r.segment(row, p.ny) = p.out_res.col(i);
    row += p.ny;
    if (p.process && i + 1 < p.length) {
      r.segment(row, p.n) = p.q_inv_sqrt.cwiseProduct(Eigen::Map<const Eigen::VectorXd>(z + p.n * (i + 1), p.n));
      row += p.n;
    }
  }
}

void MheProblem::Hessian(const double* /*z*/, double* /*hessian_row_major*/) {
  throw std::logic_error("observer mhe: the window's NLP offers the Gauss-Newton Hessian only");
}

}  // namespace issmpc_mhe

// The Elman network's free-run loss and its derivatives (rnn_sequence.h, docs/models.md#rnn-training).
#include "rnn_sequence.h"

#include <stdexcept>
#include <string>

namespace issmpc_rnn {
namespace {

using RowMajorMap = Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>;

void CheckRun(const RnnNetwork& net, const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target, int washout,
              const Eigen::VectorXd& x0) {
  const Eigen::Index T = u.rows();
  if (u.cols() != net.nu() || y_target.cols() != net.ny() || y_target.rows() != T || x0.size() != net.nx() ||
      washout < 0 || washout >= T) {
    throw std::invalid_argument("RnnSequenceEvaluator: got u " + std::to_string(u.rows()) + " × " +
                                std::to_string(u.cols()) + ", y " + std::to_string(y_target.rows()) + " × " +
                                std::to_string(y_target.cols()) + ", x0 of " + std::to_string(x0.size()) +
                                ", washout " + std::to_string(washout) + " for n_x = " + std::to_string(net.nx()) +
                                ", n_u = " + std::to_string(net.nu()) + ", n_y = " + std::to_string(net.ny()) +
                                " (allowed: T × n_u, T × n_y, n_x, 0 <= washout < T)");
  }
}

}  // namespace

void RnnSequenceEvaluator::Forward(const RnnNetwork& net, const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target,
                                   int washout, const Eigen::VectorXd& x0) {
  CheckRun(net, u, y_target, washout, x0);
  const Eigen::Index T = u.rows();
  ut_ = u.transpose();  // resizing to the size it has does not allocate
  x_.resize(net.nx(), T);
  e_.resize(net.ny(), T);
  x_.col(0) = x0;
  for (Eigen::Index k = 0; k + 1 < T; ++k) net.Step(x_.col(k), ut_.col(k), x_.col(k + 1));
  e_.leftCols(washout).setZero();
  for (Eigen::Index k = washout; k < T; ++k) {
    e_.col(k) = net.b_y - y_target.row(k).transpose();
    e_.col(k).noalias() += net.C * x_.col(k);
  }
}

double RnnSequenceEvaluator::Mse(const RnnNetwork& net, const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target,
                                 int washout, const Eigen::VectorXd& x0, Eigen::VectorXd* gradient) {
  Forward(net, u, y_target, washout, x0);
  const double scale = 1.0 / (static_cast<double>(net.ny()) * static_cast<double>(u.rows() - washout));
  if (gradient != nullptr) {
    if (gradient->size() != net.num_params()) {
      throw std::invalid_argument("RnnSequenceEvaluator::Mse: the gradient has " + std::to_string(gradient->size()) +
                                  " entries, the network " + std::to_string(net.num_params()) + " parameters");
    }
    BackPropagate(net, scale, gradient->data());
  }
  return scale * e_.squaredNorm();
}

void RnnSequenceEvaluator::BackPropagate(const RnnNetwork& net, double scale, double* gradient) {
  // λ(k) = ∂MSE/∂x(k) = 2·scale·Cᵀ e(k) + Uᵀ g(k), g(k) = D(k) λ(k+1), D(k) = diag(1 − x(k+1)²);
  // x(k) moves MSE through y(k) and through x(k+1) = tanh(W u(k) + U x(k) + b).
  const int T = static_cast<int>(x_.cols()), nx = net.nx(), ny = net.ny();
  Eigen::Map<Eigen::MatrixXd> g_C(gradient + net.offset_C(), ny, nx);
  Eigen::Map<Eigen::VectorXd> g_by(gradient + net.offset_by(), ny);
  lambda_.setZero(nx);
  g_.resize(nx);
  for (int k = T - 1; k >= 0; --k) {
    if (k + 1 < T) {
      g_ = ((1.0 - x_.col(k + 1).array().square()) * lambda_.array()).matrix();
      net.AddParamVjp(x_.col(k), ut_.col(k), g_, gradient);
      lambda_.noalias() = net.U.transpose() * g_;
    }
    lambda_.noalias() += (2.0 * scale) * (net.C.transpose() * e_.col(k));
    g_C.noalias() += (2.0 * scale) * (e_.col(k) * x_.col(k).transpose());
    g_by += (2.0 * scale) * e_.col(k);
  }
}

void RnnSequenceEvaluator::Residuals(const RnnNetwork& net, const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target,
                                     int washout, const Eigen::VectorXd& x0, double* residuals,
                                     double* jacobian_row_major) {
  Forward(net, u, y_target, washout, x0);
  const int T = static_cast<int>(u.rows()), ny = net.ny();
  for (int k = washout; k < T; ++k) Eigen::Map<Eigen::VectorXd>(residuals + (k - washout) * ny, ny) = e_.col(k);
  if (jacobian_row_major == nullptr) return;
  s_.setZero(net.nx(), net.offset_C());  // S(0) = 0: x(0) is given
  s_next_.resize(net.nx(), net.offset_C());
  d_.resize(net.nx());
  for (int k = 0; k < T; ++k) {
    if (k >= washout) {
      JacobianRows(net, k, jacobian_row_major + static_cast<std::ptrdiff_t>(k - washout) * ny * net.num_params());
    }
    if (k + 1 < T) PropagateSensitivity(net, k);
  }
}

void RnnSequenceEvaluator::JacobianRows(const RnnNetwork& net, int k, double* rows) const {
  // e(k) = C x(k) + b_y − y(k): ∂e/∂θ_step = C S(k), ∂e_i/∂C_ij = x_j(k), ∂e_i/∂b_y,i = 1.
  const int nx = net.nx(), ny = net.ny(), P = net.num_params(), n_step = net.offset_C();
  RowMajorMap J(rows, ny, P);
  J.leftCols(n_step).noalias() = net.C * s_;
  J.rightCols(P - n_step).setZero();
  for (int i = 0; i < ny; ++i) {
    for (int j = 0; j < nx; ++j) J(i, net.offset_C() + i + j * ny) = x_(j, k);
    J(i, net.offset_by() + i) = 1.0;
  }
}

void RnnSequenceEvaluator::PropagateSensitivity(const RnnNetwork& net, int k) {
  const int nx = net.nx(), nu = net.nu();
  s_next_.noalias() = net.U * s_;
  for (int i = 0; i < nx; ++i) {  // ∂a_i/∂W_ij = u_j(k), ∂a_i/∂U_ij = x_j(k), ∂a_i/∂b_i = 1
    for (int j = 0; j < nu; ++j) s_next_(i, net.offset_W() + i + j * nx) += ut_(j, k);
    for (int j = 0; j < nx; ++j) s_next_(i, net.offset_U() + i + j * nx) += x_(j, k);
    s_next_(i, net.offset_b() + i) += 1.0;
  }
  d_ = (1.0 - x_.col(k + 1).array().square()).matrix();
  s_next_.array().colwise() *= d_.array();  // D(k), row by row
  s_.swap(s_next_);
}

}  // namespace issmpc_rnn

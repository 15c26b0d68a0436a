// The Elman network's step, Jacobians and vector–Jacobian products (rnn_network.h,
// docs/models.md#rnn). Every work vector is a StateBuffer (inline storage), so nothing here allocates.
#include "rnn_network.h"

#include <cmath>
#include <stdexcept>
#include <string>

#include "issmpc/rng.h"

namespace issmpc_rnn {
namespace {

/// a = W u + U x + b, the pre-activation of the state update.
void PreActivation(const RnnNetwork& n, const Eigen::Ref<const Eigen::VectorXd>& x,
                   const Eigen::Ref<const Eigen::VectorXd>& u, StateBuffer* a) {
  *a = n.b;
  a->noalias() += n.U * x;
  a->noalias() += n.W * u;
}

}  // namespace

RnnNetwork::RnnNetwork(int nx, int nu, int ny) {
  if (nx < 1 || nx > kMaxStates || nu < 1 || ny < 1) {
    throw std::invalid_argument("RnnNetwork: sizes n_x = " + std::to_string(nx) + ", n_u = " + std::to_string(nu) +
                                ", n_y = " + std::to_string(ny) +
                                " (allowed: 1 <= n_x <= " + std::to_string(kMaxStates) + ", n_u >= 1, n_y >= 1)");
  }
  W.setZero(nx, nu);
  U.setZero(nx, nx);
  b.setZero(nx);
  C.setZero(ny, nx);
  b_y.setZero(ny);
}

RnnNetwork RnnNetwork::Random(int nx, int nu, int ny, std::uint64_t seed) {
  RnnNetwork n(nx, nu, ny);
  issmpc::Rng rng(seed, 0x2E11);  // the rnn class's own stream of the seed
  const double s = 1.0 / std::sqrt(static_cast<double>(nx));
  auto fill = [&](auto& m) {
    for (Eigen::Index c = 0; c < m.cols(); ++c)
      for (Eigen::Index r = 0; r < m.rows(); ++r) m(r, c) = rng.Uniform(-s, s);
  };
  fill(n.W);
  fill(n.U);
  fill(n.b);
  fill(n.C);
  return n;
}

void RnnNetwork::GetParams(double* theta) const {
  Eigen::Map<Eigen::MatrixXd>(theta + offset_W(), nx(), nu()) = W;
  Eigen::Map<Eigen::MatrixXd>(theta + offset_U(), nx(), nx()) = U;
  Eigen::Map<Eigen::VectorXd>(theta + offset_b(), nx()) = b;
  Eigen::Map<Eigen::MatrixXd>(theta + offset_C(), ny(), nx()) = C;
  Eigen::Map<Eigen::VectorXd>(theta + offset_by(), ny()) = b_y;
}

void RnnNetwork::SetParams(const double* theta) {
  W = Eigen::Map<const Eigen::MatrixXd>(theta + offset_W(), nx(), nu());
  U = Eigen::Map<const Eigen::MatrixXd>(theta + offset_U(), nx(), nx());
  b = Eigen::Map<const Eigen::VectorXd>(theta + offset_b(), nx());
  C = Eigen::Map<const Eigen::MatrixXd>(theta + offset_C(), ny(), nx());
  b_y = Eigen::Map<const Eigen::VectorXd>(theta + offset_by(), ny());
}

bool RnnNetwork::AllFinite() const {
  return W.allFinite() && U.allFinite() && b.allFinite() && C.allFinite() && b_y.allFinite();
}

void RnnNetwork::Step(const Eigen::Ref<const Eigen::VectorXd>& x, const Eigen::Ref<const Eigen::VectorXd>& u,
                      Eigen::Ref<Eigen::VectorXd> x_next) const {
  StateBuffer a;
  PreActivation(*this, x, u, &a);
  x_next = a.array().tanh().matrix();
}

void RnnNetwork::StepJacobians(const Eigen::Ref<const Eigen::VectorXd>& x, const Eigen::Ref<const Eigen::VectorXd>& u,
                               Eigen::Ref<Eigen::VectorXd> x_next, Eigen::Ref<Eigen::MatrixXd> d_x,
                               Eigen::Ref<Eigen::MatrixXd> d_u) const {
  StateBuffer a;
  PreActivation(*this, x, u, &a);
  x_next = a.array().tanh().matrix();
  StateBuffer d = (1.0 - x_next.array().square()).matrix();  // tanh'(a) = 1 − tanh²(a)
  d_x.noalias() = d.asDiagonal() * U;
  d_u.noalias() = d.asDiagonal() * W;
}

void RnnNetwork::Output(const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Ref<Eigen::VectorXd> y) const {
  y = b_y;
  y.noalias() += C * x;
}

void RnnNetwork::AddParamVjp(const Eigen::Ref<const Eigen::VectorXd>& x, const Eigen::Ref<const Eigen::VectorXd>& u,
                             const Eigen::Ref<const Eigen::VectorXd>& g, double* grad_step) const {
  // a = W u + U x + b: ∂a_i/∂W_ij = u_j, ∂a_i/∂U_ij = x_j, ∂a_i/∂b_i = 1.
  Eigen::Map<Eigen::MatrixXd>(grad_step + offset_W(), nx(), nu()).noalias() += g * u.transpose();
  Eigen::Map<Eigen::MatrixXd>(grad_step + offset_U(), nx(), nx()).noalias() += g * x.transpose();
  Eigen::Map<Eigen::VectorXd>(grad_step + offset_b(), nx()) += g;
}

void RnnNetwork::StepVjp(const Eigen::Ref<const Eigen::VectorXd>& x, const Eigen::Ref<const Eigen::VectorXd>& u,
                         const Eigen::Ref<const Eigen::VectorXd>& lambda, Eigen::Ref<Eigen::VectorXd> grad_step,
                         Eigen::Ref<Eigen::VectorXd> lambda_x, Eigen::Ref<Eigen::VectorXd> lambda_u) const {
  StateBuffer g;
  PreActivation(*this, x, u, &g);
  g = ((1.0 - g.array().tanh().square()) * lambda.array()).matrix();  // g = D λ, D = diag(1 − x⁺²)
  AddParamVjp(x, u, g, grad_step.data());
  lambda_x.noalias() = U.transpose() * g;
  lambda_u.noalias() = W.transpose() * g;
}

}  // namespace issmpc_rnn

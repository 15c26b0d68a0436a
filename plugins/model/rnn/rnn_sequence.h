#pragma once
// The free-run loss of the Elman network (rnn_network.h) and its derivatives in θ, for the trainers
// (issmpc/trainer.h): the MSE with its gradient by back-propagation through time, the residuals
// with their Jacobian by forward sensitivities. The work arrays are members, sized on the first
// call of a shape and reused, so the per-step loops never allocate.
#include <Eigen/Core>

#include "rnn_network.h"

namespace issmpc_rnn {

class RnnSequenceEvaluator {
 public:
  /// MSE = (1 / (n_y (T − washout))) Σ_{k ≥ washout} ‖y(k) − y_target(k)‖² of the free run from x0
  /// over u (T × n_u), y(k) = C x(k) + b_y; if `gradient` is given (size num_params), adds ∂MSE/∂θ.
  /// std::invalid_argument when the sizes do not fit the network or washout is not in [0, T).
  double Mse(const RnnNetwork& net, const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target, int washout,
             const Eigen::VectorXd& x0, Eigen::VectorXd* gradient);
  /// Residuals y(k) − y_target(k), k ≥ washout (n_y per sample), into `residuals` and, if
  /// `jacobian_row_major` is not null, their Jacobian in θ ((T − washout) n_y × num_params, row-major).
  void Residuals(const RnnNetwork& net, const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target, int washout,
                 const Eigen::VectorXd& x0, double* residuals, double* jacobian_row_major);

 private:
  /// The free run x(0..T−1) into x_ and the residuals e(k) into e_ (0 before the washout).
  void Forward(const RnnNetwork& net, const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target, int washout,
               const Eigen::VectorXd& x0);
  /// Adds ∂MSE/∂θ of the run in x_, e_ (MSE = scale · Σ‖e(k)‖²).
  void BackPropagate(const RnnNetwork& net, double scale, double* gradient);
  /// The rows of sample k of the residual Jacobian, from the sensitivity S(k) = ∂x(k)/∂θ in s_.
  void JacobianRows(const RnnNetwork& net, int k, double* rows) const;
  /// s_ ← S(k+1) = D(k) (U S(k) + ∂a/∂θ at x(k)), a = W u + U x + b, D(k) = diag(1 − x(k+1)²).
  void PropagateSensitivity(const RnnNetwork& net, int k);

  Eigen::MatrixXd ut_;          ///< n_u × T: the inputs as columns (contiguous for the step)
  Eigen::MatrixXd x_;           ///< n_x × T: the states
  Eigen::MatrixXd e_;           ///< n_y × T: the residuals, 0 before the washout
  Eigen::MatrixXd s_, s_next_;  ///< n_x × offset_C(): ∂x(k)/∂θ, θ's step part (C, b_y do not move x)
  Eigen::VectorXd lambda_, g_;  ///< n_x: the adjoint ∂MSE/∂x(k) and D(k) λ(k+1)
  Eigen::VectorXd d_;           ///< n_x: the diagonal of D(k)
};

}  // namespace issmpc_rnn

#pragma once
// The loss and derivatives of one free run of the LSTM (eq. model:lstm in lstm.h), used by
// TrainingProblem (training.cpp) and by the `lstm` model plugin's sequence evaluator (model.h).
#include <Eigen/Core>

#include "issmpc/lstm.h"

namespace issmpc {

/// Loss and derivatives of one free-run experiment, for TrainingProblem. Holds preallocated work arrays
/// (sized on first use for the longest experiment), so repeated calls do not allocate.
class LstmSequenceEvaluator {
 public:
  /// MSE = (1 / (n_y · (T − washout))) Σ_{k ≥ washout} ‖y(k) − y_target(k)‖² of the free run from
  /// (x0, ξ0) over u; if `gradient` is given (size num_params), adds ∂MSE/∂θ to it (BPTT).
  double Mse(const LstmModel& model, const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target, int washout,
             const Eigen::VectorXd& x0, const Eigen::VectorXd& xi0, Eigen::VectorXd* gradient);

  /// Residuals e(k) = y(k) − y_target(k) for k ≥ washout (stacked, n_y per sample) and, if given,
  /// their Jacobian ∂e/∂θ ((T − washout)·n_y × num_params, row-major order of samples) by forward
  /// sensitivities. `residuals` and `jacobian` must point at preallocated storage of that size.
  void Residuals(const LstmModel& model, const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target, int washout,
                 const Eigen::VectorXd& x0, const Eigen::VectorXd& xi0, double* residuals, double* jacobian_row_major);

 private:
  void Resize(const LstmModel& model, int T);
  /// Transition k of Mse's forward pass: the gates (kept for the backward pass) and x(k+1), ξ(k+1).
  void ForwardTransition(const LstmModel& model, const Eigen::MatrixXd& u, int k);
  /// Mse's backward pass (BPTT): adds ∂MSE/∂θ to *gradient; c = 1 / (n_y (T − washout)).
  void Backward(const LstmModel& model, const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target, int washout,
                double c, Eigen::VectorXd* gradient);
  // Trajectory storage, one column per step.
  Eigen::MatrixXd x_, xi_, gates_, tanh_x_;
  Eigen::MatrixXd sx_, sxi_, sz_;
  Eigen::VectorXd ax_, axi_, az_, ey_;
  int cap_T_ = -1, cap_nx_ = -1, cap_nu_ = -1, cap_ny_ = -1;
};

}  // namespace issmpc

#pragma once
// The loss and derivatives of one free run of the GRU (gru.h), the counterpart of
// LstmSequenceEvaluator (lstm_sequence.h): what the `gru` model plugin's sequence evaluator runs.
#include <Eigen/Core>

#include "issmpc/gru.h"

namespace issmpc {

/// Throws std::invalid_argument, naming `where` (the caller) and the block, when W, U, b, C or
/// b_y do not have the shapes of the model's n_x, n_u, n_y (the weights are public members).
void RequireGruWeightShapes(const GruModel& model, const char* where);

/// Loss and derivatives of one free-run experiment. Holds preallocated work arrays (sized on first use
/// for the longest experiment), so repeated calls do not allocate. Not for concurrent calls on one
/// evaluator. Sizes that do not fit the model, and washout ∉ [0, T), throw std::invalid_argument.
class GruSequenceEvaluator {
 public:
  /// MSE = (1 / (n_y · (T − washout))) Σ_{k ≥ washout} ‖y(k) − y_target(k)‖² of the free run from x0
  /// over u (T × n_u), y(k) = C x(k) + b_y; if `gradient` is given (size num_params), adds ∂MSE/∂θ to
  /// it (back-propagation through time).
  double Mse(const GruModel& model, const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target, int washout,
             const Eigen::VectorXd& x0, Eigen::VectorXd* gradient);

  /// Residuals e(k) = y(k) − y_target(k) for k ≥ washout (stacked, n_y per sample) and, if given,
  /// their Jacobian ∂e/∂θ ((T − washout)·n_y × num_params, row-major order of samples) by forward
  /// sensitivities. `residuals` and `jacobian_row_major` must point at preallocated storage of that size.
  void Residuals(const GruModel& model, const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target, int washout,
                 const Eigen::VectorXd& x0, double* residuals, double* jacobian_row_major);

 private:
  void Prepare(const GruModel& model, const Eigen::MatrixXd& u, const Eigen::MatrixXd& y_target, int washout,
               const Eigen::VectorXd& x0, const char* what);
  /// One transition x → x⁺ at input row k of u: fills z, f, r (gates, 3n) and h = f ∘ x.
  void Forward(const GruModel& model, const Eigen::MatrixXd& u, int k, const Eigen::Ref<const Eigen::VectorXd>& x,
               Eigen::Ref<Eigen::VectorXd> gates, Eigen::Ref<Eigen::VectorXd> x_next);
  void Backward(const GruModel& model, const Eigen::MatrixXd& u, int k, Eigen::VectorXd* gradient);
  void PropagateSensitivities(const GruModel& model, const Eigen::MatrixXd& u, int k);

  Eigen::MatrixXd x_, gates_;  // x(k) (n × (T+1)) and [z; f; r] of transition k (3n × T)
  Eigen::MatrixXd s_, sa_, sh_;  // ∂x/∂θ_d (n × p_d), ∂[a_z; a_f; a_r]/∂θ_d (3n × p_d), ∂h/∂θ_d (n × p_d)
  Eigen::VectorXd lambda_, lambda_h_, delta_, h_, ey_;  // adjoints, gate adjoints, f ∘ x, output error
  int cap_T_ = -1, cap_nx_ = -1, cap_nu_ = -1, cap_ny_ = -1;
};

}  // namespace issmpc

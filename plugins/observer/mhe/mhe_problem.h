#pragma once
// observer/mhe: the moving-horizon estimation problem of one window as a bound-constrained least-squares
// NLP (issmpc/mpc.h's MpcNlp), so that every `mpc_solver` plugin solves it. Normalised units throughout.
//
// The window holds the L ≤ M latest samples t₀ … t₀+L−1 (inputs u_i, measurements y_i, i = 0..L−1) of
// the filter state s = [χ; d] (d: the offset-free output disturbance, only when enabled; n_s entries):
//   s_{i+1} = F(s_i, u_i) + w_i,  F([χ; d], u) = [f(χ, u); d],  y_i = C_s s_i + b_y + v_i,  C_s = [C_χ  I],
// with decision variables z = [s₀; w₀; …; w_{L−2}] (process noise; single shooting) or z = s₀ (the
// window's initial state only, w ≡ 0), and the cost
//   f(z) = ‖L_P⁻¹ (s₀ − s̄₀)‖² + Σ_{i=0}^{L−1} ‖R^{−1/2} (C_s s_i + b_y − y_i)‖² + Σ_{i=0}^{L−2} ‖Q^{−1/2} w_i‖²
// (the arrival cost with prior s̄₀ and covariance P = L_P L_Pᵀ; R, Q diagonal), the negative log-likelihood
// of the Gaussian model up to a factor ½ and a constant (docs/design-notes/mhe.md). Residuals r, in this
// order: L_P⁻¹(s₀ − s̄₀); then per sample i the output residual and, for i < L−1, Q^{−1/2} w_i. All of them
// are multiplied by 1/w_max, w_max the largest entry of the weights R^{−1/2}, Q^{−1/2} and diag L_P⁻¹: the
// minimiser is the same, and a solver's gradient tolerance then measures steps in the state's units rather
// than in units of the weights (Q^{−1/2} = 10³ and L_P⁻¹ ≈ 3·10³ at the defaults make the Hessian of the
// unscaled cost ≈ 10⁷, whose converged gradients of 10⁻⁵ failed a tolerance of 10⁻⁸;
// docs/design-notes/mhe.md). Cost() is f(z) of the scaled residuals.
// Gradient by the adjoint recursion through the model's horizon kernel; Jacobian by forward
// sensitivities; Gauss–Newton only (has_exact_hessian() is false). Bounds: s₀ in the model's invariant
// box, w_i within the box's width (MheBounds). Every work array is sized in the constructor for M: no
// call allocates.
#include <memory>

#include <Eigen/Core>

#include "issmpc/model.h"
#include "issmpc/mpc.h"

namespace issmpc_mhe {

/// The NLP of one MHE window.
class MheProblem final : public issmpc::MpcNlp {
 public:
  /// For `model` (copied), windows of up to `max_window` ≥ 1 samples, process noise as decisions or
  /// not, and `disturbance_outputs` entries of d (0: none, or n_y).
  MheProblem(const issmpc::RecurrentModel& model, int max_window, bool process_noise, int disturbance_outputs);
  ~MheProblem() override;
  MheProblem(const MheProblem&) = delete;
  MheProblem& operator=(const MheProblem&) = delete;

  int filter_dim() const;  ///< n_s = state_dim (+ n_y with d)
  int max_window() const;
  int window() const;  ///< L: the samples in the window now
  bool process_noise() const;
  /// Weights: R^{−1/2} (n_y), Q^{−1/2} (n_s; unused without process noise), and the box bounds of s
  /// (n_s each, finite) and of each w_i (±w_bound, n_s).
  void SetWeights(const Eigen::VectorXd& r_inv_sqrt, const Eigen::VectorXd& q_inv_sqrt);
  void SetBounds(const Eigen::VectorXd& s_lower, const Eigen::VectorXd& s_upper, const Eigen::VectorXd& w_bound);
  /// The arrival cost: prior s̄₀ (n_s) and L_P⁻¹ (n_s × n_s, lower triangular).
  void SetArrival(const Eigen::Ref<const Eigen::VectorXd>& prior, const Eigen::MatrixXd& inverse_factor);
  /// Appends (u, y) as the window's newest sample; when the window is full (L = M) the oldest one
  /// leaves it first. Returns true when one left (the arrival cost must then move: SetArrival).
  bool Push(const Eigen::VectorXd& u, const Eigen::VectorXd& y);
  /// Empties the window.
  void Clear();
  /// The window's oldest input u₀ (before Push removes it).
  const Eigen::Ref<const Eigen::VectorXd> oldest_input() const;
  /// C_s = [C_χ  I] (n_y × n_s): y = C_s s + b_y.
  const Eigen::MatrixXd& output_matrix() const;
  /// s_{L−1}(z), the estimate at the window's newest sample (n_s).
  void LastState(const double* z, Eigen::Ref<Eigen::VectorXd> s_last);
  /// s₁(z) (n_s): the state at the second sample, the next window's start (L ≥ 2).
  void SecondState(const double* z, Eigen::Ref<Eigen::VectorXd> s_second);

  int num_variables() const override;
  int num_residuals() const override;
  const Eigen::VectorXd& lower() const override;
  const Eigen::VectorXd& upper() const override;
  double Cost(const double* z, double* gradient) override;
  void Residuals(const double* z, double* residuals, double* jacobian_row_major) override;
  void Hessian(const double* z, double* hessian_row_major) override;
  bool has_exact_hessian() const override { return false; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace issmpc_mhe

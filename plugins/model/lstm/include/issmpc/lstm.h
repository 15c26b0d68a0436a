#pragma once
// The LSTM network of the paper, eq. (model:lstm):
//   x⁺ = σ_g(W_f u + U_f ξ + b_f) ∘ x + σ_g(W_i u + U_i ξ + b_i) ∘ σ_c(W_c u + U_c ξ + b_c)
//   ξ⁺ = σ_g(W_o u + U_o ξ + b_o) ∘ σ_c(x⁺)
//   y  = C ξ + b_y
// with σ_g the logistic function and σ_c = tanh. The state is χ = [x; ξ] (2 n_x). The output at step
// k is read from ξ(k) before u(k) is applied (no direct feedthrough), which matches the plant's
// sampling convention (simulation.h). Everything here works in normalised units (u, y ∈ [−1, 1]).
//
// Exact derivatives: the loss gradient by back-propagation through time, the residual Jacobian by
// forward sensitivities, the step Jacobians for observers and MPC. tests/lstm_test.cpp checks each
// against finite differences.
#include <string>

#include <Eigen/Core>

namespace issmpc {

/// Gate blocks in the stacked weights: rows [k·n_x, (k+1)·n_x) of W, U, b.
enum LstmGate { kGateF = 0, kGateI = 1, kGateO = 2, kGateC = 3 };

class LstmModel {
 public:
  LstmModel() = default;
  LstmModel(int nx, int nu, int ny);

  int nx() const { return nx_; }
  int nu() const { return nu_; }
  int ny() const { return ny_; }
  int state_dim() const { return 2 * nx_; }

  // Weights. Stacked gates [f; i; o; c] (see LstmGate): W is 4n_x × n_u, U is 4n_x × n_x, b is 4n_x.
  Eigen::MatrixXd W, U;
  Eigen::VectorXd b;
  Eigen::MatrixXd C;    ///< n_y × n_x
  Eigen::VectorXd b_y;  ///< n_y

  /// Gate block of W / U / b.
  Eigen::Block<Eigen::MatrixXd> Wg(LstmGate g) { return W.middleRows(g * nx_, nx_); }
  Eigen::Block<const Eigen::MatrixXd> Wg(LstmGate g) const { return W.middleRows(g * nx_, nx_); }
  Eigen::Block<Eigen::MatrixXd> Ug(LstmGate g) { return U.middleRows(g * nx_, nx_); }
  Eigen::Block<const Eigen::MatrixXd> Ug(LstmGate g) const { return U.middleRows(g * nx_, nx_); }
  Eigen::VectorBlock<Eigen::VectorXd> bg(LstmGate g) { return b.segment(g * nx_, nx_); }
  Eigen::VectorBlock<const Eigen::VectorXd> bg(LstmGate g) const { return b.segment(g * nx_, nx_); }

  // Parameter vector θ = [vec(W); vec(U); b; vec(C); b_y] (column-major vec), for trainers.
  int num_params() const;
  void GetParams(double* theta) const;
  void SetParams(const double* theta);
  Eigen::VectorXd params() const;
  /// Offsets of each block inside θ.
  int offset_W() const { return 0; }
  int offset_U() const { return 4 * nx_ * nu_; }
  int offset_b() const { return offset_U() + 4 * nx_ * nx_; }
  int offset_C() const { return offset_b() + 4 * nx_; }
  int offset_by() const { return offset_C() + ny_ * nx_; }

  bool AllFinite() const;

  /// One step: (x, ξ, u) → (x⁺, ξ⁺). Allocation-free. Aliasing in/out is allowed.
  void Step(const Eigen::Ref<const Eigen::VectorXd>& x, const Eigen::Ref<const Eigen::VectorXd>& xi,
            const Eigen::Ref<const Eigen::VectorXd>& u, Eigen::Ref<Eigen::VectorXd> x_next,
            Eigen::Ref<Eigen::VectorXd> xi_next) const;
  /// Same on the stacked state χ = [x; ξ].
  void StepState(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::Ref<const Eigen::VectorXd>& u,
                 Eigen::Ref<Eigen::VectorXd> chi_next) const;
  /// One step with its Jacobians ∂χ⁺/∂χ (2n_x × 2n_x) and ∂χ⁺/∂u (2n_x × n_u).
  void StepJacobians(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::Ref<const Eigen::VectorXd>& u,
                     Eigen::Ref<Eigen::VectorXd> chi_next, Eigen::Ref<Eigen::MatrixXd> d_chi,
                     Eigen::Ref<Eigen::MatrixXd> d_u) const;
  /// y = C ξ + b_y.
  void Output(const Eigen::Ref<const Eigen::VectorXd>& xi, Eigen::Ref<Eigen::VectorXd> y) const;

  /// Free run from (x0, ξ0) over u (T × n_u): returns y (T × n_y) with y(k) = C ξ(k) + b_y.
  Eigen::MatrixXd Simulate(const Eigen::MatrixXd& u, const Eigen::VectorXd& x0, const Eigen::VectorXd& xi0) const;

  /// Random weights and biases, uniform in [−scale, scale] (seeded; default scale 1/√n_x), b_y = 0.
  static LstmModel Random(int nx, int nu, int ny, std::uint64_t seed, double scale = -1.0);

  // ---- Stacking: one step's vector–Jacobian products, for a layer of a deep network (model.h) ----
  /// Given λ = ∂L/∂χ⁺ at (χ, u): adds (∂χ⁺/∂θ)ᵀ λ to grad_theta (θ's first offset_C() entries: W, U,
  /// b), writes (∂χ⁺/∂χ)ᵀ λ to lambda_chi and (∂χ⁺/∂u)ᵀ λ to lambda_u. Allocation-free (up to the
  /// stack buffer of Step); the outputs must not alias λ.
  void StepVjp(const Eigen::Ref<const Eigen::VectorXd>& chi, const Eigen::Ref<const Eigen::VectorXd>& u,
               const Eigen::Ref<const Eigen::VectorXd>& lambda, Eigen::Ref<Eigen::VectorXd> grad_theta,
               Eigen::Ref<Eigen::VectorXd> lambda_chi, Eigen::Ref<Eigen::VectorXd> lambda_u) const;

 private:
  int nx_ = 0, nu_ = 0, ny_ = 0;
};

}  // namespace issmpc

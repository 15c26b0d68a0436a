#pragma once
// The state-space GRU (Bonassi, Farina, Scattolini, "On the stability properties of Gated Recurrent
// Units neural networks", Systems & Control Letters 157, 2021; docs/models.md):
//   z  = σ(W_z u + U_z x + b_z)            update gate
//   f  = σ(W_f u + U_f x + b_f)            reset ("forget") gate
//   r  = tanh(W_r u + U_r (f ∘ x) + b_r)   candidate
//   x⁺ = z ∘ x + (1 − z) ∘ r
//   y  = C x + b_y
// The state is χ = x (n_x). As for the LSTM, y(k) is read from x(k) before u(k) is applied (no direct
// feedthrough), and everything works in normalised units (u, y ∈ [−1, 1]). The invariant set is the
// unit box ‖x‖∞ ≤ 1: x⁺ is a convex combination of x and r ∈ (−1, 1).
#include <cstdint>

#include <Eigen/Core>

namespace issmpc {

/// Gate blocks in the stacked weights: rows [k·n_x, (k+1)·n_x) of W, U, b.
enum GruGate { kGruGateZ = 0, kGruGateF = 1, kGruGateR = 2 };

class GruModel {
 public:
  GruModel() = default;
  GruModel(int nx, int nu, int ny);

  int nx() const { return nx_; }
  int nu() const { return nu_; }
  int ny() const { return ny_; }
  int state_dim() const { return nx_; }

  // Weights. Stacked gates [z; f; r] (see GruGate): W is 3n_x × n_u, U is 3n_x × n_x, b is 3n_x.
  Eigen::MatrixXd W, U;
  Eigen::VectorXd b;
  Eigen::MatrixXd C;    ///< n_y × n_x
  Eigen::VectorXd b_y;  ///< n_y

  Eigen::Block<Eigen::MatrixXd> Wg(GruGate g) { return W.middleRows(g * nx_, nx_); }
  Eigen::Block<const Eigen::MatrixXd> Wg(GruGate g) const { return W.middleRows(g * nx_, nx_); }
  Eigen::Block<Eigen::MatrixXd> Ug(GruGate g) { return U.middleRows(g * nx_, nx_); }
  Eigen::Block<const Eigen::MatrixXd> Ug(GruGate g) const { return U.middleRows(g * nx_, nx_); }
  Eigen::VectorBlock<Eigen::VectorXd> bg(GruGate g) { return b.segment(g * nx_, nx_); }
  Eigen::VectorBlock<const Eigen::VectorXd> bg(GruGate g) const { return b.segment(g * nx_, nx_); }

  // Parameter vector θ = [vec(W); vec(U); b; vec(C); b_y] (column-major vec), as LstmModel's.
  int num_params() const;
  void GetParams(double* theta) const;
  void SetParams(const double* theta);
  Eigen::VectorXd params() const;
  int offset_W() const { return 0; }
  int offset_U() const { return 3 * nx_ * nu_; }
  int offset_b() const { return offset_U() + 3 * nx_ * nx_; }
  int offset_C() const { return offset_b() + 3 * nx_; }
  int offset_by() const { return offset_C() + ny_ * nx_; }

  bool AllFinite() const;

  /// One step x → x⁺. Allocation-free; x_next may alias x.
  void Step(const Eigen::Ref<const Eigen::VectorXd>& x, const Eigen::Ref<const Eigen::VectorXd>& u,
            Eigen::Ref<Eigen::VectorXd> x_next) const;
  /// One step with its Jacobians ∂x⁺/∂x (n_x × n_x) and ∂x⁺/∂u (n_x × n_u). Allocation-free.
  void StepJacobians(const Eigen::Ref<const Eigen::VectorXd>& x, const Eigen::Ref<const Eigen::VectorXd>& u,
                     Eigen::Ref<Eigen::VectorXd> x_next, Eigen::Ref<Eigen::MatrixXd> d_x,
                     Eigen::Ref<Eigen::MatrixXd> d_u) const;
  /// y = C x + b_y.
  void Output(const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Ref<Eigen::VectorXd> y) const;

  /// Free run from x0 over u (T × n_u): returns y (T × n_y) with y(k) = C x(k) + b_y.
  Eigen::MatrixXd Simulate(const Eigen::MatrixXd& u, const Eigen::VectorXd& x0) const;

  /// Random weights and biases, uniform in [−scale, scale] (seeded; default scale 1/√n_x), b_y = 0.
  static GruModel Random(int nx, int nu, int ny, std::uint64_t seed, double scale = -1.0);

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

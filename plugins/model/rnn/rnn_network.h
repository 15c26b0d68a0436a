#pragma once
// The Elman network of the `rnn` model class (docs/models.md#rnn), in normalised units:
//     x⁺ = tanh(W u + U x + b),      y = C x + b_y,
// state χ = x (n_x), no direct feedthrough (y(k) is read from x(k) before u(k) is applied, as for
// the LSTM and the GRU). θ = [vec(W); vec(U); b; vec(C); b_y] (column-major vec), the order of the
// LSTM's and the GRU's θ. The invariant set is the unit box ‖x‖∞ ≤ 1: tanh maps into (−1, 1).
//
// This file is the network only: its step, its Jacobians and vector–Jacobian products. The
// certificate is rnn_certificate.h, the free-run loss rnn_sequence.h, the file format rnn_weights.h.
#include <cstdint>

#include <Eigen/Core>

namespace issmpc_rnn {

/// The largest state size a model shape allows (issmpc::ModelShape: 1 to 1000 states a layer). The
/// step's work vector has it as its fixed capacity, so no step allocates.
constexpr int kMaxStates = 1000;
/// A vector of at most kMaxStates entries, stored inline (on the stack): no heap allocation.
using StateBuffer = Eigen::Matrix<double, Eigen::Dynamic, 1, Eigen::ColMajor, kMaxStates, 1>;

struct RnnNetwork {
  Eigen::MatrixXd W;    ///< n_x × n_u, input weights
  Eigen::MatrixXd U;    ///< n_x × n_x, recurrent weights (the certificate is ‖U‖∞ < 1)
  Eigen::VectorXd b;    ///< n_x, bias of the state update
  Eigen::MatrixXd C;    ///< n_y × n_x, output map
  Eigen::VectorXd b_y;  ///< n_y, output bias

  RnnNetwork() = default;
  /// All weights zero. std::invalid_argument unless 1 ≤ nx ≤ kMaxStates, nu ≥ 1, ny ≥ 1.
  RnnNetwork(int nx, int nu, int ny);
  /// W, U, b, C uniform in [−1/√n_x, 1/√n_x] (the common initialisation of Elman networks), b_y = 0;
  /// seeded: the same seed gives the same weights on every machine (issmpc::Rng).
  static RnnNetwork Random(int nx, int nu, int ny, std::uint64_t seed);

  int nx() const { return static_cast<int>(U.rows()); }
  int nu() const { return static_cast<int>(W.cols()); }
  int ny() const { return static_cast<int>(C.rows()); }

  // ---- θ: offsets of its blocks ------------------------------------------------------------------
  int offset_W() const { return 0; }
  int offset_U() const { return nx() * nu(); }
  int offset_b() const { return offset_U() + nx() * nx(); }
  int offset_C() const { return offset_b() + nx(); }  ///< also the number of θ entries the step depends on
  int offset_by() const { return offset_C() + ny() * nx(); }
  int num_params() const { return offset_by() + ny(); }
  void GetParams(double* theta) const;
  void SetParams(const double* theta);
  bool AllFinite() const;

  // ---- The network (allocation-free; sizes are the caller's to check) ----------------------------
  /// x⁺ = tanh(W u + U x + b). x_next may alias x (the pre-activation is formed first).
  void Step(const Eigen::Ref<const Eigen::VectorXd>& x, const Eigen::Ref<const Eigen::VectorXd>& u,
            Eigen::Ref<Eigen::VectorXd> x_next) const;
  /// x⁺ and the Jacobians ∂x⁺/∂x = D U (n_x × n_x), ∂x⁺/∂u = D W (n_x × n_u), D = diag(1 − x⁺²).
  /// x_next may alias x.
  void StepJacobians(const Eigen::Ref<const Eigen::VectorXd>& x, const Eigen::Ref<const Eigen::VectorXd>& u,
                     Eigen::Ref<Eigen::VectorXd> x_next, Eigen::Ref<Eigen::MatrixXd> d_x,
                     Eigen::Ref<Eigen::MatrixXd> d_u) const;
  /// y = C x + b_y.
  void Output(const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Ref<Eigen::VectorXd> y) const;
  /// The θ part of a step's vector–Jacobian product, given g = D λ (λ = ∂L/∂x⁺ at (x, u)): adds g uᵀ
  /// to the W block, g xᵀ to the U block and g to the b block of grad_step (θ's layout; its first
  /// offset_C() entries are written). Back-propagation through time and StepVjp share it.
  void AddParamVjp(const Eigen::Ref<const Eigen::VectorXd>& x, const Eigen::Ref<const Eigen::VectorXd>& u,
                   const Eigen::Ref<const Eigen::VectorXd>& g, double* grad_step) const;
  /// Given λ = ∂L/∂x⁺ at (x, u), with g = D λ: adds (∂x⁺/∂θ)ᵀ λ to grad_step (θ's step part, its first
  /// offset_C() entries: g uᵀ to W, g xᵀ to U, g to b), writes Uᵀ g to lambda_x and Wᵀ g to lambda_u.
  /// The outputs must not alias λ or x.
  void StepVjp(const Eigen::Ref<const Eigen::VectorXd>& x, const Eigen::Ref<const Eigen::VectorXd>& u,
               const Eigen::Ref<const Eigen::VectorXd>& lambda, Eigen::Ref<Eigen::VectorXd> grad_step,
               Eigen::Ref<Eigen::VectorXd> lambda_x, Eigen::Ref<Eigen::VectorXd> lambda_u) const;
};

}  // namespace issmpc_rnn

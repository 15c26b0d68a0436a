// The MPC's terminal ingredient for any model class (mpc.h, ComputeModelTerminalWeight;
// docs/models.md#terminal-ingredient): the class's own through the model seam (the LSTM: the paper's P
// of eq. mpc:P_matrix from A_δ), else the framework's default, a Lyapunov weight of the linearisation
// at the target equilibrium.
#include <Eigen/Eigenvalues>
#include <cmath>
#include <stdexcept>
#include <string>

#include "issmpc/mpc.h"
#include "issmpc/text.h"

namespace issmpc {
namespace {

double LambdaMax(const Eigen::MatrixXd& s) {
  return Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(0.5 * (s + s.transpose()), Eigen::EigenvaluesOnly)
      .eigenvalues()
      .maxCoeff();
}

/// P = Σ_k (Aᵀ)ᵏ C Aᵏ, the solution of AᵀPA − P + C = 0 for a Schur A, by the doubling (squared
/// Smith) iteration P ← P + A_kᵀ P A_k, A_k ← A_k²: after k steps it holds 2ᵏ terms, so it
/// converges in O(log(1/(1 − ρ(A)))) steps of O(d³) (no d² × d² Kronecker system).
Eigen::MatrixXd SolveDiscreteLyapunov(const Eigen::MatrixXd& A, const Eigen::MatrixXd& C) {
  Eigen::MatrixXd P = C, Ak = A;
  for (int k = 0; k < 64; ++k) {
    const Eigen::MatrixXd increment = Ak.transpose() * P * Ak;
    P += increment;
    if (!(increment.cwiseAbs().maxCoeff() > 1e-17 * P.cwiseAbs().maxCoeff())) break;
    Ak = Ak * Ak;
  }
  return 0.5 * (P + P.transpose());
}

/// The default ingredient at the target (ū, χ̄): see ComputeModelTerminalWeight in mpc.h.
TerminalWeight LinearizationWeight(const RecurrentModel& model, const Eigen::MatrixXd& Q, double q,
                                   const ModelEquilibrium& target) {
  const int d = model.state_dim();
  if (target.chi.size() != d || target.u.size() != model.nu()) {
    throw std::invalid_argument("ComputeModelTerminalWeight: the target has " + std::to_string(target.chi.size()) +
                                " states and " + std::to_string(target.u.size()) + " inputs; the model has " +
                                std::to_string(d) + " and " + std::to_string(model.nu()));
  }
  Eigen::MatrixXd A(d, d), B(d, model.nu());
  Eigen::VectorXd next(d);
  model.StepJacobians(target.chi, target.u, next, A, B);
  const double rho = Eigen::EigenSolver<Eigen::MatrixXd>(A, false).eigenvalues().cwiseAbs().maxCoeff();
  TerminalWeight w;
  w.q = q;
  w.depends_on_target = true;
  if (rho < 1) {
    w.P_chi = SolveDiscreteLyapunov(A, (1.0 + 1e-6) * q * Eigen::MatrixXd::Identity(d, d));
    const Eigen::MatrixXd M = A.transpose() * w.P_chi * A - w.P_chi + q * Eigen::MatrixXd::Identity(d, d);
    w.lyapunov_max_eigenvalue = LambdaMax(M);
    if (w.P_chi.allFinite() && w.lyapunov_max_eigenvalue < 0) {
      w.kind = "lyapunov_linearization";
      w.description =
          "P solves A'PA - P + (1 + 1e-6) q I = 0 for A = df/dchi at the target (rho(A) = " + Num(rho, 4) +
          " < 1): lambda_max(A'PA - P + q I) = " + Num(w.lyapunov_max_eigenvalue) +
          "; a terminal cost of the linearisation, so a local guarantee only (docs/models.md#terminal-ingredient)";
      return w;
    }
  }
  w.P_chi = 0.5 * (Q + Q.transpose());
  w.kind = "state_weight";
  w.lyapunov_max_eigenvalue = LambdaMax(A.transpose() * w.P_chi * A - w.P_chi + q * Eigen::MatrixXd::Identity(d, d));
  w.description = "A = df/dchi at the target is not Schur (rho(A) = " + Num(rho, 4) +
                  " >= 1, or its Lyapunov solution failed its check): no Lyapunov terminal weight exists, P = Q is "
                  "used and the closed loop has no terminal guarantee (docs/models.md#terminal-ingredient)";
  return w;
}

}  // namespace

TerminalWeight ComputeModelTerminalWeight(const RecurrentModel& model, const Eigen::MatrixXd& Q,
                                          const ModelEquilibrium* target) {
  const int d = model.state_dim();
  if (Q.rows() != d || Q.cols() != d) {
    throw std::invalid_argument("ComputeModelTerminalWeight: Q must be " + std::to_string(d) + " × " +
                                std::to_string(d));
  }
  // q = λ_max(Q), the paper's ρ(Q) (docs/paper-notes.md#terminal-weight), as the controller always computed it.
  const double q = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(Q, Eigen::EigenvaluesOnly).eigenvalues().maxCoeff();
  TerminalWeight own = model.ControlTerminalWeight(Q, q);
  if (own.P_chi.size() != 0) return own;
  if (target != nullptr) return LinearizationWeight(model, Q, q, *target);
  TerminalWeight w;
  w.q = q;
  w.P_chi = 0.5 * (Q + Q.transpose());
  w.kind = "state_weight";
  w.description = "no target yet: P = Q until the default ingredient is computed at the first set-point";
  w.depends_on_target = true;
  return w;
}

}  // namespace issmpc

#pragma once
// The paper's MPC ingredients that belong to the LSTM (Section "Model Predictive Control design"):
// the terminal weight P of eq. (mpc:P_matrix) on Δ = [‖x − x̄‖, ‖ξ − ξ̄‖]ᵀ (eq. delta_X,
// docs/paper-notes.md#terminal-weight), and the framework's MPC helpers (issmpc/mpc.h) on the LSTM
// class itself, which run on the LSTM behind the model seam (MakeLstmRecurrentModel): the same
// arithmetic as through the `lstm` plugin.
#include <Eigen/Core>

#include "issmpc/lstm.h"
#include "issmpc/model.h"
#include "issmpc/mpc.h"

namespace issmpc {

/// The paper's terminal weight on Δ: P = diag(p₁, p₂) ≻ 0 with A_δᵀ P A_δ − P + q I ≺ 0.
struct DeltaTerminalWeight {
  Eigen::Matrix2d P = Eigen::Matrix2d::Zero();
  double q = 0;                        ///< λ_max(Q)
  double lyapunov_max_eigenvalue = 0;  ///< λ_max(A_δᵀ P A_δ − P + q I) (< 0: it holds)
  /// The same as the seam's weight on χ = [x; ξ] of an n_x LSTM: P_χ = diag(p₁ I, p₂ I), kind
  /// "lstm_delta_iss", its description and figures (summary.json: terminal_weight_P and
  /// terminal_lyapunov_max_eigenvalue).
  TerminalWeight OnState(int nx) const;
};
/// A diagonal P ≻ 0 with A_δᵀ P A_δ − P + q I ≺ 0 (one exists for every Schur-stable A_δ with
/// nonnegative entries, which A_δ of Thm 2 always has), chosen with the smallest λ_max(P), and
/// checked. Throws InputError when ρ(A_δ) ≥ 1 (the model is not δISS: no such P exists),
/// std::invalid_argument when A_δ is not finite or q ≤ 0.
DeltaTerminalWeight ComputeTerminalWeight(const Eigen::Matrix2d& A_delta, double q);

/// MpcSettings::Complete, SolveSteadyState, SteadyState, FindEquilibrium and ComputeEquilibrium
/// (issmpc/mpc.h) on the LSTM class itself.
std::string CompleteForLstm(MpcSettings& settings, const LstmModel& model);
SteadyStateResult SolveLstmSteadyState(const LstmModel& model, const Eigen::VectorXd& u, int max_iterations = 100000);
Eigen::VectorXd LstmSteadyState(const LstmModel& model, const Eigen::VectorXd& u, int max_iterations = 100000);
EquilibriumResult FindEquilibrium(const LstmModel& model, const Eigen::VectorXd& y_bar, const Eigen::VectorXd& u_min,
                                  const Eigen::VectorXd& u_max);
ModelEquilibrium ComputeEquilibrium(const LstmModel& model, const Eigen::VectorXd& y_bar, const Eigen::VectorXd& u_min,
                                    const Eigen::VectorXd& u_max);

}  // namespace issmpc

#pragma once
// Internal to the control layer: moves the MPC's target equilibrium to a nearby output each sample,
// without allocating — offset-free MPC (docs/paper-notes.md#offset-free) tracks ȳ − d̂ as the
// disturbance estimate d̂ moves. FindEquilibrium (mpc.h) searches the whole input range once per
// set-point; this continues from the previous equilibrium.
#include <string>

#include <Eigen/Core>
#include <Eigen/LU>

#include "issmpc/model.h"
#include "issmpc/mpc.h"

namespace issmpc::internal {

class EquilibriumTracker {
 public:
  /// `model` must outlive the tracker; n_u = n_y (checked by the caller's FindEquilibrium).
  explicit EquilibriumTracker(const RecurrentModel& model);

  /// From *eq (an equilibrium of the model, in/out) to the equilibrium whose output is y_bar with ū in
  /// [u_min, u_max]: damped Newton on ȳ(ū) − y_bar = 0 with the exact dȳ/dū = C_χ (I − ∂f/∂χ)⁻¹ ∂f/∂u
  /// (implicit function theorem on χ̄ = f(χ̄, ū)), steps projected onto the box, each steady state
  /// warm-started at the previous χ̄. kFound: ‖ȳ(ū) − y_bar‖∞ ≤ 1e-10. kUnreachable: y_bar is out of
  /// reach; *eq is the nearest reachable equilibrium Newton found (ū at a bound, typically). Between
  /// calls the derivatives of a recent target are reused (chord steps; exact residuals, so the same
  /// fixed point), refreshed when ū has moved by more than 1e-3 (normalised).
  /// kNoSteadyState: a steady state did not converge; *eq is unchanged. The message says why.
  EquilibriumResult::Status Track(const Eigen::VectorXd& y_bar, const Eigen::VectorXd& u_min,
                                  const Eigen::VectorXd& u_max, ModelEquilibrium* eq);
  /// Newton steps of the last Track; why it did not reach y_bar (empty when it did).
  int last_newton_steps() const { return newton_steps_; }
  const std::string& message() const { return message_; }

 private:
  /// χ̄ for ū = u from the warm start *chi (in/out); false when it did not converge.
  bool SteadyFrom(const Eigen::VectorXd& u, Eigen::VectorXd* chi);
  /// y, the factorisation of I − A and dȳ/dū at the steady state (chi, u), from A_ and B_ there.
  void OutputAndSensitivity(const Eigen::VectorXd& chi, const Eigen::VectorXd& u);
  /// The Jacobians at the current target, then OutputAndSensitivity.
  void Refresh();
  bool ChordSteady(const Eigen::VectorXd& u, Eigen::VectorXd* chi);
  bool SteadyAtTrial(bool* fresh);

  const RecurrentModel& model_;
  Eigen::MatrixXd c_chi_, A_, B_, I_minus_A_, dchi_du_, dy_du_;
  Eigen::VectorXd b_y_, next_, r_, delta_, y_, step_, step_trial_, u_jacobian_, u_cur_, chi_cur_, u_trial_, chi_trial_, y_trial_;
  Eigen::PartialPivLU<Eigen::MatrixXd> lu_state_, lu_input_;
  int newton_steps_ = 0;
  bool has_cache_ = false;  // u_cur_, chi_cur_, y_ are the last Track's result; the factorisations and
                            // dchi_du_, dy_du_ are those at ū = u_jacobian_ (a recent target)
  std::string message_;
};

}  // namespace issmpc::internal

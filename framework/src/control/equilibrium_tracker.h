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
  /// [u_min, u_max]: Newton on ȳ(ū) − y_bar = 0 with dȳ/dū = C_χ (I − ∂f/∂χ)⁻¹ ∂f/∂u (implicit
  /// function theorem on χ̄ = f(χ̄, ū)), steps projected onto the box with backtracking, each steady
  /// state from the first-order prediction χ̄ + (dχ̄/dū)δū by chord steps. Between calls the
  /// derivatives of a recent target are reused (exact residuals, so the same fixed point), refreshed
  /// when ū has moved by more than 1e-3 (normalised).
  ///   kFound: ‖ȳ(ū) − y_bar‖∞ ≤ 1e-10.
  ///   kUnreachable: y_bar is out of reach with ū in the box: Newton's projected step is zero with ū
  ///     at a bound; *eq is that nearest reachable equilibrium.
  ///   kNoSteadyState: a steady state did not converge, or Newton stalled inside the box; *eq is
  ///     unchanged (the previous target is kept).
  /// Allocation-free after the first call; message() formats the reason only when asked.
  EquilibriumResult::Status Track(const Eigen::VectorXd& y_bar, const Eigen::VectorXd& u_min,
                                  const Eigen::VectorXd& u_max, ModelEquilibrium* eq);
  /// Newton steps of the last Track.
  int last_newton_steps() const { return newton_steps_; }
  /// Why the last Track did not reach y_bar (empty when it did).
  std::string message() const;

 private:
  enum class Outcome { kReached, kAtBound, kNoSteadyState, kStalled };
  /// χ̄ for ū = u from the warm start *chi (in/out) by full Newton steps (its own factorisation);
  /// false when it did not converge. On return A_, B_ are the Jacobians at χ̄.
  bool SteadyFrom(const Eigen::VectorXd& u, Eigen::VectorXd* chi);
  /// y, the factorisation of I − A and dȳ/dū at the steady state (chi, u), from A_ and B_ there.
  void OutputAndSensitivity(const Eigen::VectorXd& chi, const Eigen::VectorXd& u);
  /// The Jacobians at the current target, then OutputAndSensitivity.
  void Refresh();
  bool ChordSteady(const Eigen::VectorXd& u, Eigen::VectorXd* chi);
  /// χ̄ at u_trial_ into chi_trial_; *fresh: by full Newton (A_, B_ are at χ̄).
  bool SteadyAtTrial(bool* fresh);
  /// One projected, backtracked Newton step on ū toward y_bar; false when none lowered the residual.
  bool NewtonStep(const Eigen::VectorXd& y_bar, const Eigen::VectorXd& u_min, const Eigen::VectorXd& u_max,
                  double* res);

  const RecurrentModel& model_;
  Eigen::MatrixXd c_chi_, A_, B_, I_minus_A_, dchi_du_, dy_du_;
  Eigen::VectorXd b_y_, next_, r_, delta_, y_, y_res_, step_, step_trial_, u_jacobian_, u_cur_, chi_cur_, u_trial_,
      chi_trial_, y_trial_, y_target_;
  // lu_chord_ / lu_input_: I − A and dȳ/dū at ū = u_jacobian_ (the chord steps); lu_newton_: SteadyFrom's.
  Eigen::PartialPivLU<Eigen::MatrixXd> lu_chord_, lu_newton_, lu_input_;
  int newton_steps_ = 0;
  bool at_bound_ = false;   // the last projected step was zero with ū at a bound
  bool has_cache_ = false;  // u_cur_, chi_cur_, y_ are the last Track's result
  Outcome outcome_ = Outcome::kReached;
  double residual_ = 0;  // ‖ȳ(ū) − y_bar‖∞ where the last Track stopped
};

}  // namespace issmpc::internal

#pragma once
// The `observer` plugin category: a state estimator for a recurrent model of any class (issmpc/model.h;
// the paper's Section "Observer design" for the LSTM). Everything here is in the model's normalised
// units; the closed loop converts. An observer built for one class only (lstm_observer: Prop. 3)
// says so through CheckModelClass, which the control stage asks at validation.
//
// Timing convention (the same as the paper's eq. (obsv:model) and simulation.h): at sample k the
// observer holds χ̂(k); the MPC uses χ̂(k) to choose u(k); Update(u(k), y_m(k)) then moves the estimate
// to χ̂(k+1). ŷ(k) = g(χ̂(k)) (the LSTM: C ξ̂(k) + b_y) is the output estimate at sample k, before the update.
//
// Shaped as the seam of docs/architecture.md: public non-virtual entry points validate and then call private Do…().
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "issmpc/model.h"
#include "issmpc/plugin.h"

namespace issmpc {

enum class ObserverStatus {
  kOk,
  kInvalidInput,      ///< wrong size or non-finite u / y / χ̂₀, or Update() before Initialize()
  kNotApplicable,     ///< the theory does not hold for this model (e.g. the model is not δISS)
  kDesignFailed,      ///< the observer's design step failed (e.g. the gain optimisation)
  kNumericalFailure,  ///< the estimate became non-finite (the previous estimate is kept)
};
const char* ToString(ObserverStatus status);

struct ObserverResult {
  ObserverStatus status = ObserverStatus::kOk;
  std::string message;
  bool ok() const { return status == ObserverStatus::kOk; }
};

/// What an observer says about its design, for the log and summary.json.
struct ObserverDesign {
  std::string description;  ///< one line, e.g. "L tuned by Prop. 3: ‖Â‖ = 0.91"
  std::vector<std::pair<std::string, double>>
      values;  ///< named figures, e.g. {"norm_A_hat", 0.91}, {"rho_A_hat", 0.88}
  Eigen::MatrixXd
      gain;  ///< the observer gain if it has a constant one (lstm_observer: [L_f; L_i; L_o], 3n_x × n_y), else empty
};

/// For an observer's option that is the diagonal of a covariance: `values` has 1 entry (the same for
/// every one of the `size` entries) or `size` entries; expands it into *diagonal. "" when it fits, else
/// "<observer>: option <key> has m values; give 1 (the same for <what>) or <size> (one per <what>)".
std::string ExpandDiagonalOption(const std::string& observer, const std::string& key, const std::vector<double>& values,
                                 int size, const std::string& what, Eigen::VectorXd* diagonal);

class Observer : public PluginObject {
 public:
  static constexpr PluginCategory kCategory = PluginCategory::kObserver;

  Observer();
  ~Observer() override;
  Observer(const Observer&) = delete;
  Observer& operator=(const Observer&) = delete;

  /// "" when the observer takes models of the class `model_class` (RecurrentModel::class_name()),
  /// else why not, naming the class (e.g. lstm_observer takes the LSTM only). Cheap: no design.
  std::string CheckModelClass(const std::string& model_class) const;
  /// Designs the observer for `model` (e.g. tunes its gains; the model is copied) and sets the
  /// estimate to `chi0` (size state_dim, finite). On failure the observer stays uninitialised; a
  /// class it does not take (CheckModelClass) is kNotApplicable.
  ObserverResult Initialize(const RecurrentModel& model, const Eigen::VectorXd& chi0);
  /// Sets the estimate again without redesigning (size state_dim, finite).
  ObserverResult Reset(const Eigen::VectorXd& chi0);
  /// χ̂(k) → χ̂(k+1) from the input u(k) applied at sample k and the measurement y_m(k) (normalised,
  /// sizes n_u and n_y, finite). Does not allocate. On failure the estimate is left unchanged.
  ObserverResult Update(const Eigen::VectorXd& u, const Eigen::VectorXd& y_measured);

  /// Offset-free tracking (docs/paper-notes.md#offset-free): asks the observer to estimate an output
  /// disturbance d itself from now on (y = g(χ) + d, d⁺ = d; e.g. an EKF on [χ; d]); d̂ starts at 0.
  /// After Initialize. kOk: it does, output_disturbance() is its d̂ and it takes y_m unchanged;
  /// kNotApplicable (the default): it has no disturbance model (the closed loop then feeds it
  /// y_m − d̂ from its own disturbance filter).
  ObserverResult EnableOutputDisturbance();
  /// Whether EnableOutputDisturbance succeeded.
  bool estimates_output_disturbance() const;
  /// d̂(k) (n_y; zeros unless estimates_output_disturbance()).
  const Eigen::VectorXd& output_disturbance() const;

  bool initialized() const;
  /// χ̂(k) (the LSTM: [x̂; ξ̂]).
  const Eigen::VectorXd& state() const;
  /// ŷ(k) = g(χ̂(k)) (the LSTM: C ξ̂(k) + b_y).
  const Eigen::VectorXd& output() const;
  /// The model given to Initialize (a copy); only after a successful Initialize.
  const RecurrentModel& model() const;
  const ObserverDesign& design() const;
  /// The plugins the observer made for itself (e.g. the mhe's NLP solver, an `mpc_solver`), each
  /// once, as (category, name): the control stage refuses control.parallel_pairs when two pairs would
  /// share one that is not thread-safe (PluginDescriptor::thread_safe). Known from construction on.
  std::vector<std::pair<PluginCategory, std::string>> InnerPlugins() const { return DoInnerPlugins(); }

 private:
  /// InnerPlugins' answer; the default: none.
  virtual std::vector<std::pair<PluginCategory, std::string>> DoInnerPlugins() const { return {}; }
  /// Designs for `model` (already checked: finite weights, state_dim ≥ 1, a class it takes). Fills *design.
  virtual ObserverResult DoInitialize(const RecurrentModel& model, ObserverDesign* design) = 0;
  /// CheckModelClass's answer; the default takes every class.
  virtual std::string DoCheckModelClass(const std::string& /*model_class*/) const { return ""; }
  /// Called after the estimate was set by Initialize() or Reset() (e.g. an EKF resets its covariance).
  virtual void DoReset(const Eigen::VectorXd& /*chi0*/) {}
  /// Switches to the disturbance model (EnableOutputDisturbance); the default refuses (kNotApplicable).
  virtual ObserverResult DoEnableOutputDisturbance();
  /// The plugin's d̂ (n_y) once DoEnableOutputDisturbance succeeded; DoUpdate moves it with χ̂.
  virtual const Eigen::VectorXd* DoOutputDisturbance() const { return nullptr; }
  /// χ̂(k) (in *chi) → χ̂(k+1), given u(k), y_m(k) and ŷ(k) = g(χ̂(k)). Must not allocate.
  virtual ObserverResult DoUpdate(const Eigen::VectorXd& u, const Eigen::VectorXd& y_measured,
                                  const Eigen::VectorXd& y_hat, Eigen::VectorXd* chi) = 0;

  // The model, the design, the estimate and the work buffer Update() writes into live in
  // observer.cpp: a plugin sees only this pointer.
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace issmpc

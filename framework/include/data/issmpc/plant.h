#pragma once
// The `plant` plugin category: a continuous-time process sampled with zero-order hold.
// Shaped like Drake's solvers: public non-virtual entry points validate and then call private Do…().
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "issmpc/plugin.h"

namespace issmpc {

/// What a plant is: names and units of its signals, and its admissible input range.
struct PlantInfo {
  std::vector<std::string> input_names;   ///< e.g. {"q3"}
  std::vector<std::string> input_units;   ///< e.g. {"mL/s"}
  std::vector<std::string> output_names;  ///< e.g. {"pH"}
  std::vector<std::string> output_units;  ///< e.g. {"pH"}
  std::vector<std::string> state_names;   ///< e.g. {"W_a4", "W_b4", "h"}
  Eigen::VectorXd input_min;              ///< admissible input range (excitation, normalisation, MPC bounds)
  Eigen::VectorXd input_max;
  /// Shortest sample time the plant can be advanced by (0: any > 0), and why; a run refuses a shorter
  /// plant.sample_time_s at validation instead of failing inside the integrator.
  double min_sample_time_s = 0.0;
  std::string min_sample_time_reason;  ///< e.g. "CVODE squares its step, …"
  /// The parameters that may change while the plant runs (scheduled disturbances, e.g. a buffer flow
  /// "q2_mL_s"), each name with its unit in it; empty: none.
  std::vector<std::string> parameter_names;
};

enum class PlantStatus {
  kOk,
  kInvalidInput,       ///< non-finite input, wrong size, negative duration, physically impossible input
  kNoSteadyState,      ///< the constant input has no admissible steady state (e.g. the tank empties)
  kLeftDomain,         ///< the state left the physical domain during integration (e.g. h <= 0)
  kIntegratorFailure,  ///< the ODE integrator failed (CVODE error flag)
};
const char* ToString(PlantStatus status);

/// Outcome of a plant call. On failure `message` names the time and the state where it happened.
struct PlantResult {
  PlantStatus status = PlantStatus::kOk;
  std::string message;
  double time_s = 0.0;  ///< plant time at which the call ended (or failed)
  bool ok() const { return status == PlantStatus::kOk; }
};

class Plant : public PluginObject {
 public:
  static constexpr PluginCategory kCategory = PluginCategory::kPlant;

  ~Plant() override;
  Plant(const Plant&) = delete;
  Plant& operator=(const Plant&) = delete;

  const PlantInfo& info() const;
  int num_inputs() const { return static_cast<int>(info().input_names.size()); }
  int num_outputs() const { return static_cast<int>(info().output_names.size()); }
  int num_states() const { return static_cast<int>(info().state_names.size()); }

  /// Steady state reached under the constant input `u` (size num_inputs()).
  PlantResult SteadyState(const Eigen::VectorXd& u, Eigen::VectorXd* state) const;
  /// Sets the state and the clock (state of size num_states(), finite).
  PlantResult Reset(const Eigen::VectorXd& state, double time_s = 0.0);
  /// Holds `u` constant over [time_s(), time_s() + duration_s] (zero-order hold) and integrates.
  /// On failure the state is left at the last value the integrator reached and the result says
  /// when and where it failed; never a silent NaN. An exception from the plugin (other than
  /// InputError) becomes kIntegratorFailure with its message and the state before the call.
  PlantResult Advance(const Eigen::VectorXd& u, double duration_s);
  /// Noise-free output at the current state.
  Eigen::VectorXd Output() const;
  /// Noise-free output at a given state.
  Eigen::VectorXd OutputAt(const Eigen::VectorXd& state) const;

  const Eigen::VectorXd& state() const;
  double time_s() const;
  bool has_state() const { return state().size() == num_states() && num_states() > 0; }

  /// The current value of parameter `name` (one of info().parameter_names). Throws InputError naming
  /// the parameters there are for another name.
  double Parameter(const std::string& name) const;
  /// Sets parameter `name` to `value` from the current time on; the state is kept. kInvalidInput,
  /// with what is allowed, for another name, a non-finite value or one the plant refuses (e.g. a flow
  /// that empties the tank); the parameter is then unchanged.
  PlantResult SetParameter(const std::string& name, double value);

  /// "q3 = 15.6 mL/s" style text of a vector of inputs / states, for messages.
  std::string DescribeInput(const Eigen::VectorXd& u) const;
  std::string DescribeState(const Eigen::VectorXd& x) const;

 protected:
  explicit Plant(PlantInfo info);

 private:
  virtual PlantResult DoSteadyState(const Eigen::VectorXd& u, Eigen::VectorXd* state) const = 0;
  /// Integrates from (t0_s, *state) to t1_s with u held; updates *state (to the last good state on
  /// failure) and sets result.time_s.
  virtual PlantResult DoAdvance(const Eigen::VectorXd& u, double t0_s, double t1_s, Eigen::VectorXd* state) = 0;
  virtual void DoOutput(const Eigen::VectorXd& state, Eigen::VectorXd* y) const = 0;
  /// Called after Reset() so an integrator can drop its history.
  virtual void DoReset() {}
  /// Parameter `index` of info().parameter_names (index checked by the caller).
  virtual double DoParameter(int index) const;
  /// Sets parameter `index` to the finite `value`, or refuses it (kInvalidInput with the reason and
  /// the parameter unchanged). The defaults: a plant without parameters is never asked.
  virtual PlantResult DoSetParameter(int index, double value);

  // The info, the state, the clock and the work copy Advance() integrates on live in plant.cpp: a
  // plugin sees only this pointer, so the seam's storage can change without changing this header.
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace issmpc

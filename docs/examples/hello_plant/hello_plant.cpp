// plant/hello_plant: the smallest useful plant, the worked example of docs/writing-a-plugin.md.
//
// A first-order linear process with static gain K and time constant tau:
//     dx/dt = (K·u − x) / tau,      y = x.
// Because it is linear, everything is exact: the steady state is x̄ = K·u and, with u held constant
// over a step of length T (zero-order hold), the state after the step is
//     x(t0 + T) = K·u + (x(t0) − K·u)·exp(−T / tau).
// No ODE integrator is needed, so the file shows only what the plugin seam asks for.
#include <cmath>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "issmpc/options.h"  // OptionSpec, Options
#include "issmpc/plant.h"    // the plant category's base class
#include "issmpc/plugin.h"   // ISSMPC_PLUGIN_ENTRY, PluginDescriptor

namespace {  // nothing here needs to be visible outside the module (the build also hides symbols)

using issmpc::OptionSpec;
using issmpc::PlantResult;

/// The plugin's options: the keys a scenario may write under `plant.options` (or `--option k=v` on
/// the command line). The framework checks the user's keys against this list, so the plant only ever
/// sees typed values inside these ranges, every key present.
std::vector<OptionSpec> Schema() {
  return {
      OptionSpec::Double("gain", 1.0, "K: static gain from the input u to the output y (y/u at steady state).", -1e6,
                         1e6),
      OptionSpec::Double("time_constant_s", 10.0, "tau: time constant of the first-order response, s (> 0).", 0.0, 1e6,
                         /*lo_exclusive=*/true),
  };
}

/// What the plant is: signal names and units, and the admissible input range. The range is used for
/// excitation signals, normalisation and MPC bounds.
issmpc::PlantInfo MakeInfo() {
  issmpc::PlantInfo info;
  info.input_names = {"u"};
  info.input_units = {""};  // dimensionless
  info.output_names = {"y"};
  info.output_units = {""};
  info.state_names = {"x"};
  info.input_min = Eigen::VectorXd::Constant(1, -10.0);
  info.input_max = Eigen::VectorXd::Constant(1, 10.0);
  return info;
}

class HelloPlant final : public issmpc::Plant {
 public:
  /// Built by the registry from validated options (every key of Schema() present, within range).
  explicit HelloPlant(const issmpc::Options& options)
      : Plant(MakeInfo()), gain_(options.GetDouble("gain")), tau_s_(options.GetDouble("time_constant_s")) {
    // Checks that involve several options at once go here: throw issmpc::InputError (issmpc/error.h)
    // with a message naming the keys, and the CLI reports it and exits with status 2.
  }

 private:
  // The base class's public SteadyState()/Advance()/OutputAt() have already checked sizes, finiteness
  // and the duration before they call these; the overrides only do the physics.

  PlantResult DoSteadyState(const Eigen::VectorXd& u, Eigen::VectorXd* state) const override {
    *state = Eigen::VectorXd::Constant(1, gain_ * u[0]);  // dx/dt = 0  ⇔  x = K·u
    return {};                                            // status kOk
  }

  PlantResult DoAdvance(const Eigen::VectorXd& u, double t0_s, double t1_s, Eigen::VectorXd* state) override {
    const double x_ss = gain_ * u[0];
    const double decay = std::exp(-(t1_s - t0_s) / tau_s_);  // exact zero-order-hold step
    (*state)[0] = x_ss + ((*state)[0] - x_ss) * decay;
    PlantResult r;
    r.time_s = t1_s;  // where the call ended (on failure: where it failed, with status and message)
    return r;
  }

  void DoOutput(const Eigen::VectorXd& state, Eigen::VectorXd* y) const override { (*y)[0] = state[0]; }

  double gain_;   // K
  double tau_s_;  // tau, s
};

}  // namespace

// The module's entry points: the ABI version the loader checks first, the framework version for its
// message, and the registration function. One ISSMPC_PLUGIN_ENTRY per module; it may register several
// plugins, of any category.
ISSMPC_PLUGIN_ENTRY(registrar) {
  issmpc::PluginDescriptor descriptor;
  descriptor.name = "hello_plant";  // the name scenarios use: plant.name: hello_plant
  descriptor.description = "First-order linear plant dx/dt = (K u - x)/tau, y = x (docs/writing-a-plugin.md)";
  descriptor.options = Schema();
  registrar.Add<issmpc::Plant, HelloPlant>(std::move(descriptor));  // category from Plant::kCategory
}

// plant/lstm: a trained model file of any class (issmpc/model_file.h: the paper's LSTM in either
// format, a GRU, …) used as the plant, in PHYSICAL units: the input (e.g. q3 in mL/s) is normalised
// with the file's normalisation, the network steps (the LSTM: eq. model:lstm), and the output g(χ)
// (the LSTM: C ξ + b_y) is denormalised (e.g. to pH). The state is the model's χ (the LSTM: [x; ξ],
// 2n_x). With this plant the closed loop has no model–plant mismatch, so the observer and MPC results
// of the paper (Thm 3, Thm 4) can be tested as stated. The model file's class is read by the model
// plugin of the registry the module registers into (Registrar::registry).
//
// The model is a discrete-time system: Advance() must cover a whole number of the file's sample times.
// The sampling convention is simulation.h's (y(k) read from χ(k), then u(k) held), identical to
// RecurrentModel::Simulate, so SimulateSampled on this plant reproduces Simulate exactly.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "issmpc/error.h"
#include "issmpc/model_file.h"
#include "issmpc/options.h"
#include "issmpc/plant.h"
#include "issmpc/plugin.h"
#include "issmpc/text.h"

namespace {

using issmpc::Num;
using issmpc::OptionSpec;
using issmpc::PlantResult;
using issmpc::PlantStatus;

std::vector<OptionSpec> Schema() {
  return {
      OptionSpec::String("model_file", "",
                         "Path of the model file (issmpc-lstm or issmpc-model JSON of any model class, as written "
                         "by the identification stage; see model_file.h) to use as the plant; a relative path is "
                         "taken from the current directory. Required.")
          .Required(),
      OptionSpec::StringList("input_units", {},
                             "Units of the inputs, one per input (messages, plots); empty: the model file's "
                             "metadata 'input_units' (comma-separated) if present, else none."),
      OptionSpec::StringList("output_units", {},
                             "Units of the outputs, one per output; empty: the model file's metadata "
                             "'output_units' (comma-separated) if present, else none."),
      OptionSpec::Double("steady_state_tolerance", 1e-12,
                         "SteadyState(): stop the fixed-point iteration chi <- f(chi, u) when a step changes no "
                         "state entry by more than this (normalised state units). For a delta-ISS model the "
                         "map contracts (Thm 2), so the iteration converges from any start.",
                         0.0, 1e-3, true),
      OptionSpec::Int("steady_state_max_iterations", 100000,
                      "SteadyState(): iteration budget of the fixed-point iteration; a model that has not "
                      "converged by then gets status no_steady_state.",
                      1, 1e9),
  };
}

std::vector<std::string> SplitCommas(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    const auto b = item.find_first_not_of(' '), e = item.find_last_not_of(' ');
    out.push_back(b == std::string::npos ? std::string() : item.substr(b, e - b + 1));
  }
  return out;
}

issmpc::ModelFile Load(const issmpc::Options& o, const issmpc::PluginRegistry& registry) {
  const std::string& path = o.GetString("model_file");
  if (path.empty()) {
    throw issmpc::InputError(
        "plant lstm: option model_file is empty: give the path of an LSTM model file (issmpc-lstm JSON, e.g. the "
        "model.json of an identification run)");
  }
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    throw issmpc::InputError("plant lstm: model_file '" + path + "' does not exist or is not a file" +
                             (std::filesystem::path(path).is_relative()
                                  ? " (relative paths are taken from the current directory " +
                                        std::filesystem::current_path(ec).string() + ")"
                                  : std::string()));
  }
  issmpc::ModelFile f;
  try {
    f = issmpc::LoadAnyModelFile(path, registry);
  } catch (const std::exception& e) {
    throw issmpc::InputError("plant lstm: model_file is not a usable model file: " + std::string(e.what()));
  }
  if (!(f.sample_time_s > 0.0) || !std::isfinite(f.sample_time_s)) {
    throw issmpc::InputError("plant lstm: model_file '" + path + "' has sample_time_s = " + Num(f.sample_time_s) +
                             "; it must be a finite number > 0 s");
  }
  return f;
}

std::vector<std::string> Units(const issmpc::Options& o, const issmpc::ModelFile& f, const char* key, int n,
                               const std::string& path) {
  std::vector<std::string> units = o.GetStringList(key);
  if (units.empty()) {
    const auto it = f.metadata.find(key);
    if (it != f.metadata.end()) units = SplitCommas(it->second);
  }
  if (units.empty()) units.assign(n, "");
  if (static_cast<int>(units.size()) != n) {
    throw issmpc::InputError("plant lstm: " + std::string(key) + " has " + std::to_string(units.size()) +
                             " entries but the model in '" + path + "' has " + std::to_string(n));
  }
  return units;
}

issmpc::PlantInfo MakeInfo(const issmpc::Options& o, const issmpc::ModelFile& f) {
  const issmpc::RecurrentModel& m = *f.model;
  const std::string& path = o.GetString("model_file");
  issmpc::PlantInfo info;
  info.input_names = f.input_names;
  info.output_names = f.output_names;
  if (info.input_names.empty())
    for (int i = 0; i < m.nu(); ++i) info.input_names.push_back("u" + std::to_string(i + 1));
  if (info.output_names.empty())
    for (int i = 0; i < m.ny(); ++i) info.output_names.push_back("y" + std::to_string(i + 1));
  info.input_units = Units(o, f, "input_units", m.nu(), path);
  info.output_units = Units(o, f, "output_units", m.ny(), path);
  info.state_names = m.Description().state_names;  // the class's own (the LSTM's x1…, xi1…)
  // The admissible input range is the one the normalisation maps to u ∈ [−1, 1] (eq. model:bound_u).
  info.input_min = f.normalization.u_min;
  info.input_max = f.normalization.u_max;
  return info;
}

class LstmPlant final : public issmpc::Plant {
 public:
  /// `registry`: the one the module registered into, whose model plugins read the model file.
  LstmPlant(const issmpc::Options& o, const issmpc::PluginRegistry& registry) : LstmPlant(o, Load(o, registry)) {}

 private:
  LstmPlant(const issmpc::Options& o, issmpc::ModelFile f)
      : Plant(MakeInfo(o, f)),
        file_(std::move(f)),
        tolerance_(o.GetDouble("steady_state_tolerance")),
        max_iterations_(o.GetInt("steady_state_max_iterations")),
        u_n_(file_.model->nu()) {}

  const issmpc::RecurrentModel& model() const { return *file_.model; }

  /// u_n by Normalization::NormalizeU, so the plant and a normalised Simulate see the same bits.
  /// Allocation-free (u_n has the model's n_u entries).
  void Normalise(const Eigen::VectorXd& u, Eigen::VectorXd* u_n) const { file_.normalization.NormalizeU(u, u_n); }

  PlantResult DoSteadyState(const Eigen::VectorXd& u, Eigen::VectorXd* state) const override {
    PlantResult r;
    Eigen::VectorXd u_n(model().nu()), chi = Eigen::VectorXd::Zero(model().state_dim()), next(chi.size());
    Normalise(u, &u_n);
    for (std::int64_t k = 0; k < max_iterations_; ++k) {
      model().Step(chi, u_n, next);
      const double change = (next - chi).lpNorm<Eigen::Infinity>();
      chi.swap(next);
      if (!std::isfinite(change)) break;
      if (change <= tolerance_) {
        *state = chi;
        return r;
      }
    }
    r.status = PlantStatus::kNoSteadyState;
    r.message = "plant lstm: the fixed-point iteration chi <- f(chi, u) for " + DescribeInput(u) +
                " did not settle to " + Num(tolerance_) + " within " + std::to_string(max_iterations_) +
                " iterations (a model that is not delta-ISS may have no unique steady state)";
    return r;
  }

  PlantResult DoAdvance(const Eigen::VectorXd& u, double t0_s, double t1_s, Eigen::VectorXd* state) override {
    PlantResult r;
    r.time_s = t0_s;
    const double ts = file_.sample_time_s, duration = t1_s - t0_s;
    const double steps = std::round(duration / ts);
    // Tolerance for the rounding of t0 + duration (the clock is a sum of sample times).
    const double tol = 1e-9 * std::max({ts, std::abs(t0_s), std::abs(t1_s)});
    if (!(steps >= 1.0) || std::abs(duration - steps * ts) > tol) {
      r.status = PlantStatus::kInvalidInput;
      r.message = "plant lstm: Advance over " + Num(duration) + " s is not a whole number of the model's sample time " +
                  Num(ts) + " s (the model is discrete-time: advance by multiples of " + Num(ts) + " s)";
      return r;
    }
    if (state->size() != model().state_dim()) {
      r.status = PlantStatus::kInvalidInput;
      r.message = "plant lstm: the state has " + std::to_string(state->size()) + " entries, the model has " +
                  std::to_string(model().state_dim()) + " (its state_dim)";
      return r;
    }
    Normalise(u, &u_n_);
    for (long k = 0; k < static_cast<long>(steps); ++k) model().Step(*state, u_n_, *state);  // aliasing allowed
    r.time_s = t1_s;
    return r;
  }

  void DoOutput(const Eigen::VectorXd& state, Eigen::VectorXd* y) const override {
    if (state.size() != model().state_dim()) {
      throw std::invalid_argument("plant lstm: the output needs a state of " + std::to_string(model().state_dim()) +
                                  " entries (its state_dim), got " + std::to_string(state.size()));
    }
    y->resize(model().ny());
    model().Output(state, *y);
    file_.normalization.DenormalizeY(*y, y);  // in place (allowed: channel by channel)
  }

  issmpc::ModelFile file_;
  double tolerance_;
  std::int64_t max_iterations_;
  Eigen::VectorXd u_n_;  // normalised input, preallocated: Advance() does not allocate
};

}  // namespace

ISSMPC_PLUGIN_ENTRY(registrar) {
  issmpc::PluginDescriptor descriptor;
  descriptor.name = "lstm";
  descriptor.description =
      "A trained model file of any class as the plant (physical units via its normalisation; the LSTM: state chi = [x; "
      "xi])";
  descriptor.options = Schema();
  descriptor.category = issmpc::PluginCategory::kPlant;
  // The factory keeps the registry the module registers into (it outlives its factories, plugin.h):
  // the model file is read by that registry's model plugins.
  const issmpc::PluginRegistry* registry = &registrar.registry();
  registrar.AddFactory(std::move(descriptor),
                       [registry](const issmpc::Options& o) -> std::unique_ptr<issmpc::PluginObject> {
                         return std::make_unique<LstmPlant>(o, *registry);
                       });
}

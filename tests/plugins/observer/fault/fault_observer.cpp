// Test-only observer "fault" (injected faults): the open-loop LSTM predictor of the paper's
// eq. (obsv:model) with L = 0, χ̂⁺ = f(χ̂, u) (reimplemented here: plugins never include each
// other), which returns a non-finite estimate at chosen updates, so that the observer seam
// (Observer::Update keeps the previous estimate and reports kNumericalFailure) and the closed loop's
// recovery (closed_loop.h) are exercised. Built into <build>/test-plugins only.
//
// Update index n = the n-th call of DoUpdate since Initialize, from 0 (in the closed loop: sample n).
// Because the predictor is open loop, the closed loop's recovery — propagate the last finite estimate
// through the model, χ̂(k+1) = f(χ̂(k), u(k)), and Reset the observer there — gives exactly the
// estimate a fault-free update would have given: a faulty run must then equal the fault-free run.
#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <limits>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "issmpc/error.h"
#include "issmpc/observer.h"
#include "issmpc/options.h"
#include "issmpc/plugin.h"
#include "issmpc/rng.h"

namespace {

using issmpc::ObserverResult;
using issmpc::OptionSpec;

/// Rng(seed, kFaultStream): one Uniform() per update; < random_fault_fraction → a non-finite estimate.
constexpr std::uint64_t kFaultStream = 0x0B5E;

std::set<std::int64_t> StepSet(const issmpc::Options& o, const std::string& key) {
  std::set<std::int64_t> out;
  for (double v : o.GetDoubleList(key)) {
    if (!(v >= 0) || v != std::floor(v) || v > 1e12) {
      throw issmpc::InputError("observer fault: " + key + " must list update indices (integers >= 0), got " +
                               std::to_string(v));
    }
    out.insert(static_cast<std::int64_t>(v));
  }
  return out;
}

class FaultObserver final : public issmpc::Observer {
 public:
  explicit FaultObserver(const issmpc::Options& o)
      : nonfinite_(StepSet(o, "nonfinite_steps")),
        throw_(StepSet(o, "throw_steps")),
        from_(o.GetInt("nonfinite_from_step")),
        fraction_(o.GetDouble("random_fault_fraction")),
        refuse_(o.GetBool("refuse_model")),
        seed_(static_cast<std::uint64_t>(o.GetInt("seed"))),
        rng_(seed_, kFaultStream) {}

 private:
  ObserverResult DoInitialize(const issmpc::RecurrentModel& /*model*/, issmpc::ObserverDesign* design) override {
    if (refuse_) {
      ObserverResult r;
      r.status = issmpc::ObserverStatus::kNotApplicable;
      r.message = "injected fault: the observer refuses every model";
      return r;
    }
    design->description = "TEST ONLY: open-loop predictor (L = 0) with injected non-finite estimates";
    updates_ = 0;
    rng_ = issmpc::Rng(seed_, kFaultStream);
    return {};
  }

  ObserverResult DoUpdate(const Eigen::VectorXd& u, const Eigen::VectorXd& /*y_measured*/,
                          const Eigen::VectorXd& /*y_hat*/, Eigen::VectorXd* chi) override {
    const std::int64_t n = updates_++;
    const bool random = rng_.Uniform() < fraction_;
    if (throw_.count(n)) throw std::runtime_error("injected fault: throw at update " + std::to_string(n));
    model().Step(*chi, u, *chi);  // χ̂⁺ = f(χ̂, u), eq. (obsv:model) with L = 0
    if (nonfinite_.count(n) || random || (from_ >= 0 && n >= from_)) {
      (*chi)[0] = std::numeric_limits<double>::quiet_NaN();
      (*chi)[chi->size() - 1] = -std::numeric_limits<double>::infinity();
    }
    return {};  // claims success: the seam must notice the NaN
  }

  std::set<std::int64_t> nonfinite_, throw_;
  std::int64_t from_;
  double fraction_;
  bool refuse_;
  std::uint64_t seed_;
  issmpc::Rng rng_;
  std::int64_t updates_ = 0;
};

}  // namespace

ISSMPC_PLUGIN_ENTRY(registrar) {
  issmpc::PluginDescriptor descriptor;
  descriptor.name = "fault";
  descriptor.description =
      "TEST ONLY: open-loop LSTM predictor returning NaN/Inf estimates at chosen updates (robustness tests)";
  descriptor.options = {
      OptionSpec::DoubleList("nonfinite_steps", {},
                             "Update indices (0 = first Update after Initialize) whose "
                             "estimate gets NaN and -Inf entries while the update claims success.",
                             0.0),
      OptionSpec::DoubleList("throw_steps", {}, "Update indices at which DoUpdate throws std::runtime_error.", 0.0),
      OptionSpec::Int("nonfinite_from_step", -1,
                      "Every update from this index on is non-finite (a dead observer); "
                      "-1: never.",
                      -1, 9.2e18),
      OptionSpec::Double("random_fault_fraction", 0.0,
                         "Probability that an update is non-finite, drawn per update "
                         "from Rng(seed, 0x0B5E).Uniform() (drawn at every update).",
                         0.0, 1.0),
      OptionSpec::Int("seed", 1, "Seed of the random faults.", 0, 9.2e18),
      OptionSpec::Bool("refuse_model", false,
                       "Initialize() refuses every model (kNotApplicable): the pair cannot run at all."),
  };
  registrar.Add<issmpc::Observer, FaultObserver>(std::move(descriptor));
}

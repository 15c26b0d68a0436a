// One Update() of each observer plugin (χ̂(k) → χ̂(k+1) from u(k), y_m(k)) on the certified pH model
// of the tests (n_x = 7). The design (e.g. lstm_observer's Prop. 3 gain optimisation) runs once,
// outside the timed loop. The inputs cycle through 1000 samples of a noisy excitation around the
// model's working range (deterministic seed), so the estimate stays in a realistic region. An observer
// with a disturbance model of its own (EnableOutputDisturbance: ekf, ukf on [χ; d]) also runs offset-free.
// The mhe runs with its defaults (M = 10, the process noise as decisions, projected_newton) and in the
// variants named after the row: the window's initial state as the only decision, and the other solvers
// (compare solvers within one run: docs/performance.md#observers).
// Names: Observer/<plugin>/paper_ph/update[/offset_free], Observer/mhe/paper_ph/update/<variant>.
#include <benchmark/benchmark.h>

#include <map>
#include <string>
#include <utility>
#include <vector>

#include "bench_util.h"

namespace {
using namespace issmpc;

void BM_ObserverUpdate(benchmark::State& state, const std::string& name, bool offset_free,
                       const std::map<std::string, std::string>& options) {
  const LstmModel& model = bench::PaperModel().model;
  auto observer = bench::MakePlugin<Observer>(name, options);
  const ObserverResult init = observer->Initialize(*bench::AsModel(model), Eigen::VectorXd::Zero(model.state_dim()));
  if (!init.ok()) {
    state.SkipWithError(("Initialize failed: " + init.message).c_str());
    return;
  }
  if (offset_free && !observer->EnableOutputDisturbance().ok()) {
    state.SkipWithError("EnableOutputDisturbance failed");
    return;
  }
  // u(k) a slow sine in [-0.5, 0.5], y_m(k) the model's own output plus noise of std 0.02 (normalised).
  constexpr int kSamples = 1000;
  std::vector<Eigen::VectorXd> u(kSamples, Eigen::VectorXd(1)), y(kSamples, Eigen::VectorXd(1));
  Rng rng(1, 0x0B5);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(model.nx()), xi = x, yk(1);
  for (int k = 0; k < kSamples; ++k) {
    u[k][0] = 0.5 * std::sin(0.02 * k);
    model.Output(xi, yk);
    y[k][0] = yk[0] + rng.Normal(0.0, 0.02);
    model.Step(x, xi, u[k], x, xi);
  }
  int k = 0;
  bool ok = true;
  for (auto _ : state) {
    ok = observer->Update(u[k], y[k]).ok() && ok;
    benchmark::DoNotOptimize(observer->state().data());
    if (++k == kSamples) k = 0;
  }
  if (!ok || !observer->state().allFinite()) state.SkipWithError("an update failed");
}

/// Whether the observer estimates an output disturbance itself (asked once, at registration: one design).
bool HasDisturbanceModel(const std::string& name) {
  const LstmModel& model = bench::PaperModel().model;
  auto observer = bench::Registry().CreateWithDefaults<Observer>(name);
  return observer->Initialize(*bench::AsModel(model), Eigen::VectorXd::Zero(model.state_dim())).ok() &&
         observer->EnableOutputDisturbance().ok();
}

int Register() {
  for (const std::string& name : bench::Registry().Names(PluginCategory::kObserver)) {
    const std::string row = "Observer/" + name + "/paper_ph/update";
    benchmark::RegisterBenchmark(row.c_str(), BM_ObserverUpdate, name, false, std::map<std::string, std::string>{});
    if (HasDisturbanceModel(name)) {
      benchmark::RegisterBenchmark((row + "/offset_free").c_str(), BM_ObserverUpdate, name, true,
                                   std::map<std::string, std::string>{});
    }
  }
  if (!bench::Registry().Has(PluginCategory::kObserver, "mhe")) return 0;
  const std::vector<std::pair<std::string, std::map<std::string, std::string>>> variants = {
      {"initial_state", {{"decision_variables", "initial_state"}}},
      {"initial_state/ceres", {{"decision_variables", "initial_state"}, {"solver", "ceres"}}},
      {"initial_state/ipopt", {{"decision_variables", "initial_state"}, {"solver", "ipopt"}}},
      {"process_noise/ceres", {{"solver", "ceres"}}},
      {"process_noise/ipopt", {{"solver", "ipopt"}}},
  };
  for (const auto& [variant, options] : variants) {
    if (options.count("solver") && !bench::Registry().Has(PluginCategory::kMpcSolver, options.at("solver"))) continue;
    benchmark::RegisterBenchmark(("Observer/mhe/paper_ph/update/" + variant).c_str(), BM_ObserverUpdate, "mhe", false,
                                 options);
  }
  return 0;
}
const int kRegistered = Register();

}  // namespace

BENCHMARK_MAIN();

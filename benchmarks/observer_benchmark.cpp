// One Update() of each observer plugin (χ̂(k) → χ̂(k+1) from u(k), y_m(k)) on the certified pH model
// of the tests (n_x = 7). The design (e.g. lstm_observer's Prop. 3 gain optimisation) runs once,
// outside the timed loop. The inputs cycle through 1000 samples of a noisy excitation around the
// model's working range (deterministic seed), so the estimate stays in a realistic region. An observer
// with a disturbance model of its own (EnableOutputDisturbance: ekf, ukf on [χ; d]) also runs offset-free.
// Names: Observer/<plugin>/paper_ph/update[/offset_free].
#include <benchmark/benchmark.h>

#include <string>
#include <vector>

#include "bench_util.h"

namespace {
using namespace issmpc;

void BM_ObserverUpdate(benchmark::State& state, const std::string& name, bool offset_free) {
  const LstmModel& model = bench::PaperModel().model;
  auto observer = bench::Registry().CreateWithDefaults<Observer>(name);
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
    benchmark::RegisterBenchmark(row.c_str(), BM_ObserverUpdate, name, false);
    if (HasDisturbanceModel(name)) {
      benchmark::RegisterBenchmark((row + "/offset_free").c_str(), BM_ObserverUpdate, name, true);
    }
  }
  return 0;
}
const int kRegistered = Register();

}  // namespace

BENCHMARK_MAIN();

// Simulating one 2000-sample experiment of the pH plant at Ts = 10 s (CVODE BDF).
#include <benchmark/benchmark.h>

#include "bench_util.h"

namespace {

void BM_PhExperiment(benchmark::State& state) {
  auto plant = issmpc::bench::Registry().CreateWithDefaults<issmpc::Plant>("ph_reactor");
  issmpc::Rng rng(1);
  issmpc::MprsOptions mprs;
  mprs.level_min = plant->info().input_min;
  mprs.level_max = plant->info().input_max;
  const Eigen::MatrixXd u = issmpc::MakeMprs(mprs, 2000, &rng);
  Eigen::VectorXd x0;
  plant->SteadyState(u.row(0).transpose(), &x0);
  bool ok = true;
  for (auto _ : state) {
    plant->Reset(x0);
    const issmpc::SampledRun run = issmpc::SimulateSampled(*plant, u, 10.0);
    ok = ok && run.result.ok();
    benchmark::DoNotOptimize(run.y_clean.data());
  }
  if (!ok) state.SkipWithError("plant failed");
  state.counters["samples"] = 2000;
}
BENCHMARK(BM_PhExperiment)->Name("Plant/ph_reactor/experiment_2000")->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();

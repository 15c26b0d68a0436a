// One iteration (ceres) / one epoch (rmsprop) of each trainer plugin on the paper's data set
// (n_x = 7, 15 training experiments of 2000 samples).
#include <benchmark/benchmark.h>

#include "bench_util.h"
#include "issmpc/trainer.h"

namespace {

void BM_TrainerIteration(benchmark::State& state, const std::string& name) {
  auto& reg = issmpc::bench::Registry();
  if (!reg.Has(issmpc::PluginCategory::kTrainer, name)) {
    state.SkipWithError(("trainer plugin '" + name + "' is not built").c_str());
    return;
  }
  issmpc::TrainingOptions opt;
  opt.max_iterations = 1;
  opt.jobs = 0;
  const issmpc::TrainingProblem problem(issmpc::bench::PaperDataset(), opt, reg);
  auto trainer = reg.CreateWithDefaults<issmpc::Trainer>(name);
  int iterations = 0;
  bool usable = true;
  for (auto _ : state) {
    const issmpc::TrainingResult r = trainer->Train(problem);
    iterations += r.iterations;
    usable = usable && r.usable();
  }
  if (!usable) state.SkipWithError("training produced no usable model");
  state.counters["iterations"] = benchmark::Counter(iterations, benchmark::Counter::kAvgIterations);
}
BENCHMARK_CAPTURE(BM_TrainerIteration, ceres, std::string("ceres"))
    ->Name("Trainer/ceres/paper_ph/one_iteration")
    ->Unit(benchmark::kMillisecond)
    ->Iterations(3);
BENCHMARK_CAPTURE(BM_TrainerIteration, rmsprop, std::string("rmsprop"))
    ->Name("Trainer/rmsprop/paper_ph/one_epoch")
    ->Unit(benchmark::kMillisecond)
    ->Iterations(3);

}  // namespace

BENCHMARK_MAIN();

// The paper's closed loop (Figs. 4–5; scenarios/paper_ph.yaml: 550 samples at Ts = 10 s, controller on at 500 s,
// set-points 7, 8, 6.5, 6, 7.5 pH for 1000 s each, measurement noise std 0.02 pH) with the ph_reactor plant (CVODE),
// per (observer, solver) pair of the build's plugins (the pairs of paper_ph.yaml among them), excluding training and
// the observer's design: the certified pH model of the tests stands for the trained one. Target (scripts/bench): ≤ 2 s
// per pair. One closed loop per iteration. Names: ClosedLoop/<observer>/<solver>/paper_ph[/offset_free]. Counters:
// samples, MPC solves, fallbacks, median solver iterations, median solve time (µs: the warm solves of a real closed
// loop, where the estimate moves with the noise); a run that did not complete fails the benchmark. The offset_free
// variants run the same loop with control.offset_free (docs/paper-notes.md#offset-free): d̂ and the target move every
// sample.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <string>
#include <vector>

#include "bench_util.h"

namespace {
using namespace issmpc;

void BM_ClosedLoop(benchmark::State& state, const std::string& observer, const std::string& solver_name,
                   bool offset_free) {
  auto solver = bench::MakePlugin<MpcSolver>(solver_name);
  ClosedLoopSettings loop = bench::PaperLoopSettings();
  loop.offset_free.enabled = offset_free;
  bench::PaperLoop paper(observer, loop);  // plant, observer design, noise: outside the timed loop
  ClosedLoopTrace trace;
  for (auto _ : state) {
    trace = paper.Run(solver.get());
    benchmark::DoNotOptimize(trace.y.data());
  }
  if (!trace.complete()) {
    state.SkipWithError(("plant failed: " + trace.plant_result.message).c_str());
    return;
  }
  const ClosedLoopMetrics m =
      ComputeClosedLoopMetrics(trace, loop, Eigen::VectorXd::Constant(1, 0.0), Eigen::VectorXd::Constant(1, 1e9));
  state.counters["samples"] = trace.samples_completed;
  state.counters["solves"] = m.solves;
  state.counters["fallbacks"] = m.fallbacks;
  state.counters["iterations_median"] = m.iterations_median;
  state.counters["iae"] = m.iae;
  state.counters["solve_median_us"] = 1e6 * m.solve_time_median_s;
}

/// One closed loop per (observer, solver) pair of the build's plugins (the registry's lists, so a new
/// plugin is measured without an edit here), nominal and offset-free.
int Register() {
  for (const std::string& observer : bench::Registry().Names(PluginCategory::kObserver)) {
    for (const std::string& solver : bench::Registry().Names(PluginCategory::kMpcSolver)) {
      for (bool offset_free : {false, true}) {
        const std::string name =
            "ClosedLoop/" + observer + "/" + solver + "/paper_ph" + (offset_free ? "/offset_free" : "");
        benchmark::RegisterBenchmark(name.c_str(), BM_ClosedLoop, observer, solver, offset_free)
            ->Unit(benchmark::kMillisecond)
            ->Iterations(1);
      }
    }
  }
  return 0;
}
const int kRegistered = Register();

}  // namespace

BENCHMARK_MAIN();

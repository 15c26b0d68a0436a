// The GRU's hot paths next to the LSTM's at the same state sizes n_x ∈ {8, 16, 32, 64}, so one run
// compares the two model classes: one step (observers, plant/lstm) and one training experiment's
// loss with its BPTT gradient (the trainers' inner loop, T = 2000 samples, washout 50). The LSTM's
// state is 2 n_x ([x; ξ]), the GRU's n_x.
#include <benchmark/benchmark.h>

#include <cmath>

#include "issmpc/gru_sequence.h"
#include "issmpc/lstm_sequence.h"
#include "issmpc/gru.h"
#include "issmpc/lstm.h"

namespace {
using issmpc::GruModel;
using issmpc::LstmModel;

constexpr int kSamples = 2000, kWashout = 50;

/// The state sizes every benchmark here runs at.
void StateSizes(benchmark::internal::Benchmark* b) {
  b->ArgName("nx");
  for (int nx : {8, 16, 32, 64}) b->Arg(nx);
}

void ExperimentSignals(Eigen::MatrixXd* u, Eigen::MatrixXd* y) {
  u->resize(kSamples, 1);
  y->resize(kSamples, 1);
  for (int k = 0; k < kSamples; ++k) {
    (*u)(k, 0) = std::sin(0.01 * k);
    (*y)(k, 0) = std::cos(0.013 * k);
  }
}

void BM_GruStep(benchmark::State& state) {
  const int nx = static_cast<int>(state.range(0));
  const GruModel m = GruModel::Random(nx, 1, 1, 1);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(nx), u(1);
  u[0] = 0.3;
  for (auto _ : state) {
    m.Step(x, u, x);
    benchmark::DoNotOptimize(x.data());
  }
  if (!x.allFinite()) state.SkipWithError("non-finite state");
}
BENCHMARK(BM_GruStep)->Name("Gru/step")->Apply(StateSizes);

void BM_LstmStepSameSize(benchmark::State& state) {
  const int nx = static_cast<int>(state.range(0));
  const LstmModel m = LstmModel::Random(nx, 1, 1, 1);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(nx), xi = Eigen::VectorXd::Zero(nx), u(1);
  u[0] = 0.3;
  for (auto _ : state) {
    m.Step(x, xi, u, x, xi);
    benchmark::DoNotOptimize(x.data());
  }
  if (!x.allFinite()) state.SkipWithError("non-finite state");
}
BENCHMARK(BM_LstmStepSameSize)->Name("Lstm/step")->Apply(StateSizes);

void BM_GruMseGradient(benchmark::State& state) {
  const int nx = static_cast<int>(state.range(0));
  const GruModel m = GruModel::Random(nx, 1, 1, 3);
  Eigen::MatrixXd u, y;
  ExperimentSignals(&u, &y);
  const Eigen::VectorXd x0 = Eigen::VectorXd::Zero(nx);
  issmpc::GruSequenceEvaluator ev;
  Eigen::VectorXd g = Eigen::VectorXd::Zero(m.num_params());
  for (auto _ : state) {
    g.setZero();
    benchmark::DoNotOptimize(ev.Mse(m, u, y, kWashout, x0, &g));
  }
  if (!g.allFinite()) state.SkipWithError("non-finite gradient");
  state.counters["params"] = m.num_params();
}
BENCHMARK(BM_GruMseGradient)->Name("Gru/mse_gradient")->Apply(StateSizes)->Unit(benchmark::kMicrosecond);

void BM_LstmMseGradient(benchmark::State& state) {
  const int nx = static_cast<int>(state.range(0));
  const LstmModel m = LstmModel::Random(nx, 1, 1, 3);
  Eigen::MatrixXd u, y;
  ExperimentSignals(&u, &y);
  const Eigen::VectorXd z = Eigen::VectorXd::Zero(nx);
  issmpc::LstmSequenceEvaluator ev;
  Eigen::VectorXd g = Eigen::VectorXd::Zero(m.num_params());
  for (auto _ : state) {
    g.setZero();
    benchmark::DoNotOptimize(ev.Mse(m, u, y, kWashout, z, z, &g));
  }
  if (!g.allFinite()) state.SkipWithError("non-finite gradient");
  state.counters["params"] = m.num_params();
}
BENCHMARK(BM_LstmMseGradient)->Name("Lstm/mse_gradient")->Apply(StateSizes)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();

// The LSTM model's hot paths: one step (n_x = 7), a rollout over N = 10 with the exact gradient
// (the MPC's inner loop), and one training experiment's loss with its BPTT gradient and its
// residual Jacobian (the trainers' inner loop).
#include <benchmark/benchmark.h>

#include "issmpc/lstm.h"
#include "issmpc/lstm_sequence.h"

namespace {
using issmpc::LstmModel;

void BM_LstmStep(benchmark::State& state) {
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
BENCHMARK(BM_LstmStep)->Name("Lstm/step")->Arg(7);

// Rollout over N steps from a state, cost Σ ‖y − ȳ‖² and its gradient w.r.t. the N inputs by the
// sequence evaluator's BPTT (the same exact-gradient path an MPC uses).
void BM_LstmRolloutGradient(benchmark::State& state) {
  const int N = static_cast<int>(state.range(0));
  const LstmModel m = LstmModel::Random(7, 1, 1, 2);
  Eigen::MatrixXd u = Eigen::MatrixXd::Constant(N + 1, 1, 0.2), y = Eigen::MatrixXd::Constant(N + 1, 1, 0.5);
  const Eigen::VectorXd x0 = Eigen::VectorXd::Constant(7, 0.1), xi0 = Eigen::VectorXd::Constant(7, -0.1);
  issmpc::LstmSequenceEvaluator ev;
  Eigen::VectorXd g = Eigen::VectorXd::Zero(m.num_params());
  double loss = 0;
  for (auto _ : state) {
    g.setZero();
    loss = ev.Mse(m, u, y, 0, x0, xi0, &g);
    benchmark::DoNotOptimize(loss);
  }
  if (!std::isfinite(loss) || !g.allFinite()) state.SkipWithError("non-finite result");
}
BENCHMARK(BM_LstmRolloutGradient)->Name("Lstm/rollout_weight_gradient")->Arg(10);

void BM_LstmExperimentGradient(benchmark::State& state) {
  const int T = static_cast<int>(state.range(0));
  const LstmModel m = LstmModel::Random(7, 1, 1, 3);
  Eigen::MatrixXd u(T, 1), y(T, 1);
  for (int k = 0; k < T; ++k) {
    u(k, 0) = std::sin(0.01 * k);
    y(k, 0) = std::cos(0.013 * k);
  }
  const Eigen::VectorXd z = Eigen::VectorXd::Zero(7);
  issmpc::LstmSequenceEvaluator ev;
  Eigen::VectorXd g = Eigen::VectorXd::Zero(m.num_params());
  for (auto _ : state) {
    g.setZero();
    benchmark::DoNotOptimize(ev.Mse(m, u, y, 50, z, z, &g));
  }
  if (!g.allFinite()) state.SkipWithError("non-finite gradient");
  state.counters["samples"] = T;
}
BENCHMARK(BM_LstmExperimentGradient)->Name("Lstm/experiment_bptt")->Arg(2000)->Unit(benchmark::kMicrosecond);

void BM_LstmExperimentJacobian(benchmark::State& state) {
  const int T = static_cast<int>(state.range(0));
  const LstmModel m = LstmModel::Random(7, 1, 1, 3);
  Eigen::MatrixXd u(T, 1), y(T, 1);
  for (int k = 0; k < T; ++k) {
    u(k, 0) = std::sin(0.01 * k);
    y(k, 0) = std::cos(0.013 * k);
  }
  const Eigen::VectorXd z = Eigen::VectorXd::Zero(7);
  issmpc::LstmSequenceEvaluator ev;
  std::vector<double> r(T - 50), J(static_cast<std::size_t>(T - 50) * m.num_params());
  for (auto _ : state) {
    ev.Residuals(m, u, y, 50, z, z, r.data(), J.data());
    benchmark::DoNotOptimize(J.data());
  }
  state.counters["samples"] = T;
}
BENCHMARK(BM_LstmExperimentJacobian)->Name("Lstm/experiment_jacobian")->Arg(2000)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();

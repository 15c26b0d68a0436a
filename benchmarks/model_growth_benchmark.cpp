// How the cost of a model class grows with its size, through the model seam (issmpc/model.h), for
// every model plugin of the build (lstm, gru, the stacks, any other): one step (plant/lstm, the open-
// loop observer), one step with its Jacobians (EKF, MPC sensitivities), a 2000-sample free run's MSE
// with its BPTT gradient (the first-order trainers' inner loop) and a 60-sample run's residual
// Jacobian by forward sensitivities (Levenberg–Marquardt), at layer sizes n_x ∈ {7, 16, 32, 64}
// (a stack: two layers of n_x). docs/performance.md sets the measured log–log slopes next to what the
// algorithms predict; scripts/bench-growth makes that table from this binary's JSON output.
#include <benchmark/benchmark.h>

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "bench_util.h"
#include "issmpc/model.h"

namespace {
using issmpc::ModelShape;
using issmpc::RecurrentModel;

constexpr int kLongSamples = 2000, kWashout = 50;
constexpr int kShortSamples = 60, kShortWashout = 10;  // the Jacobian is T·n_y × num_params
const int kSizes[] = {7, 16, 32, 64};

/// A class's model of layer size nx (a class that refuses one layer gets two), its weights seeded.
std::unique_ptr<RecurrentModel> MakeModel(const std::string& name, int nx) {
  return issmpc::bench::ModelOfLayerSize(name, nx,
                                         [](RecurrentModel& m, const ModelShape& shape) { m.Initialize(shape, 1); });
}

void Signals(int samples, Eigen::MatrixXd* u, Eigen::MatrixXd* y) {
  u->resize(samples, 1);
  y->resize(samples, 1);
  for (int k = 0; k < samples; ++k) {
    (*u)(k, 0) = std::sin(0.01 * k);
    (*y)(k, 0) = 0.5 * std::cos(0.013 * k);
  }
}

void Counters(benchmark::State& state, const RecurrentModel& m) {
  state.counters["state_dim"] = m.state_dim();
  state.counters["params"] = m.num_params();
}

void Step(benchmark::State& state, const std::string& name) {
  const auto m = MakeModel(name, static_cast<int>(state.range(0)));
  Eigen::VectorXd chi = Eigen::VectorXd::Zero(m->state_dim()), u = Eigen::VectorXd::Constant(1, 0.3);
  for (auto _ : state) {
    m->Step(chi, u, chi);
    benchmark::DoNotOptimize(chi.data());
  }
  if (!chi.allFinite()) state.SkipWithError("non-finite state");
  Counters(state, *m);
}

void StepJacobians(benchmark::State& state, const std::string& name) {
  const auto m = MakeModel(name, static_cast<int>(state.range(0)));
  const int n = m->state_dim();
  Eigen::VectorXd chi = Eigen::VectorXd::Constant(n, 0.1), next(n), u = Eigen::VectorXd::Constant(1, 0.3);
  Eigen::MatrixXd d_chi(n, n), d_u(n, 1);
  for (auto _ : state) {
    m->StepJacobians(chi, u, next, d_chi, d_u);
    benchmark::DoNotOptimize(d_chi.data());
  }
  if (!d_chi.allFinite()) state.SkipWithError("non-finite Jacobian");
  Counters(state, *m);
}

void RolloutGradient(benchmark::State& state, const std::string& name) {
  const auto m = MakeModel(name, static_cast<int>(state.range(0)));
  auto eval = m->MakeSequenceEvaluator();
  Eigen::MatrixXd u, y;
  Signals(kLongSamples, &u, &y);
  const Eigen::VectorXd chi0 = Eigen::VectorXd::Zero(m->state_dim());
  Eigen::VectorXd gradient = Eigen::VectorXd::Zero(m->num_params());
  for (auto _ : state) {
    gradient.setZero();
    benchmark::DoNotOptimize(eval->Mse(u, y, kWashout, chi0, &gradient));
  }
  if (!gradient.allFinite()) state.SkipWithError("non-finite gradient");
  Counters(state, *m);
}

void ResidualJacobian(benchmark::State& state, const std::string& name) {
  const auto m = MakeModel(name, static_cast<int>(state.range(0)));
  auto eval = m->MakeSequenceEvaluator();
  Eigen::MatrixXd u, y;
  Signals(kShortSamples, &u, &y);
  const Eigen::VectorXd chi0 = Eigen::VectorXd::Zero(m->state_dim());
  const int rows = kShortSamples - kShortWashout;
  std::vector<double> r(static_cast<std::size_t>(rows)), jac(static_cast<std::size_t>(rows) * m->num_params());
  for (auto _ : state) {
    eval->Residuals(u, y, kShortWashout, chi0, r.data(), jac.data());
    benchmark::DoNotOptimize(jac.data());
  }
  if (!std::isfinite(jac.back())) state.SkipWithError("non-finite Jacobian");
  Counters(state, *m);
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  using Fn = void (*)(benchmark::State&, const std::string&);
  const std::pair<const char*, Fn> kinds[] = {{"step", Step},
                                              {"step_jacobians", StepJacobians},
                                              {"rollout_gradient", RolloutGradient},
                                              {"residual_jacobian", ResidualJacobian}};
  for (const issmpc::PluginDescriptor& d : issmpc::bench::Registry().List()) {
    if (d.category != issmpc::PluginCategory::kModel) continue;
    for (const auto& [kind, fn] : kinds) {
      auto* b = benchmark::RegisterBenchmark(("Model/" + d.name + "/" + kind).c_str(), fn, d.name);
      b->ArgName("nx");
      for (int nx : kSizes) b->Arg(nx);
      if (std::string(kind) == "residual_jacobian") b->Unit(benchmark::kMillisecond);
      if (std::string(kind) == "rollout_gradient") b->Unit(benchmark::kMicrosecond);
    }
  }
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}

// A warm MPC solve per model class and mpc_solver plugin with its default options (the LSTM's MPC
// has the exact Hessian, the GRU's is Gauss–Newton only: docs/models.md#control): the paper's
// certified pH LSTM (n_x = 7, state_dim 14) against certified GRUs of the same state size (n_x = 14)
// and of n_x = 8, all with N = 10, Q = I, R = 5, u ∈ [−1, 1] (docs/paper-notes.md#mpc-paper-test).
// The problem is the same for every class: the target is the equilibrium whose output lies 70 % of
// the way from the steady output at ū = −0.5 to that at ū = +0.5; the controller has been at the
// steady state of ū = −0.5, has solved once (cold, from ū·1) and applied its first move, and now
// solves from the next state with its shifted plan as the warm start, as MpcController::Step does.
// Names: ModelMpc/<class>_nx<n>/<solver>/N:10/warm. Counter solver_iterations: iterations per solve.
// ModelMpc/trained_<class>_nx<n>/…: the same problem on trained models of the same state size, the
// LSTM n_x = 7 and the GRU n_x = 14 of benchmarks/fixtures (trained alike on Dataset_6000).
//
// How the warm solve grows (docs/performance.md#mpc-cost-growth): MpcGrowth/<class>/<solver>/nx:<n>/N:<N>
// for every model plugin of the build, layer sizes n_x ∈ {7, 16, 32, 64} (a stack: two layers of n_x)
// and horizons N ∈ {10, 20, 50}, the same problem as above; each model is the class's own training
// initialisation (InitializeForTraining: random, shrunk until certified with a 0.05 clearance), so
// that every size is certified without training.
// scripts/bench-growth gives the slopes in n_x and in N.
#include <benchmark/benchmark.h>

#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "bench_util.h"
#include "issmpc/model_file.h"

namespace {
using namespace issmpc;

/// A δISS-certified GRU (θ = [vec W; vec U; b; vec C; b_y], gru.h): drawn at random, then its
/// recurrent weights U shrunk by 0.8 until the certificate holds (all of θ if that is not enough).
std::unique_ptr<RecurrentModel> CertifiedGru(int nx) {
  auto m = bench::Registry().CreateWithDefaults<RecurrentModel>("gru");
  m->Initialize(ModelShape{1, 1, {nx}}, 2026);
  Eigen::VectorXd theta(m->num_params());
  const Eigen::Index u_begin = 3 * nx, u_size = 3 * nx * nx;  // n_u = 1
  for (int k = 0; k < 120 && !m->Certify().delta_iss; ++k) {
    m->GetParams(theta);
    if (k < 60) {
      theta.segment(u_begin, u_size) *= 0.8;
    } else {
      theta *= 0.8;
    }
    m->SetParams(theta);
  }
  if (!m->Certify().delta_iss) throw std::runtime_error("no certified GRU of n_x = " + std::to_string(nx));
  return m;
}

std::unique_ptr<RecurrentModel> MakeModel(const std::string& model_class, int nx) {
  return model_class == "lstm" ? bench::AsModel(bench::PaperModel().model) : CertifiedGru(nx);
}

/// The warm problem of the header: problem, its state χ(k) and the shifted plan.
struct WarmCase {
  std::unique_ptr<MpcProblem> problem;
  Eigen::VectorXd warm;
};

WarmCase MakeCase(const RecurrentModel& model, MpcSolver& solver, int horizon_steps = 10) {
  MpcSettings s;  // the paper's Q = I, R = 5 (and N = 10 by default)
  s.horizon_steps = horizon_steps;
  if (!s.Complete(model).empty()) throw std::runtime_error("bad settings");
  Eigen::VectorXd y_lo(1), y_hi(1);
  const Eigen::VectorXd chi_lo = SteadyState(model, Eigen::VectorXd::Constant(1, -0.5));
  model.Output(chi_lo, y_lo);
  model.Output(SteadyState(model, Eigen::VectorXd::Constant(1, 0.5)), y_hi);
  const ModelEquilibrium eq = ComputeEquilibrium(model, y_lo + 0.7 * (y_hi - y_lo), s.u_min, s.u_max);
  WarmCase c;
  c.problem = std::make_unique<MpcProblem>(model, s, ComputeModelTerminalWeight(model, s.Q, &eq));
  c.problem->SetTarget(eq);
  c.problem->SetInitialState(chi_lo);
  MpcSolveResult r;
  solver.Solve(*c.problem, eq.u.replicate(s.horizon_steps, 1), bench::PaperBudget(), &r);
  if (!r.usable()) throw std::runtime_error("the cold solve failed: " + r.message);
  Eigen::VectorXd chi1(model.state_dim());
  model.Step(chi_lo, r.z.head(1), chi1);
  c.problem->SetInitialState(chi1);
  const Eigen::Index nz = r.z.size();
  c.warm.resize(nz);
  c.warm.head(nz - 1) = r.z.tail(nz - 1);
  c.warm[nz - 1] = r.z[nz - 1];
  return c;
}

/// Times warm solves of `c` (the benchmark loop) and sets the counters; skips with the solver's message
/// when a solve is not usable. Counter solver_iterations (not "iterations": the JSON has that key).
void TimeWarmSolves(benchmark::State& state, MpcSolver& solver, WarmCase& c) {
  MpcSolveResult r;
  int iterations = 0;
  for (auto _ : state) {
    solver.Solve(*c.problem, c.warm, bench::PaperBudget(), &r);
    if (!r.usable()) {
      state.SkipWithError(("not usable: " + r.message).c_str());
      return;
    }
    iterations = r.iterations;
  }
  state.counters["solver_iterations"] = iterations;
  state.counters["exact_hessian"] = c.problem->has_exact_hessian() ? 1 : 0;
}

void BM_WarmSolve(benchmark::State& state, const std::string& model_class, int nx, const std::string& solver_name) {
  const auto model = MakeModel(model_class, nx);
  auto solver = bench::Registry().CreateWithDefaults<MpcSolver>(solver_name);
  WarmCase c = MakeCase(*model, *solver);
  TimeWarmSolves(state, *solver, c);
}

/// The same comparison on trained models: an LSTM of n_x = 7 and a GRU of n_x = 14 (state size 14
/// both), trained alike (benchmarks/fixtures/README.md). A random certified GRU is a near-linear model
/// whose warm solve takes fewer iterations than a trained LSTM's; these two are like for like.
void BM_WarmSolveTrained(benchmark::State& state, const std::string& fixture, const std::string& solver_name) {
  const ModelFile file = LoadAnyModelFile(bench::SourcePath("benchmarks/fixtures/" + fixture), bench::Registry());
  auto solver = bench::Registry().CreateWithDefaults<MpcSolver>(solver_name);
  WarmCase c = MakeCase(*file.model, *solver);
  TimeWarmSolves(state, *solver, c);
}

/// A model of class `name` with layer size nx (two layers when the class refuses one), certified.
std::unique_ptr<RecurrentModel> TrainingInitModel(const std::string& name, int nx) {
  return bench::ModelOfLayerSize(
      name, nx, [](RecurrentModel& m, const ModelShape& shape) { m.InitializeForTraining(shape, 2026, 1.0, 0.05); });
}

void BM_WarmSolveGrowth(benchmark::State& state, const std::string& model_class, const std::string& solver_name) {
  const auto model = TrainingInitModel(model_class, static_cast<int>(state.range(0)));
  if (!model->Certify().delta_iss) {
    state.SkipWithError("the training initialisation is not certified");
    return;
  }
  auto solver = bench::Registry().CreateWithDefaults<MpcSolver>(solver_name);
  WarmCase c = MakeCase(*model, *solver, static_cast<int>(state.range(1)));
  TimeWarmSolves(state, *solver, c);
  state.counters["state_dim"] = model->state_dim();
}

int Register() {
  struct ModelCase {
    const char* model_class;
    int nx;
  };
  const std::vector<ModelCase> models = {{"lstm", 7}, {"gru", 14}, {"gru", 8}};
  const std::vector<std::string> solvers = bench::Registry().Names(PluginCategory::kMpcSolver);
  for (const std::string& solver : solvers) {
    for (const ModelCase& m : models) {
      const std::string name =
          std::string("ModelMpc/") + m.model_class + "_nx" + std::to_string(m.nx) + "/" + solver + "/N:10/warm";
      benchmark::RegisterBenchmark(name.c_str(), BM_WarmSolve, std::string(m.model_class), m.nx, solver)
          ->Unit(benchmark::kMicrosecond);
    }
    for (const char* trained : {"lstm_nx7", "gru_nx14"}) {
      const std::string name = std::string("ModelMpc/trained_") + trained + "/" + solver + "/N:10/warm";
      benchmark::RegisterBenchmark(name.c_str(), BM_WarmSolveTrained,
                                   std::string("ph_") + trained + "_dataset6000.json", solver)
          ->Unit(benchmark::kMicrosecond);
    }
  }
  for (const std::string& model_class : bench::Registry().Names(PluginCategory::kModel)) {
    for (const std::string& solver : solvers) {
      const std::string name = "MpcGrowth/" + model_class + "/" + solver;
      benchmark::RegisterBenchmark(name.c_str(), BM_WarmSolveGrowth, model_class, solver)
          ->ArgNames({"nx", "N"})
          ->ArgsProduct({{7, 16, 32, 64}, {10, 20, 50}})
          ->Unit(benchmark::kMicrosecond);
    }
  }
  return 0;
}
const int kRegistered = Register();

}  // namespace

BENCHMARK_MAIN();

// One MPC solve per mpc_solver plugin of the build (once per choice of its `hessian` option) on the paper's problem:
// the certified pH model of the tests (n_x = 7), N = 10, Q = I, R = 5 (docs/paper-notes.md#mpc-paper-test), the budget
// of scenarios/paper_ph.yaml. The problems are taken from a real closed loop (bench_util.h: ph_reactor plant,
// lstm_observer, measurement noise, ipopt with the exact Hessian as the controller, stepped here as RunClosedLoop steps
// it), so the state χ̂(k) and the warm start are what a controller meets:
//   setpoint_change  the first solve after the set-point moves from 7 to 8 pH (k = 150, t = 1500 s)
//   transient        five samples later (k = 155), while the output moves
//   steady           steady tracking of 8 pH (k = 249, the end of that segment)
// and each is solved cold (U = ū·1 of the new target) and warm (the controller's shifted previous
// plan, mpc_controller.cpp). Names: Mpc/<plugin>/paper_ph/N:10/<state>/<start>. Counters: solver
// iterations and cost evaluations per solve; a solve that is not usable fails the benchmark.
// MpcStep/<plugin>/paper_ph/N:10/<state>/{nominal,offset_free}: one controller step (BM_ControllerStep).
// Mpc/<plugin>/quadruple_tank/N:10/<state>/{cold,warm}: the same solves on the quadruple-tank MPC of
// two inputs and two outputs and the same state size (quadruple_tank_snapshots.h), in the same run.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "bench_util.h"
#include "quadruple_tank_snapshots.h"
#include "issmpc/lstm_control.h"

namespace {
using namespace issmpc;

struct Snapshot {
  const char* name;
  int sample;                 // k of the closed loop
  Eigen::VectorXd chi, warm;  // χ̂(k) and the controller's warm start
  Eigen::VectorXd y_bar;      // the set-point, normalised
};

/// Runs the paper's closed loop (set-points 7 then 8 pH) as RunClosedLoop does (closed_loop.cpp:
/// y_m = y + v normalised → observer; the MPC from χ̂(k) once t ≥ 500 s) and records χ̂(k) and the
/// controller's warm start (its plan shifted by one move, the last repeated: mpc_controller.cpp).
const std::vector<Snapshot>& Snapshots() {
  static const std::vector<Snapshot> shots = [] {
    std::vector<Snapshot> s = {
        {"setpoint_change", 150, {}, {}, {}}, {"transient", 155, {}, {}, {}}, {"steady", 249, {}, {}, {}}};
    const ClosedLoopSettings loop = bench::PaperLoopSettings(2);  // 7 pH from k = 50, 8 pH from k = 150
    bench::PaperLoop paper("lstm_observer", loop);
    const Normalization& norm = bench::PaperModel().normalization;
    auto ipopt = bench::MakePlugin<MpcSolver>("ipopt");
    MpcController controller(*bench::AsModel(bench::PaperModel().model), bench::PaperMpcSettings(), ipopt.get(),
                             bench::PaperBudget());
    paper.plant->Reset(paper.x0, 0.0);
    paper.observer->Reset(Eigen::VectorXd::Zero(bench::PaperModel().model.state_dim()));
    Eigen::MatrixXd u(1, 1), y(1, 1), sp(1, 1);
    u(0, 0) = loop.initial_input[0];
    Eigen::VectorXd u_n = norm.NormalizeU(u).row(0).transpose();
    MpcStepRecord rec;
    const int nu = 1;
    for (int k = 0; k < 250; ++k) {
      y.row(0) = paper.plant->Output().transpose() + paper.noise.row(k);
      const Eigen::VectorXd y_n = norm.NormalizeY(y).row(0).transpose();
      if (k == 50 || k == 150) {
        sp(0, 0) = k == 50 ? 7.0 : 8.0;
        controller.SetSetpoint(norm.NormalizeY(sp).row(0).transpose());
      }
      if (k >= 50) {
        for (Snapshot& x : s) {
          if (x.sample != k) continue;
          const Eigen::VectorXd& plan = controller.plan();
          const int nz = static_cast<int>(plan.size());
          x.chi = paper.observer->state();
          x.warm.resize(nz);
          x.warm.head(nz - nu) = plan.tail(nz - nu);
          x.warm.tail(nu) = plan.tail(nu);
          x.y_bar = norm.NormalizeY(sp).row(0).transpose();
        }
        controller.Step(paper.observer->state(), &rec);
        u_n = rec.u;
      }
      paper.observer->Update(u_n, y_n);
      const PlantResult r = paper.plant->Advance(norm.DenormalizeU(u_n.transpose()).row(0).transpose(), 10.0);
      if (!r.ok()) throw std::runtime_error("plant failed at k = " + std::to_string(k) + ": " + r.message);
    }
    return s;
  }();
  return shots;
}

/// Times `plugin` with `options` on `problem` from z0 (one untimed solve first: the plugin's lazy
/// set-up). Counters: iterations and cost evaluations per solve, the objective; a solve that is not
/// usable fails the benchmark.
void TimeSolves(benchmark::State& state, MpcNlp& problem, const Eigen::VectorXd& z0, const std::string& plugin,
                const std::map<std::string, std::string>& options) {
  auto solver = bench::MakePlugin<MpcSolver>(plugin, options);
  const MpcSolverBudget budget = bench::PaperBudget();
  MpcSolveResult result;
  solver->Solve(problem, z0, budget, &result);
  long iterations = 0, evaluations = 0;
  bool usable = true;
  std::string message;
  for (auto _ : state) {
    solver->Solve(problem, z0, budget, &result);
    iterations += result.iterations;
    evaluations += result.cost_evaluations;
    if (!result.usable() && usable) {
      usable = false;
      message = std::string(ToString(result.status)) + ": " + result.message;
    }
    benchmark::DoNotOptimize(result.z.data());
  }
  if (!usable) state.SkipWithError(("solve not usable: " + message).c_str());
  state.counters["iterations"] =
      benchmark::Counter(static_cast<double>(iterations), benchmark::Counter::kAvgIterations);
  state.counters["evaluations"] =
      benchmark::Counter(static_cast<double>(evaluations), benchmark::Counter::kAvgIterations);
  state.counters["objective"] = result.objective;
}

void BM_MpcSolve(benchmark::State& state, const std::string& plugin, const std::map<std::string, std::string>& options,
                 int snapshot, bool warm) {
  const LstmModel& model = bench::PaperModel().model;
  const Snapshot& shot = Snapshots()[static_cast<std::size_t>(snapshot)];
  const MpcSettings settings = bench::PaperMpcSettings();
  const TerminalWeight terminal =
      ComputeTerminalWeight(Certify(model).A_delta, 1.0).OnState(model.nx());  // q = λ_max(I)
  MpcProblem problem(*bench::AsModel(model), settings, terminal);
  const ModelEquilibrium eq = ComputeEquilibrium(model, shot.y_bar, settings.u_min, settings.u_max);
  problem.SetTarget(eq);
  problem.SetInitialState(shot.chi);
  TimeSolves(state, problem, warm ? shot.warm : Eigen::VectorXd(eq.u.replicate(settings.horizon_steps, 1)), plugin,
             options);
}

/// One solve of the quadruple-tank MPC (two inputs, two outputs) from a snapshot, cold (U = ū·1) or
/// warm; the terminal weight is the one MpcController uses (the class's own: the LSTM's P).
void BM_QuadrupleTankSolve(benchmark::State& state, const std::string& plugin,
                           const std::map<std::string, std::string>& options, int snapshot, bool warm) {
  const RecurrentModel& model = *bench::QuadrupleTankModel().model;
  const bench::QuadrupleTankSnapshot& shot = bench::QuadrupleTankSnapshots()[static_cast<std::size_t>(snapshot)];
  const MpcSettings settings = bench::QuadrupleTankMpcSettings();
  const ModelEquilibrium eq = ComputeEquilibrium(model, shot.y_bar, settings.u_min, settings.u_max);
  MpcProblem problem(model, settings, ComputeModelTerminalWeight(model, settings.Q, &eq));
  problem.SetTarget(eq);
  problem.SetInitialState(shot.chi);
  TimeSolves(state, problem, warm ? shot.warm : Eigen::VectorXd(eq.u.replicate(settings.horizon_steps, 1)), plugin,
             options);
}

/// One receding-horizon step of MpcController from a snapshot's χ̂(k), nominal or offset-free
/// (docs/paper-notes.md#offset-free). Offset-free, each step first moves the target for a d̂ that
/// alternates between 0.05 and 0.0501 (normalised; about 0.1 pH), as a disturbance estimate creeps
/// from sample to sample, so the step pays the target's Newton continuation and a solve toward a
/// target that moved. Both variants warm-start from the controller's own shifted plan.
void BM_ControllerStep(benchmark::State& state, const std::string& plugin, int snapshot, bool offset_free) {
  const Snapshot& shot = Snapshots()[static_cast<std::size_t>(snapshot)];
  auto solver = bench::MakePlugin<MpcSolver>(plugin);
  MpcController controller(*bench::AsModel(bench::PaperModel().model), bench::PaperMpcSettings(), solver.get(),
                           bench::PaperBudget());
  controller.SetSetpoint(shot.y_bar);
  const Eigen::VectorXd d_a = Eigen::VectorXd::Constant(1, 0.05), d_b = Eigen::VectorXd::Constant(1, 0.0501);
  MpcStepRecord rec;
  for (int i = 0; i < 5; ++i) {  // settle the plan (and the target) before timing
    if (offset_free) controller.SetOutputDisturbance(i % 2 ? d_b : d_a);
    controller.Step(shot.chi, &rec);
  }
  long iterations = 0, steps = 0, not_reached = 0;
  bool usable = true;
  for (auto _ : state) {
    if (offset_free && controller.SetOutputDisturbance(steps % 2 ? d_b : d_a) != EquilibriumResult::Status::kFound) {
      ++not_reached;
    }
    controller.Step(shot.chi, &rec);
    iterations += rec.iterations;
    usable = usable && !rec.fallback;
    ++steps;
    benchmark::DoNotOptimize(rec.u.data());
  }
  if (!usable || not_reached > 0) state.SkipWithError("a step fell back or a target was not reached");
  state.counters["solver_iterations"] =
      benchmark::Counter(static_cast<double>(iterations), benchmark::Counter::kAvgIterations);
}

struct SolverCase {
  std::string label, plugin;
  std::map<std::string, std::string> options;
};

/// The configurations of every mpc_solver plugin of the build: its defaults under its own name and,
/// for a plugin with a `hessian` option, one per choice of it, named <plugin>_<choice> (the default
/// choice keeps the plain name; "auto" is left out: it picks one of the others, exact on the LSTM).
/// For the tree's solvers: ipopt_exact, ipopt_gauss_newton, ipopt_lbfgs, nlopt, ceres,
/// projected_newton (Gauss–Newton), projected_newton_exact.
std::vector<SolverCase> SolverCases() {
  std::vector<SolverCase> cases;
  for (const std::string& plugin : bench::Registry().Names(PluginCategory::kMpcSolver)) {
    const PluginDescriptor& d = bench::Registry().Descriptor(PluginCategory::kMpcSolver, plugin);
    const auto hessian = std::find_if(d.options.begin(), d.options.end(),
                                      [](const OptionSpec& o) { return o.name == "hessian" && !o.choices.empty(); });
    if (hessian == d.options.end()) {
      cases.push_back({plugin, plugin, {}});
      continue;
    }
    const std::string default_choice = FormatOptionValue(hessian->default_value);
    for (const std::string& choice : hessian->choices) {
      if (choice == "auto") continue;
      cases.push_back({choice == default_choice ? plugin : plugin + "_" + choice, plugin, {{"hessian", choice}}});
    }
  }
  return cases;
}

int Register() {
  const char* states[] = {"setpoint_change", "transient", "steady"};
  for (const SolverCase& c : SolverCases()) {
    for (int s = 0; s < 3; ++s) {
      for (bool warm : {false, true}) {
        const std::string name = "Mpc/" + c.label + "/paper_ph/N:10/" + states[s] + (warm ? "/warm" : "/cold");
        benchmark::RegisterBenchmark(name.c_str(), BM_MpcSolve, c.plugin, c.options, s, warm)
            ->Unit(benchmark::kMicrosecond);
      }
    }
  }
  for (const SolverCase& c : SolverCases()) {
    for (int s = 0; s < 3; ++s) {
      for (bool warm : {false, true}) {
        const std::string name = "Mpc/" + c.label + "/quadruple_tank/N:10/" + states[s] + (warm ? "/warm" : "/cold");
        benchmark::RegisterBenchmark(name.c_str(), BM_QuadrupleTankSolve, c.plugin, c.options, s, warm)
            ->Unit(benchmark::kMicrosecond);
      }
    }
  }
  for (const std::string& plugin : bench::Registry().Names(PluginCategory::kMpcSolver)) {
    for (int s : {1, 2}) {
      for (bool offset_free : {false, true}) {
        const std::string name =
            "MpcStep/" + plugin + "/paper_ph/N:10/" + states[s] + (offset_free ? "/offset_free" : "/nominal");
        benchmark::RegisterBenchmark(name.c_str(), BM_ControllerStep, plugin, s, offset_free)
            ->Unit(benchmark::kMicrosecond);
      }
    }
  }
  return 0;
}
const int kRegistered = Register();

}  // namespace

BENCHMARK_MAIN();

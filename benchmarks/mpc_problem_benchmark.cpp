// The MPC problem's evaluations (mpc.h) on the certified pH model of the tests (n_x = 7), with the
// paper's tuning (N = 10, Q = I, R = 5, docs/paper-notes.md#mpc-paper-test): what one solver iteration costs.
//   MpcProblem/cost_gradient/N:10       f and ∇f (adjoint recursion)
//   MpcProblem/residuals_jacobian/N:10  r and ∂r/∂U (forward sensitivities)
//   MpcProblem/hessian/N:10             ∇²f (forward-over-adjoint, N·n_u dual directions)
#include <benchmark/benchmark.h>

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "issmpc/certificate.h"
#include "issmpc/lstm_io.h"
#include "issmpc/lstm_control.h"
#include "issmpc/mpc.h"
#include "bench_util.h"

namespace {
using namespace issmpc;

struct Setup {
  std::unique_ptr<MpcProblem> problem;
  Eigen::VectorXd z;
};

/// Target: the equilibrium of pH 8 (normalised); start: the equilibrium of pH 7; z: the warm start
/// ū·1 moved by a deterministic pattern, inside the bounds.
Setup MakeSetup(int N) {
  const LstmModelFile& file = bench::PaperModel();
  const LstmModel& m = file.model;
  MpcSettings s;
  s.horizon_steps = N;
  CompleteForLstm(s, m);
  const TerminalWeight w = ComputeTerminalWeight(Certify(m).A_delta, 1.0).OnState(m.nx());  // q = λ_max(I)
  Eigen::MatrixXd ph(2, 1);
  ph << 7.0, 8.0;
  const Eigen::MatrixXd yn = file.normalization.NormalizeY(ph);
  const ModelEquilibrium from = ComputeEquilibrium(m, yn.row(0).transpose(), s.u_min, s.u_max);
  const ModelEquilibrium to = ComputeEquilibrium(m, yn.row(1).transpose(), s.u_min, s.u_max);
  Setup st;
  st.problem = std::make_unique<MpcProblem>(*bench::AsModel(m), s, w);
  st.problem->SetTarget(to);
  st.problem->SetInitialState(from.chi);
  st.z.resize(st.problem->num_variables());
  for (int i = 0; i < st.z.size(); ++i) st.z[i] = std::max(-1.0, std::min(1.0, to.u[0] + 0.2 * std::sin(1.0 + i)));
  return st;
}

void BM_CostGradient(benchmark::State& state) {
  Setup st = MakeSetup(static_cast<int>(state.range(0)));
  std::vector<double> g(st.problem->num_variables());
  double f = 0;
  for (auto _ : state) {
    f = st.problem->Cost(st.z.data(), g.data());
    benchmark::DoNotOptimize(f);
    benchmark::DoNotOptimize(g.data());
  }
  if (!std::isfinite(f)) state.SkipWithError("non-finite cost");
  state.counters["variables"] = st.problem->num_variables();
}
BENCHMARK(BM_CostGradient)->Name("MpcProblem/cost_gradient")->ArgName("N")->Arg(10);

void BM_ResidualsJacobian(benchmark::State& state) {
  Setup st = MakeSetup(static_cast<int>(state.range(0)));
  const int nz = st.problem->num_variables(), nr = st.problem->num_residuals();
  std::vector<double> r(nr), J(static_cast<std::size_t>(nr) * nz);
  for (auto _ : state) {
    st.problem->Residuals(st.z.data(), r.data(), J.data());
    benchmark::DoNotOptimize(J.data());
  }
  for (double v : J) {
    if (!std::isfinite(v)) {
      state.SkipWithError("non-finite Jacobian");
      break;
    }
  }
  state.counters["residuals"] = nr;
}
BENCHMARK(BM_ResidualsJacobian)->Name("MpcProblem/residuals_jacobian")->ArgName("N")->Arg(10);

void BM_Hessian(benchmark::State& state) {
  Setup st = MakeSetup(static_cast<int>(state.range(0)));
  const int nz = st.problem->num_variables();
  std::vector<double> H(static_cast<std::size_t>(nz) * nz);
  for (auto _ : state) {
    st.problem->Hessian(st.z.data(), H.data());
    benchmark::DoNotOptimize(H.data());
  }
  for (double v : H) {
    if (!std::isfinite(v)) {
      state.SkipWithError("non-finite Hessian");
      break;
    }
  }
  state.counters["variables"] = nz;
}
BENCHMARK(BM_Hessian)->Name("MpcProblem/hessian")->ArgName("N")->Arg(10);

// For comparison: the Gauss–Newton Hessian 2JᵀJ of the seam (one Jacobian and a product).
void BM_GaussNewton(benchmark::State& state) {
  Setup st = MakeSetup(static_cast<int>(state.range(0)));
  const int nz = st.problem->num_variables();
  std::vector<double> H(static_cast<std::size_t>(nz) * nz);
  for (auto _ : state) {
    st.problem->GaussNewtonHessian(st.z.data(), H.data());
    benchmark::DoNotOptimize(H.data());
  }
}
BENCHMARK(BM_GaussNewton)->Name("MpcProblem/gauss_newton_hessian")->ArgName("N")->Arg(10);

}  // namespace

BENCHMARK_MAIN();

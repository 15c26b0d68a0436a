// The control side on every model class through the model seam (docs/models.md#control): a GRU's
// MPC problem (derivatives by central differences, Gauss–Newton only), its default terminal
// ingredient (the discrete Lyapunov inequality at the linearisation), lstm_observer's refusal of a
// non-LSTM model, the lstm plant reading a GRU model file, and a short GRU closed loop on the pH plant
// with every solver and the ekf and open_loop observers, with zero failures.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "issmpc/closed_loop.h"
#include "issmpc/error.h"
#include "issmpc/model.h"
#include "issmpc/model_file.h"
#include "issmpc/lstm_control.h"
#include "issmpc/mpc.h"
#include "issmpc/observer.h"
#include "issmpc/options.h"
#include "issmpc/plant.h"
#include "issmpc/scenario.h"
#include "run_context.h"
#include "support/ph_lstm_fixture.h"
#include "test_util.h"

namespace issmpc {
namespace {

using ::testing::HasSubstr;

/// Round-trip text of a number for a --set value.
std::string Str(double v) {
  char text[32];
  std::snprintf(text, sizeof(text), "%.17g", v);
  return text;
}

/// A δISS-certified GRU (θ = [vec W; vec U; b; vec C; b_y], gru.h): drawn at random, then its
/// recurrent weights U shrunk by 0.8 until the certificate holds (all of θ if that is not enough).
std::unique_ptr<RecurrentModel> CertifiedGru(int nx, std::uint64_t seed) {
  auto m = test::BuildRegistry().CreateWithDefaults<RecurrentModel>("gru");
  m->Initialize(ModelShape{1, 1, {nx}}, seed);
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
  return m;
}

double LambdaMax(const Eigen::MatrixXd& s) {
  return Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(0.5 * (s + s.transpose())).eigenvalues().maxCoeff();
}

/// ȳ between the steady-state outputs at ū = ±0.5 (reachable with ū in [−1, 1]).
Eigen::VectorXd ReachableSetpoint(const RecurrentModel& m, double t) {
  Eigen::VectorXd y_lo(1), y_hi(1);
  m.Output(SteadyState(m, Eigen::VectorXd::Constant(1, -0.5)), y_lo);
  m.Output(SteadyState(m, Eigen::VectorXd::Constant(1, 0.5)), y_hi);
  return (1 - t) * y_lo + t * y_hi;
}

TEST(ControlModelClasses, GruMpcDerivativesByCentralDifferencesAndGaussNewtonOnly) {
  const auto gru = CertifiedGru(5, 3);
  ASSERT_TRUE(gru->Certify().delta_iss);
  MpcSettings s;
  s.horizon_steps = 6;
  ASSERT_EQ(s.Complete(*gru), "");
  const ModelEquilibrium eq = ComputeEquilibrium(*gru, ReachableSetpoint(*gru, 0.7), s.u_min, s.u_max);
  const TerminalWeight w = ComputeModelTerminalWeight(*gru, s.Q, &eq);
  EXPECT_EQ(w.kind, "lyapunov_linearization") << w.description;
  MpcProblem p(*gru, s, w);
  EXPECT_FALSE(p.has_exact_hessian());
  p.SetTarget(eq);
  p.SetInitialState(SteadyState(*gru, Eigen::VectorXd::Constant(1, -0.6)));
  const int nz = p.num_variables(), nr = p.num_residuals();
  Eigen::VectorXd z(nz);
  for (int i = 0; i < nz; ++i) z[i] = 0.8 * std::sin(1.3 * i + 0.4);
  Eigen::VectorXd g(nz), r(nr), rp(nr), rm(nr);
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> J(nr, nz);
  const double f = p.Cost(z.data(), g.data());
  p.Residuals(z.data(), r.data(), J.data());
  EXPECT_NEAR(f, r.squaredNorm() + p.constant_cost(), 1e-12 * (1 + f));  // cost = ‖r‖² + constant
  const double h = 1e-6;
  for (int j = 0; j < nz; ++j) {
    Eigen::VectorXd zp = z, zm = z;
    zp[j] += h;
    zm[j] -= h;
    const double fd = (p.Cost(zp.data(), nullptr) - p.Cost(zm.data(), nullptr)) / (2 * h);
    EXPECT_NEAR(g[j], fd, 1e-7 * (1 + std::abs(fd))) << "gradient " << j;
    p.Residuals(zp.data(), rp.data(), nullptr);
    p.Residuals(zm.data(), rm.data(), nullptr);
    const Eigen::VectorXd jd = (rp - rm) / (2 * h);
    EXPECT_LT((J.col(j) - jd).lpNorm<Eigen::Infinity>(), 1e-7 * (1 + jd.lpNorm<Eigen::Infinity>())) << "column " << j;
  }
  Eigen::MatrixXd H(nz, nz);
  EXPECT_THROW(p.Hessian(z.data(), H.data()), std::logic_error);
  p.GaussNewtonHessian(z.data(), H.data());  // what the solvers use instead
  EXPECT_TRUE(H.allFinite());
}

TEST(ControlModelClasses, GruTerminalIngredientSatisfiesTheLyapunovInequality) {
  for (int nx : {4, 8}) {
    const auto gru = CertifiedGru(nx, 11 + nx);
    ASSERT_TRUE(gru->Certify().delta_iss);
    MpcSettings s;
    ASSERT_EQ(s.Complete(*gru), "");
    s.Q.diagonal().setLinSpaced(nx, 0.5, 2.0);  // q = λ_max(Q) = 2
    const ModelEquilibrium eq = ComputeEquilibrium(*gru, ReachableSetpoint(*gru, 0.3), s.u_min, s.u_max);
    const TerminalWeight w = ComputeModelTerminalWeight(*gru, s.Q, &eq);
    ASSERT_EQ(w.kind, "lyapunov_linearization") << w.description;
    EXPECT_TRUE(w.depends_on_target);
    EXPECT_DOUBLE_EQ(w.q, 2.0);
    // Independently: A = ∂f/∂χ at (χ̄, ū) is Schur, P ≻ 0 and AᵀPA − P + q I ≺ 0.
    Eigen::MatrixXd A(nx, nx), B(nx, 1);
    Eigen::VectorXd next(nx);
    gru->StepJacobians(eq.chi, eq.u, next, A, B);
    EXPECT_LT(Eigen::EigenSolver<Eigen::MatrixXd>(A).eigenvalues().cwiseAbs().maxCoeff(), 1.0);
    const double pmin = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(w.P_chi).eigenvalues().minCoeff();
    EXPECT_GT(pmin, 0.0);
    const double lmax = LambdaMax(A.transpose() * w.P_chi * A - w.P_chi + w.q * Eigen::MatrixXd::Identity(nx, nx));
    EXPECT_LT(lmax, 0.0);
    EXPECT_NEAR(w.lyapunov_max_eigenvalue, lmax, 1e-9 * w.P_chi.norm());
  }
  // The LSTM keeps the paper's P (target-independent), as diag(p₁ I, p₂ I) on χ − χ̄.
  const auto lstm = test::AsModel(test::PhLstmFixture().model);
  const TerminalWeight wl = ComputeModelTerminalWeight(*lstm, Eigen::MatrixXd::Identity(14, 14), nullptr);
  const DeltaTerminalWeight paper = ComputeTerminalWeight(Certify(test::PhLstmFixture().model).A_delta, 1.0);
  EXPECT_EQ(wl.kind, "lstm_delta_iss");
  EXPECT_FALSE(wl.depends_on_target);
  EXPECT_EQ(wl.P_chi(0, 0), paper.P(0, 0));
  EXPECT_EQ(wl.P_chi(13, 13), paper.P(1, 1));
}

TEST(ControlModelClasses, LstmObserverRefusesAGruNamingTheClass) {
  auto obs = test::BuildRegistry().CreateWithDefaults<Observer>("lstm_observer");
  EXPECT_EQ(obs->CheckModelClass("lstm"), "");
  EXPECT_THAT(obs->CheckModelClass("gru"), HasSubstr("class 'gru'"));
  const auto gru = CertifiedGru(4, 5);
  const ObserverResult r = obs->Initialize(*gru, Eigen::VectorXd::Zero(4));
  EXPECT_EQ(r.status, ObserverStatus::kNotApplicable);
  EXPECT_THAT(r.message, HasSubstr("class 'gru'"));
  EXPECT_FALSE(obs->initialized());
  for (const char* any : {"ekf", "open_loop", "ukf"}) {
    auto o = test::BuildRegistry().CreateWithDefaults<Observer>(any);
    EXPECT_EQ(o->CheckModelClass("gru"), "") << any;
    EXPECT_TRUE(o->Initialize(*gru, Eigen::VectorXd::Zero(4)).ok()) << any;
  }
}

std::string WriteGruFile(const std::string& dir);

TEST(ControlModelClasses, LstmPlantReadsAGruModelFile) {
  const std::string path = WriteGruFile(test::TempDir("plant-gru"));
  const auto gru = CertifiedGru(4, 9);  // the file's model
  PluginRegistry& reg = test::BuildRegistry();
  RawValue file;
  file.text = path;
  auto plant = reg.Create<Plant>(
      "lstm", ParseOptions(reg.Descriptor(PluginCategory::kPlant, "lstm").options, {{"model_file", file}}, "plant"));
  // The GRU names no state entries: the default of ModelDescription, chi1…chi4.
  EXPECT_EQ(plant->info().state_names, (std::vector<std::string>{"chi1", "chi2", "chi3", "chi4"}));
  const Eigen::VectorXd u_phys = Eigen::VectorXd::Constant(1, 15.6);
  Eigen::VectorXd x0;
  ASSERT_TRUE(plant->SteadyState(u_phys, &x0).ok());
  Eigen::VectorXd u_n(1);
  test::PhLstmFixture().normalization.NormalizeU(u_phys, &u_n);
  EXPECT_LT((x0 - SteadyState(*gru, u_n)).lpNorm<Eigen::Infinity>(), 1e-10);
}

/// A certified GRU's model file with the pH fixture's normalisation (Ts = 10 s), in `dir`.
std::string WriteGruFile(const std::string& dir) {
  ModelFile f;
  f.model_class = "gru";
  f.model = CertifiedGru(4, 9);
  f.normalization = test::PhLstmFixture().normalization;
  f.sample_time_s = 10.0;
  f.input_names = {"q3"};
  f.output_names = {"pH"};
  SaveAnyModelFile(f, dir + "/gru.json");
  return dir + "/gru.json";
}

const char* kGruControlScenario = R"(name: gru_control
seed: 3
stages: [dataset, identification, control]
dataset:
  train_experiments: 2
  validation_experiments: 1
  test_experiments: 1
  samples_per_experiment: 200
  hold_min_samples: 10
  hold_max_samples: 30
  save: []
control:
  start_time_s: 100
  setpoints: [7]
  hold_time_s: [400]
  initial_input: [15.6]
)";

/// The control stage's validation (internal::ValidateControlStage, as ValidateScenarioForRun calls it
/// with the loaded identification.model_file) on the GRU file with `sets`: its InputError, or "".
std::string ValidationError(const std::string& gru_file, const std::vector<std::string>& sets) {
  try {
    const Scenario sc = LoadScenarioText(kGruControlScenario, "gru_control.yaml", sets, test::BuildRegistry());
    internal::ValidateControlStage(sc, test::BuildRegistry(), LoadAnyModelFile(gru_file, test::BuildRegistry()));
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(ControlModelClasses, ValidationRefusesLstmObserverAndAnExactHessianForAGru) {
  const std::string gru = WriteGruFile(test::TempDir("gru-validation"));
  // lstm_observer: refused before the run folder exists, naming the class and the observers that take it.
  const std::string refused = ValidationError(gru, {"control.pairs=[lstm_observer/ceres]"});
  EXPECT_THAT(refused, HasSubstr("control.pairs"));
  EXPECT_THAT(refused, HasSubstr("class 'gru'"));
  EXPECT_THAT(refused, HasSubstr("the observers that take a 'gru' model: ekf, mhe, open_loop, ukf"));
  // An explicit exact Hessian cannot be met (the GRU's MPC is Gauss–Newton only); the defaults can.
  EXPECT_THAT(ValidationError(gru, {"control.pairs=[ekf/ipopt]", "mpc_solvers.ipopt.hessian=exact"}),
              HasSubstr("hessian: exact was asked for"));
  EXPECT_THAT(
      ValidationError(gru, {"control.pairs=[ekf/projected_newton]", "mpc_solvers.projected_newton.hessian=exact"}),
      HasSubstr("hessian: exact was asked for"));
  // The set-point: the file's model's steady output at ū = 0, in pH (inside its span).
  const ModelFile f = LoadAnyModelFile(gru, test::BuildRegistry());
  Eigen::MatrixXd y_n(1, 1);
  Eigen::VectorXd y(1);
  f.model->Output(SteadyState(*f.model, Eigen::VectorXd::Zero(1)), y);
  y_n(0, 0) = y[0];
  const double ph = f.normalization.DenormalizeY(y_n)(0, 0);
  EXPECT_EQ(ValidationError(gru, {"control.pairs=[ekf/ipopt, ekf/nlopt, open_loop/ceres, open_loop/projected_newton]",
                                  "control.setpoints=[" + Str(ph) + "]"}),
            "");
  // At solve time too: the seam refuses the problem (kInvalidInput), never calls the plugin.
  RawValue exact;
  exact.text = "exact";
  auto ipopt = test::BuildRegistry().Create<MpcSolver>(
      "ipopt", ParseOptions(test::BuildRegistry().Descriptor(PluginCategory::kMpcSolver, "ipopt").options,
                            {{"hessian", exact}}, "ipopt"));
  const auto model = CertifiedGru(4, 9);
  MpcController controller(*model, MpcSettings{}, ipopt.get(), MpcSolverBudget{});
  controller.SetSetpoint(ReachableSetpoint(*model, 0.5));
  MpcStepRecord rec;
  controller.Step(Eigen::VectorXd::Zero(4), &rec);
  EXPECT_EQ(rec.status, MpcSolveStatus::kInvalidInput);
  EXPECT_TRUE(rec.fallback);
  EXPECT_THAT(rec.message, HasSubstr("hessian: exact was asked for"));
}

/// A GRU closed loop on the pH reactor: 150 s open loop at 15.6 mL/s, then 300 s of MPC towards a
/// set-point the model can reach; every (observer, solver) pair must run with no failure, fallback
/// or observer failure (the GRU's MPC is Gauss–Newton only: every solver must cope by default).
TEST(ControlModelClasses, GruClosedLoopOnThePhPlantWithEverySolverAndObserver) {
  PluginRegistry& reg = test::BuildRegistry();
  const auto gru = CertifiedGru(8, 21);
  ASSERT_TRUE(gru->Certify().delta_iss);
  const Normalization& norm = test::PhLstmFixture().normalization;
  Eigen::MatrixXd y_n(1, 1);
  y_n(0, 0) = ReachableSetpoint(*gru, 0.6)[0];
  ClosedLoopSettings s;
  s.sample_time_s = 10;
  s.start_time_s = 150;
  s.setpoints = norm.DenormalizeY(y_n);
  s.hold_times_s = Eigen::VectorXd::Constant(1, 450.0);
  s.initial_input = Eigen::VectorXd::Constant(1, 15.6);
  ASSERT_EQ(s.Validate(1, 1), "");
  const Eigen::MatrixXd noise = Eigen::MatrixXd::Zero(s.num_samples(), 1);
  for (const std::string& observer_name : {"ekf", "open_loop"}) {
    for (const std::string& solver_name : reg.Names(PluginCategory::kMpcSolver)) {
      auto plant = reg.CreateWithDefaults<Plant>("ph_reactor");
      Eigen::VectorXd x0;
      ASSERT_TRUE(plant->SteadyState(s.initial_input, &x0).ok());
      ASSERT_TRUE(plant->Reset(x0, 0.0).ok());
      auto observer = reg.CreateWithDefaults<Observer>(observer_name);
      ASSERT_TRUE(observer->Initialize(*gru, Eigen::VectorXd::Zero(8)).ok());
      auto solver = reg.CreateWithDefaults<MpcSolver>(solver_name);
      EXPECT_EQ(solver->CheckHessianSupport(false), "") << solver_name;
      MpcSolverBudget budget;
      budget.max_time_s = 5.0;  // room on a loaded machine
      MpcController controller(*gru, MpcSettings{}, solver.get(), budget);
      const ClosedLoopTrace tr = RunClosedLoop(plant.get(), observer.get(), &controller, norm, s, noise);
      const std::string pair = observer_name + "/" + solver_name;
      ASSERT_TRUE(tr.complete()) << pair << ": " << tr.plant_result.message;
      const ClosedLoopMetrics m = ComputeClosedLoopMetrics(tr, s, plant->info().input_min, plant->info().input_max);
      EXPECT_EQ(m.failures, 0) << pair << (tr.events.empty() ? "" : ": " + tr.events.front());
      EXPECT_EQ(m.fallbacks, 0) << pair;
      EXPECT_EQ(m.observer_failures, 0) << pair;
      EXPECT_EQ(controller.terminal_weight().kind, "lyapunov_linearization") << pair;
    }
  }
}

}  // namespace
}  // namespace issmpc

// Named plugin instances (observers.<name>, mpc_solvers.<name> with `plugin:`), the scenario as run
// recording only the instances a run uses or the file writes, and the solver seam's guards on what a
// plugin returns (a message on every outcome; the optional projected-gradient optimality check).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <functional>
#include <string>
#include <vector>

#include "issmpc/error.h"
#include "issmpc/mpc.h"
#include "issmpc/runner.h"
#include "issmpc/scenario.h"
#include "test_util.h"

namespace issmpc {
namespace {

const char* kTwoIpopts =
    "name: t\n"
    "stages: [dataset, identification, control]\n"
    "control:\n"
    "  pairs: [lstm_observer/ipopt, lstm_observer/ipopt_lbfgs]\n"
    "mpc_solvers:\n"
    "  ipopt_lbfgs: {plugin: ipopt, hessian: lbfgs}\n";

Scenario Load(const std::string& text, const std::vector<std::string>& sets = {},
              const PluginRegistry& registry = test::BuildRegistry()) {
  return LoadScenarioText(text, "s.yaml", sets, registry);
}

std::string ErrorOf(const std::string& text, const std::vector<std::string>& sets = {}) {
  try {
    Load(text, sets);
  } catch (const InputError& e) {
    return e.what();
  }
  return "<no error>";
}

TEST(PluginInstances, AnInstanceConfiguresItsPluginBesideTheDefaultOne) {
  const Scenario s = Load(kTwoIpopts);
  EXPECT_EQ(s.plugin_set_plugin("mpc_solvers", "ipopt_lbfgs"), "ipopt");
  EXPECT_EQ(s.plugin_set_plugin("mpc_solvers", "ipopt"), "ipopt");
  EXPECT_EQ(s.plugin_set_options("mpc_solvers", "ipopt_lbfgs").GetString("hessian"), "lbfgs");
  // The plugin's own instance keeps its defaults (the option's default is in the plugin's schema).
  const PluginDescriptor& d = test::BuildRegistry().Descriptor(PluginCategory::kMpcSolver, "ipopt");
  EXPECT_EQ(s.plugin_set_options("mpc_solvers", "ipopt").values(), Options::Defaults(d.options).values());
  EXPECT_FALSE(s.has_plugin_set_instance("mpc_solvers", "ipopt_exact"));
  EXPECT_TRUE(s.has_plugin_set_instance("observers", "ekf"));  // every loaded plugin is an instance
}

TEST(PluginInstances, BadInstancesAreLocatedErrors) {
  // An instance must not take a loaded plugin's name for another plugin.
  EXPECT_NE(ErrorOf("mpc_solvers:\n  nlopt: {plugin: ipopt}\nstages: [control]\n")
                .find("'mpc_solvers.nlopt.plugin' = 'ipopt', but 'nlopt' is a loaded mpc_solver plugin's own name"),
            std::string::npos)
      << ErrorOf("mpc_solvers:\n  nlopt: {plugin: ipopt}\nstages: [control]\n");
  // The plugin must be loaded (the registry's message, with the closest name).
  const std::string unknown = ErrorOf("stages: [identification, control]\nmpc_solvers:\n  fast: {plugin: ipopd}\n");
  EXPECT_NE(unknown.find("s.yaml:3:"), std::string::npos) << unknown;
  EXPECT_NE(unknown.find("unknown mpc_solver plugin 'ipopd'"), std::string::npos) << unknown;
  EXPECT_NE(unknown.find("did you mean 'ipopt'"), std::string::npos) << unknown;
  // Its options are the plugin's (unknown keys and bad values as for the plugin itself).
  const std::string bad_option =
      ErrorOf("stages: [identification, control]\nmpc_solvers:\n  fast: {plugin: ipopt, hessain: lbfgs}\n");
  EXPECT_NE(bad_option.find("mpc_solvers.fast.hessain"), std::string::npos) << bad_option;
  EXPECT_NE(bad_option.find("hessian"), std::string::npos) << bad_option;
  // A name that is neither an instance nor a plugin: the hint says how to define one.
  const std::string entry = ErrorOf("stages: [identification, control]\nobservers:\n  kalman: {gain: 1}\n");
  EXPECT_NE(entry.find("unknown observer plugin 'kalman'"), std::string::npos) << entry;
  EXPECT_NE(entry.find("plugin: <name>"), std::string::npos) << entry;
  // Instance names label pairs, file names and figures.
  const std::string name =
      ErrorOf("stages: [identification, control]\nmpc_solvers:\n  \"my solver\": {plugin: ipopt}\n");
  EXPECT_NE(name.find("only letters, digits, '_' and '-'"), std::string::npos) << name;
  const std::string list = ErrorOf("stages: [identification, control]\nmpc_solvers:\n  fast: {plugin: [ipopt]}\n");
  EXPECT_NE(list.find("'mpc_solvers.fast.plugin' must name a loaded mpc_solver plugin"), std::string::npos) << list;
}

TEST(PluginInstances, AsRunYamlRecordsTheUsedAndWrittenInstancesOnly) {
  const Scenario s = Load(kTwoIpopts);
  const std::string yaml = s.AsRunYaml();
  EXPECT_NE(yaml.find("ipopt_lbfgs:"), std::string::npos) << yaml;
  EXPECT_NE(yaml.find("plugin: ipopt"), std::string::npos) << yaml;
  // Loaded but unused: not recorded (the file must reload where only the used plugins exist).
  for (const char* unused : {"nlopt:", "projected_newton:", "ekf:", "open_loop:"}) {
    EXPECT_EQ(yaml.find(unused), std::string::npos) << unused << " in\n" << yaml;
  }
  const Scenario b = Load(yaml);
  EXPECT_EQ(b.AsRunYaml(), yaml);
  EXPECT_EQ(b.plugin_set_options("mpc_solvers", "ipopt_lbfgs").values(),
            s.plugin_set_options("mpc_solvers", "ipopt_lbfgs").values());
}

TEST(PluginInstances, TheScenarioAsRunReloadsWithoutTheUnusedPlugins) {
  // A registry with only the modules the run used: its plant, trainer, observer and solver.
  PluginRegistry few;
  for (const char* m : {"plant_ph_reactor", "trainer_ceres", "observer_lstm_observer", "mpc_solver_ipopt"}) {
    const std::string path = std::string(ISSMPC_BUILD_PLUGIN_DIR) + "/issmpc_plugin_" + m + ".so";
    ASSERT_TRUE(std::filesystem::exists(path)) << path;
    ASSERT_TRUE(few.LoadModule(path)) << path;
  }
  ASSERT_FALSE(few.Has(PluginCategory::kMpcSolver, "nlopt"));
  const Scenario s = Load(kTwoIpopts);
  const Scenario b = Load(s.AsRunYaml(), {}, few);
  EXPECT_EQ(b.values().values(), s.values().values());
  EXPECT_EQ(b.plugin_set_options("mpc_solvers", "ipopt_lbfgs").values(),
            s.plugin_set_options("mpc_solvers", "ipopt_lbfgs").values());
}

TEST(PluginInstances, TrainerNameSelectsATrainerInstance) {
  const std::string text =
      "stages: [dataset, identification]\n"
      "trainer: {name: ceres_lm}\n"
      "trainers:\n"
      "  ceres_lm: {plugin: ceres, method: lm}\n";
  const Scenario s = Load(text);
  EXPECT_EQ(s.plugin_name("trainer"), "ceres");
  EXPECT_EQ(s.instance_name("trainer"), "ceres_lm");
  EXPECT_EQ(s.plugin_options("trainer").GetString("method"), "lm");
  // The scenario as run keeps the instance (and no trainer.options beside it): it reloads the same.
  const Scenario b = Load(s.AsRunYaml());
  EXPECT_EQ(b.plugin_name("trainer"), "ceres");
  EXPECT_EQ(b.plugin_options("trainer").values(), s.plugin_options("trainer").values());
  EXPECT_EQ(b.AsRunYaml(), s.AsRunYaml());
  // Options in both places are refused; so is an instance name that is another trainer's.
  const std::string both = ErrorOf(text + "  \n", {"trainer.options.method=lbfgs"});
  EXPECT_NE(
      both.find("'trainer.options' is given, but trainer.name = 'ceres_lm' selects the instance trainers.ceres_lm"),
      std::string::npos)
      << both;
  const std::string hides = ErrorOf("stages: [dataset, identification]\ntrainers:\n  rmsprop: {plugin: ceres}\n");
  EXPECT_NE(hides.find("'rmsprop' is a loaded trainer plugin's own name"), std::string::npos) << hides;
  const std::string unknown = ErrorOf("stages: [dataset, identification]\ntrainer: {name: ceres_fast}\n");
  EXPECT_NE(unknown.find("unknown trainer plugin 'ceres_fast'"), std::string::npos) << unknown;
  EXPECT_NE(unknown.find("or an instance of trainers"), std::string::npos) << unknown;
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

TEST(PluginInstances, TwoConfigurationsOfASolverRunSideBySide) {
  // scenarios/solver_configurations.yaml, shortened: a small data set and two set-points.
  const std::vector<std::string> shorter = {
      "dataset.train_experiments=1", "dataset.validation_experiments=1", "dataset.samples_per_experiment=300",
      "control.start_time_s=50",     "control.setpoints=[7, 8]",         "control.hold_time_s=[150]",
      "output.figures=false"};
  const std::string root = test::TempDir("instances-run");
  const std::filesystem::path cwd = std::filesystem::current_path();
  std::filesystem::current_path(test::SourceDir());  // the scenario's model_file is relative to the repository
  const Scenario sc = LoadScenario("scenarios/solver_configurations.yaml", shorter, test::BuildRegistry());
  RunOptions o;
  o.results_root = root;
  o.quiet = true;
  o.jobs = 2;
  const RunOutcome out = RunScenario(sc, test::BuildRegistry(), o);
  std::filesystem::current_path(cwd);
  ASSERT_EQ(out.status, RunStatus::kSucceeded) << out.message;
  const std::string log = ReadText(out.run_dir + "/run.log");
  for (const char* label :
       {"lstm_observer/ipopt ", "lstm_observer/ipopt_lbfgs", "lstm_observer/nlopt_slsqp", "lstm_observer/nlopt_mma"}) {
    EXPECT_NE(log.find(label), std::string::npos) << label << " not in the table of\n" << log;
  }
  const std::string summary = ReadText(out.run_dir + "/summary.json");
  EXPECT_NE(summary.find("\"solver\": \"ipopt_lbfgs\""), std::string::npos) << summary;
  EXPECT_NE(summary.find("\"solver_plugin\": \"ipopt\""), std::string::npos) << summary;
  EXPECT_TRUE(std::filesystem::exists(out.run_dir + "/closed_loop/lstm_observer+ipopt_lbfgs.csv"));
  // The scenario as run reloads to the same instances.
  std::filesystem::current_path(test::SourceDir());
  const Scenario again = LoadScenario(out.run_dir + "/scenario.yaml", {}, test::BuildRegistry());
  std::filesystem::current_path(cwd);
  EXPECT_EQ(again.plugin_set_options("mpc_solvers", "nlopt_mma").GetString("algorithm"), "LD_MMA");
  EXPECT_EQ(again.plugin_set_plugin("mpc_solvers", "nlopt_mma"), "nlopt");
}

// ---- the solver seam's guards ------------------------------------------------------------------

/// f(z) = Σ (z_i − c_i)², c = (0.5, −2) in the box [−1, 1]²: z* = (0.5, −1), ∇f(z*) = (0, 2).
class Quadratic final : public MpcNlp {
 public:
  int num_variables() const override { return 2; }
  int num_residuals() const override { return 2; }
  const Eigen::VectorXd& lower() const override { return lo_; }
  const Eigen::VectorXd& upper() const override { return hi_; }
  double Cost(const double* z, double* g) override {
    double f = 0;
    for (int i = 0; i < 2; ++i) {
      f += (z[i] - c_[i]) * (z[i] - c_[i]);
      if (g) g[i] = 2 * (z[i] - c_[i]);
    }
    return f;
  }
  void Residuals(const double* z, double* r, double* j) override {
    for (int i = 0; i < 2; ++i) r[i] = z[i] - c_[i];
    if (j) Eigen::Map<Eigen::Matrix2d>(j).setIdentity();
  }
  void Hessian(const double*, double* h) override {
    Eigen::Map<Eigen::Matrix2d> hessian(h);
    hessian = 2 * Eigen::Matrix2d::Identity();
  }

 private:
  Eigen::VectorXd lo_ = Eigen::Vector2d(-1, -1), hi_ = Eigen::Vector2d(1, 1), c_ = Eigen::Vector2d(0.5, -2);
};

class ScriptedSolver final : public MpcSolver {
 public:
  explicit ScriptedSolver(std::function<void(MpcSolveResult*)> script) : script_(std::move(script)) {}

 private:
  void DoSolve(MpcNlp&, const MpcSolverBudget&, MpcSolveResult* result) override { script_(result); }
  std::function<void(MpcSolveResult*)> script_;
};

TEST(MpcSolverGuards, AnOutcomeWithoutAMessageIsAFailure) {
  Quadratic nlp;
  ScriptedSolver s([](MpcSolveResult* r) {
    r->z = Eigen::Vector2d(0.5, -1);
    r->status = MpcSolveStatus::kSolved;
  });
  MpcSolveResult r;
  s.Solve(nlp, Eigen::Vector2d::Zero(), MpcSolverBudget{}, &r);
  EXPECT_EQ(r.status, MpcSolveStatus::kFailed);
  EXPECT_NE(r.message.find("returned status 'solved' without a message"), std::string::npos) << r.message;
}

TEST(MpcSolverGuards, TheOptimalityCheckTurnsAFalseSolvedIntoAFailure) {
  Quadratic nlp;
  // Reports "solved" where it started, z = 0: ∇f(0) = (−1, 4), Π(z − ∇f) − z = (1, −1): residual 1.
  ScriptedSolver liar([](MpcSolveResult* r) {
    r->status = MpcSolveStatus::kSolved;
    r->message = "converged (it says)";
  });
  MpcSolverBudget budget;
  MpcSolveResult r;
  liar.Solve(nlp, Eigen::Vector2d::Zero(), budget, &r);
  EXPECT_EQ(r.status, MpcSolveStatus::kSolved) << "the check is off by default";
  budget.check_optimality = true;
  liar.Solve(nlp, Eigen::Vector2d::Zero(), budget, &r);
  EXPECT_EQ(r.status, MpcSolveStatus::kNumericalFailure);
  EXPECT_NE(r.message.find("not optimal: ‖Π(z − ∇f) − z‖∞ = 1 >"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("converged (it says)"), std::string::npos) << r.message;
  // The true optimum, with its active bound (∇f = (0, 2) pushes against z₂ = −1): passes.
  ScriptedSolver honest([](MpcSolveResult* r) {
    r->z = Eigen::Vector2d(0.5, -1);
    r->status = MpcSolveStatus::kSolved;
    r->message = "converged";
  });
  honest.Solve(nlp, Eigen::Vector2d::Zero(), budget, &r);
  EXPECT_EQ(r.status, MpcSolveStatus::kSolved) << r.message;
  // An in-tree solver on the same problem passes it too (projected_newton: this project's own; an
  // Ipopt object made here left LeakSanitizer's exit-time tracer crashing in the sanitizer build).
  auto newton = test::BuildRegistry().CreateWithDefaults<MpcSolver>("projected_newton");
  newton->Solve(nlp, Eigen::Vector2d::Zero(), budget, &r);
  EXPECT_EQ(r.status, MpcSolveStatus::kSolved) << r.message;
}

TEST(MpcSolverGuards, ProjectedGradientResidual) {
  const Eigen::Vector2d lo(-1, -1), hi(1, 1);
  EXPECT_EQ(ProjectedGradientResidual(Eigen::Vector2d(0.5, -1), Eigen::Vector2d(0, 2), lo, hi), 0.0);
  EXPECT_EQ(ProjectedGradientResidual(Eigen::Vector2d(0, 0), Eigen::Vector2d(-1, 4), lo, hi), 1.0);
  EXPECT_TRUE(std::isnan(ProjectedGradientResidual(Eigen::Vector2d(0, 0), Eigen::Vector2d(NAN, 0), lo, hi)));
  MpcSolverBudget b;
  b.optimality_tolerance = 0;
  EXPECT_NE(b.Validate().find("optimality_tolerance must be a finite number > 0"), std::string::npos);
}

}  // namespace
}  // namespace issmpc

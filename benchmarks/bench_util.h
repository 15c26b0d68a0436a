#pragma once
// Shared set-up of the benchmarks: the build's plugins, the paper's data set (generated once per
// process with the ph_reactor plugin: 15/4/1 experiments of 2000 samples, seed 1), the certified pH
// model of the tests (tests/fixtures/ph_lstm_nx7.json, n_x = 7) and plugins with chosen options.
//
// Data is found one way: SourcePath(), from the absolute source folder that benchmarks/CMakeLists.txt
// compiles in (ISSMPC_SOURCE_DIR), and the plugins from the absolute ISSMPC_BUILD_PLUGIN_DIR; never
// through __FILE__ (ccache's base folder makes it relative) or the working folder. The smoke tests run
// every binary in an empty temporary folder (benchmarks/in_temp_folder.sh), so a relative lookup fails
// there.
#include <cstdio>
#include <cstdlib>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>

#include "issmpc/certificate.h"
#include "issmpc/closed_loop.h"
#include "issmpc/dataset.h"
#include "issmpc/error.h"
#include "issmpc/lstm_io.h"
#include "issmpc/lstm_control.h"
#include "issmpc/mpc.h"
#include "issmpc/observer.h"
#include "issmpc/options.h"
#include "issmpc/plant.h"
#include "issmpc/plugin.h"
#include "issmpc/rng.h"
#include "issmpc/signals.h"
#include "issmpc/simulation.h"

namespace issmpc::bench {

static_assert(ISSMPC_SOURCE_DIR[0] == '/', "ISSMPC_SOURCE_DIR must be an absolute path");
static_assert(ISSMPC_BUILD_PLUGIN_DIR[0] == '/', "ISSMPC_BUILD_PLUGIN_DIR must be an absolute path");

/// The build's plugins. The benchmark lists (solvers, observers, model classes) come from it, so a
/// module it refuses would drop its benchmarks without a word: the binary exits with status 1 instead,
/// naming each refused module and why.
inline PluginRegistry& Registry() {
  static PluginRegistry* r = [] {
    auto* reg = new PluginRegistry();
    reg->LoadFolder(ISSMPC_BUILD_PLUGIN_DIR);
    if (!reg->load_errors().empty()) {
      for (const std::string& e : reg->load_errors())
        std::fprintf(stderr, "benchmark: plugin load error: %s\n", e.c_str());
      std::fprintf(stderr, "benchmark: every plugin module of %s must load (rebuild it)\n", ISSMPC_BUILD_PLUGIN_DIR);
      std::exit(1);
    }
    return reg;
  }();
  return *r;
}

/// A path inside the source tree, absolute: `relative` is relative to the repository root.
inline std::string SourcePath(const std::string& relative) { return std::string(ISSMPC_SOURCE_DIR) + "/" + relative; }

/// The LSTM `m` as the build's `lstm` model plugin (θ copied exactly).
inline std::unique_ptr<RecurrentModel> AsModel(const LstmModel& m) {
  auto model = Registry().CreateWithDefaults<RecurrentModel>("lstm");
  model->Initialize(ModelShape{m.nu(), m.ny(), {m.nx()}}, 0);
  Eigen::VectorXd theta(m.num_params());
  m.GetParams(theta.data());
  model->SetParams(theta);
  return model;
}

/// A model of class `name` with layer size nx, made by `init(model, shape)`: one layer of nx, or two
/// when the class refuses one (a stack, e.g. deep_lstm).
template <typename Init>
std::unique_ptr<RecurrentModel> ModelOfLayerSize(const std::string& name, int nx, Init init) {
  auto model = Registry().CreateWithDefaults<RecurrentModel>(name);
  try {
    init(*model, ModelShape{1, 1, {nx}});
  } catch (const InputError&) {
    init(*model, ModelShape{1, 1, {nx, nx}});
  }
  return model;
}

/// The certified pH model of the tests (n_x = 7, n_u = n_y = 1, ρ(A_δ) = 0.95) with its normalisation.
inline const LstmModelFile& PaperModel() {
  static const LstmModelFile file = LoadModelFile(SourcePath("tests/fixtures/ph_lstm_nx7.json"));
  return file;
}

/// A plugin of the build with the given options (the others at their defaults), checked against
/// its schema as a scenario's options would be.
template <class Base>
std::unique_ptr<Base> MakePlugin(const std::string& name, const std::map<std::string, std::string>& options = {}) {
  std::map<std::string, RawValue> raw;
  for (const auto& [key, text] : options) {
    RawValue v;
    v.text = text;
    v.location = "benchmark";
    raw[key] = v;
  }
  const PluginDescriptor& d = Registry().Descriptor(Base::kCategory, name);
  return Registry().Create<Base>(name, ParseOptions(d.options, raw, name));
}

/// The paper's identification data set (same recipe as scenarios/ph_dataset.yaml, sequentially).
inline const Dataset& PaperDataset() {
  static const Dataset ds = [] {
    auto plant = Registry().CreateWithDefaults<Plant>("ph_reactor");
    Dataset d;
    d.sample_time_s = 10.0;
    d.input_names = plant->info().input_names;
    d.output_names = plant->info().output_names;
    MprsOptions mprs;
    mprs.level_min = plant->info().input_min;
    mprs.level_max = plant->info().input_max;
    MeasurementNoise noise{{0.02}, {0.02}};
    for (int g = 0; g < 20; ++g) {
      Rng rng(1, 0x10000 + g);
      Eigen::VectorXd u0(1);
      u0[0] = rng.Uniform(mprs.level_min[0], mprs.level_max[0]);
      const Eigen::MatrixXd u = MakeMprs(mprs, 2000, &rng);
      Eigen::VectorXd x0;
      plant->SteadyState(u0, &x0);
      plant->Reset(x0);
      SampledRun run = SimulateSampled(*plant, u, 10.0, &noise, &rng);
      Experiment e{run.u_recorded, run.y_measured, run.y_clean};
      (g < 15 ? d.train : g < 19 ? d.validation : d.test).push_back(e);
    }
    d.FitNormalization(plant->info().input_min, plant->info().input_max);
    return d;
  }();
  return ds;
}

/// The MPC tuning of the paper (N = 10, Q = I, R = 5; docs/paper-notes.md#mpc-paper-test), completed for the model.
inline MpcSettings PaperMpcSettings() {
  MpcSettings s;
  s.horizon_steps = 10;
  CompleteForLstm(s, PaperModel().model);
  return s;
}

/// The budget of scenarios/paper_ph.yaml (the scenario defaults: 200 iterations, 2 s, tolerance 1e-8).
inline MpcSolverBudget PaperBudget() {
  MpcSolverBudget b;
  b.max_iterations = 200;
  b.max_time_s = 2.0;
  b.tolerance = 1e-8;
  return b;
}

/// The paper's closed-loop schedule (scenarios/paper_ph.yaml, docs/paper-notes.md#mpc-paper-test): Ts = 10 s, the
/// controller on at 500 s, set-points 7, 8, 6.5, 6, 7.5 pH held 1000 s each (550 samples), the plant
/// at the steady state of q3 = 15.6 mL/s before. `segments` keeps the first set-points only.
inline ClosedLoopSettings PaperLoopSettings(int segments = 5) {
  const double all[] = {7.0, 8.0, 6.5, 6.0, 7.5};
  ClosedLoopSettings s;
  s.sample_time_s = 10.0;
  s.start_time_s = 500.0;
  s.setpoints.resize(segments, 1);
  for (int i = 0; i < segments; ++i) s.setpoints(i, 0) = all[i];
  s.hold_times_s = Eigen::VectorXd::Constant(segments, 1000.0);
  s.initial_input = Eigen::VectorXd::Constant(1, 15.6);
  return s;
}

/// The paper's closed loop, set up once: ph_reactor plant (run from the steady state of the initial
/// input), the observer plugin `observer` with its defaults, designed for the certified model and
/// started from χ̂(0) = 0, measurement noise of std 0.02 pH (seed 1, the control stage's stream).
/// Run() resets plant and observer and runs one loop with a fresh controller on `solver`.
struct PaperLoop {
  ClosedLoopSettings settings;
  std::unique_ptr<Plant> plant;
  std::unique_ptr<Observer> observer;
  LstmCertificate certificate;
  Eigen::VectorXd x0;
  Eigen::MatrixXd noise;

  PaperLoop(const std::string& observer_name, const ClosedLoopSettings& loop) : settings(loop) {
    const LstmModelFile& file = PaperModel();
    const int T = settings.num_samples();
    noise.resize(T, 1);
    Rng rng(1, 0x50000);
    for (int k = 0; k < T; ++k) noise(k, 0) = rng.Normal(0.0, 0.02);
    plant = Registry().CreateWithDefaults<Plant>("ph_reactor");
    if (!plant->SteadyState(settings.initial_input, &x0).ok()) throw std::runtime_error("no plant steady state");
    observer = Registry().CreateWithDefaults<Observer>(observer_name);
    const ObserverResult init =
        observer->Initialize(*AsModel(file.model), Eigen::VectorXd::Zero(file.model.state_dim()));
    if (!init.ok()) throw std::runtime_error("observer " + observer_name + " refused the model: " + init.message);
    certificate = Certify(file.model);
  }

  ClosedLoopTrace Run(MpcSolver* solver) {
    const LstmModelFile& file = PaperModel();
    plant->Reset(x0, 0.0);
    observer->Reset(Eigen::VectorXd::Zero(file.model.state_dim()));
    MpcController controller(*AsModel(file.model), PaperMpcSettings(), solver, PaperBudget());
    return RunClosedLoop(plant.get(), observer.get(), &controller, file.normalization, settings, noise);
  }
};

}  // namespace issmpc::bench

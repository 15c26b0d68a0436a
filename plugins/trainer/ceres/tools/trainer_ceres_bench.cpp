// Measurement driver for trainer/ceres on a real data set (used to choose the plugin's defaults).
//
//   issmpc_trainer_ceres_bench <dataset.mat|.csv> [key=value ...]
//
// Keys of TrainingOptions: model (the model class, default lstm), nx, layers (e.g. 8,8), washout_steps, rho_plus,
// rho_minus, clearance, seed, max_iterations, max_wall_time_s, restarts, jobs; `log=1` prints every iteration;
// `trainer=<name>` picks another trainer plugin; every other key is a plugin option (method, linear_solver,
// penalty_weight, ...). Prints one result line: status, iterations, wall time, validation FIT, test FIT (free run from
// the zero state, after the washout, against the measured output; eq. example:fit) and the class's stability residuals
// by name (the LSTM's r1, r2). `save=<path>` writes the model file (issmpc-lstm for the LSTM, issmpc-model for every
// other class).
#include <sys/resource.h>

#include <Eigen/Core>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "issmpc/certificate.h"
#include "issmpc/dataset.h"
#include "issmpc/error.h"
#include "issmpc/lstm_io.h"
#include "issmpc/model_file.h"
#include "issmpc/options.h"
#include "issmpc/plugin.h"
#include "issmpc/trainer.h"

namespace {

double CpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + u.ru_stime.tv_sec + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

double TestFit(const issmpc::Dataset& ds, const issmpc::RecurrentModel& m, int washout, bool clean) {
  double s = 0;
  for (const issmpc::Experiment& e : ds.test) {
    const Eigen::MatrixXd u = ds.normalization.NormalizeU(e.u);
    const Eigen::MatrixXd y = ds.normalization.DenormalizeY(m.Simulate(u, Eigen::VectorXd::Zero(m.state_dim())));
    const int T = static_cast<int>(y.rows());
    const Eigen::MatrixXd& ym = clean ? e.y_clean : e.y;
    s += issmpc::FitPercent(ym.bottomRows(T - washout), y.bottomRows(T - washout));
  }
  return s / static_cast<double>(ds.test.size());
}

std::vector<int> ParseLayers(const std::string& v) {
  std::vector<int> layers;
  std::stringstream ss(v);
  for (std::string item; std::getline(ss, item, ',');) layers.push_back(std::atoi(item.c_str()));
  return layers;
}

/// The model file of the trained model: issmpc-lstm for the paper's class, issmpc-model otherwise.
void Save(const issmpc::Dataset& ds, const issmpc::TrainingOptions& to, const issmpc::RecurrentModel& m,
          const std::string& path) {
  issmpc::ModelFile mf;
  mf.model_class = to.model_class;
  mf.model = m.Clone();
  mf.normalization = ds.normalization;
  mf.sample_time_s = ds.sample_time_s;
  mf.input_names = ds.input_names;
  mf.output_names = ds.output_names;
  if (to.model_class != "lstm") {
    issmpc::SaveAnyModelFile(mf, path);
    return;
  }
  issmpc::LstmModelFile lf;
  lf.model = issmpc::LstmModel(m.shape().layers.at(0), m.nu(), m.ny());
  Eigen::VectorXd theta(m.num_params());
  m.GetParams(theta);
  lf.model.SetParams(theta.data());
  lf.normalization = mf.normalization;
  lf.sample_time_s = mf.sample_time_s;
  lf.input_names = mf.input_names;
  lf.output_names = mf.output_names;
  issmpc::SaveModelFile(lf, path);
}

/// "name=value" for every residual of the certificate.
std::string ResidualText(const issmpc::ModelCertificate& c) {
  std::string s;
  char buf[96];
  for (Eigen::Index j = 0; j < c.residuals.size(); ++j) {
    std::snprintf(buf, sizeof buf, "%s%s=%+.4f", j ? " " : "", c.residual_names[j].c_str(), c.residuals[j]);
    s += buf;
  }
  return s;
}

/// Sets the TrainingOptions field `k` from text; false when `k` is no such field.
bool SetTrainingOption(const std::string& k, const std::string& v, issmpc::TrainingOptions* to) {
  if (k == "nx")
    to->nx = std::atoi(v.c_str());
  else if (k == "model")
    to->model_class = v;
  else if (k == "layers")
    to->layers = ParseLayers(v);
  else if (k == "washout_steps")
    to->washout_steps = std::atoi(v.c_str());
  else if (k == "rho_plus")
    to->rho_plus = std::atof(v.c_str());
  else if (k == "rho_minus")
    to->rho_minus = std::atof(v.c_str());
  else if (k == "clearance")
    to->clearance = std::atof(v.c_str());
  else if (k == "seed")
    to->seed = std::strtoull(v.c_str(), nullptr, 10);
  else if (k == "max_iterations")
    to->max_iterations = std::atoi(v.c_str());
  else if (k == "max_wall_time_s")
    to->max_wall_time_s = std::atof(v.c_str());
  else if (k == "restarts")
    to->restarts = std::atoi(v.c_str());
  else if (k == "jobs")
    to->jobs = std::atoi(v.c_str());
  else
    return false;
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s <dataset.mat|csv> [key=value ...]\n", argv[0]);
    return 2;
  }
  try {
    const issmpc::Dataset ds = issmpc::LoadDataset(argv[1]);
    issmpc::TrainingOptions to;
    to.max_iterations = 1000;  // the tool's budget unless max_iterations=… is given
    to.jobs = 0;
    std::map<std::string, issmpc::RawValue> raw;
    std::string trainer_name = "ceres";
    bool log = false;
    std::string save_path;
    for (int i = 2; i < argc; ++i) {
      const std::string a = argv[i];
      const auto eq = a.find('=');
      if (eq == std::string::npos) throw issmpc::InputError("expected key=value, got '" + a + "'");
      const std::string k = a.substr(0, eq), v = a.substr(eq + 1);
      if (SetTrainingOption(k, v, &to)) continue;
      if (k == "log")
        log = v == "1";
      else if (k == "trainer")
        trainer_name = v;
      else if (k == "save")
        save_path = v;
      else {
        issmpc::RawValue rv;
        rv.text = v;
        rv.location = "argument " + std::to_string(i);
        raw[k] = rv;
      }
    }
    issmpc::PluginRegistry registry;
    registry.LoadFolder(ISSMPC_BUILD_PLUGIN_DIR);
    for (const std::string& e : registry.load_errors()) std::fprintf(stderr, "plugin load error: %s\n", e.c_str());
    const auto& desc = registry.Descriptor(issmpc::PluginCategory::kTrainer, trainer_name);
    const issmpc::Options po = issmpc::ParseOptions(desc.options, raw, "trainer.options");
    auto trainer = registry.Create<issmpc::Trainer>(trainer_name, po);
    const issmpc::TrainingProblem problem(ds, to, registry);
    const double cpu0 = CpuSeconds();
    const issmpc::TrainingResult res = trainer->Train(problem);
    const double cpu_s = CpuSeconds() - cpu0;
    if (log) {
      for (const issmpc::TrainingIteration& it : res.log) {
        std::printf("  r%d it %4d  t %7.2f s  loss %.5e  mse %.5e  r1 %+.4f  r2 %+.4f  valMSE %.5e  valFIT %.3f\n",
                    it.restart, it.iteration, it.wall_time_s, it.loss, it.mse, it.r1, it.r2, it.validation_mse,
                    it.validation_fit_percent);
      }
    }
    std::printf("message: %s\n", res.message.c_str());
    if (!res.usable()) {
      std::printf("RESULT status=%s usable=0\n", issmpc::ToString(res.status));
      return 1;
    }
    if (!save_path.empty()) Save(ds, to, *res.model, save_path);
    const issmpc::ModelCertificate c = res.model->Certify(to.u_max);
    const double clean = ds.test.front().has_clean_output() ? TestFit(ds, *res.model, to.washout_steps, true) : NAN;
    double plant = NAN;
    if (ds.test.front().has_clean_output()) {
      const auto& e = ds.test.front();
      const int T = e.num_samples(), w = to.washout_steps;
      plant = issmpc::FitPercent(e.y.bottomRows(T - w), e.y_clean.bottomRows(T - w));
    }
    std::printf(
        "RESULT status=%s iterations=%d wall_s=%.1f cpu_s=%.1f best_restart=%d val_mse=%.4e val_fit=%.3f test_fit=%.3f "
        "test_fit_clean=%.3f plant_fit=%.3f %s delta_iss=%d\n",
        issmpc::ToString(res.status), res.iterations, res.wall_time_s, cpu_s, res.best_restart, res.best_validation_mse,
        problem.ValidationFit(*res.model), TestFit(ds, *res.model, to.washout_steps, false), clean, plant,
        ResidualText(c).c_str(), c.delta_iss ? 1 : 0);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  }
}

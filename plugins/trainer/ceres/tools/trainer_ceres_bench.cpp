// Measurement driver for trainer/ceres on a real data set (used to choose the plugin's defaults).
//
//   issmpc_trainer_ceres_bench <dataset.mat|.csv> [key=value ...]
//
// Keys of TrainingOptions: nx, washout_steps, rho_plus, rho_minus, clearance, seed, max_iterations,
// max_wall_time_s, restarts, jobs; `log=1` prints every iteration; `trainer=<name>` picks another
// trainer plugin; every other key is a plugin option (method, linear_solver, penalty_weight, ...).
// Prints one result line: status, iterations, wall time, validation FIT, test FIT (free run from the
// zero state, after the washout, against the measured output; eq. example:fit), r1, r2.
#include <sys/resource.h>

#include <Eigen/Core>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>

#include "issmpc/certificate.h"
#include "issmpc/dataset.h"
#include "issmpc/error.h"
#include "issmpc/lstm_io.h"
#include "issmpc/options.h"
#include "issmpc/plugin.h"
#include "issmpc/trainer.h"

namespace {

double CpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + u.ru_stime.tv_sec + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

double TestFit(const issmpc::Dataset& ds, const issmpc::LstmModel& m, int washout, bool clean) {
  double s = 0;
  for (const issmpc::Experiment& e : ds.test) {
    const Eigen::MatrixXd u = ds.normalization.NormalizeU(e.u);
    const Eigen::MatrixXd y =
        ds.normalization.DenormalizeY(m.Simulate(u, Eigen::VectorXd::Zero(m.nx()), Eigen::VectorXd::Zero(m.nx())));
    const int T = static_cast<int>(y.rows());
    const Eigen::MatrixXd& ym = clean ? e.y_clean : e.y;
    s += issmpc::FitPercent(ym.bottomRows(T - washout), y.bottomRows(T - washout));
  }
  return s / static_cast<double>(ds.test.size());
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
      if (k == "nx")
        to.nx = std::atoi(v.c_str());
      else if (k == "washout_steps")
        to.washout_steps = std::atoi(v.c_str());
      else if (k == "rho_plus")
        to.rho_plus = std::atof(v.c_str());
      else if (k == "rho_minus")
        to.rho_minus = std::atof(v.c_str());
      else if (k == "clearance")
        to.clearance = std::atof(v.c_str());
      else if (k == "seed")
        to.seed = std::strtoull(v.c_str(), nullptr, 10);
      else if (k == "max_iterations")
        to.max_iterations = std::atoi(v.c_str());
      else if (k == "max_wall_time_s")
        to.max_wall_time_s = std::atof(v.c_str());
      else if (k == "restarts")
        to.restarts = std::atoi(v.c_str());
      else if (k == "jobs")
        to.jobs = std::atoi(v.c_str());
      else if (k == "log")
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
    const issmpc::TrainingProblem problem(ds, to);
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
    if (!save_path.empty()) {
      issmpc::LstmModelFile mf;
      mf.model = res.model;
      mf.normalization = ds.normalization;
      mf.sample_time_s = ds.sample_time_s;
      mf.input_names = ds.input_names;
      mf.output_names = ds.output_names;
      issmpc::SaveModelFile(mf, save_path);
    }
    const issmpc::LstmCertificate c = issmpc::Certify(res.model, to.u_max);
    const double clean = ds.test.front().has_clean_output() ? TestFit(ds, res.model, to.washout_steps, true) : NAN;
    double plant = NAN;
    if (ds.test.front().has_clean_output()) {
      const auto& e = ds.test.front();
      const int T = e.num_samples(), w = to.washout_steps;
      plant = issmpc::FitPercent(e.y.bottomRows(T - w), e.y_clean.bottomRows(T - w));
    }
    std::printf(
        "RESULT status=%s iterations=%d wall_s=%.1f cpu_s=%.1f best_restart=%d val_mse=%.4e val_fit=%.3f test_fit=%.3f "
        "test_fit_clean=%.3f plant_fit=%.3f r1=%+.4f r2=%+.4f\n",
        issmpc::ToString(res.status), res.iterations, res.wall_time_s, cpu_s, res.best_restart, res.best_validation_mse,
        problem.ValidationFit(res.model), TestFit(ds, res.model, to.washout_steps, false), clean, plant, c.r1, c.r2);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  }
}

#pragma once
// Shared set-up of the benchmarks: the build's plugins and the paper's data set (generated once per
// process with the ph_reactor plugin: 15/4/1 experiments of 2000 samples, seed 1).
#include <memory>

#include "issmpc/dataset.h"
#include "issmpc/plant.h"
#include "issmpc/plugin.h"
#include "issmpc/rng.h"
#include "issmpc/signals.h"
#include "issmpc/simulation.h"

namespace issmpc::bench {

inline PluginRegistry& Registry() {
  static PluginRegistry* r = [] {
    auto* reg = new PluginRegistry();
    reg->LoadFolder(ISSMPC_BUILD_PLUGIN_DIR);
    return reg;
  }();
  return *r;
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

}  // namespace issmpc::bench

// Stage "dataset": excite the plant and record identification experiments (paper, Section
// "Identification": 15/4/1 experiments of 2000 samples at Ts = 10 s, MPRS input, noisy input and
// output records), or load a recorded data set from a file.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <filesystem>

#include "issmpc/error.h"
#include "issmpc/parallel.h"
#include "issmpc/plot.h"
#include "issmpc/signals.h"
#include "issmpc/simulation.h"
#include "run_context.h"

namespace issmpc::internal {
namespace {

// Random streams of this stage: experiment g draws from Rng(seed, kDatasetStream + g).
constexpr std::uint64_t kDatasetStream = 0x10000;

std::vector<double> Broadcast(const std::vector<double>& v, int n) {
  if (static_cast<int>(v.size()) == n) return v;
  // NOLINTNEXTLINE(modernize-return-braced-init-list): {n, v} would be a list of two elements.
  return std::vector<double>(static_cast<std::size_t>(n), v.empty() ? 0.0 : v[0]);
}

void CheckNoiseSizes(const Scenario& sc, const Plant& plant) {
  const auto& in = sc.values().GetDoubleList("plant.input_noise_std");
  const auto& out = sc.values().GetDoubleList("plant.output_noise_std");
  if (in.size() > 1 && static_cast<int>(in.size()) != plant.num_inputs()) {
    sc.Fail("plant.input_noise_std", "has " + std::to_string(in.size()) +
                                         " entries; give one for all inputs or one per input (" +
                                         std::to_string(plant.num_inputs()) + ")");
  }
  if (out.size() > 1 && static_cast<int>(out.size()) != plant.num_outputs()) {
    sc.Fail("plant.output_noise_std", "has " + std::to_string(out.size()) +
                                          " entries; give one for all outputs or one per output (" +
                                          std::to_string(plant.num_outputs()) + ")");
  }
}

struct Range {
  Eigen::VectorXd lo, hi;
};

Range ExcitationRange(const Scenario& sc, const Plant& plant) {
  Range r{plant.info().input_min, plant.info().input_max};
  const auto& lo = sc.values().GetDoubleList("dataset.input_min");
  const auto& hi = sc.values().GetDoubleList("dataset.input_max");
  const int nu = plant.num_inputs();
  if (!lo.empty()) {
    if (static_cast<int>(lo.size()) != nu)
      sc.Fail("dataset.input_min", "needs " + std::to_string(nu) + " value(s), one per plant input");
    r.lo = Eigen::Map<const Eigen::VectorXd>(lo.data(), nu);
  }
  if (!hi.empty()) {
    if (static_cast<int>(hi.size()) != nu)
      sc.Fail("dataset.input_max", "needs " + std::to_string(nu) + " value(s), one per plant input");
    r.hi = Eigen::Map<const Eigen::VectorXd>(hi.data(), nu);
  }
  for (int j = 0; j < nu; ++j) {
    if (!(r.hi[j] > r.lo[j])) {
      sc.Fail(hi.empty() && lo.empty() ? "plant.name" : (hi.empty() ? "dataset.input_min" : "dataset.input_max"),
              "gives an empty excitation range for " + plant.info().input_names[j] + ": [" + Num(r.lo[j]) + ", " +
                  Num(r.hi[j]) + "] (max must exceed min)");
    }
  }
  return r;
}

int SplitCount(const Scenario& sc, const std::string& split) {
  return static_cast<int>(sc.values().GetInt("dataset." + split + "_experiments"));
}

Split ParseSplit(const std::string& s) {
  return s == "train" ? Split::kTrain : s == "validation" ? Split::kValidation : Split::kTest;
}

/// Most samples a generated data set may hold in all splits together: 2500 times the paper's 20 × 2000,
/// well inside the int counts of the trainers (residuals = samples × outputs) and about 5 GB of records
/// for one input and one output.
constexpr long double kMaxDatasetSamples = 1e8L;

// The data set's size from its keys, in long double (10000 experiments × 10^7 samples would overflow
// an int and need terabytes): refused here instead of failing after hours of simulation.
void CheckDatasetSize(const Scenario& sc, const Plant& plant) {
  const auto& v = sc.values();
  const std::vector<std::string> keys = {"dataset.samples_per_experiment", "dataset.train_experiments",
                                         "dataset.validation_experiments", "dataset.test_experiments"};
  long double experiments = 0;
  std::string sum;
  for (std::size_t i = 1; i < keys.size(); ++i) {
    experiments += static_cast<long double>(v.GetInt(keys[i]));
    sum += (i > 1 ? " + " : "") + keys[i] + " = " + std::to_string(v.GetInt(keys[i]));
  }
  const long double samples = experiments * static_cast<long double>(v.GetInt(keys[0]));
  // Every sample records the inputs, the measured and the noise-free outputs (8 bytes each), once as
  // generated and once in its split.
  const long double bytes = samples * (plant.num_inputs() + 2.0L * plant.num_outputs()) * 8.0L * 2.0L;
  CheckDerivedCount(sc, keys, samples, kMaxDatasetSamples, "samples",
                    keys[0] + " = " + std::to_string(v.GetInt(keys[0])) + " × (" + sum + ") experiments",
                    "of a data set (the trainers count residuals in int; the records alone would take " +
                        Num(static_cast<double>(bytes / 1e9L)) + " GB)");
}

}  // namespace

void ValidateDatasetStage(const Scenario& sc, const PluginRegistry& registry, std::optional<Dataset>* loaded) {
  auto plant = registry.Create<Plant>(sc.plugin_name("plant"), sc.plugin_options("plant"));
  CheckNoiseSizes(sc, *plant);
  const auto& v = sc.values();
  const std::string fig_split = v.GetString("dataset.figure_split");
  const int fig_index = static_cast<int>(v.GetInt("dataset.figure_experiment"));
  if (v.GetString("dataset.source") == "generate") {
    CheckSampleTime(sc, *plant);
    CheckDatasetSize(sc, *plant);
    if (v.GetInt("dataset.hold_max_samples") < v.GetInt("dataset.hold_min_samples")) {
      sc.Fail("dataset.hold_max_samples",
              "= " + std::to_string(v.GetInt("dataset.hold_max_samples")) +
                  " must be >= dataset.hold_min_samples = " + std::to_string(v.GetInt("dataset.hold_min_samples")));
    }
    const Range r = ExcitationRange(sc, *plant);
    // Every level of the range must have a steady state (e.g. a flow that empties the tank fails here).
    for (const auto* bound : {&r.lo, &r.hi}) {
      Eigen::VectorXd x;
      const PlantResult res = plant->SteadyState(*bound, &x);
      if (!res.ok()) {
        sc.Fail(bound == &r.lo ? "dataset.input_min" : "dataset.input_max",
                "gives an input the plant cannot take: " + res.message);
      }
    }
    const int n = SplitCount(sc, fig_split == "validation" ? "validation" : fig_split);
    if (fig_index >= n) {
      sc.Fail("dataset.figure_experiment", "= " + std::to_string(fig_index) + " but the " + fig_split + " split has " +
                                               std::to_string(n) + " experiment(s)");
    }
  } else {
    const std::string& file = v.GetString("dataset.file");
    if (file.empty()) sc.Fail("dataset.file", "is required when dataset.source is 'file' (a .mat or .csv data set)");
    DatasetImportOptions io;
    io.sample_time_s = v.GetDouble("plant.sample_time_s");
    io.input_name = plant->info().input_names.empty() ? "u" : plant->info().input_names[0];
    io.output_name = plant->info().output_names.empty() ? "y" : plant->info().output_names[0];
    io.input_names = plant->info().input_names;
    io.output_names = plant->info().output_names;
    Dataset ds;
    try {
      ds = LoadDataset(file, io);
    } catch (const InputError& e) {
      throw InputError(sc.Location("dataset.file") + ": 'dataset.file': " + e.what());
    }
    if (ds.num_inputs() != plant->num_inputs() || ds.num_outputs() != plant->num_outputs()) {
      sc.Fail("dataset.file", "= " + file + " has " + std::to_string(ds.num_inputs()) + " input(s) and " +
                                  std::to_string(ds.num_outputs()) + " output(s), but plant '" +
                                  sc.plugin_name("plant") + "' has " + std::to_string(plant->num_inputs()) + " and " +
                                  std::to_string(plant->num_outputs()));
    }
    const int n = static_cast<int>(ds.split(ParseSplit(fig_split)).size());
    if (fig_index >= n) {
      sc.Fail("dataset.figure_experiment", "= " + std::to_string(fig_index) + " but the " + fig_split + " split of " +
                                               file + " has " + std::to_string(n) + " experiment(s)");
    }
    *loaded = std::move(ds);
  }
}

namespace {

Dataset Generate(RunContext& ctx) {
  const Scenario& sc = ctx.scenario;
  const auto& v = sc.values();
  auto proto = ctx.MakePlant();
  const Range range = ExcitationRange(sc, *proto);
  const int n_train = SplitCount(sc, "train"), n_val = SplitCount(sc, "validation"), n_test = SplitCount(sc, "test");
  const int total = n_train + n_val + n_test;
  const int T = static_cast<int>(v.GetInt("dataset.samples_per_experiment"));
  const double Ts = v.GetDouble("plant.sample_time_s");
  const std::string excitation = v.GetString("dataset.excitation");
  const bool random_initial = v.GetString("dataset.initial_state") == "random_steady_state";
  MeasurementNoise noise;
  noise.input_std = Broadcast(v.GetDoubleList("plant.input_noise_std"), proto->num_inputs());
  noise.output_std = Broadcast(v.GetDoubleList("plant.output_noise_std"), proto->num_outputs());
  MprsOptions mprs;
  mprs.level_min = range.lo;
  mprs.level_max = range.hi;
  mprs.hold_min_samples = static_cast<int>(v.GetInt("dataset.hold_min_samples"));
  mprs.hold_max_samples = static_cast<int>(v.GetInt("dataset.hold_max_samples"));
  if (excitation == "steps") mprs.hold_min_samples = mprs.hold_max_samples;

  ctx.Log("dataset: generating " + std::to_string(total) + " experiments (" + std::to_string(n_train) + " train, " +
          std::to_string(n_val) + " validation, " + std::to_string(n_test) + " test) of " + std::to_string(T) +
          " samples at Ts = " + Num(Ts) + " s on " + std::to_string(std::min(ctx.jobs(), total)) + " thread(s)");
  std::vector<Experiment> experiments(static_cast<std::size_t>(total));
  std::atomic<int> done{0};
  Progress progress("dataset", total, ctx.progress_enabled());
  ParallelFor(total, ctx.jobs(), [&](int g) {
    auto plant = ctx.MakePlant();
    Rng rng(static_cast<std::uint64_t>(sc.seed()), kDatasetStream + static_cast<std::uint64_t>(g));
    Eigen::VectorXd u0(plant->num_inputs());
    for (int j = 0; j < u0.size(); ++j) u0[j] = rng.Uniform(range.lo[j], range.hi[j]);
    Eigen::MatrixXd u;
    if (excitation == "constant") {
      u = MakeConstant(0.5 * (range.lo + range.hi), T);
    } else {
      u = MakeMprs(mprs, T, &rng);
    }
    if (!random_initial) u0 = u.row(0).transpose();
    const std::string which = g < n_train           ? "train experiment " + std::to_string(g)
                              : g < n_train + n_val ? "validation experiment " + std::to_string(g - n_train)
                                                    : "test experiment " + std::to_string(g - n_train - n_val);
    Eigen::VectorXd x0;
    PlantResult r = plant->SteadyState(u0, &x0);
    if (!r.ok()) throw StageError("dataset, " + which + ": initial steady state: " + r.message);
    r = plant->Reset(x0, 0.0);
    if (!r.ok()) throw StageError("dataset, " + which + ": " + r.message);
    SampledRun run = SimulateSampled(*plant, u, Ts, &noise, &rng);
    if (!run.result.ok()) {
      throw StageError("dataset, " + which + ": the plant failed after " + std::to_string(run.samples_completed) +
                       " samples: " + run.result.message);
    }
    Experiment& e = experiments[static_cast<std::size_t>(g)];
    e.u = std::move(run.u_recorded);
    e.y = std::move(run.y_measured);
    e.y_clean = std::move(run.y_clean);
    progress.Tick(++done);
  });
  progress.Finish();

  Dataset ds;
  ds.sample_time_s = Ts;
  ds.input_names = proto->info().input_names;
  ds.output_names = proto->info().output_names;
  ds.train.assign(experiments.begin(), experiments.begin() + n_train);
  ds.validation.assign(experiments.begin() + n_train, experiments.begin() + n_train + n_val);
  ds.test.assign(experiments.begin() + n_train + n_val, experiments.end());
  // docs/paper-notes.md#normalisation: the input normalisation is the admissible range (q3 ∈ [12.5, 17] → [−1, 1]).
  ds.FitNormalization(proto->info().input_min, proto->info().input_max);
  ds.Validate("generated data set");
  return ds;
}

nlohmann::json SplitJson(const std::vector<Experiment>& exps) {
  const SplitSummary s = Summarize(exps);
  return {{"experiments", s.experiments}, {"samples", s.samples},     {"u_min", ToJson(s.u_min)},
          {"u_max", ToJson(s.u_max)},     {"y_min", ToJson(s.y_min)}, {"y_max", ToJson(s.y_max)}};
}

/// " [unit]" after a signal's name, unless there is no unit or it is the name itself (pH).
std::string UnitSuffix(const std::vector<std::string>& units, int i, const std::string& name) {
  const auto k = static_cast<std::size_t>(i);
  return k < units.size() && !units[k].empty() && units[k] != name ? " [" + units[k] + "]" : "";
}

/// The figure of one experiment: a panel per input (the recorded signal), then a panel per output
/// (measured and, for a generated set, noise-free).
void DrawFigure(RunContext& ctx, const Dataset& ds) {
  const auto& v = ctx.scenario.values();
  const std::string split = v.GetString("dataset.figure_split");
  const int index = static_cast<int>(v.GetInt("dataset.figure_experiment"));
  const Experiment& e = ds.split(ParseSplit(split)).at(static_cast<std::size_t>(index));
  const int T = e.num_samples();
  const Eigen::VectorXd t = Eigen::VectorXd::LinSpaced(T, 0.0, ds.sample_time_s * (T - 1));
  Figure fig;
  fig.title = ctx.scenario.name() + ": " + split + " experiment " + std::to_string(index);
  const auto plant = ctx.MakePlant();
  const PlantInfo& info = plant->info();
  for (int i = 0; i < ds.num_inputs(); ++i) {
    const std::string& name = ds.input_names[static_cast<std::size_t>(i)];
    PlotPanel in;
    in.ylabel = name + UnitSuffix(info.input_units, i, name);
    in.series.push_back({"recorded " + name, t, e.u.col(i), "lines", "#1f77b4", 1.0});
    fig.panels.push_back(in);
  }
  for (int i = 0; i < ds.num_outputs(); ++i) {
    const std::string& name = ds.output_names[static_cast<std::size_t>(i)];
    PlotPanel out;
    out.ylabel = name + UnitSuffix(info.output_units, i, name);
    out.series.push_back({"measured " + name, t, e.y.col(i), "lines", "#e6a700", 1.0});
    if (e.has_clean_output())
      out.series.push_back({"noise-free plant output", t, e.y_clean.col(i), "lines", "#7b2d8b", 1.5});
    fig.panels.push_back(out);
  }
  ctx.DrawFigure(fig, "dataset_" + split + "_" + std::to_string(index));
}

}  // namespace

void RunDatasetStage(RunContext& ctx) {
  const auto t0 = std::chrono::steady_clock::now();
  const auto& v = ctx.scenario.values();
  const std::string source = v.GetString("dataset.source");
  if (source == "generate") {
    ctx.dataset = Generate(ctx);
  } else {
    ctx.Log("dataset: loaded " + v.GetString("dataset.file"));
  }
  const auto t_gen = std::chrono::steady_clock::now();
  const Dataset& ds = *ctx.dataset;
  nlohmann::json j;
  j["source"] = source;
  if (source == "file") j["file"] = v.GetString("dataset.file");
  j["sample_time_s"] = ds.sample_time_s;
  j["input_names"] = ds.input_names;
  j["output_names"] = ds.output_names;
  j["normalization"] = {{"u_min", ToJson(ds.normalization.u_min)},
                        {"u_max", ToJson(ds.normalization.u_max)},
                        {"y_min", ToJson(ds.normalization.y_min)},
                        {"y_max", ToJson(ds.normalization.y_max)}};
  j["splits"] = {
      {"train", SplitJson(ds.train)}, {"validation", SplitJson(ds.validation)}, {"test", SplitJson(ds.test)}};
  std::vector<std::string> files;
  for (const auto& fmt : v.GetStringList("dataset.save")) {
    const std::string name = "dataset." + fmt;
    SaveDataset(ds, ctx.Path(name));
    files.push_back(name);
  }
  j["files"] = files;
  DrawFigure(ctx, ds);
  ctx.summary["dataset"] = j;
  const auto t1 = std::chrono::steady_clock::now();
  ctx.timing["dataset_generate_s"] = std::chrono::duration<double>(t_gen - t0).count();
  ctx.timing["dataset_total_s"] = std::chrono::duration<double>(t1 - t0).count();
  ctx.Log("dataset: " + std::to_string(ds.train.size() + ds.validation.size() + ds.test.size()) + " experiments in " +
          Num(ctx.timing["dataset_generate_s"].get<double>(), 3) + " s; written " + std::to_string(files.size()) +
          " file(s) and a figure");
}

}  // namespace issmpc::internal

// Stage "identification": train a model of the class identification.model (the paper's LSTM by
// default; any model plugin, issmpc/model.h) or load a trained model of any class, certify it (its
// class's certificate), and measure its FIT on the test split (eq. example:fit) with the figure of
// the paper's Fig. 3. A trained model is written in the issmpc-model format (issmpc/model_file.h).
#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <sstream>
#include <tuple>
#include <utility>

#include "issmpc/error.h"
#include "issmpc/files.h"
#include "issmpc/plot.h"
#include "issmpc/rng.h"
#include "issmpc/trainer.h"
#include "run_context.h"

namespace issmpc::internal {
namespace {

constexpr std::uint64_t kFitStream = 0x30000;

TrainingOptions OptionsFrom(const RunContext& ctx) {
  const auto& v = ctx.scenario.values();
  TrainingOptions o;
  o.model_class = v.GetString("identification.model");
  o.nx = static_cast<int>(v.GetInt("identification.nx"));
  o.layers = LayersFrom(ctx.scenario);
  o.washout_steps = static_cast<int>(v.GetInt("identification.washout_steps"));
  o.rho_plus = v.GetDouble("identification.rho_plus");
  o.rho_minus = v.GetDouble("identification.rho_minus");
  o.clearance = v.GetDouble("identification.clearance");
  o.seed = static_cast<std::uint64_t>(ctx.scenario.seed());
  o.max_iterations = static_cast<int>(v.GetInt("identification.max_iterations"));
  o.max_wall_time_s = v.GetDouble("identification.max_wall_time_s");
  o.restarts = static_cast<int>(v.GetInt("identification.restarts"));
  o.jobs = ctx.jobs();
  o.progress = ctx.progress_enabled();
  return o;
}

/// How figures and messages name a model class: "LSTM" for lstm, "GRU" for gru.
std::string ClassLabel(const std::string& model_class) {
  std::string s = model_class;
  for (char& c : s) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return s;
}

struct FitResult {
  double measured = 0, clean = NAN;                       // the mean over the outputs (one output: its FIT)
  Eigen::VectorXd measured_per_output, clean_per_output;  // each output's, averaged over the experiments
  Eigen::MatrixXd y_model;                                // physical units, first test experiment
};

// FIT (docs/paper-notes.md#fit-definition) of the free run over each experiment of a split, from a
// random state of the invariant set (RecurrentModel::SampleInitialState; the LSTM's is the paper's
// x_j ∈ [−x̄, x̄], ξ_j ∈ (−1, 1)) or from zero; after the washout. Per output, and their mean.
FitResult Fit(const ModelFile& mf, const std::vector<Experiment>& exps, int washout, bool random_state,
              std::uint64_t seed, std::uint64_t stream) {
  FitResult r;
  const RecurrentModel& m = *mf.model;
  Eigen::VectorXd sum = Eigen::VectorXd::Zero(m.ny()), sum_clean = Eigen::VectorXd::Zero(m.ny());
  int n_clean = 0;
  for (std::size_t e = 0; e < exps.size(); ++e) {
    Rng rng(seed, stream + e);
    Eigen::VectorXd chi0 = Eigen::VectorXd::Zero(m.state_dim());
    if (random_state) m.SampleInitialState(1.0, &rng, chi0);
    const Eigen::MatrixXd y = mf.normalization.DenormalizeY(m.Simulate(mf.normalization.NormalizeU(exps[e].u), chi0));
    const int T = static_cast<int>(y.rows());
    const int w = std::min(washout, T - 1);
    sum += FitPercentPerOutput(exps[e].y.bottomRows(T - w), y.bottomRows(T - w));
    if (exps[e].has_clean_output()) {
      sum_clean += FitPercentPerOutput(exps[e].y_clean.bottomRows(T - w), y.bottomRows(T - w));
      ++n_clean;
    }
    if (e == 0) r.y_model = y;
  }
  r.measured_per_output = sum / static_cast<double>(exps.size());
  r.measured = r.measured_per_output.mean();
  if (n_clean == static_cast<int>(exps.size())) {
    r.clean_per_output = sum_clean / n_clean;
    r.clean = r.clean_per_output.mean();
  }
  return r;
}

/// {"pH": 96.02} or {"y1": 97.1, "y2": 96.4}: a FIT per output, by the data set's output names.
nlohmann::json PerOutputJson(const Eigen::VectorXd& fit, const std::vector<std::string>& names) {
  nlohmann::json out = nlohmann::json::object();
  for (Eigen::Index j = 0; j < fit.size(); ++j) out[names.at(static_cast<std::size_t>(j))] = fit[j];
  return out;
}

/// "y1 97.1 %, y2 96.4 %" (several outputs) for the log.
std::string PerOutputText(const Eigen::VectorXd& fit, const std::vector<std::string>& names) {
  std::string text;
  for (Eigen::Index j = 0; j < fit.size(); ++j)
    text += (j ? ", " : "") + names.at(static_cast<std::size_t>(j)) + " " + Num(fit[j]) + " %";
  return text;
}

/// "r1 = -0.05, r2 = -0.999": the certificate's residuals by name, 3 significant digits.
std::string ResidualsText(const ModelCertificate& c) {
  std::string s;
  for (Eigen::Index i = 0; i < c.residuals.size(); ++i)
    s += (i ? ", " : "") + c.residual_names[i] + " = " + Num(c.residuals[i], 3);
  return s;
}

void WriteTrainingLog(RunContext& ctx, const TrainingResult& res, const std::vector<std::string>& names) {
  std::ostringstream ss;
  ss.precision(10);
  ss << "restart,iteration,loss,mse,";
  for (const std::string& n : names) ss << n << ',';
  ss << "validation_mse,validation_fit_percent,wall_time_s\n";
  for (const auto& it : res.log) {
    ss << it.restart << ',' << it.iteration << ',' << it.loss << ',' << it.mse << ',';
    for (std::size_t i = 0; i < names.size(); ++i) ss << (i < it.residuals.size() ? it.residuals[i] : NAN) << ',';
    ss << it.validation_mse << ',' << it.validation_fit_percent << ',' << it.wall_time_s << '\n';
  }
  WriteFileAtomic(ctx.Path("training_log.csv"), ss.str());
  if (res.log.size() < 2) return;
  Figure fig;
  fig.title = ctx.scenario.name() + ": training (" + ctx.scenario.plugin_name("trainer") + ")";
  fig.xlabel = "iteration (over restarts)";
  const int n = static_cast<int>(res.log.size());
  Eigen::VectorXd it(n), fit(n), loss(n);
  Eigen::MatrixXd r(n, static_cast<Eigen::Index>(names.size()));
  for (int i = 0; i < n; ++i) {
    it[i] = i;
    fit[i] = res.log[i].validation_fit_percent;
    for (std::size_t k = 0; k < names.size(); ++k) {
      r(i, static_cast<Eigen::Index>(k)) = k < res.log[i].residuals.size() ? res.log[i].residuals[k] : NAN;
    }
    loss[i] = std::log10(std::max(res.log[i].loss, 1e-300));
  }
  const char* const colors[] = {"#d62728", "#2ca02c", "#1f77b4", "#9467bd", "#8c564b", "#e377c2"};
  PlotPanel p1{"validation FIT [%]", {{"validation FIT", it, fit, "lines", "#1f77b4", 1.5}}};
  PlotPanel p2{"log10 loss", {{"loss", it, loss, "lines", "#333333", 1.5}}};
  PlotPanel p3{"δISS residuals", {}};
  for (std::size_t k = 0; k < names.size(); ++k) {
    p3.series.push_back({names[k], it, r.col(static_cast<Eigen::Index>(k)), "lines", colors[k % 6], 1.5});
  }
  fig.panels = {p1, p2, p3};
  fig.panel_height_px = 260;
  ctx.DrawFigure(fig, "training");
}

std::string NameList(const std::vector<std::string>& names) {
  std::string s = "[";
  for (std::size_t i = 0; i < names.size(); ++i) s += (i ? ", " : "") + names[i];
  return s + "]";
}

// A loaded model must be one of this plant: the same sample time (an LSTM predicts one of its own
// samples ahead, eq. (model:lstm)) and the same signals, in the same order. A file that does not record
// them (written before they existed) is checked on its numbers of inputs and outputs only.
void CheckModelMatchesPlant(const Scenario& sc, const ModelFileEnvelope& mf, const Plant& plant) {
  const std::string file = sc.values().GetString("identification.model_file");
  const double ts = sc.values().GetDouble("plant.sample_time_s");
  if (mf.records_sample_time && std::abs(mf.sample_time_s - ts) > 1e-9 * std::max(ts, mf.sample_time_s)) {
    sc.Fail("identification.model_file",
            "= " + file + " was identified at model file field 'sample_time_s' = " + Num(mf.sample_time_s, 10) +
                " s, but plant.sample_time_s = " + Num(ts, 10) +
                " s: the LSTM predicts one of its own samples ahead, so it would predict the wrong times (set "
                "plant.sample_time_s: " +
                Num(mf.sample_time_s, 10) + ", or identify a model at this sample time)");
  }
  if (!mf.records_names) return;
  const PlantInfo& info = plant.info();
  for (const auto& [field, model_names, plant_names] :
       {std::make_tuple("input_names", mf.input_names, info.input_names),
        std::make_tuple("output_names", mf.output_names, info.output_names)}) {
    if (model_names != plant_names) {
      sc.Fail("identification.model_file", "= " + file + " has model file field '" + field +
                                               "' = " + NameList(model_names) + ", but plant '" +
                                               sc.plugin_name("plant") + "' has " + NameList(plant_names) +
                                               ": the model was made for another plant's signals");
    }
  }
}

/// Keys that a loaded model file decides (its class and its shape) must not say otherwise when the
/// scenario writes them: identification.model, identification.nx and identification.layers.
void CheckKeysTheFileDecides(const Scenario& sc, const ModelFile& f) {
  const auto written = [&sc](const char* key) { return sc.Location(key) != sc.path(); };
  const std::string& file = sc.values().GetString("identification.model_file");
  const std::string& cls = sc.values().GetString("identification.model");
  if (written("identification.model") && cls != f.model_class) {
    sc.Fail("identification.model",
            "= " + cls + " but identification.model_file = " + file + " holds a model of class '" + f.model_class +
                "': the file's class is the model's; drop identification.model or load a '" + cls + "' file");
  }
  const std::vector<int>& shape = f.model->shape().layers;
  std::vector<int> layers = LayersFrom(sc);
  if (layers.empty() && written("identification.nx")) {
    layers = {static_cast<int>(sc.values().GetInt("identification.nx"))};
  }
  if (!layers.empty() && layers != shape) {
    std::string have;
    for (int n : shape) have += (have.empty() ? "" : ", ") + std::to_string(n);
    sc.Fail(WrittenKey(sc, {"identification.layers", "identification.nx"}),
            "asks for layers of other sizes than identification.model_file = " + file + " holds ([" + have +
                "]): the file's shape is the model's; drop the key or load a model of that shape");
  }
}

/// What the identification stage asks of any model, trained or loaded: its certificate (FIT figure,
/// summary.json) and, for identification.fit_initial_state: random, its invariant box.
void CheckModelCapabilities(const Scenario& sc, const std::string& key, const RecurrentModel& model) {
  RequireCapability(sc, key, model, ModelCapability::kCertificate, "the identification stage's certificate");
  if (sc.values().GetString("identification.fit_initial_state") == "random") {
    RequireCapability(sc, "identification.fit_initial_state", model, ModelCapability::kInvariantBox,
                      "identification.fit_initial_state: random");
  }
}

/// identification.model names a loaded model plugin that takes the shape (identification.layers or
/// nx, the plant's inputs and outputs).
void CheckModelClass(const Scenario& sc, const PluginRegistry& registry, const Plant& plant) {
  const std::string& model_class = sc.values().GetString("identification.model");
  if (!registry.Has(PluginCategory::kModel, model_class)) {
    sc.Fail("identification.model", registry.UnknownPluginMessage(PluginCategory::kModel, model_class));
  }
  std::vector<int> layers = LayersFrom(sc);
  if (layers.empty()) layers = {static_cast<int>(sc.values().GetInt("identification.nx"))};
  const ModelShape shape{plant.num_inputs(), plant.num_outputs(), layers};
  const auto model = registry.CreateWithDefaults<RecurrentModel>(model_class);
  try {
    model->Initialize(shape, 1);
  } catch (const InputError& e) {
    sc.Fail(WrittenKey(sc, {"identification.layers", "identification.nx", "identification.model"}),
            "does not fit model class '" + model_class + "': " + e.what());
  }
  RequireCapability(sc, "identification.model", *model, ModelCapability::kSequenceEvaluator, "training");
  RequireCapability(sc, "identification.model", *model, ModelCapability::kCertificate, "the training's certificate");
  RequireCapability(sc, "identification.model", *model, ModelCapability::kTrainingPenalty,
                    "the training's δISS penalty");
  CheckModelCapabilities(sc, "identification.model", *model);
}

}  // namespace

std::vector<int> LayersFrom(const Scenario& sc) {
  const auto& v = sc.values();
  std::vector<int> layers;
  for (double n : v.GetDoubleList("identification.layers")) {
    if (n != std::floor(n)) {
      sc.Fail("identification.layers", "holds " + Num(n) + ": each entry is a whole number of states");
    }
    layers.push_back(static_cast<int>(n));
  }
  const int nx = static_cast<int>(v.GetInt("identification.nx"));
  const bool nx_written = sc.Location("identification.nx") != sc.path();
  if (!layers.empty() && nx_written && layers != std::vector<int>{nx}) {
    sc.Fail("identification.nx", "= " + std::to_string(nx) +
                                     " and identification.layers are both given and differ: nx is the one-layer "
                                     "shorthand for identification.layers: [nx]; give one of them");
  }
  return layers;
}

void ValidateIdentificationStage(const Scenario& sc, const PluginRegistry& registry, std::optional<ModelFile>* loaded) {
  if (!sc.HasStage("dataset")) {
    sc.Fail("stages",
            "lists 'identification' without 'dataset': training and FIT need a data set (use dataset.source: file to "
            "load one)");
  }
  const auto& v = sc.values();
  const std::string& file = v.GetString("identification.model_file");
  auto plant = registry.Create<Plant>(sc.plugin_name("plant"), sc.plugin_options("plant"));
  if (!file.empty()) {
    // Either format through the model plugin the file's "class" names (an issmpc-lstm file: lstm).
    ModelFile f;
    try {
      f = LoadAnyModelFile(file, registry);
    } catch (const InputError& e) {
      throw InputError(sc.Location("identification.model_file") + ": 'identification.model_file': " + e.what());
    }
    const RecurrentModel& m = *f.model;
    if (m.nu() != plant->num_inputs() || m.ny() != plant->num_outputs()) {
      sc.Fail("identification.model_file",
              "= " + file + " holds a model with " + std::to_string(m.nu()) + " input(s) and " +
                  std::to_string(m.ny()) + " output(s), but plant '" + sc.plugin_name("plant") + "' has " +
                  std::to_string(plant->num_inputs()) + " and " + std::to_string(plant->num_outputs()));
    }
    CheckModelMatchesPlant(sc, f, *plant);
    CheckKeysTheFileDecides(sc, f);
    CheckModelCapabilities(sc, "identification.model_file", m);
    *loaded = std::move(f);
    return;
  }
  try {
    registry.Create<Trainer>(sc.plugin_name("trainer"), sc.plugin_options("trainer"));
  } catch (const InputError& e) {
    throw InputError(sc.Location("trainer.name") + ": 'trainer.options': " + e.what());
  }
  CheckModelClass(sc, registry, *plant);
  if (v.GetString("dataset.source") == "generate" &&
      v.GetInt("identification.washout_steps") + 1 >= v.GetInt("dataset.samples_per_experiment")) {
    sc.Fail("identification.washout_steps",
            "= " + std::to_string(v.GetInt("identification.washout_steps")) + " leaves no samples of the " +
                std::to_string(v.GetInt("dataset.samples_per_experiment")) + "-sample experiments to fit");
  }
}

namespace {

/// Trains the scenario's model class; the model (with the data set's normalisation and names) goes
/// into ctx.model, the training's figures into *j.
void Train(RunContext& ctx, nlohmann::json* j) {
  const Scenario& sc = ctx.scenario;
  const Dataset& ds = *ctx.dataset;
  const TrainingOptions opts = OptionsFrom(ctx);
  const TrainingProblem problem(ds, opts, ctx.registry);
  auto trainer = ctx.registry.Create<Trainer>(sc.plugin_name("trainer"), sc.plugin_options("trainer"));
  const std::string& instance = sc.instance_name("trainer");
  const std::string trainer_label =
      "'" + instance + "'" + (instance == sc.plugin_name("trainer") ? "" : " (" + sc.plugin_name("trainer") + ")");
  const std::vector<int> layers = opts.Layers();
  std::string what = "an n_x = " + std::to_string(layers[0]) + " " + ClassLabel(opts.model_class);
  if (layers.size() > 1) {
    what = "a " + ClassLabel(opts.model_class) + " of layers [";
    for (std::size_t l = 0; l < layers.size(); ++l) what += (l ? ", " : "") + std::to_string(layers[l]);
    what += "]";
  }
  ctx.Log("identification: training " + what + " with " + trainer_label + " on " + std::to_string(problem.num_train()) +
          " experiments (" + std::to_string(problem.total_residuals()) + " residuals), budget " +
          std::to_string(opts.max_iterations) + " iterations / " + Num(opts.max_wall_time_s) + " s");
  const TrainingResult res = trainer->Train(problem);
  WriteTrainingLog(ctx, res, problem.InitialModel(opts.seed)->Certify(opts.u_max).residual_names);
  if (!res.usable()) throw StageError("identification: training failed: " + res.message);
  if (res.status == TrainingStatus::kNonFiniteLoss) {
    ctx.Log(
        "identification: warning: training diverged (the loss became non-finite); the best finite model "
        "seen before is kept: " +
        res.message);
  }
  ModelFile mf;
  mf.model_class = opts.model_class;
  mf.model = res.model->Clone();
  mf.normalization = ds.normalization;
  mf.sample_time_s = ds.sample_time_s;
  mf.input_names = ds.input_names;
  mf.output_names = ds.output_names;
  mf.metadata = {{"trainer", sc.plugin_name("trainer")},
                 {"status", ToString(res.status)},
                 {"scenario", sc.name()},
                 {"seed", std::to_string(sc.seed())},
                 {"iterations", std::to_string(res.iterations)}};
  ctx.model = std::move(mf);
  (*j)["model_source"] = "trained";
  (*j)["training"] = {{"plugin", sc.plugin_name("trainer")},
                      {"instance", sc.instance_name("trainer")},
                      {"status", ToString(res.status)},
                      {"message", res.message},
                      {"iterations", res.iterations},
                      {"best_restart", res.best_restart},
                      {"best_validation_mse", res.best_validation_mse},
                      {"timing", {{"wall_time_s", res.wall_time_s}}}};
  ctx.timing["training_s"] = res.wall_time_s;
  ctx.Log("identification: " + std::string(ToString(res.status)) + " after " + std::to_string(res.iterations) +
          " iterations in " + Num(res.wall_time_s, 3) + " s: " + res.message);
}

/// model.json: the issmpc-model format of every class (an issmpc-lstm file that was loaded is written
/// back in its own format). Never a model with NaN/Inf weights.
void WriteModel(RunContext& ctx) {
  const ModelFile& mf = *ctx.model;
  if (!mf.model->AllFinite()) {
    throw StageError(
        "identification: the model has non-finite weights; model.json is not written (training "
        "diverged: lower the learning rate, or see the training log)");
  }
  SaveAnyModelFile(mf, ctx.Path("model.json"));
}

/// Fig. 3 of the paper: measured vs simulated output on the test experiment, a panel per output.
void DrawFitFigure(const RunContext& ctx, const FitResult& test, const ModelCertificate& cert) {
  const Dataset& ds = *ctx.dataset;
  const std::string label = ClassLabel(ctx.model->model_class);
  const Experiment& e = ds.test.at(0);
  const int T = e.num_samples();
  const Eigen::VectorXd t = Eigen::VectorXd::LinSpaced(T, 0.0, ds.sample_time_s * (T - 1));
  Figure fig;
  std::ostringstream title;
  title.precision(4);
  title << ctx.scenario.name() << ": " << label << " on the test experiment (FIT " << test.measured << " %";
  for (Eigen::Index i = 0; i < cert.residuals.size(); ++i)
    title << ", " << cert.residual_names[i] << " = " << cert.residuals[i];
  title << ")";
  fig.title = title.str();
  const std::size_t ny = ds.output_names.size();
  for (std::size_t j = 0; j < ny; ++j) {
    const auto c = static_cast<Eigen::Index>(j);
    std::ostringstream ylabel;
    ylabel.precision(4);
    ylabel << ds.output_names[j];
    if (ny > 1) ylabel << " (FIT " << test.measured_per_output[c] << " %)";
    fig.panels.push_back(PlotPanel{ylabel.str(),
                                   {{"measured " + ds.output_names[j], t, e.y.col(c), "lines", "#e6a700", 1.2},
                                    {label + " free run", t, test.y_model.col(c), "dotted", "#7b2d8b", 2.0}}});
  }
  fig.panel_height_px = ny == 1 ? 420 : 330;
  ctx.DrawFigure(fig, "fit_test");
}

}  // namespace

void RunIdentificationStage(RunContext& ctx) {
  const auto t0 = std::chrono::steady_clock::now();
  const Scenario& sc = ctx.scenario;
  const auto& v = sc.values();
  const Dataset& ds = *ctx.dataset;
  nlohmann::json j;
  if (ctx.model) {
    ctx.Log("identification: loaded " + v.GetString("identification.model_file"));
    j["model_source"] = v.GetString("identification.model_file");
  } else {
    Train(ctx, &j);
  }
  WriteModel(ctx);
  const ModelFile& mf = *ctx.model;
  const ModelCertificate cert = mf.model->Certify(1.0);
  const nlohmann::json cert_json = nlohmann::json::parse(cert.json);
  j["certificate"] = cert_json;
  const int washout = static_cast<int>(v.GetInt("identification.washout_steps"));
  const bool random_state = v.GetString("identification.fit_initial_state") == "random";
  const auto seed = static_cast<std::uint64_t>(sc.seed());
  const FitResult test = Fit(mf, ds.test, washout, random_state, seed, kFitStream);
  const FitResult val = Fit(mf, ds.validation, washout, random_state, seed, kFitStream + 0x1000);
  const FitResult train = Fit(mf, ds.train, washout, random_state, seed, kFitStream + 0x2000);
  j["fit_test_percent"] = test.measured;
  if (std::isfinite(test.clean)) j["fit_test_clean_percent"] = test.clean;
  j["fit_percent"] = {{"train", train.measured}, {"validation", val.measured}, {"test", test.measured}};
  j["fit_percent_per_output"] = {{"train", PerOutputJson(train.measured_per_output, ds.output_names)},
                                 {"validation", PerOutputJson(val.measured_per_output, ds.output_names)},
                                 {"test", PerOutputJson(test.measured_per_output, ds.output_names)}};
  if (std::isfinite(test.clean))
    j["fit_test_clean_percent_per_output"] = PerOutputJson(test.clean_per_output, ds.output_names);
  j["fit_washout_steps"] = washout;
  j["fit_initial_state"] = v.GetString("identification.fit_initial_state");
  j["model_file"] = "model.json";
  ctx.summary["fit_test_percent"] = test.measured;
  ctx.summary["fit_test_percent_per_output"] = PerOutputJson(test.measured_per_output, ds.output_names);
  // The residuals by name (the LSTM: r1, r2, and its ρ(A_δ)), ISS and δISS.
  nlohmann::json summary_cert = {{"iss", cert.iss}, {"delta_iss", cert.delta_iss}};
  for (Eigen::Index i = 0; i < cert.residuals.size(); ++i) summary_cert[cert.residual_names[i]] = cert.residuals[i];
  if (cert_json.contains("rho_a_delta")) summary_cert["rho_a_delta"] = cert_json["rho_a_delta"];
  // The largest residual: the δISS margin of any class (< 0: certified), comparable across classes.
  if (cert.residuals.size() > 0) summary_cert["max_residual"] = cert.residuals.maxCoeff();
  ctx.summary["certificate"] = summary_cert;
  if (j.contains("training")) ctx.summary["training"] = j["training"];
  ctx.summary["identification"] = j;
  DrawFitFigure(ctx, test, cert);

  ctx.timing["identification_total_s"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ctx.Log("identification: test FIT " + Num(test.measured) + " %" +
          (ds.output_names.size() > 1 ? " (mean of " + PerOutputText(test.measured_per_output, ds.output_names) + ")"
                                      : std::string()) +
          (std::isfinite(test.clean) ? " (noise-free " + Num(test.clean) + " %)" : std::string()) + ", " +
          ResidualsText(cert) + (cert.delta_iss ? " (δISS certified)" : " (NOT δISS)"));
}

}  // namespace issmpc::internal

// Stage "mismatch": a probabilistic bound ρ_w of the model–plant mismatch w = y_plant − y_model by the
// scenario approach (paper, Section "Model-plant mismatch and robustness", eqs.
// (verification:scenario)–(verification:Nscen); docs/paper-notes.md#scenario-count, docs/paper-notes.md#mismatch-w).
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>

#include "issmpc/error.h"
#include "issmpc/parallel.h"
#include "issmpc/plot.h"
#include "issmpc/signals.h"
#include "issmpc/simulation.h"
#include "run_context.h"

namespace issmpc::internal {
namespace {
constexpr std::uint64_t kMismatchStream = 0x40000;

/// Most scenarios K of one run: the maximum of mismatch.scenarios (the scenario loop counts in int).
constexpr long double kMaxScenarios = 1e8L;
/// Most plant samples the stage may simulate, K × τ: 10^4 times the paper's 2964 × 300, about two days
/// of the pH reactor on one core.
constexpr long double kMaxScenarioSamples = 1e10L;

// K from ε and β by eq. (verification:Nscen) in long double (a tiny ε gives a K beyond any integer
// type), and the work K × τ: refused here instead of overflowing the count after the training.
void CheckScenarioCounts(const Scenario& sc, int outputs) {
  const auto& v = sc.values();
  const long double eps = v.GetDouble("mismatch.epsilon"), beta = v.GetDouble("mismatch.beta");
  const long double k_min = std::ceil(2.0L / eps * (std::log(1.0L / beta) + outputs) - 1e-9L);
  const std::string eps_beta = "K ≥ (2/ε)(ln(1/β) + " + std::to_string(outputs) +
                               ") with mismatch.epsilon = " + Num(v.GetDouble("mismatch.epsilon")) +
                               " and mismatch.beta = " + Num(v.GetDouble("mismatch.beta"));
  CheckDerivedCount(sc, {"mismatch.epsilon", "mismatch.beta"}, k_min, kMaxScenarios, "scenarios", eps_beta,
                    "of a run (the maximum of mismatch.scenarios; raise mismatch.epsilon or mismatch.beta)");
  const std::int64_t given = v.GetInt("mismatch.scenarios");
  const long double k = given > 0 ? static_cast<long double>(given) : k_min;
  const std::int64_t tau = v.GetInt("mismatch.horizon_steps");
  CheckDerivedCount(sc,
                    {given > 0 ? "mismatch.scenarios" : "mismatch.epsilon", "mismatch.horizon_steps", "mismatch.beta"},
                    k * static_cast<long double>(tau), kMaxScenarioSamples, "plant samples",
                    (given > 0 ? "mismatch.scenarios = " + std::to_string(given)
                               : eps_beta + " gives K = " + std::to_string(static_cast<long long>(k))) +
                        ", × mismatch.horizon_steps = " + std::to_string(tau),
                    "of the mismatch stage (K scenarios of τ samples each)");
}
}  // namespace

long long ScenarioCount(double epsilon, double beta, int outputs) {
  // K ≥ (2/ε)(ln(1/β) + d) with d decision variables, one bound per output.
  return static_cast<long long>(std::ceil(2.0 / epsilon * (std::log(1.0 / beta) + outputs) - 1e-9));
}

void ValidateMismatchStage(const Scenario& sc, const PluginRegistry& registry, const std::optional<ModelFile>& loaded) {
  if (!sc.HasStage("identification")) {
    sc.Fail("stages",
            "lists 'mismatch' without 'identification': ρ_w needs a model (use identification.model_file to load one)");
  }
  const auto& v = sc.values();
  if (v.GetInt("mismatch.hold_max_samples") < v.GetInt("mismatch.hold_min_samples")) {
    sc.Fail("mismatch.hold_max_samples", "must be >= mismatch.hold_min_samples");
  }
  if (v.GetInt("mismatch.washout_steps") >= v.GetInt("mismatch.horizon_steps")) {
    sc.Fail("mismatch.washout_steps", "must be shorter than mismatch.horizon_steps");
  }
  auto plant = registry.Create<Plant>(sc.plugin_name("plant"), sc.plugin_options("plant"));
  CheckScenarioCounts(sc, plant->num_outputs());
  RequireCapability(sc, loaded ? "identification.model_file" : "identification.model",
                    *ModelForChecks(sc, registry, loaded), ModelCapability::kInvariantBox,
                    "the mismatch stage (its scenarios start at random states of the invariant set)");
  CheckSampleTime(sc, *plant);
}

namespace {
/// The mismatch section's settings of one run, shared by every scenario.
struct MismatchSettings {
  double eps = 0, beta = 0;    ///< ε and β of the scenario approach
  long long K_min = 0, K = 0;  ///< the count eq. (verification:Nscen) asks for, and the count run
  int tau = 0;                 ///< τ, samples per scenario
  int washout = 0;             ///< first samples of each scenario left out of ‖w‖∞
  double Ts = 0;               ///< plant.sample_time_s
  bool noisy = false;          ///< mismatch.noise: the plant's output with its measurement noise
  MeasurementNoise noise;      ///< that noise (used when noisy)
  MprsOptions mprs;            ///< the scenarios' inputs
};

MismatchSettings ReadMismatchSettings(const Options& v, const Plant& proto) {
  MismatchSettings ms;
  ms.eps = v.GetDouble("mismatch.epsilon");
  ms.beta = v.GetDouble("mismatch.beta");
  ms.K_min = ScenarioCount(ms.eps, ms.beta, proto.num_outputs());
  ms.K = v.GetInt("mismatch.scenarios") > 0 ? v.GetInt("mismatch.scenarios") : ms.K_min;
  ms.tau = static_cast<int>(v.GetInt("mismatch.horizon_steps"));
  ms.washout = static_cast<int>(v.GetInt("mismatch.washout_steps"));
  ms.Ts = v.GetDouble("plant.sample_time_s");
  ms.noisy = v.GetBool("mismatch.noise");
  const int ny = proto.num_outputs();
  const auto& out_std = v.GetDoubleList("plant.output_noise_std");
  if (ms.noisy) {
    ms.noise.output_std = std::vector<double>(static_cast<std::size_t>(ny), out_std.empty() ? 0.0 : out_std[0]);
  }
  if (ms.noisy && static_cast<int>(out_std.size()) == ny) ms.noise.output_std = out_std;
  ms.mprs.level_min = proto.info().input_min;
  ms.mprs.level_max = proto.info().input_max;
  ms.mprs.hold_min_samples = static_cast<int>(v.GetInt("mismatch.hold_min_samples"));
  ms.mprs.hold_max_samples = static_cast<int>(v.GetInt("mismatch.hold_max_samples"));
  return ms;
}

/// ‖w_j⁽ⁱ⁾‖∞ of one scenario after the washout, per output j, normalised and in physical units.
struct ScenarioMismatch {
  Eigen::VectorXd normalized, physical;
};

/// Scenario i: its own random stream and its own plant, so the result is the same for any number
/// of threads. The model starts at a random state of its invariant set (the paper: uniform over
/// it), the plant at the steady state of a random input; both get the same MPRS input.
ScenarioMismatch RunScenario(const RunContext& ctx, const MismatchSettings& ms, int i) {
  const ModelFile& mf = *ctx.model;
  const RecurrentModel& model = *mf.model;
  auto plant = ctx.MakePlant();
  Rng rng(static_cast<std::uint64_t>(ctx.scenario.seed()), kMismatchStream + static_cast<std::uint64_t>(i));
  Eigen::VectorXd chi0(model.state_dim());
  model.SampleInitialState(1.0, &rng, chi0);
  Eigen::VectorXd u0(plant->num_inputs());
  for (int j = 0; j < u0.size(); ++j) u0[j] = rng.Uniform(ms.mprs.level_min[j], ms.mprs.level_max[j]);
  const Eigen::MatrixXd u = MakeMprs(ms.mprs, ms.tau, &rng);
  Eigen::VectorXd xp;
  PlantResult r = plant->SteadyState(u0, &xp);
  if (!r.ok()) throw StageError("mismatch, scenario " + std::to_string(i) + ": " + r.message);
  plant->Reset(xp, 0.0);
  const SampledRun run = SimulateSampled(*plant, u, ms.Ts, ms.noisy ? &ms.noise : nullptr, &rng);
  if (!run.result.ok()) throw StageError("mismatch, scenario " + std::to_string(i) + ": " + run.result.message);
  const Eigen::MatrixXd y_model_n = model.Simulate(mf.normalization.NormalizeU(u), chi0);
  const Eigen::MatrixXd y_plant_n = mf.normalization.NormalizeY(run.y_measured);
  const Eigen::MatrixXd w = (y_plant_n - y_model_n).bottomRows(ms.tau - ms.washout);
  const Eigen::MatrixXd w_phys =
      (run.y_measured - mf.normalization.DenormalizeY(y_model_n)).bottomRows(ms.tau - ms.washout);
  return {w.cwiseAbs().colwise().maxCoeff().transpose(), w_phys.cwiseAbs().colwise().maxCoeff().transpose()};
}

/// The distribution of the scenarios' ‖w‖∞ (physical units, sorted): an empirical CDF.
void DrawMismatchCdf(const RunContext& ctx, const std::vector<double>& sorted, long long K, double rho_phys,
                     const std::string& unit) {
  Figure fig;
  fig.title = ctx.scenario.name() + ": model-plant mismatch, K = " + std::to_string(K) +
              " scenarios, rho_w = " + Num(rho_phys) + " " + unit;
  fig.xlabel = "||w||_inf of a scenario [" + unit + "]";
  Eigen::VectorXd xs = Eigen::Map<const Eigen::VectorXd>(sorted.data(), static_cast<Eigen::Index>(sorted.size()));
  Eigen::VectorXd cdf = Eigen::VectorXd::LinSpaced(xs.size(), 1.0 / xs.size(), 1.0);
  fig.panels = {PlotPanel{"empirical CDF", {{"scenarios", xs, cdf, "steps", "#1f77b4", 1.5}}}};
  fig.panel_height_px = 380;
  ctx.DrawFigure(fig, "mismatch_cdf");
}

/// "0.159 pH" or "y1 0.12 V, y2 0.09 V": each output's bound in physical units.
std::string PerOutputText(const Eigen::VectorXd& rho, const PlantInfo& info) {
  std::string text;
  for (Eigen::Index j = 0; j < rho.size(); ++j) {
    const auto i = static_cast<std::size_t>(j);
    const std::string unit = i < info.output_units.size() ? info.output_units[i] : "";
    text += (j ? ", " : "") + (rho.size() > 1 && i < info.output_names.size() ? info.output_names[i] + " " : "") +
            Num(rho[j]) + (unit.empty() ? " (output units)" : " " + unit);
  }
  return text;
}

std::vector<double> AsList(const Eigen::VectorXd& v) { return {v.data(), v.data() + v.size()}; }
}  // namespace

void RunMismatchStage(RunContext& ctx) {
  const auto t0 = std::chrono::steady_clock::now();
  auto proto = ctx.MakePlant();
  const MismatchSettings ms = ReadMismatchSettings(ctx.scenario.values(), *proto);
  const long long K = ms.K, K_min = ms.K_min;
  const std::vector<std::string>& units = proto->info().output_units;
  const std::string unit = units.empty() ? "" : units[0];
  const int ny = proto->num_outputs();

  ctx.Log("mismatch: " + std::to_string(K) + " scenarios (ε = " + Num(ms.eps) + ", β = " + Num(ms.beta) +
          ", K_min = " + std::to_string(K_min) + (ny > 1 ? " for " + std::to_string(ny) + " bounds" : "") + ") of " +
          std::to_string(ms.tau) + " samples on " + std::to_string(std::min<long long>(ctx.jobs(), K)) + " thread(s)");
  if (K < K_min)
    ctx.Log("mismatch: warning: K = " + std::to_string(K) + " < K_min: the (ε, β) guarantee does not hold");
  std::vector<ScenarioMismatch> w(static_cast<std::size_t>(K));
  std::atomic<int> done{0};
  Progress progress("mismatch", static_cast<int>(K), ctx.progress_enabled());
  ParallelFor(static_cast<int>(K), ctx.jobs(), [&](int i) {
    w[static_cast<std::size_t>(i)] = RunScenario(ctx, ms, i);
    progress.Tick(++done);
  });
  progress.Finish();
  // ρ_w,j* = max_i ‖w_j⁽ⁱ⁾‖∞ per output, eq. (verification:scenario) with one bound per output
  // (docs/paper-notes.md#scenario-count); the scalar ρ_w is their largest.
  Eigen::VectorXd rho_j = Eigen::VectorXd::Zero(ny), rho_phys_j = Eigen::VectorXd::Zero(ny);
  std::vector<double> w_inf_phys(static_cast<std::size_t>(K));
  for (std::size_t i = 0; i < w.size(); ++i) {
    rho_j = rho_j.cwiseMax(w[i].normalized);
    rho_phys_j = rho_phys_j.cwiseMax(w[i].physical);
    w_inf_phys[i] = w[i].physical.maxCoeff();
  }
  const double rho = rho_j.maxCoeff(), rho_phys = rho_phys_j.maxCoeff();
  std::vector<double> sorted = w_inf_phys;
  std::sort(sorted.begin(), sorted.end());
  const double median_phys = sorted[sorted.size() / 2];
  ctx.summary["rho_w"] = {{"epsilon", ms.eps},
                          {"beta", ms.beta},
                          {"scenarios", K},
                          {"scenarios_required", K_min},
                          {"horizon_steps", ms.tau},
                          {"washout_steps", ms.washout},
                          {"noise", ms.noisy},
                          {"value", rho},
                          {"value_normalized", rho},
                          {"value_physical", rho_phys},
                          {"physical_unit", unit},
                          {"median_scenario_physical", median_phys},
                          {"value_normalized_per_output", AsList(rho_j)},
                          {"value_physical_per_output", AsList(rho_phys_j)}};
  DrawMismatchCdf(ctx, sorted, K, rho_phys, unit);
  ctx.timing["mismatch_s"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::string normalized = Num(rho);
  if (ny > 1) {
    normalized = "[";
    for (int j = 0; j < ny; ++j) normalized += (j ? ", " : "") + Num(rho_j[j]);
    normalized += "]";
  }
  ctx.Log("mismatch: rho_w = " + normalized + " (normalised), " + PerOutputText(rho_phys_j, proto->info()) + " in " +
          Num(ctx.timing["mismatch_s"].get<double>(), 3) + " s");
}

}  // namespace issmpc::internal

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
void CheckScenarioCounts(const Scenario& sc) {
  const auto& v = sc.values();
  const long double eps = v.GetDouble("mismatch.epsilon"), beta = v.GetDouble("mismatch.beta");
  const long double k_min = std::ceil(2.0L / eps * (std::log(1.0L / beta) + 1.0L) - 1e-9L);
  const std::string eps_beta =
      "K ≥ (2/ε)(ln(1/β) + 1) with mismatch.epsilon = " + Num(v.GetDouble("mismatch.epsilon")) +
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

long long ScenarioCount(double epsilon, double beta) {
  // K ≥ (2/ε)(ln(1/β) + d) with one decision variable (d = 1).
  return static_cast<long long>(std::ceil(2.0 / epsilon * (std::log(1.0 / beta) + 1.0) - 1e-9));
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
  CheckScenarioCounts(sc);
  RequireCapability(sc, loaded ? "identification.model_file" : "identification.model",
                    *ModelForChecks(sc, registry, loaded), ModelCapability::kInvariantBox,
                    "the mismatch stage (its scenarios start at random states of the invariant set)");
  CheckSampleTime(sc, *registry.Create<Plant>(sc.plugin_name("plant"), sc.plugin_options("plant")));
}

void RunMismatchStage(RunContext& ctx) {
  const auto t0 = std::chrono::steady_clock::now();
  const Scenario& sc = ctx.scenario;
  const auto& v = sc.values();
  const ModelFile& mf = *ctx.model;
  const RecurrentModel& model = *mf.model;
  const double eps = v.GetDouble("mismatch.epsilon"), beta = v.GetDouble("mismatch.beta");
  const long long K_min = ScenarioCount(eps, beta);
  const long long K = v.GetInt("mismatch.scenarios") > 0 ? v.GetInt("mismatch.scenarios") : K_min;
  const int tau = static_cast<int>(v.GetInt("mismatch.horizon_steps"));
  const int washout = static_cast<int>(v.GetInt("mismatch.washout_steps"));
  const double Ts = v.GetDouble("plant.sample_time_s");
  const bool noisy = v.GetBool("mismatch.noise");
  auto proto = ctx.MakePlant();
  const int ny = proto->num_outputs();
  MeasurementNoise noise;
  const auto& out_std = v.GetDoubleList("plant.output_noise_std");
  if (noisy) noise.output_std = std::vector<double>(static_cast<std::size_t>(ny), out_std.empty() ? 0.0 : out_std[0]);
  if (noisy && static_cast<int>(out_std.size()) == ny) noise.output_std = out_std;
  MprsOptions mprs;
  mprs.level_min = proto->info().input_min;
  mprs.level_max = proto->info().input_max;
  mprs.hold_min_samples = static_cast<int>(v.GetInt("mismatch.hold_min_samples"));
  mprs.hold_max_samples = static_cast<int>(v.GetInt("mismatch.hold_max_samples"));

  ctx.Log("mismatch: " + std::to_string(K) + " scenarios (ε = " + Num(eps) + ", β = " + Num(beta) +
          ", K_min = " + std::to_string(K_min) + ") of " + std::to_string(tau) + " samples on " +
          std::to_string(std::min<long long>(ctx.jobs(), K)) + " thread(s)");
  if (K < K_min)
    ctx.Log("mismatch: warning: K = " + std::to_string(K) + " < K_min: the (ε, β) guarantee does not hold");
  std::vector<double> w_inf(static_cast<std::size_t>(K), 0.0), w_inf_phys(static_cast<std::size_t>(K), 0.0);
  std::atomic<int> done{0};
  Progress progress("mismatch", static_cast<int>(K), ctx.progress_enabled());
  // Each scenario draws from its own stream and builds its own plant: the result is the same for any
  // number of threads.
  ParallelFor(static_cast<int>(K), ctx.jobs(), [&](int i) {
    auto plant = ctx.MakePlant();
    Rng rng(static_cast<std::uint64_t>(sc.seed()), kMismatchStream + static_cast<std::uint64_t>(i));
    // χ(0) drawn from the model's invariant set (the paper: uniform over it).
    Eigen::VectorXd chi0(model.state_dim());
    model.SampleInitialState(1.0, &rng, chi0);
    Eigen::VectorXd u0(plant->num_inputs());
    for (int j = 0; j < u0.size(); ++j) u0[j] = rng.Uniform(mprs.level_min[j], mprs.level_max[j]);
    const Eigen::MatrixXd u = MakeMprs(mprs, tau, &rng);
    Eigen::VectorXd xp;
    PlantResult r = plant->SteadyState(u0, &xp);
    if (!r.ok()) throw StageError("mismatch, scenario " + std::to_string(i) + ": " + r.message);
    plant->Reset(xp, 0.0);
    const SampledRun run = SimulateSampled(*plant, u, Ts, noisy ? &noise : nullptr, &rng);
    if (!run.result.ok()) throw StageError("mismatch, scenario " + std::to_string(i) + ": " + run.result.message);
    const Eigen::MatrixXd y_model_n = model.Simulate(mf.normalization.NormalizeU(u), chi0);
    const Eigen::MatrixXd y_plant_n = mf.normalization.NormalizeY(run.y_measured);
    const Eigen::MatrixXd w = (y_plant_n - y_model_n).bottomRows(tau - washout);
    const Eigen::MatrixXd w_phys =
        (run.y_measured - mf.normalization.DenormalizeY(y_model_n)).bottomRows(tau - washout);
    w_inf[i] = w.cwiseAbs().maxCoeff();
    w_inf_phys[i] = w_phys.cwiseAbs().maxCoeff();
    progress.Tick(++done);
  });
  progress.Finish();
  // ρ_w* = max_i ‖w⁽ⁱ⁾‖∞, eq. (verification:scenario).
  const double rho = *std::max_element(w_inf.begin(), w_inf.end());
  const double rho_phys = *std::max_element(w_inf_phys.begin(), w_inf_phys.end());
  std::vector<double> sorted = w_inf_phys;
  std::sort(sorted.begin(), sorted.end());
  const double median_phys = sorted[sorted.size() / 2];
  ctx.summary["rho_w"] = {{"epsilon", eps},
                          {"beta", beta},
                          {"scenarios", K},
                          {"scenarios_required", K_min},
                          {"horizon_steps", tau},
                          {"washout_steps", washout},
                          {"noise", noisy},
                          {"value", rho},
                          {"value_normalized", rho},
                          {"value_physical", rho_phys},
                          {"physical_unit", proto->info().output_units.empty() ? "" : proto->info().output_units[0]},
                          {"median_scenario_physical", median_phys}};
  // Distribution of the scenarios' ‖w‖∞ (physical units), sorted: an empirical CDF.
  Figure fig;
  fig.title = sc.name() + ": model-plant mismatch, K = " + std::to_string(K) + " scenarios, rho_w = " + Num(rho_phys) +
              " " + (proto->info().output_units.empty() ? "" : proto->info().output_units[0]);
  fig.xlabel = "||w||_inf of a scenario [" +
               (proto->info().output_units.empty() ? std::string() : proto->info().output_units[0]) + "]";
  Eigen::VectorXd xs = Eigen::Map<const Eigen::VectorXd>(sorted.data(), static_cast<Eigen::Index>(sorted.size()));
  Eigen::VectorXd cdf = Eigen::VectorXd::LinSpaced(xs.size(), 1.0 / xs.size(), 1.0);
  fig.panels = {PlotPanel{"empirical CDF", {{"scenarios", xs, cdf, "steps", "#1f77b4", 1.5}}}};
  fig.panel_height_px = 380;
  ctx.DrawFigure(fig, "mismatch_cdf");
  ctx.timing["mismatch_s"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ctx.Log("mismatch: rho_w = " + Num(rho) + " (normalised), " + Num(rho_phys) + " in " +
          (proto->info().output_units.empty() ? std::string("output units") : proto->info().output_units[0]) + " in " +
          Num(ctx.timing["mismatch_s"].get<double>(), 3) + " s");
}

}  // namespace issmpc::internal

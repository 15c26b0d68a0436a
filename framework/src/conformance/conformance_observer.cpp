// The observer conformance checks (docs/writing-a-plugin.md, "Conformance checks: plant, observer,
// trainer"): what the seam of issmpc/observer.h promises and an observer plugin must keep.
//
// Everything runs on the certified pH LSTM (FixtureModel(): n_x = 7, ρ(A_δ) = 0.95; through the model
// seam, as the `lstm` model plugin of CheckTarget::registry) in its normalised
// units, the observer's own: inputs are steps in the admissible range u ∈ [−1, 1] (eq. model:bound_u),
// the "plant" is the model itself and the measurement its noise-free output y = C ξ + b_y, so the
// true state is known at every sample. Not checked here: observer.h's "Update does not allocate"
// (counting allocations needs a malloc hook in the executable; tests/observer_test.cpp checks the
// in-tree observers).
#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "issmpc/error.h"
#include "check_util.h"
#include "checks.h"
#include "fixture.h"
#include "issmpc/observer.h"
#include "issmpc/text.h"

namespace issmpc::conformance {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();
/// Samples of the tracking run: with the model's certified ρ(A_δ) = 0.95, even the open-loop error
/// decays like 0.95^k up to a constant (Thm 2; 0.95^300 ≈ 2e-7), so 300 samples leave every observer
/// ample time to reach a thousandth of the initial error (the in-tree observers reach 1e-16 of it).
constexpr int kTrackSamples = 300;
/// Samples of the runs the determinism check compares.
constexpr int kReplaySamples = 100;
/// The estimate must end within this fraction of the initial estimation error.
constexpr double kConvergedFraction = 1e-3;

const RecurrentModel& Model() { return *FixtureModel().model; }

/// The fixture through CheckTarget::registry's model plugins (the observer seam takes any class).
std::unique_ptr<RecurrentModel> Seam(const CheckTarget& t) { return FixtureSeamModel(t.registry); }

/// The model's steady state under the constant normalised input `level` (the δISS model contracts,
/// Thm 2, so iterating χ ← f(χ, u) from 0 converges).
Eigen::VectorXd ModelSteadyState(double level) {
  const RecurrentModel& m = Model();
  const Eigen::VectorXd u = Eigen::VectorXd::Constant(m.nu(), level);
  Eigen::VectorXd chi = Eigen::VectorXd::Zero(m.state_dim()), next(chi.size());
  for (int k = 0; k < 20000; ++k) {
    m.Step(chi, u, next);
    const double change = (next - chi).lpNorm<Eigen::Infinity>();
    chi.swap(next);
    if (change <= 1e-14) break;
  }
  return chi;
}

/// The true start (steady state at u = 0.8) and the observer's start (at u = −0.8): far apart.
Eigen::VectorXd TrueStart() { return ModelSteadyState(0.8); }
Eigen::VectorXd EstimateStart() { return ModelSteadyState(-0.8); }
Eigen::MatrixXd Inputs(int samples, std::uint64_t seed) {
  const int nu = Model().nu();
  return StepSequence(Eigen::VectorXd::Constant(nu, -1.0), Eigen::VectorXd::Constant(nu, 1.0), samples, seed, 0);
}

/// Records a non-ok result as a failure (and a missing message as another); returns r.ok().
bool ExpectOk(const ObserverResult& r, const std::string& call, CheckContext* ctx) {
  if (r.ok()) return true;
  ctx->Expect(!r.message.empty(), call + " returned " + ToString(r.status) + " without a message");
  ctx->Expect(false, call + " returned " + ToString(r.status) + ": " + r.message);
  return false;
}

/// One run against the model: the estimate before each update (rows) and its error ‖χ̂ − χ‖∞.
struct Track {
  Eigen::MatrixXd estimates;
  std::vector<double> errors;
  bool ok = true;
};

/// Feeds the initialised observer u(k) and the model's noise-free y(k) from the true state `chi_true`.
Track Follow(Observer& obs, Eigen::VectorXd chi_true, const Eigen::MatrixXd& u, const std::string& label,
             CheckContext* ctx) {
  const RecurrentModel& m = Model();
  Track t;
  t.estimates.resize(u.rows(), m.state_dim());
  Eigen::VectorXd y(m.ny());
  for (Eigen::Index k = 0; k < u.rows(); ++k) {
    t.estimates.row(k) = obs.state().transpose();
    t.errors.push_back((obs.state() - chi_true).lpNorm<Eigen::Infinity>());
    m.Output(chi_true, y);
    const Eigen::VectorXd uk = u.row(k).transpose();
    if (!ExpectOk(obs.Update(uk, y), label + ": Update at sample " + std::to_string(k), ctx)) {
      t.ok = false;
      return t;
    }
    m.Step(chi_true, uk, chi_true);
  }
  return t;
}

// ---- initializes_on_fixture -------------------------------------------------------------------------

void CheckInitialize(const CheckTarget& t, CheckContext* ctx) {
  const auto obs = t.Make<Observer>();
  const Eigen::VectorXd chi0 = EstimateStart();
  if (!ExpectOk(obs->Initialize(*Seam(t), chi0), "Initialize on the certified pH LSTM (n_x = 7)", ctx)) return;
  ctx->Expect(obs->initialized(), "Initialize returned ok, but initialized() is false");
  ctx->Expect(BitEqual(obs->state(), chi0), "after Initialize the estimate is not chi0");
  Eigen::VectorXd y(Model().ny());
  Model().Output(chi0, y);
  ctx->Expect(BitEqual(obs->output(), y), "after Initialize output() is not C xi0 + b_y");
  const ObserverDesign& d = obs->design();
  for (const auto& [name, value] : d.values) {
    ctx->Expect(!name.empty() && std::isfinite(value),
                "the design value '" + name + "' = " + Num(value) + " (a named, finite figure for summary.json)");
  }
  ctx->Expect(d.gain.size() == 0 || d.gain.allFinite(), "the design's gain is not finite");
  ctx->Note(d.description.empty() ? "no design description" : d.description);
}

// ---- tracks_noise_free_model ------------------------------------------------------------------------

void CheckTracking(const CheckTarget& t, CheckContext* ctx) {
  const auto obs = t.Make<Observer>();
  if (!ExpectOk(obs->Initialize(*Seam(t), EstimateStart()), "Initialize", ctx)) return;
  const Track track = Follow(*obs, TrueStart(), Inputs(kTrackSamples, 2), "tracking", ctx);
  if (!track.ok) return;
  const double e0 = track.errors.front(), e_end = track.errors.back();
  const double e_max = *std::max_element(track.errors.begin(), track.errors.end());
  ctx->Expect(e_end <= kConvergedFraction * e0,
              "the estimate does not converge to the model's state: the error ||chi_hat - chi||_inf went from " +
                  Num(e0, 3) + " to " + Num(e_end, 3) + " in " + std::to_string(kTrackSamples) +
                  " noise-free samples (at most " + Num(kConvergedFraction * e0, 3) + " expected; largest " +
                  Num(e_max, 3) + ")");
  ctx->Note("error " + Num(e0, 3) + " -> " + Num(e_end, 3) + " in " + std::to_string(kTrackSamples) +
            " samples (largest " + Num(e_max, 3) + ")");
}

// ---- invalid_input ----------------------------------------------------------------------------------

/// `call` must be refused with invalid_input and a message, leaving the estimate alone.
void ExpectRefused(const Observer& obs, const std::function<ObserverResult()>& call, const std::string& what,
                   CheckContext* ctx) {
  const Eigen::VectorXd before = obs.state();  // NOLINT(performance-unnecessary-copy-initialization): a snapshot
  ObserverResult r;
  if (!NoThrow(call, what, ctx, &r)) return;
  ctx->Expect(r.status == ObserverStatus::kInvalidInput,
              what + " returned " + ToString(r.status) + ", expected invalid_input");
  ctx->Expect(!r.message.empty(), what + " was refused without a message");
  ctx->Expect(BitEqual(obs.state(), before), what + " changed the estimate");
}

/// Before Initialize, and Initialize with what it must refuse (the observer stays uninitialised).
void ExpectRefusedSetup(const CheckTarget& t, Observer& obs, CheckContext* ctx) {
  const Eigen::VectorXd u = Eigen::VectorXd::Zero(Model().nu()), y = Eigen::VectorXd::Zero(Model().ny());
  const Eigen::VectorXd chi0 = EstimateStart();
  ExpectRefused(
      obs, [&] { return obs.Update(u, y); }, "Update before Initialize", ctx);
  ExpectRefused(
      obs, [&] { return obs.Reset(chi0); }, "Reset before Initialize", ctx);
  const auto empty =
      ModelRegistry(t.registry)
          .CreateWithDefaults<RecurrentModel>(FixtureModel().model_class);  // no shape yet: state_dim = 0
  ExpectRefused(
      obs, [&] { return obs.Initialize(*empty, chi0); }, "Initialize with an empty model", ctx);
  const auto model = Seam(t);
  Eigen::VectorXd nan_chi = chi0;
  nan_chi[1] = kNaN;
  ExpectRefused(
      obs, [&] { return obs.Initialize(*model, nan_chi); }, "Initialize with a NaN in chi0", ctx);
  ExpectRefused(
      obs, [&] { return obs.Initialize(*model, Eigen::VectorXd::Zero(chi0.size() + 1)); },
      "Initialize with chi0 of 2 n_x + 1 entries", ctx);
  ctx->Expect(!obs.initialized(), "a refused Initialize left the observer initialised");
}

/// After Initialize: non-finite and wrong-size u, y and χ̂₀.
void ExpectRefusedUpdates(Observer& obs, CheckContext* ctx) {
  const int nu = Model().nu(), ny = Model().ny();
  const Eigen::VectorXd u = Eigen::VectorXd::Zero(nu), y = Eigen::VectorXd::Zero(ny);
  const Eigen::VectorXd nan_u = Eigen::VectorXd::Constant(nu, kNaN), inf_y = Eigen::VectorXd::Constant(ny, kInf);
  const Eigen::VectorXd nan_y = Eigen::VectorXd::Constant(ny, kNaN);
  ExpectRefused(
      obs, [&] { return obs.Update(nan_u, y); }, "Update with u = NaN", ctx);
  ExpectRefused(
      obs, [&] { return obs.Update(u, nan_y); }, "Update with y = NaN", ctx);
  ExpectRefused(
      obs, [&] { return obs.Update(u, inf_y); }, "Update with y = +Inf", ctx);
  ExpectRefused(
      obs, [&] { return obs.Update(Eigen::VectorXd::Zero(nu + 1), y); }, "Update with n_u + 1 inputs", ctx);
  ExpectRefused(
      obs, [&] { return obs.Update(u, Eigen::VectorXd()); }, "Update with no measurement", ctx);
  Eigen::VectorXd nan_chi = obs.state();
  nan_chi[0] = kNaN;
  ExpectRefused(
      obs, [&] { return obs.Reset(nan_chi); }, "Reset to a NaN estimate", ctx);
  ExpectRefused(
      obs, [&] { return obs.Reset(Eigen::VectorXd::Zero(2)); }, "Reset to an estimate of 2 entries", ctx);
}

/// Finite values far outside the data (u beyond its bound 1, y far off the model's range): a status,
/// never an exception; on failure a message and the estimate kept.
void ExpectOutliersHandled(Observer& obs, CheckContext* ctx) {
  const int nu = Model().nu(), ny = Model().ny();
  const std::pair<double, double> outliers[] = {{3.0, 0.0}, {-3.0, 0.0}, {0.0, 10.0}, {0.0, -10.0}};
  for (const auto& [u_level, y_level] : outliers) {
    const Eigen::VectorXd u = Eigen::VectorXd::Constant(nu, u_level), y = Eigen::VectorXd::Constant(ny, y_level);
    const std::string what = "Update with u = " + Num(u_level) + ", y = " + Num(y_level);
    const Eigen::VectorXd before = obs.state();
    ObserverResult r;
    if (!NoThrow([&] { return obs.Update(u, y); }, what, ctx, &r) || r.ok()) continue;
    ctx->Expect(!r.message.empty(), what + " returned " + ToString(r.status) + " without a message");
    // observer.cpp turns an exception out of DoUpdate into this message: the plugin threw, although
    // outcomes are values, not exceptions (docs/writing-a-plugin.md, section 1).
    ctx->Expect(r.message.rfind("observer update threw", 0) != 0, what + ": " + r.message);
    ctx->Expect(BitEqual(obs.state(), before), what + " failed and changed the estimate");
  }
}

void CheckInvalidInput(const CheckTarget& t, CheckContext* ctx) {
  const auto obs = t.Make<Observer>();
  ExpectRefusedSetup(t, *obs, ctx);
  if (!ExpectOk(obs->Initialize(*Seam(t), EstimateStart()), "Initialize", ctx)) return;
  ExpectRefusedUpdates(*obs, ctx);
  ExpectOutliersHandled(*obs, ctx);
}

// ---- deterministic ----------------------------------------------------------------------------------

void CheckDeterministic(const CheckTarget& t, CheckContext* ctx) {
  const auto a = t.Make<Observer>();
  const auto b = t.Make<Observer>();
  const Eigen::MatrixXd u = Inputs(kReplaySamples, 3);
  const Eigen::VectorXd chi_hat0 = EstimateStart(), chi0 = TrueStart();
  if (!ExpectOk(a->Initialize(*Seam(t), chi_hat0), "Initialize", ctx)) return;
  const Track first = Follow(*a, chi0, u, "first run", ctx);
  if (!ExpectOk(b->Initialize(*Seam(t), chi_hat0), "Initialize of a second object", ctx)) return;
  const Track fresh = Follow(*b, chi0, u, "run on a second object", ctx);
  if (!ExpectOk(a->Initialize(*Seam(t), chi_hat0), "Initialize again", ctx)) return;
  const Track again = Follow(*a, chi0, u, "run after Initialize again", ctx);
  if (!ExpectOk(a->Reset(chi_hat0), "Reset", ctx)) return;
  const Track reset = Follow(*a, chi0, u, "run after Reset", ctx);
  if (!first.ok || !fresh.ok || !again.ok || !reset.ok) return;
  ctx->Expect(BitEqual(first.estimates, fresh.estimates),
              "two observer objects given the same model, chi0 and data gave different estimates");
  ctx->Expect(BitEqual(first.estimates, again.estimates),
              "the same object Initialized again gave other estimates than on its first run");
  ctx->Expect(BitEqual(first.estimates, reset.estimates),
              "after Reset(chi0) the estimates differ from those after Initialize(model, chi0) (does DoReset "
              "drop what the updates accumulated, e.g. an EKF's covariance?)");
  ctx->Note(std::to_string(kReplaySamples) + " estimates compared bit for bit, 4 runs");
}

}  // namespace

// ---- model_classes ----------------------------------------------------------------------------------

/// A δISS-certified random model of `model_class` (n_x = 4, or two layers of 4 for a class that
/// refuses one; n_u = n_y = 1): drawn, then θ shrunk by
/// 0.7 until its certificate holds (small weights contract), or null when that never happens.
std::unique_ptr<RecurrentModel> CertifiedRandom(const PluginRegistry& registry, const std::string& model_class) {
  auto m = registry.CreateWithDefaults<RecurrentModel>(model_class);
  if (!m->Has(ModelCapability::kCertificate)) return nullptr;  // no certificate to certify it by
  try {
    m->Initialize(ModelShape{1, 1, {4}}, 7);
  } catch (const InputError&) {
    m->Initialize(ModelShape{1, 1, {4, 4}}, 7);  // a class that refuses one layer: a stack of two
  }
  Eigen::VectorXd theta(m->num_params());
  for (int k = 0; k < 60; ++k) {
    if (m->Certify().delta_iss) return m;
    m->GetParams(theta);
    theta *= 0.7;
    m->SetParams(theta);
  }
  return nullptr;
}

/// Every other model class of the registry: the observer takes it (Initialize works and it tracks
/// the model's noise-free output) or refuses it by CheckModelClass, naming the class, and Initialize
/// then says not_applicable with that message.
void CheckModelClasses(const CheckTarget& t, CheckContext* ctx) {
  const PluginRegistry& registry = ModelRegistry(t.registry);
  std::string notes;
  for (const std::string& cls : registry.Names(PluginCategory::kModel)) {
    if (cls == FixtureModel().model_class) continue;  // the other checks
    const auto model = CertifiedRandom(registry, cls);
    if (model == nullptr) continue;  // no certificate, or random models never certify: nothing to run
    const auto obs = t.Make<Observer>();
    const std::string refusal = obs->CheckModelClass(cls);
    const Eigen::VectorXd chi_true = Eigen::VectorXd::Constant(model->state_dim(), 0.3);
    const Eigen::VectorXd chi_hat = Eigen::VectorXd::Zero(model->state_dim());
    const ObserverResult r = obs->Initialize(*model, chi_hat);
    if (!refusal.empty()) {
      ctx->Expect(refusal.find("'" + cls + "'") != std::string::npos,
                  "CheckModelClass(\"" + cls + "\") does not name the class in quotes: " + refusal);
      ctx->Expect(r.status == ObserverStatus::kNotApplicable && r.message == refusal,
                  "Initialize on a refused '" + cls + "' model returned " + ToString(r.status) + ": " + r.message);
      notes += cls + ": refused; ";
      continue;
    }
    if (!ExpectOk(r, "Initialize on a certified '" + cls + "' model", ctx)) continue;
    Eigen::VectorXd chi = chi_true, y(model->ny());
    const Eigen::MatrixXd u = Inputs(kTrackSamples, 3);
    const double e0 = (obs->state() - chi).lpNorm<Eigen::Infinity>();
    for (Eigen::Index k = 0; k < u.rows(); ++k) {
      model->Output(chi, y);
      const Eigen::VectorXd uk = u.row(k).transpose();
      if (!ExpectOk(obs->Update(uk, y), cls + ": Update at sample " + std::to_string(k), ctx)) return;
      model->Step(chi, uk, chi);
    }
    const double e_end = (obs->state() - chi).lpNorm<Eigen::Infinity>();
    ctx->Expect(e_end <= kConvergedFraction * e0, "on a certified '" + cls + "' model the error went from " +
                                                      Num(e0, 3) + " to " + Num(e_end, 3) + " in " +
                                                      std::to_string(kTrackSamples) + " samples");
    notes += cls + ": error " + Num(e0, 3) + " -> " + Num(e_end, 3) + "; ";
  }
  ctx->Note(notes.empty() ? "no other model class" : notes);
}

std::vector<ConformanceCheck> ObserverChecks() {
  return {
      {"initializes_on_fixture",
       "Initialize on the certified pH LSTM succeeds; the estimate is chi0 and the design's figures are finite",
       CheckInitialize},
      {"tracks_noise_free_model",
       "fed the model's own noise-free output, every Update succeeds and the error falls below a thousandth of its "
       "start within 300 samples",
       CheckTracking},
      {"invalid_input",
       "non-finite / wrong-size u, y, chi0 and calls before Initialize give invalid_input with a message and keep "
       "the estimate; outliers give a status, never an exception",
       CheckInvalidInput},
      {"deterministic",
       "the same model, chi0 and data give bit-identical estimates on a second object, after Initialize again and "
       "after Reset",
       CheckDeterministic},
      {"model_classes",
       "on a certified model of every other class it either tracks the noise-free output or refuses the class "
       "(CheckModelClass naming it; Initialize not_applicable)",
       CheckModelClasses},
  };
}

}  // namespace issmpc::conformance

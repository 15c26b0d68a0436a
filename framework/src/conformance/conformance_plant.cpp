// The plant conformance checks (docs/writing-a-plugin.md, "Conformance checks: plant, observer,
// trainer"): what the seam of issmpc/plant.h promises and a plant plugin must keep.
//
// The checks sample at Ts = 10 s, the default plant.sample_time_s (ClosedLoopSettings, the paper's),
// or at the plant's min_sample_time_s if that is longer: PlantInfo has no nominal sample time, and a
// discrete-time plant (plant lstm) accepts only multiples of its own. Inputs come from the plant's
// admissible range [input_min, input_max]; the nominal input is its midpoint.
#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <set>
#include <utility>
#include <string>

#include "check_util.h"
#include "checks.h"
#include "issmpc/closed_loop.h"
#include "issmpc/plant.h"
#include "issmpc/text.h"

namespace issmpc::conformance {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();
/// Samples the steady state is advanced over (100 s at Ts = 10 s: the pH reactor's level relaxes
/// with a time constant of about A1·h / q4 ≈ 90 s, so a state that is not a fixed point moves).
constexpr int kFixedPointSamples = 10;
/// Samples of the replays the determinism check compares.
constexpr int kReplaySamples = 30;

double SampleTimeS(const Plant& p) { return std::max(ClosedLoopSettings{}.sample_time_s, p.info().min_sample_time_s); }
Eigen::VectorXd MidInput(const Plant& p) { return 0.5 * (p.info().input_min + p.info().input_max); }

/// Records a non-ok result as a failure (and a missing message as another); returns r.ok().
bool ExpectOk(const PlantResult& r, const std::string& call, CheckContext* ctx) {
  if (r.ok()) return true;
  ctx->Expect(!r.message.empty(), call + " returned " + ToString(r.status) + " without a message");
  ctx->Expect(false, call + " returned " + ToString(r.status) + ": " + r.message);
  return false;
}

/// The info the checks need is usable: sizes match and the input range is finite and non-empty.
bool UsableInfo(const Plant& p, CheckContext* ctx) {
  const PlantInfo& i = p.info();
  const bool ok = p.num_inputs() >= 1 && p.num_states() >= 1 && p.num_outputs() >= 1 &&
                  i.input_min.size() == p.num_inputs() && i.input_max.size() == p.num_inputs() &&
                  i.input_min.allFinite() && i.input_max.allFinite() &&
                  (i.input_min.array() < i.input_max.array()).all();
  return ctx->Expect(ok, "the plant's info is not usable (see check info_consistent)");
}

// ---- info_consistent ------------------------------------------------------------------------------

void ExpectNames(const std::vector<std::string>& names, const std::vector<std::string>* units, const char* what,
                 CheckContext* ctx) {
  std::set<std::string> seen;
  for (const std::string& n : names) {
    ctx->Expect(!n.empty(), std::string("an empty ") + what + " name");
    ctx->Expect(n.empty() || seen.insert(n).second, std::string("the ") + what + " name '" + n + "' appears twice");
  }
  if (units) {
    ctx->Expect(units->size() == names.size(), std::string(what) + "_units has " + std::to_string(units->size()) +
                                                   " entries, " + what + "_names " + std::to_string(names.size()));
  }
}

void CheckInfo(const CheckTarget& t, CheckContext* ctx) {
  const auto plant = t.Make<Plant>();
  const PlantInfo& i = plant->info();
  const int nu = plant->num_inputs(), ny = plant->num_outputs(), nx = plant->num_states();
  ctx->Expect(nu >= 1 && ny >= 1 && nx >= 1, "a plant has at least one input, output and state; the info names " +
                                                 std::to_string(nu) + ", " + std::to_string(ny) + ", " +
                                                 std::to_string(nx));
  ExpectNames(i.input_names, &i.input_units, "input", ctx);
  ExpectNames(i.output_names, &i.output_units, "output", ctx);
  ExpectNames(i.state_names, nullptr, "state", ctx);
  if (ctx->Expect(i.input_min.size() == nu && i.input_max.size() == nu,
                  "input_min / input_max have " + std::to_string(i.input_min.size()) + " / " +
                      std::to_string(i.input_max.size()) + " entries for " + std::to_string(nu) + " inputs")) {
    for (int k = 0; k < nu; ++k) {
      ctx->Expect(std::isfinite(i.input_min[k]) && std::isfinite(i.input_max[k]) && i.input_min[k] < i.input_max[k],
                  "the admissible range of input " + std::to_string(k) + " is [" + Num(i.input_min[k]) + ", " +
                      Num(i.input_max[k]) + "]: it must be finite and non-empty");
    }
  }
  ctx->Expect(std::isfinite(i.min_sample_time_s) && i.min_sample_time_s >= 0,
              "min_sample_time_s = " + Num(i.min_sample_time_s) + " must be finite and >= 0");
  ctx->Expect(!(i.min_sample_time_s > 0) || !i.min_sample_time_reason.empty(),
              "min_sample_time_s = " + Num(i.min_sample_time_s) + " s without min_sample_time_reason");
  ctx->Note("n_u = " + std::to_string(nu) + ", n_y = " + std::to_string(ny) + ", n_x = " + std::to_string(nx));
}

// ---- steady_state_is_fixed_point ------------------------------------------------------------------

/// Per state entry, the scale its drift is judged against: the largest |x̄_i| over the steady states
/// at input_min, the midpoint and input_max (those that exist).
Eigen::VectorXd StateScale(const Plant& p, const Eigen::VectorXd& x_mid) {
  Eigen::VectorXd scale = x_mid.cwiseAbs();
  for (const Eigen::VectorXd& u : {p.info().input_min, p.info().input_max}) {
    Eigen::VectorXd x;
    if (p.SteadyState(u, &x).ok()) scale = scale.cwiseMax(x.cwiseAbs());
  }
  return scale;
}

void CheckFixedPoint(const CheckTarget& t, CheckContext* ctx) {
  const auto plant = t.Make<Plant>();
  if (!UsableInfo(*plant, ctx)) return;
  const Eigen::VectorXd u = MidInput(*plant);
  const double ts = SampleTimeS(*plant);
  Eigen::VectorXd xs;
  if (!ExpectOk(plant->SteadyState(u, &xs), "SteadyState(" + plant->DescribeInput(u) + ")", ctx)) return;
  const Eigen::VectorXd ys = plant->OutputAt(xs);
  ctx->Expect(ys.size() == plant->num_outputs() && ys.allFinite(),
              "the output at the steady state is " + VectorText(ys));
  // Tolerance: 1e-6 of each entry's own size (plus 1e-10 of the largest entry's, for entries that are
  // 0 at every input). An ODE solver at relative tolerance <= 1e-6 (ph_reactor: 1e-8), or a fixed-point
  // iteration settled to 1e-12 (lstm), holds a true fixed point far closer over 10 samples; a steady
  // state that is off by 0.01 % relaxes by more within the plant's time constants.
  const Eigen::VectorXd scale = StateScale(*plant, xs);
  const Eigen::VectorXd tol = 1e-6 * scale.array() + 1e-10 * scale.maxCoeff();
  if (!ExpectOk(plant->Reset(xs, 0.0), "Reset(steady state)", ctx)) return;
  double worst = 0;  // largest drift in units of its tolerance
  for (int k = 1; k <= kFixedPointSamples; ++k) {
    const std::string call = "Advance over sample " + std::to_string(k) + " from the steady state";
    if (!ExpectOk(plant->Advance(u, ts), call, ctx)) return;
    const Eigen::VectorXd drift = (plant->state() - xs).cwiseAbs();
    for (Eigen::Index i = 0; i < drift.size(); ++i) worst = std::max(worst, tol[i] > 0 ? drift[i] / tol[i] : drift[i]);
    if (!ctx->Expect((drift.array() <= tol.array()).all(),
                     "not a fixed point: after " + Num(k * ts) + " s under " + plant->DescribeInput(u) +
                         " the state moved from " + plant->DescribeState(xs) + " to " +
                         plant->DescribeState(plant->state()) + " (tolerance per entry " + VectorText(tol) + ")")) {
      return;
    }
  }
  ctx->Note("steady state " + plant->DescribeState(xs) + "; largest drift over " + Num(kFixedPointSamples * ts) +
            " s = " + Num(worst, 2) + " x its tolerance");
}

// ---- deterministic ----------------------------------------------------------------------------------

struct Replay {
  Eigen::MatrixXd y, x;  // row k: output before / state after the input of row k
  bool ok = true;
};

Replay RunReplay(Plant& p, const Eigen::VectorXd& x0, const Eigen::MatrixXd& u, double ts, const std::string& label,
                 CheckContext* ctx) {
  Replay r;
  r.y.resize(u.rows(), p.num_outputs());
  r.x.resize(u.rows(), p.num_states());
  r.ok = ExpectOk(p.Reset(x0, 0.0), label + ": Reset", ctx);
  for (Eigen::Index k = 0; r.ok && k < u.rows(); ++k) {
    r.y.row(k) = p.Output().transpose();
    r.ok = ExpectOk(p.Advance(u.row(k).transpose(), ts), label + ": Advance at sample " + std::to_string(k), ctx);
    r.x.row(k) = p.state().transpose();
  }
  return r;
}

void CheckDeterministic(const CheckTarget& t, CheckContext* ctx) {
  const auto a = t.Make<Plant>();
  const auto b = t.Make<Plant>();
  if (!UsableInfo(*a, ctx)) return;
  Eigen::VectorXd x0, x0_again;
  const Eigen::VectorXd u_mid = MidInput(*a);
  if (!ExpectOk(a->SteadyState(u_mid, &x0), "SteadyState", ctx)) return;
  if (ExpectOk(a->SteadyState(u_mid, &x0_again), "SteadyState (again)", ctx)) {
    ctx->Expect(BitEqual(x0, x0_again), "SteadyState twice for the same input gave different states");
  }
  const Eigen::MatrixXd u = StepSequence(a->info().input_min, a->info().input_max, kReplaySamples, 1, 0);
  const double ts = SampleTimeS(*a);
  const Replay first = RunReplay(*a, x0, u, ts, "first replay", ctx);
  const Replay fresh = RunReplay(*b, x0, u, ts, "replay on a second plant object", ctx);
  const Replay reused = RunReplay(*a, x0, u, ts, "replay on the first object after Reset", ctx);
  if (!first.ok || !fresh.ok || !reused.ok) return;
  ctx->Expect(BitEqual(first.y, fresh.y) && BitEqual(first.x, fresh.x),
              "two plant objects given the same Reset and inputs gave different outputs or states");
  ctx->Expect(BitEqual(first.y, reused.y) && BitEqual(first.x, reused.x),
              "the same object after Reset gave other outputs or states than on its first run (does DoReset drop "
              "the integrator's history?)");
  ctx->Note(std::to_string(kReplaySamples) + " samples of Ts = " + Num(ts) + " s compared bit for bit");
}

// ---- invalid_input ------------------------------------------------------------------------------

/// `call` must be refused with invalid_input and a message, leaving the state and the clock alone.
void ExpectRefused(const Plant& p, const std::function<PlantResult()>& call, const std::string& what,
                   CheckContext* ctx) {
  const Eigen::VectorXd before = p.state();  // NOLINT(performance-unnecessary-copy-initialization): a snapshot
  const double t0 = p.time_s();
  PlantResult r;
  if (!NoThrow(call, what, ctx, &r)) return;
  ctx->Expect(r.status == PlantStatus::kInvalidInput,
              what + " returned " + ToString(r.status) + ", expected invalid_input");
  ctx->Expect(!r.message.empty(), what + " was refused without a message");
  ctx->Expect(BitEqual(p.state(), before) && p.time_s() == t0, what + " changed the plant's state or clock");
}

void ExpectRefusedInputs(Plant& p, const Eigen::VectorXd& u, double ts, const Eigen::VectorXd& xs, CheckContext* ctx) {
  const Eigen::Index nu = u.size();
  Eigen::VectorXd nan_u = u, inf_u = u, longer = Eigen::VectorXd::Zero(nu + 1);
  nan_u[0] = kNaN;
  inf_u[nu - 1] = kInf;
  longer.head(nu) = u;
  const std::pair<const char*, Eigen::VectorXd> inputs[] = {
      {"NaN", nan_u}, {"+Inf", inf_u}, {"n_u + 1 entries", longer}, {"no entries", Eigen::VectorXd()}};
  for (const auto& input : inputs) {
    const Eigen::VectorXd& bad = input.second;
    const std::string what = input.first;
    ExpectRefused(
        p, [&] { return p.Advance(bad, ts); }, "Advance with an input of " + what, ctx);
    Eigen::VectorXd x;
    ExpectRefused(
        p, [&] { return p.SteadyState(bad, &x); }, "SteadyState of an input of " + what, ctx);
  }
  for (const double d : {0.0, -ts, kNaN, kInf}) {
    ExpectRefused(
        p, [&] { return p.Advance(u, d); }, "Advance over " + Num(d) + " s", ctx);
  }
  Eigen::VectorXd nan_x = xs;
  nan_x[0] = kNaN;
  ExpectRefused(
      p, [&] { return p.Reset(nan_x, 0.0); }, "Reset to a state with NaN", ctx);
  ExpectRefused(
      p, [&] { return p.Reset(Eigen::VectorXd::Zero(xs.size() + 1), 0.0); }, "Reset to a state of n_x + 1 entries",
      ctx);
  ExpectRefused(
      p, [&] { return p.Reset(xs, kNaN); }, "Reset to the time NaN", ctx);
}

/// A non-ok outcome has a message and is the plugin's own status, not an exception the seam caught.
void ExpectOutcome(const PlantResult& r, const std::string& what, CheckContext* ctx) {
  if (r.ok()) return;
  ctx->Expect(!r.message.empty(), what + " returned " + ToString(r.status) + " without a message");
  // plant.cpp turns an exception out of DoSteadyState / DoAdvance into a status with this message:
  // the plugin threw, although outcomes are values, not exceptions (docs/writing-a-plugin.md, section 1).
  ctx->Expect(r.message.rfind("the plant threw", 0) != 0, what + ": " + r.message);
}

/// A finite input outside the admissible range, from the steady state `xs`: SteadyState and three
/// samples of Advance return a status (ok with a finite state, or a failure with a message and a
/// finite state at a time inside the sample), never an exception.
void ExpectHandled(Plant& p, const Eigen::VectorXd& xs, const Eigen::VectorXd& u, double ts, CheckContext* ctx) {
  const std::string in = p.DescribeInput(u);
  Eigen::VectorXd x;
  PlantResult r;
  if (NoThrow([&] { return p.SteadyState(u, &x); }, "SteadyState(" + in + ")", ctx, &r)) {
    ExpectOutcome(r, "SteadyState(" + in + ")", ctx);
  }
  if (!ExpectOk(p.Reset(xs, 0.0), "Reset(steady state)", ctx)) return;
  for (int k = 0; k < 3; ++k) {
    const double t0 = p.time_s();
    const std::string what = "Advance under " + in + " (sample " + std::to_string(k) + ")";
    if (!NoThrow([&] { return p.Advance(u, ts); }, what, ctx, &r)) return;
    ExpectOutcome(r, what, ctx);
    ctx->Expect(p.state().allFinite(), what + " left a non-finite state " + VectorText(p.state()));
    ctx->Expect(r.time_s >= t0 && r.time_s <= t0 + ts, what + " reported the time " + Num(r.time_s) +
                                                           " s, outside the sample [" + Num(t0) + ", " + Num(t0 + ts) +
                                                           "] s");
    if (!r.ok()) return;
  }
}

void CheckPlantInvalidInput(const CheckTarget& t, CheckContext* ctx) {
  const auto plant = t.Make<Plant>();
  if (!UsableInfo(*plant, ctx)) return;
  const Eigen::VectorXd u = MidInput(*plant);
  const double ts = SampleTimeS(*plant);
  ExpectRefused(
      *plant, [&] { return plant->Advance(u, ts); }, "Advance before Reset", ctx);
  Eigen::VectorXd xs;
  if (!ExpectOk(plant->SteadyState(u, &xs), "SteadyState(" + plant->DescribeInput(u) + ")", ctx) ||
      !ExpectOk(plant->Reset(xs, 0.0), "Reset(steady state)", ctx) ||
      !ExpectOk(plant->Advance(u, ts), "Advance from the steady state", ctx)) {
    return;
  }
  ExpectRefusedInputs(*plant, u, ts, xs, ctx);
  // Outside the range by its own width on either side, and negative (a flow below 0: physically
  // impossible for many plants, which then answer invalid_input).
  const Eigen::VectorXd lo = plant->info().input_min, hi = plant->info().input_max, span = hi - lo;
  const double below_zero = -(lo.cwiseAbs().cwiseMax(hi.cwiseAbs()).maxCoeff() + span.maxCoeff());
  for (const Eigen::VectorXd& out : {Eigen::VectorXd(lo - span), Eigen::VectorXd(hi + span),
                                     Eigen::VectorXd(Eigen::VectorXd::Constant(lo.size(), below_zero))}) {
    ExpectHandled(*plant, xs, out, ts, ctx);
  }
}

}  // namespace

std::vector<ConformanceCheck> PlantChecks() {
  return {
      {"info_consistent",
       "PlantInfo: as many units as names, unique non-empty names, a finite non-empty input range, "
       "min_sample_time_s finite and >= 0 (with a reason when > 0)",
       CheckInfo},
      {"steady_state_is_fixed_point",
       "the steady state of the midpoint input is finite and Advance from it stays put for 10 samples (to 1e-6 of "
       "each state's size)",
       CheckFixedPoint},
      {"deterministic",
       "the same Reset and inputs give bit-identical outputs and states, on a second object and on the same "
       "object after Reset",
       CheckDeterministic},
      {"invalid_input",
       "non-finite / wrong-size inputs, non-positive durations and bad states give invalid_input with a message "
       "and change nothing; inputs outside the admissible range give a status, never an exception",
       CheckPlantInvalidInput},
  };
}

}  // namespace issmpc::conformance

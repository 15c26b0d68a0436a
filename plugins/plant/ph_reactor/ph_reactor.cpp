// plant/ph_reactor: the Hall–Seborg pH neutralisation reactor of the paper's Section "Illustrative
// example" (eq. processEq1, table "Nominal operating conditions"), with docs/paper-notes.md#ph-wa3-sign to
// docs/paper-notes.md#ph-input-range. The physics is in ph_model.h; this file adds the options, the steady state with
// its messages and the CVODE integration (BDF, dense direct solver, analytic Jacobian, root function on the level).
// CVODE headers stay in this file (docs/architecture.md: third-party headers only inside the plugin that wraps them).
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include "issmpc/error.h"
#include "issmpc/options.h"
#include "issmpc/plant.h"
#include "issmpc/plugin.h"
#include "issmpc/text.h"
#include "ph_model.h"

namespace {

using issmpc::Num;
using issmpc::OptionSpec;
using issmpc::PlantResult;
using issmpc::PlantStatus;

/// The level at which the tank counts as empty, cm. The root function fires at h = kEmptyLevelCm
/// rather than at h = 0 exactly: the invariants' equations carry 1/h, so just above 0 they become
/// arbitrarily stiff and just below 0 they are meaningless; 10 µm is far below any level the
/// plant holds (h ≈ 14 cm nominal) and keeps CVODE's root search on well-defined ground.
constexpr double kEmptyLevelCm = 1e-3;

/// The shortest sample time, s: CVODE's initial step and error test use h², which leaves the normal
/// doubles below h ≈ √DBL_MIN ≈ 1.5e-154 s; measured, 1e-155 s still integrates and 1e-156 s fails
/// (CV_ILL_INPUT, "tout too far back"). 1e-150 s keeps a margin of 10^4 over that edge.
constexpr double kMinSampleTimeS = 1e-150;

std::string StateText(const double* x) {
  return "W_a4 = " + Num(x[0]) + " M, W_b4 = " + Num(x[1]) + " M, h = " + Num(x[2]) + " cm";
}

/// The parameters that may change while the plant runs (Plant::SetParameter): the disturbance flows,
/// the streams' reaction invariants and the pK values, each with the range its option allows.
struct ChangeableParameter {
  const char* name;
  double issmpc::ph::PhParameters::*field;
  double min, max;
};
const ChangeableParameter kParameters[] = {
    {"q1_mL_s", &issmpc::ph::PhParameters::q1_mL_s, 0.0, 1e4},
    {"q2_mL_s", &issmpc::ph::PhParameters::q2_mL_s, 0.0, 1e4},
    {"wa1_M", &issmpc::ph::PhParameters::wa1_M, -1.0, 1.0},
    {"wb1_M", &issmpc::ph::PhParameters::wb1_M, 0.0, 1.0},
    {"wa2_M", &issmpc::ph::PhParameters::wa2_M, -1.0, 1.0},
    {"wb2_M", &issmpc::ph::PhParameters::wb2_M, 0.0, 1.0},
    {"wa3_M", &issmpc::ph::PhParameters::wa3_M, -1.0, 1.0},
    {"wb3_M", &issmpc::ph::PhParameters::wb3_M, 0.0, 1.0},
    {"pk1", &issmpc::ph::PhParameters::pk1, 0.0, 14.0},
    {"pk2", &issmpc::ph::PhParameters::pk2, 0.0, 14.0},
};

std::vector<OptionSpec> Schema() {
  const char* kTable = "paper, table 'Nominal operating conditions' (Hall & Seborg 1989)";
  auto doc = [&](const std::string& what) { return what + "; " + kTable + "."; };
  return {
      OptionSpec::Double("z_cm", 11.5,
                         doc("z: vertical distance from the bottom of tank 1 down to the effluent outlet "
                             "q4 = C_v4·(h + z)^n, cm"),
                         0.0, 1e3, true),
      OptionSpec::Double("cv4", 4.59, doc("C_v4: outlet valve coefficient in q4 = C_v4·(h + z)^n, mL/s per cm^n"), 0.0,
                         1e3, true),
      OptionSpec::Double("n", 0.607, doc("n: outlet exponent in q4 = C_v4·(h + z)^n, dimensionless, in (0, 2]"), 0.0,
                         2.0, true),
      OptionSpec::Double("pk1", 6.35, doc("pK1: first dissociation constant of H2CO3 (must be < pk2)"), 0.0, 14.0),
      OptionSpec::Double("pk2", 10.25, doc("pK2: second dissociation constant of H2CO3 (HCO3-)"), 0.0, 14.0),
      OptionSpec::Double("wa1_M", 3.0e-3, doc("W_a1: reaction invariant W_a of the acid stream q1 (HNO3), M"), -1.0,
                         1.0),
      OptionSpec::Double("wb1_M", 0.0, doc("W_b1: reaction invariant W_b of the acid stream q1, M"), 0.0, 1.0),
      OptionSpec::Double("wa2_M", -0.03, doc("W_a2: reaction invariant W_a of the buffer stream q2 (NaHCO3), M"), -1.0,
                         1.0),
      OptionSpec::Double("wb2_M", 0.03, doc("W_b2: reaction invariant W_b of the buffer stream q2, M"), 0.0, 1.0),
      OptionSpec::Double("wa3_M", -3.05e-3,
                         "W_a3: reaction invariant W_a of the alkaline stream q3 (NaOH + NaHCO3), M; negative: "
                         "docs/paper-notes.md#ph-wa3-sign (the paper's table drops the minus sign).",
                         -1.0, 1.0),
      OptionSpec::Double("wb3_M", 5.0e-5, doc("W_b3: reaction invariant W_b of the alkaline stream q3, M"), 0.0, 1.0),
      OptionSpec::Double("q1_mL_s", 16.6, doc("q1: acid stream flow (constant disturbance), mL/s"), 0.0, 1e4),
      OptionSpec::Double("q2_mL_s", 0.55,
                         doc("q2: buffer stream flow, the disturbance d of eq. (processEq1), held constant, mL/s"), 0.0,
                         1e4),
      OptionSpec::Double("a1_cm2", 207.0, doc("A1: cross-section of tank 1, cm^2"), 0.0, 1e6, true),
      OptionSpec::Double("q3_min_mL_s", 12.5,
                         "Lower end of the admissible alkaline flow q3 (excitation, normalisation to u = -1, MPC "
                         "bound), mL/s; docs/paper-notes.md#ph-input-range (range of the authors' Dataset_6000.mat).",
                         0.0, 1e4),
      OptionSpec::Double("q3_max_mL_s", 17.0,
                         "Upper end of the admissible alkaline flow q3 (normalisation to u = +1, MPC bound), mL/s; "
                         "must exceed q3_min_mL_s; docs/paper-notes.md#ph-input-range.",
                         0.0, 1e4, true),
      OptionSpec::Double(
          "rtol", 1e-8,
          "CVODE relative tolerance (dimensionless); at 1e-8 the pH stays within 1e-5 of a converged reference "
          "(tests/plant_ph_reactor_test.cpp).",
          1e-14, 1e-2),
      OptionSpec::Double("atol_w_M", 1e-12,
                         "CVODE absolute tolerance on W_a4 and W_b4, M (the invariants are about 1e-4 M at the "
                         "nominal point, so 1e-12 M is rtol 1e-8 relative to them).",
                         0.0, 1e-3, true),
      OptionSpec::Double("atol_h_cm", 1e-8,
                         "CVODE absolute tolerance on the level h, cm (h is about 14 cm at the nominal point).", 0.0,
                         1.0, true),
      OptionSpec::Bool("reinit_every_sample", false,
                       "Restart CVODE (CVodeReInit) at every Advance() call. When false (default) CVODE is restarted "
                       "only where the zero-order-hold input changes (or after Reset()/a failure) and otherwise "
                       "continues its BDF history across the sample boundary, where the right-hand side is smooth: "
                       "the same ODE to the same tolerances, about 2-3x faster for inputs held over many samples."),
      OptionSpec::Int("max_steps_per_sample", 20000,
                      "CVODE's step limit (mxstep) for one Advance() call, i.e. one sample of a sampled simulation; "
                      "a call that needs more fails with CV_TOO_MUCH_WORK.",
                      1, 1e9),
  };
}

issmpc::PlantInfo MakeInfo(const issmpc::Options& o) {
  const double lo = o.GetDouble("q3_min_mL_s");
  const double hi = o.GetDouble("q3_max_mL_s");
  if (!(hi > lo)) {
    throw issmpc::InputError("plant ph_reactor: q3_max_mL_s (" + Num(hi) + " mL/s) must be greater than q3_min_mL_s (" +
                             Num(lo) + " mL/s)");
  }
  if (!(o.GetDouble("pk1") < o.GetDouble("pk2"))) {
    throw issmpc::InputError("plant ph_reactor: pk1 (" + Num(o.GetDouble("pk1")) + ") must be smaller than pk2 (" +
                             Num(o.GetDouble("pk2")) + "): the first dissociation of H2CO3 is the stronger one");
  }
  // The admissible range is the excitation range, the normalisation (u = -1 at q3_min) and the MPC's
  // bound, so every q3 in it must have a steady state: the level of eq. (processEq1),
  // dh/dt = (q1 + q2 + q3 - C_v4 (h + z)^n) / A1, has one with h > 0 only if q1 + q2 + q3 > C_v4 z^n.
  const double q12 = o.GetDouble("q1_mL_s") + o.GetDouble("q2_mL_s");
  const double empty_outflow = o.GetDouble("cv4") * std::pow(o.GetDouble("z_cm"), o.GetDouble("n"));
  if (!(q12 + lo > empty_outflow)) {
    throw issmpc::InputError(
        "plant ph_reactor: q3_min_mL_s = " + Num(lo) +
        " mL/s empties the tank: the total inflow q1 + q2 + q3 must exceed C_v4·z^n = " + Num(empty_outflow) +
        " mL/s, i.e. q3_min_mL_s > " + Num(empty_outflow - q12) + " mL/s (q1 = " + Num(o.GetDouble("q1_mL_s")) +
        " mL/s, q2 = " + Num(o.GetDouble("q2_mL_s")) + " mL/s)");
  }
  issmpc::PlantInfo info;
  info.input_names = {"q3"};
  info.input_units = {"mL/s"};
  info.output_names = {"pH"};
  info.output_units = {"pH"};
  info.state_names = {"W_a4", "W_b4", "h"};
  info.input_min = Eigen::VectorXd::Constant(1, lo);
  info.input_max = Eigen::VectorXd::Constant(1, hi);
  for (const auto& c : kParameters) info.parameter_names.emplace_back(c.name);
  info.min_sample_time_s = kMinSampleTimeS;
  info.min_sample_time_reason =
      "CVODE squares its step size, which underflows double precision below about 1e-154 s; a sample of "
      "1e-156 s fails with CV_ILL_INPUT";
  return info;
}

issmpc::ph::PhParameters MakeParameters(const issmpc::Options& o) {
  issmpc::ph::PhParameters p;
  p.z_cm = o.GetDouble("z_cm");
  p.cv4 = o.GetDouble("cv4");
  p.n = o.GetDouble("n");
  p.pk1 = o.GetDouble("pk1");
  p.pk2 = o.GetDouble("pk2");
  p.wa1_M = o.GetDouble("wa1_M");
  p.wb1_M = o.GetDouble("wb1_M");
  p.wa2_M = o.GetDouble("wa2_M");
  p.wb2_M = o.GetDouble("wb2_M");
  p.wa3_M = o.GetDouble("wa3_M");
  p.wb3_M = o.GetDouble("wb3_M");
  p.q1_mL_s = o.GetDouble("q1_mL_s");
  p.q2_mL_s = o.GetDouble("q2_mL_s");
  p.a1_cm2 = o.GetDouble("a1_cm2");
  return p;
}

class PhReactor final : public issmpc::Plant {
 public:
  explicit PhReactor(const issmpc::Options& options)
      : Plant(MakeInfo(options)),
        p_(MakeParameters(options)),
        rtol_(options.GetDouble("rtol")),
        atol_w_(options.GetDouble("atol_w_M")),
        atol_h_(options.GetDouble("atol_h_cm")),
        max_steps_(options.GetInt("max_steps_per_sample")),
        reinit_every_sample_(options.GetBool("reinit_every_sample")) {
    InitCvode();
  }
  ~PhReactor() override { FreeCvode(); }
  PhReactor(const PhReactor&) = delete;
  PhReactor& operator=(const PhReactor&) = delete;

 private:
  // ---- input checks and messages -----------------------------------------------------------------
  /// Checks q3 itself (finite, >= 0); size is checked by the caller.
  static bool CheckQ3(double q3, PlantResult* r) {
    if (!std::isfinite(q3)) {
      r->status = PlantStatus::kInvalidInput;
      r->message = "q3 = " + Num(q3) + " mL/s is not a finite number";
      return false;
    }
    if (q3 < 0.0) {
      r->status = PlantStatus::kInvalidInput;
      r->message = "q3 = " + Num(q3) + " mL/s is negative: a flow must be >= 0 mL/s";
      return false;
    }
    return true;
  }
  static bool CheckSize(const Eigen::VectorXd& u, PlantResult* r) {
    if (u.size() != 1) {
      r->status = PlantStatus::kInvalidInput;
      r->message = "ph_reactor takes 1 input (q3, mL/s), got " + std::to_string(u.size());
      return false;
    }
    return true;
  }
  /// "the total inflow must exceed C_v4·z^n = 20.2 mL/s, i.e. q3 > 3.05 mL/s".
  std::string EmptyLimitText() const {
    const double limit = issmpc::ph::EmptyTankOutflow(p_);
    return "the total inflow q1 + q2 + q3 must exceed C_v4·z^n = " + Num(limit) + " mL/s, i.e. q3 > " +
           Num(limit - p_.q1_mL_s - p_.q2_mL_s) + " mL/s (q1 = " + Num(p_.q1_mL_s) + " mL/s, q2 = " + Num(p_.q2_mL_s) +
           " mL/s)";
  }

  // ---- Plant ------------------------------------------------------------------------------------
  PlantResult DoSteadyState(const Eigen::VectorXd& u, Eigen::VectorXd* state) const override {
    PlantResult r;
    if (!CheckSize(u, &r) || !CheckQ3(u[0], &r)) return r;
    double x[3];
    if (!issmpc::ph::SteadyState(p_, u[0], x)) {
      r.status = PlantStatus::kNoSteadyState;
      r.message = "q3 = " + Num(u[0]) + " mL/s empties the tank: " + EmptyLimitText();
      return r;
    }
    state->resize(3);
    (*state) << x[0], x[1], x[2];
    return r;
  }

  PlantResult DoAdvance(const Eigen::VectorXd& u, double t0_s, double t1_s, Eigen::VectorXd* state) override {
    PlantResult r;
    r.time_s = t0_s;
    if (!CheckSize(u, &r) || !CheckQ3(u[0], &r)) return r;
    if (state->size() != 3 || !state->allFinite()) {
      r.status = PlantStatus::kInvalidInput;
      r.message = "ph_reactor needs a finite state (W_a4, W_b4, h) of size 3";
      return r;
    }
    if (!((*state)[2] > kEmptyLevelCm)) {
      r.status = PlantStatus::kLeftDomain;
      r.message = "at t = " + Num(t0_s) + " s the tank is empty (h <= " + Num(kEmptyLevelCm) +
                  " cm): " + StateText(state->data());
      return r;
    }
    if (!(t1_s > t0_s)) {
      r.time_s = t1_s;
      return r;
    }
    double* y = N_VGetArrayPointer(y_);
    // The zero-order-hold input may jump at t0: then BDF restarts at order 1 from the sample's state
    // instead of carrying a history built on the previous input. When the input is the same as in the
    // previous call and this call starts exactly where that one ended (same time, same state, no
    // Reset() in between), the right-hand side is smooth across t0 and CVODE simply continues.
    const bool continues = !reinit_every_sample_ && history_valid_ && u[0] == q3_ && t0_s == last_t1_s_ &&
                           (*state)[0] == y[0] && (*state)[1] == y[1] && (*state)[2] == y[2];
    history_valid_ = false;
    q3_ = u[0];
    y[0] = (*state)[0];
    y[1] = (*state)[1];
    y[2] = (*state)[2];
    cvode_message_.clear();
    int flag = continues ? CV_SUCCESS : CVodeReInit(cvode_, t0_s, y_);
    if (flag == CV_SUCCESS) flag = CVodeSetStopTime(cvode_, t1_s);
    double t_reached = t0_s;
    if (flag == CV_SUCCESS) flag = CVode(cvode_, t1_s, y_, &t_reached, CV_NORMAL);

    if (flag == CV_ROOT_RETURN) {
      (*state) << y[0], y[1], y[2];
      r.time_s = t_reached;
      r.status = PlantStatus::kLeftDomain;
      r.message = "the tank ran empty (h fell to " + Num(kEmptyLevelCm) + " cm) at t = " + Num(t_reached) +
                  " s with q3 = " + Num(q3_) + " mL/s; state " + StateText(y) + "; " + EmptyLimitText();
      return r;
    }
    if (flag < 0) {
      double t_fail = t_reached;
      CVodeGetCurrentTime(cvode_, &t_fail);
      const bool usable = std::isfinite(y[0]) && std::isfinite(y[1]) && std::isfinite(y[2]);
      if (usable) (*state) << y[0], y[1], y[2];
      char* name = CVodeGetReturnFlagName(flag);
      r.status = PlantStatus::kIntegratorFailure;
      r.time_s = usable ? t_reached : t0_s;
      r.message = std::string("CVODE failed with ") + (name ? name : "an unknown flag") + " (" + std::to_string(flag) +
                  ") at t = " + Num(t_fail) + " s with q3 = " + Num(q3_) + " mL/s; state " +
                  StateText(usable ? y : state->data()) +
                  (cvode_message_.empty() ? std::string() : "; CVODE: " + cvode_message_);
      std::free(name);
      return r;
    }
    // Never a silent NaN: the state must be finite and inside the domain, and its pH computable.
    const issmpc::ph::PhRoot root = issmpc::ph::SolvePh(y[0], y[1], p_.pk1, p_.pk2);
    if (!(std::isfinite(y[0]) && std::isfinite(y[1]) && y[2] > 0.0) || !root.bracketed) {
      r.status = PlantStatus::kIntegratorFailure;
      r.time_s = t_reached;
      r.message = "CVODE returned a state outside the physical domain at t = " + Num(t_reached) +
                  " s with q3 = " + Num(q3_) + " mL/s: " + StateText(y);
      return r;
    }
    (*state) << y[0], y[1], y[2];
    r.time_s = t1_s;
    history_valid_ = (t_reached == t1_s);
    last_t1_s_ = t1_s;
    return r;
  }

  void DoReset() override { history_valid_ = false; }

  double DoParameter(int index) const override { return p_.*kParameters[index].field; }

  /// A changed parameter, checked as the options are: its range, pK1 < pK2, and a total inflow that
  /// keeps the tank from emptying at the lowest admissible q3. CVODE restarts at the change.
  PlantResult DoSetParameter(int index, double value) override {
    const ChangeableParameter& c = kParameters[index];
    PlantResult r;
    r.status = PlantStatus::kInvalidInput;
    if (value < c.min || value > c.max) {
      r.message =
          std::string(c.name) + " = " + Num(value) + " is outside its range [" + Num(c.min) + ", " + Num(c.max) + "]";
      return r;
    }
    issmpc::ph::PhParameters next = p_;
    next.*c.field = value;
    if (!(next.pk1 < next.pk2)) {
      r.message = std::string(c.name) + " = " + Num(value) + " leaves pk1 (" + Num(next.pk1) + ") not below pk2 (" +
                  Num(next.pk2) + ")";
      return r;
    }
    const double q3_min = info().input_min[0], empty = issmpc::ph::EmptyTankOutflow(next);
    if (!(next.q1_mL_s + next.q2_mL_s + q3_min > empty)) {
      r.message = std::string(c.name) + " = " + Num(value) +
                  " empties the tank: q1 + q2 + q3_min = " + Num(next.q1_mL_s + next.q2_mL_s + q3_min) +
                  " mL/s must exceed C_v4·z^n = " + Num(empty) + " mL/s";
      return r;
    }
    p_ = next;
    history_valid_ = false;  // the right-hand side changed: no BDF history across it
    r.status = PlantStatus::kOk;
    return r;
  }

  void DoOutput(const Eigen::VectorXd& state, Eigen::VectorXd* y) const override {
    if (state.size() != 3) {
      throw std::invalid_argument("ph_reactor: the output needs a state (W_a4, W_b4, h) of size 3, got size " +
                                  std::to_string(state.size()));
    }
    // A non-finite state has no pH: SolvePh returns NaN for it (Advance never produces one).
    y->resize(1);
    (*y)[0] = issmpc::ph::SolvePh(state[0], state[1], p_.pk1, p_.pk2).ph;
  }

  // ---- CVODE ------------------------------------------------------------------------------------
  static int Rhs(sunrealtype /*t*/, N_Vector y, N_Vector ydot, void* user_data) {
    const auto* self = static_cast<const PhReactor*>(user_data);
    const double* x = N_VGetArrayPointer(y);
    // Below the empty level the model does not apply: ask CVODE for a smaller step (recoverable);
    // the root function stops the integration at kEmptyLevelCm before this matters.
    if (!(x[2] > 0.0)) return 1;
    issmpc::ph::Derivatives(self->p_, self->q3_, x, N_VGetArrayPointer(ydot));
    return 0;
  }

  static int Jac(sunrealtype /*t*/, N_Vector y, N_Vector /*fy*/, SUNMatrix jac, void* user_data, N_Vector, N_Vector,
                 N_Vector) {
    const auto* self = static_cast<const PhReactor*>(user_data);
    const double* x = N_VGetArrayPointer(y);
    if (!(x[2] > 0.0)) return 1;
    double j[9];
    issmpc::ph::Jacobian(self->p_, self->q3_, x, j);
    for (int row = 0; row < 3; ++row)
      for (int col = 0; col < 3; ++col) SM_ELEMENT_D(jac, row, col) = j[3 * row + col];
    return 0;
  }

  static int Root(sunrealtype /*t*/, N_Vector y, sunrealtype* g, void* /*user_data*/) {
    g[0] = N_VGetArrayPointer(y)[2] - kEmptyLevelCm;
    return 0;
  }

  /// Keeps CVODE quiet on stderr: its message goes into the PlantResult instead.
  static void ErrorHandler(int error_code, const char* module, const char* function, char* msg, void* data) {
    auto* self = static_cast<PhReactor*>(data);
    if (error_code == CV_WARNING) return;  // e.g. "t + h = t": harmless, and not an outcome
    self->cvode_message_ = std::string(function ? function : module ? module : "CVODE") + ": " + (msg ? msg : "");
  }

  void InitCvode() {
    auto fail = [this](const char* what) {
      FreeCvode();
      throw std::runtime_error(std::string("plant ph_reactor: could not set up CVODE (") + what + ")");
    };
    if (SUNContext_Create(nullptr, &sunctx_) != 0) fail("SUNContext_Create");
    y_ = N_VNew_Serial(3, sunctx_);
    abstol_ = N_VNew_Serial(3, sunctx_);
    if (!y_ || !abstol_) fail("N_VNew_Serial");
    double* y = N_VGetArrayPointer(y_);
    double x[3] = {0.0, 0.0, 1.0};
    issmpc::ph::SteadyState(p_, 0.5 * (info().input_min[0] + info().input_max[0]), x);
    y[0] = x[0];
    y[1] = x[1];
    y[2] = x[2];
    double* a = N_VGetArrayPointer(abstol_);
    a[0] = atol_w_;
    a[1] = atol_w_;
    a[2] = atol_h_;
    cvode_ = CVodeCreate(CV_BDF, sunctx_);
    if (!cvode_) fail("CVodeCreate");
    if (CVodeSetErrHandlerFn(cvode_, &PhReactor::ErrorHandler, this) != CV_SUCCESS) fail("CVodeSetErrHandlerFn");
    if (CVodeInit(cvode_, &PhReactor::Rhs, 0.0, y_) != CV_SUCCESS) fail("CVodeInit");
    if (CVodeSetUserData(cvode_, this) != CV_SUCCESS) fail("CVodeSetUserData");
    if (CVodeSVtolerances(cvode_, rtol_, abstol_) != CV_SUCCESS) fail("CVodeSVtolerances");
    if (CVodeSetMaxNumSteps(cvode_, static_cast<long>(max_steps_)) != CV_SUCCESS) fail("CVodeSetMaxNumSteps");
    matrix_ = SUNDenseMatrix(3, 3, sunctx_);
    if (!matrix_) fail("SUNDenseMatrix");
    solver_ = SUNLinSol_Dense(y_, matrix_, sunctx_);
    if (!solver_) fail("SUNLinSol_Dense");
    if (CVodeSetLinearSolver(cvode_, solver_, matrix_) != CV_SUCCESS) fail("CVodeSetLinearSolver");
    if (CVodeSetJacFn(cvode_, &PhReactor::Jac) != CV_SUCCESS) fail("CVodeSetJacFn");
    if (CVodeRootInit(cvode_, 1, &PhReactor::Root) != CV_SUCCESS) fail("CVodeRootInit");
    int direction = -1;  // only a falling level empties the tank
    if (CVodeSetRootDirection(cvode_, &direction) != CV_SUCCESS) fail("CVodeSetRootDirection");
    CVodeSetNoInactiveRootWarn(cvode_);
  }

  void FreeCvode() {
    if (cvode_) CVodeFree(&cvode_);
    if (solver_) SUNLinSolFree(solver_);
    if (matrix_) SUNMatDestroy(matrix_);
    if (abstol_) N_VDestroy(abstol_);
    if (y_) N_VDestroy(y_);
    if (sunctx_) SUNContext_Free(&sunctx_);
    cvode_ = nullptr;
    solver_ = nullptr;
    matrix_ = nullptr;
    abstol_ = nullptr;
    y_ = nullptr;
    sunctx_ = nullptr;
  }

  issmpc::ph::PhParameters p_;
  double rtol_, atol_w_, atol_h_;
  std::int64_t max_steps_;
  bool reinit_every_sample_;
  double q3_ = 0.0;  ///< the input held during the current Advance (read by the callbacks)
  /// CVODE's history ends at (last_t1_s_, y_) under q3_ and may be continued (see DoAdvance).
  bool history_valid_ = false;
  double last_t1_s_ = 0.0;

  SUNContext sunctx_ = nullptr;
  N_Vector y_ = nullptr;
  N_Vector abstol_ = nullptr;
  SUNMatrix matrix_ = nullptr;
  SUNLinearSolver solver_ = nullptr;
  void* cvode_ = nullptr;
  std::string cvode_message_;
};

}  // namespace

ISSMPC_PLUGIN_ENTRY(registrar) {
  issmpc::PluginDescriptor descriptor;
  descriptor.category = issmpc::PluginCategory::kPlant;
  descriptor.name = "ph_reactor";
  descriptor.description = "Hall-Seborg pH neutralisation reactor (3 states, q3 [mL/s] -> pH), SUNDIALS CVODE BDF";
  descriptor.options = Schema();
  registrar.Add<issmpc::Plant, PhReactor>(std::move(descriptor));
}

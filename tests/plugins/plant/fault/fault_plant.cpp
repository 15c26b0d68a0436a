// Test-only plant "fault" (injected faults): the Hall–Seborg pH reactor of the paper's
// eq. (processEq1) at its nominal operating conditions (docs/paper-notes.md#ph-wa3-sign to docs/paper-notes.md#ph-odes; reimplemented compactly
// here, plugins never include each other), integrated with SUNDIALS CVODE, whose right-hand side
// fails on purpose once the integration passes fail_time_s, so that the real CVODE failure path
// (CVode returning a negative flag mid-sample) reaches the closed loop. Built into <build>/test-plugins only.
//
// fail_mode "unrecoverable": the RHS returns −1 → CV_RHSFUNC_FAIL.
//           "recoverable":   the RHS returns +1 every time → CVODE retries with smaller steps and gives
//                            up (CV_TOO_MUCH_WORK, CV_REPTD_RHSFUNC_ERR or CV_CONV_FAILURE).
//           "throw":         DoAdvance throws std::runtime_error (a plugin bug): the Plant seam must
//                            turn it into a failure status.
// Before fail_time_s the plant is the pH reactor (same parameters and tolerances as plant ph_reactor;
// CVODE's own difference-quotient Jacobian, acceptable in a test plugin).
#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>

#include "issmpc/options.h"
#include "issmpc/plant.h"
#include "issmpc/plugin.h"

namespace {

using issmpc::PlantResult;
using issmpc::PlantStatus;

// Paper, table "Nominal operating conditions", W_a3 < 0 (docs/paper-notes.md#ph-wa3-sign); flows mL/s, W in M, cm.
constexpr double kZ = 11.5, kCv4 = 4.59, kN = 0.607, kPk1 = 6.35, kPk2 = 10.25, kA1 = 207.0;
constexpr double kQ1 = 16.6, kWa1 = 3.0e-3, kWb1 = 0.0, kQ2 = 0.55, kWa2 = -0.03, kWb2 = 0.03;
constexpr double kWa3 = -3.05e-3, kWb3 = 5.0e-5;

/// pH: the root of the charge balance of docs/paper-notes.md#ph-charge-balance on [−1, 15] (strictly increasing), by bisection.
double Ph(double wa, double wb) {
  if (!std::isfinite(wa) || !std::isfinite(wb)) return std::nan("");
  auto c = [&](double y) {
    const double a = std::pow(10.0, kPk1 - y), b = std::pow(10.0, y - kPk2);
    return wa + std::pow(10.0, y - 14.0) - std::pow(10.0, -y) + wb * (1.0 + 2.0 * b) / (1.0 + a + b);
  };
  double lo = -1.0, hi = 15.0;
  for (int i = 0; i < 60; ++i) {
    const double mid = 0.5 * (lo + hi);
    (c(mid) < 0 ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

/// docs/paper-notes.md#ph-odes: dW_a4/dt, dW_b4/dt = Σ q_i (W_i − W_4)/(A1 h); dh/dt = (Σ q_i − C_v4 (h + z)^n)/A1.
void Derivatives(double q3, const double* x, double* dx) {
  const double q = kQ1 + kQ2 + q3, v = kA1 * x[2];
  dx[0] = (kQ1 * kWa1 + kQ2 * kWa2 + q3 * kWa3 - q * x[0]) / v;
  dx[1] = (kQ1 * kWb1 + kQ2 * kWb2 + q3 * kWb3 - q * x[1]) / v;
  dx[2] = (q - kCv4 * std::pow(x[2] + kZ, kN)) / kA1;
}

issmpc::PlantInfo Info() {
  issmpc::PlantInfo info;
  info.input_names = {"q3"};
  info.input_units = {"mL/s"};
  info.output_names = {"pH"};
  info.output_units = {"pH"};
  info.state_names = {"W_a4", "W_b4", "h"};
  info.input_min = Eigen::VectorXd::Constant(1, 12.5);  // docs/paper-notes.md#ph-input-range, as plant ph_reactor
  info.input_max = Eigen::VectorXd::Constant(1, 17.0);
  return info;
}

std::string Num(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

class FaultPlant final : public issmpc::Plant {
 public:
  explicit FaultPlant(const issmpc::Options& o)
      : Plant(Info()),
        fail_time_s_(o.GetDouble("fail_time_s")),
        unrecoverable_(o.GetString("fail_mode") == "unrecoverable"),
        throws_(o.GetString("fail_mode") == "throw") {
    if (SUNContext_Create(nullptr, &ctx_) != 0) throw std::runtime_error("plant fault: SUNContext_Create failed");
    y_ = N_VNew_Serial(3, ctx_);
    double* y = N_VGetArrayPointer(y_);
    y[0] = y[1] = 0.0;
    y[2] = 1.0;
    cvode_ = CVodeCreate(CV_BDF, ctx_);
    A_ = SUNDenseMatrix(3, 3, ctx_);
    ls_ = SUNLinSol_Dense(y_, A_, ctx_);
    if (!cvode_ || !A_ || !ls_ || CVodeInit(cvode_, &FaultPlant::Rhs, 0.0, y_) != CV_SUCCESS ||
        CVodeSetUserData(cvode_, this) != CV_SUCCESS || CVodeSStolerances(cvode_, 1e-8, 1e-12) != CV_SUCCESS ||
        CVodeSetLinearSolver(cvode_, ls_, A_) != CV_SUCCESS ||
        CVodeSetErrHandlerFn(cvode_, &FaultPlant::Quiet, nullptr) != CV_SUCCESS) {
      Free();
      throw std::runtime_error("plant fault: could not set up CVODE");
    }
  }
  ~FaultPlant() override { Free(); }
  FaultPlant(const FaultPlant&) = delete;
  FaultPlant& operator=(const FaultPlant&) = delete;

 private:
  PlantResult DoSteadyState(const Eigen::VectorXd& u, Eigen::VectorXd* state) const override {
    PlantResult r;
    const double q = kQ1 + kQ2 + u[0];
    if (!(u[0] >= 0) || !(q > kCv4 * std::pow(kZ, kN))) {
      r.status = PlantStatus::kNoSteadyState;
      r.message = "q3 = " + Num(u[0]) + " mL/s has no steady state with a filled tank";
      return r;
    }
    state->resize(3);
    (*state) << (kQ1 * kWa1 + kQ2 * kWa2 + u[0] * kWa3) / q, (kQ1 * kWb1 + kQ2 * kWb2 + u[0] * kWb3) / q,
        std::pow(q / kCv4, 1.0 / kN) - kZ;
    return r;
  }

  PlantResult DoAdvance(const Eigen::VectorXd& u, double t0_s, double t1_s, Eigen::VectorXd* state) override {
    PlantResult r;
    if (throws_ && t1_s > fail_time_s_) {
      throw std::runtime_error("injected fault: the plant throws for the sample ending at " + Num(t1_s) + " s");
    }
    q3_ = u[0];
    double* y = N_VGetArrayPointer(y_);
    for (int i = 0; i < 3; ++i) y[i] = (*state)[i];
    double t = t0_s;
    int flag = CVodeReInit(cvode_, t0_s, y_);
    if (flag == CV_SUCCESS) flag = CVodeSetStopTime(cvode_, t1_s);
    if (flag == CV_SUCCESS) flag = CVode(cvode_, t1_s, y_, &t, CV_NORMAL);
    if (flag < 0) {
      char* name = CVodeGetReturnFlagName(flag);
      r.status = PlantStatus::kIntegratorFailure;
      r.time_s = t;
      r.message = std::string("CVODE failed with ") + (name ? name : "?") + " (" + std::to_string(flag) +
                  ") at t = " + Num(t) + " s (injected: the right-hand side fails from t = " + Num(fail_time_s_) +
                  " s on)";
      std::free(name);
      if (std::isfinite(y[0]) && std::isfinite(y[1]) && std::isfinite(y[2])) (*state) << y[0], y[1], y[2];
      return r;
    }
    (*state) << y[0], y[1], y[2];
    r.time_s = t1_s;
    return r;
  }

  void DoOutput(const Eigen::VectorXd& state, Eigen::VectorXd* y) const override {
    y->resize(1);
    (*y)[0] = Ph(state[0], state[1]);
  }

  static int Rhs(sunrealtype t, N_Vector y, N_Vector ydot, void* data) {
    const auto* self = static_cast<const FaultPlant*>(data);
    if (t > self->fail_time_s_) return self->unrecoverable_ ? -1 : 1;  // the injected fault
    const double* x = N_VGetArrayPointer(y);
    if (!(x[2] > 0.0)) return 1;
    Derivatives(self->q3_, x, N_VGetArrayPointer(ydot));
    return 0;
  }
  static void Quiet(int, const char*, const char*, char*, void*) {}  // the PlantResult carries the message

  void Free() {
    if (cvode_) CVodeFree(&cvode_);
    if (ls_) SUNLinSolFree(ls_);
    if (A_) SUNMatDestroy(A_);
    if (y_) N_VDestroy(y_);
    if (ctx_) SUNContext_Free(&ctx_);
    cvode_ = nullptr;
    ls_ = nullptr;
    A_ = nullptr;
    y_ = nullptr;
    ctx_ = nullptr;
  }

  double fail_time_s_;
  bool unrecoverable_, throws_;
  double q3_ = 0.0;
  SUNContext ctx_ = nullptr;
  N_Vector y_ = nullptr;
  SUNMatrix A_ = nullptr;
  SUNLinearSolver ls_ = nullptr;
  void* cvode_ = nullptr;
};

}  // namespace

ISSMPC_PLUGIN_ENTRY(registrar) {
  issmpc::PluginDescriptor descriptor;
  descriptor.name = "fault";
  descriptor.description =
      "TEST ONLY: pH reactor (q3 [mL/s] -> pH, CVODE) whose right-hand side fails after fail_time_s (robustness tests)";
  descriptor.options = {
      issmpc::OptionSpec::Double("fail_time_s", 1e300,
                                 "From this plant time on the right-hand side fails, s "
                                 "(default: never).",
                                 0.0),
      issmpc::OptionSpec::String("fail_mode", "unrecoverable",
                                 "How the plant fails: 'unrecoverable' (the "
                                 "right-hand side returns -1: CV_RHSFUNC_FAIL), 'recoverable' (returns +1 until CVODE "
                                 "gives up) or 'throw' (Advance throws for a sample that ends after fail_time_s).",
                                 {"unrecoverable", "recoverable", "throw"}),
  };
  registrar.Add<issmpc::Plant, FaultPlant>(std::move(descriptor));
}

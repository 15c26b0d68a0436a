// Test-only plant "fault" (injected faults): the Hall–Seborg pH reactor of the paper's
// eq. (processEq1) at its nominal operating conditions (the physics of plant ph_reactor, its
// header-only ph_model.h), integrated with SUNDIALS CVODE, whose right-hand side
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
#include <memory>
#include <stdexcept>
#include <string>
#include <type_traits>

#include "issmpc/options.h"
#include "issmpc/plant.h"
#include "issmpc/plugin.h"
#include "issmpc/text.h"
#include "ph_model.h"

namespace {

using issmpc::Num;
using issmpc::PlantResult;
using issmpc::PlantStatus;

// The reactor at the paper's nominal operating conditions: the pure physics of plant ph_reactor
// (plugins/plant/ph_reactor/ph_model.h, header-only, on this plugin's include path).
const issmpc::ph::PhParameters kReactor{};

// Plant ph_reactor's description at its default options.
issmpc::PlantInfo Info() {
  issmpc::PlantInfo info;
  info.input_names = {"q3"}, info.input_units = {"mL/s"};
  info.output_names = {"pH"}, info.output_units = {"pH"};
  info.state_names = {"W_a4", "W_b4", "h"};
  info.input_min = Eigen::VectorXd::Constant(1, 12.5);  // docs/paper-notes.md#ph-input-range, as plant ph_reactor
  info.input_max = Eigen::VectorXd::Constant(1, 17.0);
  return info;
}

// Frees each CVODE object with its own function: the members that own them free themselves, also
// when the constructor throws half-way.
struct CvodeFree {
  void operator()(SUNContext c) const { SUNContext_Free(&c); }
  void operator()(N_Vector v) const { N_VDestroy(v); }
  void operator()(SUNMatrix m) const { SUNMatDestroy(m); }
  void operator()(SUNLinearSolver s) const { SUNLinSolFree(s); }
  void operator()(void* mem) const { CVodeFree(&mem); }
};
template <class Handle>
using Owned = std::unique_ptr<std::remove_pointer_t<Handle>, CvodeFree>;

class FaultPlant final : public issmpc::Plant {
 public:
  explicit FaultPlant(const issmpc::Options& o)
      : Plant(Info()),
        fail_time_s_(o.GetDouble("fail_time_s")),
        unrecoverable_(o.GetString("fail_mode") == "unrecoverable"),
        throws_(o.GetString("fail_mode") == "throw") {
    SUNContext ctx = nullptr;
    if (SUNContext_Create(nullptr, &ctx) != 0) throw std::runtime_error("plant fault: SUNContext_Create failed");
    ctx_.reset(ctx);
    y_.reset(N_VNew_Serial(3, ctx));
    double* y = N_VGetArrayPointer(y_.get());
    y[0] = y[1] = 0.0;
    y[2] = 1.0;
    cvode_.reset(CVodeCreate(CV_BDF, ctx));
    A_.reset(SUNDenseMatrix(3, 3, ctx));
    ls_.reset(SUNLinSol_Dense(y_.get(), A_.get(), ctx));
    void* mem = cvode_.get();
    if (!mem || !A_ || !ls_ || CVodeInit(mem, &FaultPlant::Rhs, 0.0, y_.get()) != CV_SUCCESS ||
        CVodeSetUserData(mem, this) != CV_SUCCESS || CVodeSStolerances(mem, 1e-8, 1e-12) != CV_SUCCESS ||
        CVodeSetLinearSolver(mem, ls_.get(), A_.get()) != CV_SUCCESS ||
        CVodeSetErrHandlerFn(mem, &FaultPlant::Quiet, nullptr) != CV_SUCCESS) {
      throw std::runtime_error("plant fault: could not set up CVODE");
    }
  }
  FaultPlant(const FaultPlant&) = delete;
  FaultPlant& operator=(const FaultPlant&) = delete;

 private:
  PlantResult DoSteadyState(const Eigen::VectorXd& u, Eigen::VectorXd* state) const override {
    PlantResult r;
    double x[3];
    if (!(u[0] >= 0) || !issmpc::ph::SteadyState(kReactor, u[0], x)) {
      r.status = PlantStatus::kNoSteadyState;
      r.message = "q3 = " + Num(u[0]) + " mL/s has no steady state with a filled tank";
      return r;
    }
    *state = Eigen::Map<const Eigen::Vector3d>(x);
    return r;
  }

  PlantResult DoAdvance(const Eigen::VectorXd& u, double t0_s, double t1_s, Eigen::VectorXd* state) override {
    PlantResult r;
    if (throws_ && t1_s > fail_time_s_) {
      throw std::runtime_error("injected fault: the plant throws for the sample ending at " + Num(t1_s) + " s");
    }
    q3_ = u[0];
    double* y = N_VGetArrayPointer(y_.get());
    for (int i = 0; i < 3; ++i) y[i] = (*state)[i];
    double t = t0_s;
    int flag = CVodeReInit(cvode_.get(), t0_s, y_.get());
    if (flag == CV_SUCCESS) flag = CVodeSetStopTime(cvode_.get(), t1_s);
    if (flag == CV_SUCCESS) flag = CVode(cvode_.get(), t1_s, y_.get(), &t, CV_NORMAL);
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
    (*y)[0] = issmpc::ph::SolvePh(state[0], state[1], kReactor.pk1, kReactor.pk2).ph;
  }

  static int Rhs(sunrealtype t, N_Vector y, N_Vector ydot, void* data) {
    const auto* self = static_cast<const FaultPlant*>(data);
    if (t > self->fail_time_s_) return self->unrecoverable_ ? -1 : 1;  // the injected fault
    const double* x = N_VGetArrayPointer(y);
    if (!(x[2] > 0.0)) return 1;
    issmpc::ph::Derivatives(kReactor, self->q3_, x, N_VGetArrayPointer(ydot));
    return 0;
  }
  static void Quiet(int, const char*, const char*, char*, void*) {}  // the PlantResult carries the message

  double fail_time_s_;
  bool unrecoverable_, throws_;
  double q3_ = 0.0;
  // Destroyed in reverse order: the integrator first, the context last.
  Owned<SUNContext> ctx_;
  Owned<N_Vector> y_;
  Owned<SUNMatrix> A_;
  Owned<SUNLinearSolver> ls_;
  Owned<void*> cvode_;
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

// The observer seam (observer.h): validation, timing and the finite-estimate guarantee shared by
// every observer plugin; the plugins implement only DoInitialize / DoReset / DoUpdate.
#include "issmpc/observer.h"

#include <chrono>
#include <cmath>
#include <exception>
#include <stdexcept>
#include <string>

#include "issmpc/error.h"

namespace issmpc {
namespace {

ObserverResult Fail(ObserverStatus status, std::string message) {
  ObserverResult r;
  r.status = status;
  r.message = std::move(message);
  return r;
}

/// "" when the model has n_u, n_y, state_dim ≥ 1 and finite weights; else what is wrong.
std::string CheckModel(const RecurrentModel& m) {
  const int d = m.state_dim(), nu = m.nu(), ny = m.ny();
  if (d < 1) return "the model is empty (n_x = 0, state_dim = 0): an observer needs a loaded or trained model";
  if (nu < 1 || ny < 1) {
    return "the model has state_dim = " + std::to_string(d) + ", n_u = " + std::to_string(nu) +
           ", n_y = " + std::to_string(ny) + "; an observer needs each >= 1 (an empty model?)";
  }
  if (!m.AllFinite()) return "the model has a non-finite (NaN or Inf) weight";
  return "";
}

}  // namespace

const char* ToString(ObserverStatus status) {
  switch (status) {
    case ObserverStatus::kOk:
      return "ok";
    case ObserverStatus::kInvalidInput:
      return "invalid_input";
    case ObserverStatus::kNotApplicable:
      return "not_applicable";
    case ObserverStatus::kDesignFailed:
      return "design_failed";
    case ObserverStatus::kNumericalFailure:
      return "numerical_failure";
  }
  return "?";
}

struct Observer::Impl {
  std::unique_ptr<RecurrentModel> model;
  ObserverDesign design;
  Eigen::VectorXd chi, chi_work, y_hat;  // sized in Initialize(): Update() does not allocate
  bool initialized = false;
  bool disturbance = false;          // EnableOutputDisturbance succeeded
  Eigen::VectorXd zero_disturbance;  // output_disturbance() of an observer without one
  /// ŷ = g(χ̂) of the current estimate.
  void RefreshOutput() { model->Output(chi, y_hat); }
};

Observer::Observer() : impl_(std::make_unique<Impl>()) {}
Observer::~Observer() = default;

bool Observer::initialized() const { return impl_->initialized; }
const Eigen::VectorXd& Observer::state() const { return impl_->chi; }
const Eigen::VectorXd& Observer::output() const { return impl_->y_hat; }
const RecurrentModel& Observer::model() const {
  if (!impl_->model) throw std::logic_error("Observer::model(): no model before Initialize()");
  return *impl_->model;
}

std::string ExpandDiagonalOption(const std::string& observer, const std::string& key, const std::vector<double>& values,
                                 int size, const std::string& what, Eigen::VectorXd* diagonal) {
  if (values.size() != 1 && values.size() != static_cast<std::size_t>(size)) {
    return observer + ": option " + key + " has " + std::to_string(values.size()) + " values; give 1 (the same for " +
           what + ") or " + std::to_string(size) + " (one per " + what + ")";
  }
  diagonal->resize(size);
  for (int i = 0; i < size; ++i) (*diagonal)[i] = values.size() == 1 ? values[0] : values[static_cast<std::size_t>(i)];
  return "";
}

ObserverResult Observer::DoEnableOutputDisturbance() {
  return Fail(ObserverStatus::kNotApplicable, "observer: no output-disturbance model of its own");
}

ObserverResult Observer::EnableOutputDisturbance() {
  if (!impl_->initialized) {
    return Fail(ObserverStatus::kInvalidInput, "observer: EnableOutputDisturbance() before Initialize()");
  }
  ObserverResult r;
  try {
    r = DoEnableOutputDisturbance();
  } catch (const std::exception& e) {
    r = Fail(ObserverStatus::kDesignFailed, std::string("observer: EnableOutputDisturbance threw: ") + e.what());
  }
  const Eigen::VectorXd* d = DoOutputDisturbance();
  if (r.ok() && (d == nullptr || d->size() != impl_->model->ny() || !d->allFinite())) {
    r = Fail(ObserverStatus::kDesignFailed,
             "observer: the plugin enabled its disturbance model but offers no finite d̂ of n_y entries");
  }
  impl_->disturbance = r.ok();
  return r;
}

bool Observer::estimates_output_disturbance() const { return impl_->disturbance; }

const Eigen::VectorXd& Observer::output_disturbance() const {
  return impl_->disturbance ? *DoOutputDisturbance() : impl_->zero_disturbance;
}

std::string Observer::CheckModelClass(const std::string& model_class) const { return DoCheckModelClass(model_class); }
const ObserverDesign& Observer::design() const { return impl_->design; }

ObserverResult Observer::Initialize(const RecurrentModel& model, const Eigen::VectorXd& chi0) {
  impl_->initialized = false;
  const std::string bad = CheckModel(model);
  if (!bad.empty()) return Fail(ObserverStatus::kInvalidInput, "observer: " + bad);
  const std::string refused = CheckModelClass(model.class_name());
  if (!refused.empty()) return Fail(ObserverStatus::kNotApplicable, refused);
  if (chi0.size() != model.state_dim()) {
    return Fail(ObserverStatus::kInvalidInput, "observer: the initial estimate chi0 has " +
                                                   std::to_string(chi0.size()) + " entries, the model's state has " +
                                                   std::to_string(model.state_dim()) + " (" +
                                                   model.Description().state + ")");
  }
  if (!chi0.allFinite())
    return Fail(ObserverStatus::kInvalidInput, "observer: the initial estimate chi0 is not finite");

  // The model is stored before the design so that DoUpdate can rely on model() (stable storage).
  impl_->model = model.Clone();
  ObserverDesign design;
  ObserverResult r;
  const auto start = std::chrono::steady_clock::now();
  try {
    r = DoInitialize(*impl_->model, &design);
  } catch (const InputError& e) {
    r = Fail(ObserverStatus::kInvalidInput, e.what());
  } catch (const std::exception& e) {
    r = Fail(ObserverStatus::kDesignFailed, std::string("observer design threw: ") + e.what());
  }
  if (!r.ok()) return r;
  design.values.emplace_back("design_time_s",
                             std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  impl_->design = std::move(design);
  // Preallocate everything Update() touches.
  impl_->chi = chi0;
  impl_->chi_work = chi0;
  impl_->y_hat.resize(impl_->model->ny());
  impl_->zero_disturbance = Eigen::VectorXd::Zero(impl_->model->ny());
  impl_->disturbance = false;
  impl_->RefreshOutput();
  DoReset(impl_->chi);
  impl_->initialized = true;
  return r;
}

ObserverResult Observer::Reset(const Eigen::VectorXd& chi0) {
  if (!impl_->initialized) return Fail(ObserverStatus::kInvalidInput, "observer: Reset() before Initialize()");
  if (chi0.size() != impl_->model->state_dim() || !chi0.allFinite()) {
    return Fail(ObserverStatus::kInvalidInput, "observer: Reset() needs a finite estimate of " +
                                                   std::to_string(impl_->model->state_dim()) +
                                                   " entries (state_dim), got " + std::to_string(chi0.size()) +
                                                   (chi0.allFinite() ? " entries" : " entries with NaN/Inf"));
  }
  impl_->chi = chi0;
  impl_->RefreshOutput();
  DoReset(impl_->chi);
  return ObserverResult{};
}

ObserverResult Observer::Update(const Eigen::VectorXd& u, const Eigen::VectorXd& y_measured) {
  // Only the failure paths build strings; the success path does not allocate.
  if (!impl_->initialized) {
    return Fail(ObserverStatus::kInvalidInput, "observer: Update() before Initialize(): call Initialize(model, chi0)");
  }
  if (u.size() != impl_->model->nu()) {
    return Fail(ObserverStatus::kInvalidInput,
                "observer: the input u has " + std::to_string(u.size()) +
                    " entries, the model takes n_u = " + std::to_string(impl_->model->nu()));
  }
  if (y_measured.size() != impl_->model->ny()) {
    return Fail(ObserverStatus::kInvalidInput,
                "observer: the measurement y has " + std::to_string(y_measured.size()) +
                    " entries, the model has n_y = " + std::to_string(impl_->model->ny()));
  }
  if (!u.allFinite()) return Fail(ObserverStatus::kInvalidInput, "observer: the input u is not finite (NaN or Inf)");
  if (!y_measured.allFinite()) {
    return Fail(ObserverStatus::kInvalidInput, "observer: the measurement y is not finite (NaN or Inf)");
  }
  impl_->chi_work = impl_->chi;  // same size: a copy, no allocation
  ObserverResult r;
  try {
    r = DoUpdate(u, y_measured, impl_->y_hat, &impl_->chi_work);
  } catch (const std::exception& e) {
    r = Fail(ObserverStatus::kNumericalFailure, std::string("observer update threw: ") + e.what());
  }
  if (!r.ok()) return r;
  if (impl_->chi_work.size() != impl_->chi.size() || !impl_->chi_work.allFinite()) {
    return Fail(ObserverStatus::kNumericalFailure,
                "observer: the updated estimate is not finite; the previous estimate is kept");
  }
  if (impl_->disturbance && !DoOutputDisturbance()->allFinite()) {
    return Fail(ObserverStatus::kNumericalFailure, "observer: the disturbance estimate is not finite");
  }
  impl_->chi.swap(impl_->chi_work);  // swaps the buffers, no allocation
  impl_->RefreshOutput();
  return r;
}

}  // namespace issmpc

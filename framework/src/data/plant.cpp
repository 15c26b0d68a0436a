#include "issmpc/plant.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>
#include <sstream>
#include <stdexcept>

#include "issmpc/error.h"
#include "issmpc/text.h"

namespace issmpc {

const char* ToString(PlantStatus status) {
  switch (status) {
    case PlantStatus::kOk:
      return "ok";
    case PlantStatus::kInvalidInput:
      return "invalid_input";
    case PlantStatus::kNoSteadyState:
      return "no_steady_state";
    case PlantStatus::kLeftDomain:
      return "left_domain";
    case PlantStatus::kIntegratorFailure:
      return "integrator_failure";
  }
  return "?";
}

struct Plant::Impl {
  PlantInfo info;
  Eigen::VectorXd state;
  Eigen::VectorXd scratch;  // work copy of the state for Advance(), sized in Reset(): no per-call allocation
  double time_s = 0.0;
};

Plant::Plant(PlantInfo info) : impl_(std::make_unique<Impl>()) { impl_->info = std::move(info); }
Plant::~Plant() = default;

const PlantInfo& Plant::info() const { return impl_->info; }
const Eigen::VectorXd& Plant::state() const { return impl_->state; }
double Plant::time_s() const { return impl_->time_s; }

namespace {
std::string Describe(const std::vector<std::string>& names, const std::vector<std::string>& units,
                     const Eigen::VectorXd& v) {
  std::ostringstream ss;
  ss.precision(6);
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    if (i) ss << ", ";
    ss << (static_cast<std::size_t>(i) < names.size() ? names[i] : "v" + std::to_string(i)) << " = " << v[i];
    if (static_cast<std::size_t>(i) < units.size() && !units[i].empty()) ss << " " << units[i];
  }
  return ss.str();
}
PlantResult Fail(PlantStatus s, std::string msg, double t) {
  PlantResult r;
  r.status = s;
  r.message = std::move(msg);
  r.time_s = t;
  return r;
}
}  // namespace

std::string Plant::DescribeInput(const Eigen::VectorXd& u) const {
  return Describe(impl_->info.input_names, impl_->info.input_units, u);
}
std::string Plant::DescribeState(const Eigen::VectorXd& x) const { return Describe(impl_->info.state_names, {}, x); }

PlantResult Plant::SteadyState(const Eigen::VectorXd& u, Eigen::VectorXd* state) const {
  if (u.size() != num_inputs()) {
    return Fail(PlantStatus::kInvalidInput,
                "input has " + std::to_string(u.size()) + " entries, the plant takes " + std::to_string(num_inputs()),
                0.0);
  }
  if (!u.allFinite()) return Fail(PlantStatus::kInvalidInput, "input is not finite: " + DescribeInput(u), 0.0);
  PlantResult r;
  try {
    r = DoSteadyState(u, state);
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    return Fail(PlantStatus::kNoSteadyState,
                "the plant threw computing the steady state for " + DescribeInput(u) + ": " + e.what(), 0.0);
  }
  if (r.ok() && (state->size() != num_states() || !state->allFinite())) {
    return Fail(PlantStatus::kNoSteadyState, "steady state for " + DescribeInput(u) + " is not finite", 0.0);
  }
  return r;
}

PlantResult Plant::Reset(const Eigen::VectorXd& state, double time_s) {
  if (state.size() != num_states() || !state.allFinite() || !std::isfinite(time_s)) {
    return Fail(
        PlantStatus::kInvalidInput,
        "reset needs a finite state of " + std::to_string(num_states()) + " entries, got " + DescribeState(state),
        time_s);
  }
  impl_->state = state;
  impl_->scratch = state;
  impl_->time_s = time_s;
  DoReset();
  PlantResult r;
  r.time_s = time_s;
  return r;
}

namespace {
int ParameterIndex(const PlantInfo& info, const std::string& name) {
  const auto& names = info.parameter_names;
  const auto it = std::find(names.begin(), names.end(), name);
  if (it != names.end()) return static_cast<int>(it - names.begin());
  std::string allowed;
  for (const auto& n : names) allowed += (allowed.empty() ? "" : ", ") + n;
  throw InputError("the plant has no parameter '" + name + "' (" +
                   (names.empty() ? std::string("it has none that may change") : "allowed: " + allowed) + ")");
}
}  // namespace

double Plant::Parameter(const std::string& name) const { return DoParameter(ParameterIndex(info(), name)); }

PlantResult Plant::SetParameter(const std::string& name, double value) {
  const int index = ParameterIndex(info(), name);
  if (!std::isfinite(value)) {
    return Fail(PlantStatus::kInvalidInput, "parameter " + name + " must be finite, got " + Num(value), impl_->time_s);
  }
  PlantResult r = DoSetParameter(index, value);
  r.time_s = impl_->time_s;
  return r;
}

double Plant::DoParameter(int /*index*/) const {
  throw std::logic_error("Plant::DoParameter: the plant names parameters but does not implement them");
}

PlantResult Plant::DoSetParameter(int /*index*/, double /*value*/) {
  throw std::logic_error("Plant::DoSetParameter: the plant names parameters but does not implement them");
}

PlantResult Plant::Advance(const Eigen::VectorXd& u, double duration_s) {
  Eigen::VectorXd& state = impl_->state;
  double& now_s = impl_->time_s;
  if (!has_state()) return Fail(PlantStatus::kInvalidInput, "Advance() before Reset(): the plant has no state", now_s);
  if (u.size() != num_inputs()) {
    return Fail(PlantStatus::kInvalidInput,
                "input has " + std::to_string(u.size()) + " entries, the plant takes " + std::to_string(num_inputs()),
                now_s);
  }
  if (!u.allFinite()) {
    return Fail(PlantStatus::kInvalidInput,
                "non-finite input at t = " + std::to_string(now_s) + " s: " + DescribeInput(u) + " (state " +
                    DescribeState(state) + ")",
                now_s);
  }
  if (!(duration_s > 0.0) || !std::isfinite(duration_s)) {
    return Fail(PlantStatus::kInvalidInput, "duration must be > 0 s, got " + std::to_string(duration_s), now_s);
  }
  const double t0 = now_s;
  Eigen::VectorXd& x = impl_->scratch;
  x = state;
  PlantResult r;
  try {
    r = DoAdvance(u, t0, t0 + duration_s, &x);
  } catch (const InputError&) {
    throw;  // bad input stays bad input (exit status 2)
  } catch (const std::exception& e) {
    // A plugin's exception is a failure with the time, not an escape.
    char when[40];
    std::snprintf(when, sizeof(when), "%.9g", t0);
    r = Fail(PlantStatus::kIntegratorFailure,
             std::string("the plant threw while integrating from t = ") + when + " s: " + e.what(), t0);
    x = state;  // the last good state
  }
  if (r.ok() && !x.allFinite()) {
    r = Fail(PlantStatus::kIntegratorFailure,
             "integration produced a non-finite state at t = " + std::to_string(t0 + duration_s) + " s",
             t0 + duration_s);
  }
  if (r.ok()) {
    state = x;
    now_s = t0 + duration_s;
    r.time_s = now_s;
  } else if (x.allFinite() && x.size() == num_states()) {
    state = x;  // last good state
    now_s = r.time_s;
  }
  return r;
}

Eigen::VectorXd Plant::Output() const { return OutputAt(impl_->state); }

Eigen::VectorXd Plant::OutputAt(const Eigen::VectorXd& state) const {
  Eigen::VectorXd y(num_outputs());
  DoOutput(state, &y);
  return y;
}

}  // namespace issmpc

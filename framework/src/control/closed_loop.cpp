// The closed loop (paper, Section "Control") and its tracking metrics. See closed_loop.h.
#include "issmpc/closed_loop.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

#include "issmpc/text.h"

namespace issmpc {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return kNaN;
  std::sort(v.begin(), v.end());
  // Nearest rank: the smallest value with at least q of the samples at or below it.
  const auto rank = static_cast<std::size_t>(std::ceil(q * static_cast<double>(v.size())));
  return v[std::min(v.size() - 1, rank == 0 ? 0 : rank - 1)];
}

std::string Seconds(double t) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.0f", t);
  return buf;
}

}  // namespace

int FirstSampleAtOrAfter(double t_s, double sample_time_s) {
  return static_cast<int>(std::ceil(t_s / sample_time_s - 1e-9));
}

double PlantDisturbance::ValueAt(double t_s, double start) const {
  if (t_s < at_s) return start;
  if (!(ramp_s > 0) || t_s >= at_s + ramp_s) return value;
  return start + (value - start) * (t_s - at_s) / ramp_s;
}

int ClosedLoopSettings::num_samples() const {
  const double total = start_time_s + hold_times_s.sum();
  return static_cast<int>(std::ceil(total / sample_time_s - 1e-9));
}

std::string ClosedLoopSettings::Validate(int nu, int ny) const {
  if (!(sample_time_s > 0) || !std::isfinite(sample_time_s)) return "the sample time must be a finite number > 0 s";
  if (!(start_time_s >= 0) || !std::isfinite(start_time_s)) return "start_time_s must be a finite number >= 0";
  if (setpoints.rows() < 1) return "at least one set-point is needed";
  if (setpoints.cols() != ny) {
    return "set-points have " + std::to_string(setpoints.cols()) + " column(s), the plant has " + std::to_string(ny) +
           " output(s)";
  }
  if (!setpoints.allFinite()) return "set-points must be finite";
  if (hold_times_s.size() != setpoints.rows()) {
    return "there are " + std::to_string(setpoints.rows()) + " set-points but " + std::to_string(hold_times_s.size()) +
           " hold times (give one per set-point)";
  }
  for (Eigen::Index i = 0; i < hold_times_s.size(); ++i) {
    if (!(hold_times_s[i] >= sample_time_s) || !std::isfinite(hold_times_s[i])) {
      return "hold time " + std::to_string(i) + " must be a finite number of at least one sample time (" +
             std::to_string(sample_time_s) + " s)";
    }
  }
  if (initial_input.size() != nu || !initial_input.allFinite()) {
    return "the initial input must have " + std::to_string(nu) + " finite value(s)";
  }
  if (!(settling_band > 0)) return "settling_band must be > 0";
  if (!(offset_window_s > 0)) return "offset_window_s must be > 0";
  if (!(rejection_band > 0) || !std::isfinite(rejection_band)) return "rejection_band must be a finite number > 0";
  if (!(estimation_band > 0) || !std::isfinite(estimation_band)) {
    return "estimation_band must be a finite number > 0 (output units), got " + Num(estimation_band);
  }
  if (!(estimation_dwell_s > 0) || !std::isfinite(estimation_dwell_s)) {
    return "estimation_dwell_s must be a finite number > 0 s, got " + Num(estimation_dwell_s);
  }
  if (offset_free.enabled && !(offset_free.filter_gain > 0 && offset_free.filter_gain <= 1)) {
    return "the offset-free filter gain L_d must lie in (0, 1], got " + Num(offset_free.filter_gain);
  }
  return ValidateDisturbances();
}

std::string ClosedLoopSettings::ValidateDisturbances() const {
  const double last_s = (num_samples() - 1) * sample_time_s;  // the last sample boundary of the run
  for (std::size_t i = 0; i < disturbances.size(); ++i) {
    const PlantDisturbance& d = disturbances[i];
    const std::string which = "disturbance " + std::to_string(i) + " (" + d.parameter + ")";
    if (d.parameter.empty()) return "disturbance " + std::to_string(i) + " names no parameter";
    if (!std::isfinite(d.value)) return which + ": the value must be finite";
    if (!(d.at_s >= 0) || !std::isfinite(d.at_s)) return which + ": its time must be a finite number >= 0 s";
    if (FirstSampleAtOrAfter(d.at_s, sample_time_s) > num_samples() - 1) {
      return which + ": at " + Num(d.at_s) + " s it starts after the last sample boundary of the run (" + Num(last_s) +
             " s), so it would never be applied";
    }
    if (!(d.ramp_s >= 0) || !std::isfinite(d.ramp_s)) return which + ": its ramp must be a finite number >= 0 s";
    if (i > 0 && d.at_s < disturbances[i - 1].at_s) return which + ": the disturbances must be in time order";
    const int k = FirstSampleAtOrAfter(d.at_s, sample_time_s);
    for (std::size_t j = 0; j < i; ++j) {
      const PlantDisturbance& p = disturbances[j];
      if (p.parameter != d.parameter) continue;
      if (k < FirstSampleAtOrAfter(p.at_s + p.ramp_s, sample_time_s) ||
          k == FirstSampleAtOrAfter(p.at_s, sample_time_s)) {
        return which + ": starts at " + Num(d.at_s) + " s, before the change of " + d.parameter + " at " + Num(p.at_s) +
               " s has ended (" + Num(p.at_s + p.ramp_s) +
               " s, at the sample boundaries): changes of one parameter must not overlap";
      }
    }
  }
  return "";
}

namespace {

/// A trace of T samples with every value unset (NaN, no segment, a failed solve).
ClosedLoopTrace EmptyTrace(int T, int nu, int ny) {
  ClosedLoopTrace tr;
  tr.time_s.resize(T);
  tr.u.setConstant(T, nu, kNaN);
  tr.y.setConstant(T, ny, kNaN);
  tr.y_measured.setConstant(T, ny, kNaN);
  tr.y_hat.setConstant(T, ny, kNaN);
  tr.setpoint.setConstant(T, ny, kNaN);
  tr.segment.setConstant(T, -1);
  tr.solve_time_s.setConstant(T, kNaN);
  tr.observer_time_s.setConstant(T, kNaN);
  tr.iterations.setZero(T);
  tr.objective.setConstant(T, kNaN);
  tr.status.assign(static_cast<std::size_t>(T), MpcSolveStatus::kFailed);
  tr.fallback.assign(static_cast<std::size_t>(T), 0);
  tr.observer_failed.assign(static_cast<std::size_t>(T), 0);
  tr.input_replaced.assign(static_cast<std::size_t>(T), 0);
  tr.target_clamped.assign(static_cast<std::size_t>(T), 0);
  tr.disturbance_estimate.setZero(T, ny);
  return tr;
}

/// The schedule of plant parameter changes, applied at the sample boundaries (PlantDisturbance): a
/// change is active from the first boundary at or after its time (FirstSampleAtOrAfter, as the
/// interval metrics count it) until a later change of the same parameter begins; the active changes
/// are set in the order of the list, as the control stage checked them.
class DisturbanceSchedule {
 public:
  DisturbanceSchedule(const std::vector<PlantDisturbance>& d, double sample_time_s, Plant* plant, ClosedLoopTrace* tr,
                      int T)
      : d_(d), plant_(plant), start_(d.size(), kNaN) {
    for (const PlantDisturbance& x : d) {
      auto it = std::find(tr->parameter_names.begin(), tr->parameter_names.end(), x.parameter);
      if (it == tr->parameter_names.end()) it = tr->parameter_names.insert(tr->parameter_names.end(), x.parameter);
      column_.push_back(static_cast<int>(it - tr->parameter_names.begin()));
      first_sample_.push_back(FirstSampleAtOrAfter(x.at_s, sample_time_s));
    }
    for (const std::string& name : tr->parameter_names) applied_.push_back(plant->Parameter(name));
    tr->parameters.setConstant(T, static_cast<Eigen::Index>(applied_.size()), kNaN);
  }
  /// Sets the parameters for the sample [t, t + Ts) (sample k) and records them in row k; a value the
  /// plant refuses is an event (the parameter keeps its value).
  void Apply(double t, int k, ClosedLoopTrace* tr) {
    for (std::size_t i = 0; i < d_.size(); ++i) {
      if (k < first_sample_[i] || Superseded(i, k)) continue;
      const auto c = static_cast<std::size_t>(column_[i]);
      if (std::isnan(start_[i])) start_[i] = applied_[c];
      const double value = d_[i].ValueAt(std::max(t, d_[i].at_s), start_[i]);
      if (value == applied_[c]) continue;
      const PlantResult r = plant_->SetParameter(tr->parameter_names[c], value);
      if (r.ok()) {
        applied_[c] = value;
      } else {
        tr->events.push_back("t = " + Seconds(t) + " s: the plant refused " + tr->parameter_names[c] + " = " +
                             Num(value) + " (" + r.message + "); it keeps " + Num(applied_[c]));
      }
    }
    for (std::size_t c = 0; c < applied_.size(); ++c) tr->parameters(k, static_cast<Eigen::Index>(c)) = applied_[c];
  }

 private:
  /// A later change of the same parameter has begun by sample k.
  bool Superseded(std::size_t i, int k) const {
    for (std::size_t j = i + 1; j < d_.size(); ++j) {
      if (column_[j] == column_[i] && k >= first_sample_[j]) return true;
    }
    return false;
  }

  const std::vector<PlantDisturbance>& d_;
  Plant* plant_;
  std::vector<double> start_;      // each change's start value (NaN until it begins)
  std::vector<int> column_;        // each change's parameter, as a column of tr->parameters
  std::vector<int> first_sample_;  // each change's first sample
  std::vector<double> applied_;    // per parameter
};

/// The offset-free estimator's disturbance part (OffsetFreeSettings): d̂ and the observer's input.
/// An observer with a disturbance model of its own (Observer::EnableOutputDisturbance, e.g. the EKF
/// on [χ; d]) estimates d̂ itself from y_m; any other gets y_m − d̂ and d̂ comes from the fixed-gain
/// filter d̂⁺ = d̂ + L_d e.
struct OutputDisturbanceFilter {
  OutputDisturbanceFilter(const OffsetFreeSettings& s, bool observer_estimates, const Normalization& norm,
                          Observer* observer, int ny)
      : on(s.enabled),
        by_observer(s.enabled && observer_estimates),
        gain(s.filter_gain),
        observer_(observer),
        d_filter(Eigen::VectorXd::Zero(ny)),
        innovation(ny),
        y_obs(ny),
        phys(ny),
        zero_phys(ny) {
    norm.DenormalizeY(Eigen::VectorXd::Zero(ny), &zero_phys);
  }
  /// d̂(k): the observer's or the filter's.
  const Eigen::VectorXd& d_hat() const { return by_observer ? observer_->output_disturbance() : d_filter; }
  /// The measurement the observer gets (y_m − d̂ for the filter) and the innovation e = y_m − ŷ − d̂, before the update.
  const Eigen::VectorXd& ObserverInput(const Eigen::VectorXd& y_m_n, const Eigen::VectorXd& y_hat_n) {
    if (!on || by_observer) return y_m_n;
    y_obs = y_m_n - d_filter;
    innovation = y_obs - y_hat_n;
    return y_obs;
  }
  void Update() {
    if (on && !by_observer) d_filter += gain * innovation;  // d̂(k+1) = d̂(k) + L_d e(k)
  }
  /// d̂ in physical units (the normalisation is affine: the difference of two denormalised outputs).
  const Eigen::VectorXd& Physical(const Normalization& norm) {
    norm.DenormalizeY(d_hat(), &phys);
    phys -= zero_phys;
    return phys;
  }
  bool on, by_observer;
  double gain;
  Observer* observer_;
  Eigen::VectorXd d_filter, innovation, y_obs, phys, zero_phys;
};

/// The first sample of each set-point's segment, and T at the end.
std::vector<int> SegmentStarts(const ClosedLoopSettings& s, int T) {
  const int n_seg = static_cast<int>(s.setpoints.rows());
  std::vector<int> seg_start(static_cast<std::size_t>(n_seg) + 1);
  double t_acc = s.start_time_s;
  for (int i = 0; i < n_seg; ++i) {
    seg_start[i] = FirstSampleAtOrAfter(t_acc, s.sample_time_s);
    t_acc += s.hold_times_s[i];
  }
  seg_start[n_seg] = T;
  return seg_start;
}

}  // namespace

namespace {

/// Never a non-finite or out-of-range input on the plant (see the header): the controller's moves are
/// finite and within the normalised bounds, so in practice this only removes the rounding of the
/// normalisation round trip at an active bound. Returns whether u_phys was changed.
bool SanitizeInput(const Plant& plant, const Eigen::VectorXd& u_prev_phys, double t, int k, Eigen::VectorXd* u_phys,
                   ClosedLoopTrace* tr) {
  const Eigen::VectorXd& in_min = plant.info().input_min;
  const Eigen::VectorXd& in_max = plant.info().input_max;
  const Eigen::Index nu = u_phys->size();
  const bool has_range = in_min.size() == nu && in_max.size() == nu;
  bool changed = false;
  if (!u_phys->allFinite()) {
    tr->input_replaced[k] = 1;
    tr->events.push_back("t = " + Seconds(t) + " s: the controller's input is not finite; applied the previous input");
    *u_phys = u_prev_phys;
    changed = true;
  }
  for (Eigen::Index j = 0; has_range && j < nu; ++j) {
    if ((*u_phys)[j] < in_min[j] || (*u_phys)[j] > in_max[j]) {
      (*u_phys)[j] = std::min(std::max((*u_phys)[j], in_min[j]), in_max[j]);
      changed = true;
    }
  }
  return changed;
}

/// The controller's move at sample k (the target moved by d̂ first when offset-free), recorded in the trace.
void ControllerMove(MpcController* controller, const Observer& observer, const OutputDisturbanceFilter& filter,
                    double t, int k, MpcStepRecord* rec, ClosedLoopTrace* tr) {
  if (filter.on) {
    const EquilibriumResult::Status st = controller->SetOutputDisturbance(filter.d_hat());
    if (st == EquilibriumResult::Status::kUnreachable) tr->target_clamped[k] = 1;
    if (st == EquilibriumResult::Status::kNoSteadyState) {
      tr->events.push_back("t = " + Seconds(t) + " s: offset-free target not moved: " + controller->TargetMessage());
    }
  }
  controller->Step(observer.state(), rec);
  tr->solve_time_s[k] = rec->solve_time_s;
  tr->iterations[k] = rec->iterations;
  tr->objective[k] = rec->objective;
  tr->status[k] = rec->status;
  tr->fallback[k] = rec->fallback ? 1 : 0;
  if (rec->fallback) {
    tr->events.push_back("t = " + Seconds(t) + " s: solve not usable (" + std::string(ToString(rec->status)) + ": " +
                         rec->message + "); applied the fallback move");
  }
}

/// The observer's update, timed (the update alone, steady clock: no allocation); on failure the
/// recovery of the header (an event, not timed).
void UpdateObserver(Observer* observer, const Eigen::VectorXd& u_n, const Eigen::VectorXd& y_obs, double t, int k,
                    Eigen::VectorXd* chi_pred, ClosedLoopTrace* tr) {
  const auto t0 = std::chrono::steady_clock::now();
  const ObserverResult orr = observer->Update(u_n, y_obs);
  tr->observer_time_s[k] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (orr.ok()) return;
  // Recovery: χ̂(k+1) = f(χ̂(k), u(k)) from the last finite estimate (the seam kept χ̂(k)), and the
  // observer continues from there (Reset: e.g. an EKF restarts its covariance).
  tr->observer_failed[k] = 1;
  observer->model().Step(observer->state(), u_n, *chi_pred);
  const ObserverResult rr = observer->Reset(*chi_pred);
  tr->events.push_back("t = " + Seconds(t) + " s: observer update failed (" + std::string(ToString(orr.status)) + ": " +
                       orr.message + "); " +
                       (rr.ok() ? "the estimate was propagated through the model and the observer reset there"
                                : "the estimate was kept (reset failed: " + rr.message + ")"));
}

}  // namespace

ClosedLoopTrace RunClosedLoop(Plant* plant, Observer* observer, MpcController* controller, const Normalization& norm,
                              const ClosedLoopSettings& s, const Eigen::MatrixXd& output_noise) {
  const int T = s.num_samples();
  const int nu = plant->num_inputs(), ny = plant->num_outputs();
  ClosedLoopTrace tr = EmptyTrace(T, nu, ny);
  const int n_seg = static_cast<int>(s.setpoints.rows());
  const std::vector<int> seg_start = SegmentStarts(s, T);
  const int k_start = seg_start[0];
  DisturbanceSchedule schedule(s.disturbances, s.sample_time_s, plant, &tr, T);
  bool observer_estimates = false;  // offset-free: the observer's own disturbance model, if it has one
  if (s.offset_free.enabled) {
    const ObserverResult er = observer->EnableOutputDisturbance();
    observer_estimates = er.ok();
    if (!er.ok() && er.status != ObserverStatus::kNotApplicable) {
      tr.events.push_back("offset-free: the observer's disturbance model failed (" + std::string(ToString(er.status)) +
                          ": " + er.message + "); the fixed-gain filter is used");
    }
  }
  OutputDisturbanceFilter filter(s.offset_free, observer_estimates, norm, observer, ny);
  tr.disturbance_estimator = !filter.on ? "" : filter.by_observer ? "observer" : "filter";

  // Preallocated per-sample vectors.
  Eigen::VectorXd u_n(nu), u_phys(nu), y_true(ny), y_m(ny), y_m_n(ny), setpoint_n(ny), y_hat_phys(ny), y_hat_n(ny);
  Eigen::VectorXd u0_n(nu);
  norm.NormalizeU(s.initial_input, &u0_n);
  Eigen::VectorXd u_prev_phys = s.initial_input;  // the last input applied (finite: Validate)
  Eigen::VectorXd chi_pred(observer->state().size());
  MpcStepRecord rec;
  int segment = -1;
  for (int k = 0; k < T; ++k) {
    const double t = k * s.sample_time_s;
    tr.time_s[k] = t;
    schedule.Apply(t, k, &tr);
    y_true = plant->Output();
    y_m = y_true + output_noise.row(k).transpose();
    tr.y.row(k) = y_true.transpose();
    tr.y_measured.row(k) = y_m.transpose();
    y_hat_n = observer->output();
    if (filter.on) y_hat_n += filter.d_hat();  // the estimator's output estimate g(χ̂) + d̂
    norm.DenormalizeY(y_hat_n, &y_hat_phys);
    tr.y_hat.row(k) = y_hat_phys.transpose();
    tr.disturbance_estimate.row(k) = filter.Physical(norm).transpose();
    if (k >= k_start) {
      while (segment + 1 < n_seg && k >= seg_start[segment + 1]) {
        ++segment;
        norm.NormalizeY(s.setpoints.row(segment).transpose(), &setpoint_n);
        controller->SetSetpoint(setpoint_n);  // reachability was checked before the run (InputError)
      }
      tr.segment[k] = segment;
      tr.setpoint.row(k) = s.setpoints.row(segment);
      ControllerMove(controller, *observer, filter, t, k, &rec, &tr);
      u_n = rec.u;
    } else {
      u_n = u0_n;
    }
    norm.DenormalizeU(u_n, &u_phys);
    if (SanitizeInput(*plant, u_prev_phys, t, k, &u_phys, &tr))
      norm.NormalizeU(u_phys, &u_n);  // the observer sees the input applied
    u_prev_phys = u_phys;
    tr.u.row(k) = u_phys.transpose();
    norm.NormalizeY(y_m, &y_m_n);
    UpdateObserver(observer, u_n, filter.ObserverInput(y_m_n, observer->output()), t, k, &chi_pred, &tr);
    filter.Update();
    const PlantResult pr = plant->Advance(u_phys, s.sample_time_s);
    tr.samples_completed = k + 1;
    if (!pr.ok()) {
      tr.plant_result = pr;
      char when[40];
      std::snprintf(when, sizeof(when), "%.9g", pr.time_s);
      tr.events.push_back("t = " + Seconds(t) + " s: the plant failed at t = " + when + " s (" +
                          std::string(ToString(pr.status)) + ": " + pr.message + "); the run stops here, " +
                          std::to_string(k + 1) + " of " + std::to_string(T) + " samples kept");
      break;
    }
  }
  return tr;
}

namespace {

/// e = y − ȳ over samples first..last: Σ|e|·Ts and Σe²·Ts per output (summed per sample, in order),
/// the mean of each output's e over the last `window` samples, the largest |e| and the first sample
/// from which max_j |e_j| stays within `band` (−1: never).
struct ErrorStats {
  Eigen::VectorXd iae, ise, offset;  // per output
  double max_abs = 0;
  int settled_from = -1;
  double iae_total() const { return iae.sum(); }
  double ise_total() const { return ise.sum(); }
};
ErrorStats ErrorStatsOver(const ClosedLoopTrace& tr, int first, int last, int window, double band, double Ts) {
  const Eigen::Index ny = tr.y.cols();
  ErrorStats st;
  st.iae = st.ise = st.offset = Eigen::VectorXd::Zero(ny);
  for (int k = first; k <= last; ++k) {
    double abs_e = 0;
    for (Eigen::Index j = 0; j < ny; ++j) {
      const double e = tr.y(k, j) - tr.setpoint(k, j);
      st.iae[j] += std::abs(e) * Ts;
      st.ise[j] += e * e * Ts;
      if (k > last - window) st.offset[j] += e;
      abs_e = std::max(abs_e, std::abs(e));
    }
    st.max_abs = std::max(st.max_abs, abs_e);
    if (abs_e <= band) {
      if (st.settled_from < 0) st.settled_from = k;
    } else {
      st.settled_from = -1;
    }
  }
  st.offset /= window;
  return st;
}

/// The entry of largest magnitude, signed (the first of equal ones).
double LargestMagnitude(const Eigen::VectorXd& v) {
  Eigen::Index i = 0;
  if (v.size() == 0) return kNaN;
  v.cwiseAbs().maxCoeff(&i);
  return v[i];
}

/// Samples in the offset window of a stretch of n samples.
int OffsetWindow(const ClosedLoopSettings& s, int n) {
  return std::max(1, std::min(n, static_cast<int>(std::lround(s.offset_window_s / s.sample_time_s))));
}

/// Boundaries of the intervals: each segment's first sample, and the first sample at or after each
/// disturbance's start within the control period; with the disturbance that starts there (−1: none).
std::vector<std::pair<int, int>> IntervalStarts(const ClosedLoopTrace& tr, const ClosedLoopSettings& s, int T) {
  std::vector<std::pair<int, int>> starts;
  for (int k = 0; k < T; ++k) {
    if (tr.segment[k] >= 0 && (k == 0 || tr.segment[k - 1] != tr.segment[k])) starts.emplace_back(k, -1);
  }
  for (std::size_t i = 0; i < s.disturbances.size(); ++i) {
    const int k = FirstSampleAtOrAfter(s.disturbances[i].at_s, s.sample_time_s);
    if (k >= T || k < 0 || tr.segment[k] < 0) continue;  // before the controller: counted from its start
    auto it = std::find_if(starts.begin(), starts.end(), [&](const auto& p) { return p.first == k; });
    if (it != starts.end()) {
      if (it->second < 0) it->second = static_cast<int>(i);  // the first change on that boundary names it
    } else {
      starts.emplace_back(k, static_cast<int>(i));
    }
  }
  std::sort(starts.begin(), starts.end());
  return starts;
}

/// The intervals between set-point changes and disturbances (only when there are disturbances).
void ComputeIntervals(const ClosedLoopTrace& tr, const ClosedLoopSettings& s, ClosedLoopMetrics* m) {
  const int T = tr.samples_completed;
  if (s.disturbances.empty() || T == 0) return;
  const double Ts = s.sample_time_s;
  const std::vector<std::pair<int, int>> starts = IntervalStarts(tr, s, T);
  // A disturbance that began before the controller was switched on is in force from its first interval.
  bool after_disturbance = false;
  for (const PlantDisturbance& x : s.disturbances) {
    after_disturbance =
        after_disturbance || (!starts.empty() && FirstSampleAtOrAfter(x.at_s, s.sample_time_s) < starts.front().first);
  }
  for (std::size_t j = 0; j < starts.size(); ++j) {
    const int first = starts[j].first;
    const int last = (j + 1 < starts.size() ? starts[j + 1].first : T) - 1;
    IntervalMetrics iv;
    iv.start_s = tr.time_s[first];
    iv.end_s = tr.time_s[last] + Ts;
    iv.segment = tr.segment[first];
    iv.disturbance = starts[j].second;
    const ErrorStats st = ErrorStatsOver(tr, first, last, OffsetWindow(s, last - first + 1), s.rejection_band, Ts);
    iv.offset_per_output = st.offset;
    iv.offset = LargestMagnitude(st.offset);
    iv.max_abs_error = st.max_abs;
    iv.rejection_time_s = st.settled_from >= 0 ? tr.time_s[st.settled_from] - iv.start_s : kNaN;
    after_disturbance = after_disturbance || iv.disturbance >= 0;
    if (after_disturbance)
      m->max_abs_offset_after_disturbance = std::max(m->max_abs_offset_after_disturbance, std::abs(iv.offset));
    m->intervals.push_back(iv);
  }
}

/// Samples of the control period whose noise-free output leaves [output_min, output_max].
void CountBandViolations(const ClosedLoopTrace& tr, const ClosedLoopSettings& s, ClosedLoopMetrics* m) {
  const Eigen::Index ny = tr.y.cols();
  const bool has_min = s.output_min.size() == ny, has_max = s.output_max.size() == ny;
  if (!has_min && !has_max) return;
  for (int k = 0; k < tr.samples_completed; ++k) {
    if (tr.segment[k] < 0) continue;
    double out = 0;
    for (Eigen::Index j = 0; j < ny; ++j) {
      if (has_max) out = std::max(out, tr.y(k, j) - s.output_max[j]);
      if (has_min) out = std::max(out, s.output_min[j] - tr.y(k, j));
    }
    if (out > 1e-9) {
      ++m->output_band_violations;
      m->output_band_max_excursion = std::max(m->output_band_max_excursion, out);
    }
  }
}

/// The segments' metrics (one per set-point; NaN for those the run did not reach) and their totals.
void ComputeSegments(const ClosedLoopTrace& tr, const ClosedLoopSettings& s, ClosedLoopMetrics* m) {
  const int T = tr.samples_completed;
  const double Ts = s.sample_time_s;
  const int n_seg = static_cast<int>(s.setpoints.rows());
  const Eigen::Index ny = s.setpoints.cols();
  Eigen::VectorXd iae_all = Eigen::VectorXd::Zero(ny), ise_all = Eigen::VectorXd::Zero(ny);
  m->max_abs_offset_per_output = Eigen::VectorXd::Zero(ny);
  int n_all = 0;  // samples in the segments reached
  for (int i = 0; i < n_seg; ++i) {
    SegmentMetrics seg;
    seg.setpoint = s.setpoints.row(i).transpose();
    int first = -1, last = -1;
    for (int k = 0; k < T; ++k) {
      if (tr.segment[k] == i) {
        if (first < 0) first = k;
        last = k;
      }
    }
    if (first < 0) {  // the run stopped before this segment
      seg.iae = seg.ise = seg.rmse = seg.offset = seg.settling_time_s = kNaN;
      seg.iae_per_output = seg.rmse_per_output = seg.offset_per_output = Eigen::VectorXd::Constant(ny, kNaN);
      m->segments.push_back(seg);
      continue;
    }
    seg.start_s = tr.time_s[first];
    seg.end_s = tr.time_s[last] + Ts;
    const int n = last - first + 1;
    const ErrorStats st = ErrorStatsOver(tr, first, last, OffsetWindow(s, n), s.settling_band, Ts);
    seg.iae = st.iae_total();
    seg.ise = st.ise_total();
    seg.rmse = std::sqrt(seg.ise / (Ts * n * static_cast<double>(ny)));
    seg.iae_per_output = st.iae;
    seg.rmse_per_output = (st.ise / (Ts * n)).cwiseSqrt();
    seg.offset_per_output = st.offset;
    seg.offset = LargestMagnitude(st.offset);
    seg.settling_time_s = st.settled_from >= 0 ? tr.time_s[st.settled_from] - seg.start_s : kNaN;
    iae_all += st.iae;
    ise_all += st.ise;
    n_all += n;
    m->max_abs_offset = std::max(m->max_abs_offset, std::abs(seg.offset));
    m->max_abs_offset_per_output = m->max_abs_offset_per_output.cwiseMax(st.offset.cwiseAbs());
    m->segments.push_back(seg);
  }
  m->iae = iae_all.sum();
  m->ise = ise_all.sum();
  m->rmse = n_all > 0 ? std::sqrt(m->ise / (Ts * n_all * static_cast<double>(ny))) : kNaN;
  m->iae_per_output = iae_all;
  m->rmse_per_output =
      n_all > 0 ? Eigen::VectorXd((ise_all / (Ts * n_all)).cwiseSqrt()) : Eigen::VectorXd::Constant(ny, kNaN);
}

/// Samples (over every completed one) with an input outside [u_min, u_max] beyond rounding.
void CountInputBoundViolations(const ClosedLoopTrace& tr, const Eigen::VectorXd& u_min, const Eigen::VectorXd& u_max,
                               ClosedLoopMetrics* m) {
  for (int k = 0; k < tr.samples_completed; ++k) {
    for (Eigen::Index j = 0; j < tr.u.cols(); ++j) {
      const double tol = 1e-9 * (1.0 + std::abs(u_max[j] - u_min[j]));
      if (tr.u(k, j) < u_min[j] - tol || tr.u(k, j) > u_max[j] + tol) {
        ++m->input_bound_violations;
        break;
      }
    }
  }
}

/// The observer's output error ŷ − y over the control period: its largest entry and its RMS (over
/// every output, and per output).
void ComputeEstimationError(const ClosedLoopTrace& tr, ClosedLoopMetrics* m) {
  const Eigen::Index ny = tr.y.cols();
  Eigen::VectorXd est_sq = Eigen::VectorXd::Zero(ny);
  int n_est = 0;  // samples
  for (int k = 0; k < tr.samples_completed; ++k) {
    if (tr.segment[k] < 0) continue;
    for (Eigen::Index j = 0; j < ny; ++j) {
      const double d = tr.y_hat(k, j) - tr.y(k, j);
      est_sq[j] += d * d;
      m->estimation_max_abs = std::max(m->estimation_max_abs, std::abs(d));
    }
    ++n_est;
  }
  m->estimation_rmse = n_est > 0 ? std::sqrt(est_sq.sum() / (n_est * static_cast<double>(ny))) : kNaN;
  m->estimation_rmse_per_output =
      n_est > 0 ? Eigen::VectorXd((est_sq / n_est).cwiseSqrt()) : Eigen::VectorXd::Constant(ny, kNaN);
}

/// The first sample k from which in_band holds for `dwell` samples, k … k + dwell − 1 (for fewer
/// left before the end: every one left); in_band.size() when there is none (never converged).
int FirstConverged(const std::vector<char>& in_band, int dwell) {
  const int T = static_cast<int>(in_band.size());
  int run = 0;  // in-band samples from k on, without a break
  int first = T;
  for (int k = T - 1; k >= 0; --k) {
    run = in_band[static_cast<std::size_t>(k)] ? run + 1 : 0;
    if (run >= std::min(dwell, T - k)) first = k;
  }
  return first;
}

/// RMS of ŷ − y over samples first..T−1 of the outputs j0..j1−1.
double RmsFrom(const ClosedLoopTrace& tr, Eigen::Index j0, Eigen::Index j1, int first) {
  double sum = 0;
  for (int k = first; k < tr.samples_completed; ++k) {
    for (Eigen::Index j = j0; j < j1; ++j) {
      const double d = tr.y_hat(k, j) - tr.y(k, j);
      sum += d * d;
    }
  }
  return std::sqrt(sum / (static_cast<double>(tr.samples_completed - first) * static_cast<double>(j1 - j0)));
}

/// Where outputs j0..j1−1 (max_j |ŷ_j − y_j|) have converged (FirstConverged), their time to the
/// band and their RMS from there (NaN, NaN: never).
struct Convergence {
  double time_s = kNaN, rmse = kNaN;
};
Convergence ConvergenceOf(const ClosedLoopTrace& tr, Eigen::Index j0, Eigen::Index j1, double band, int dwell) {
  const int T = tr.samples_completed;
  std::vector<char> in_band(static_cast<std::size_t>(T));
  for (int k = 0; k < T; ++k) {
    bool in = true;  // max_j |e_j| ≤ band; a NaN estimate is outside
    for (Eigen::Index j = j0; j < j1; ++j) in = in && std::abs(tr.y_hat(k, j) - tr.y(k, j)) <= band;
    in_band[static_cast<std::size_t>(k)] = in ? 1 : 0;
  }
  const int first = FirstConverged(in_band, dwell);
  if (first >= T) return {};
  return {tr.time_s[first], RmsFrom(tr, j0, j1, first)};
}

/// The estimate over the whole run, from sample 0: its RMS error, when it converged into
/// settings.estimation_band and its RMS error from then on (in total and per output).
void ComputeWholeRunEstimation(const ClosedLoopTrace& tr, const ClosedLoopSettings& s, ClosedLoopMetrics* m) {
  const int T = tr.samples_completed;
  const Eigen::Index ny = tr.y.cols();
  m->estimation_rmse_whole_run_per_output = Eigen::VectorXd::Constant(ny, kNaN);
  m->estimation_time_to_band_s_per_output = Eigen::VectorXd::Constant(ny, kNaN);
  m->estimation_rmse_converged_per_output = Eigen::VectorXd::Constant(ny, kNaN);
  m->estimation_rmse_whole_run = m->estimation_time_to_band_s = m->estimation_rmse_converged = kNaN;
  if (T == 0 || ny == 0) return;
  const int dwell = std::max(1, static_cast<int>(std::lround(s.estimation_dwell_s / s.sample_time_s)));
  for (Eigen::Index j = 0; j < ny; ++j) {
    m->estimation_rmse_whole_run_per_output[j] = RmsFrom(tr, j, j + 1, 0);
    const Convergence c = ConvergenceOf(tr, j, j + 1, s.estimation_band, dwell);
    m->estimation_time_to_band_s_per_output[j] = c.time_s;
    m->estimation_rmse_converged_per_output[j] = c.rmse;
  }
  m->estimation_rmse_whole_run = RmsFrom(tr, 0, ny, 0);
  const Convergence all = ConvergenceOf(tr, 0, ny, s.estimation_band, dwell);
  m->estimation_time_to_band_s = all.time_s;
  m->estimation_rmse_converged = all.rmse;
}

/// The observer's update times over every timed sample (the observer runs from sample 0).
void ComputeObserverTimes(const ClosedLoopTrace& tr, ClosedLoopMetrics* m) {
  std::vector<double> times;
  for (int k = 0; k < tr.samples_completed && k < tr.observer_time_s.size(); ++k) {
    if (std::isfinite(tr.observer_time_s[k])) times.push_back(tr.observer_time_s[k]);
  }
  m->observer_time_median_s = Quantile(times, 0.5);
  m->observer_time_p95_s = Quantile(times, 0.95);
  m->observer_time_max_s = times.empty() ? kNaN : *std::max_element(times.begin(), times.end());
}

/// One more failed solve with this status, counted by status name in order of first appearance.
void CountFailure(MpcSolveStatus status, ClosedLoopMetrics* m) {
  ++m->failures;
  const std::string name = ToString(status);
  auto it = std::find_if(m->failures_by_status.begin(), m->failures_by_status.end(),
                         [&](const auto& p) { return p.first == name; });
  if (it == m->failures_by_status.end()) {
    m->failures_by_status.emplace_back(name, 1);
  } else {
    ++it->second;
  }
}

/// The MPC's solves over the control period: counts, failures by status, fallbacks, and the
/// quantiles of their times and iterations.
void ComputeSolveStatistics(const ClosedLoopTrace& tr, ClosedLoopMetrics* m) {
  std::vector<double> times;
  std::vector<double> iters;
  for (int k = 0; k < tr.samples_completed; ++k) {
    if (tr.segment[k] < 0 || std::isnan(tr.solve_time_s[k])) continue;
    ++m->solves;
    times.push_back(tr.solve_time_s[k]);
    iters.push_back(tr.iterations[k]);
    m->iterations_max = std::max(m->iterations_max, tr.iterations[k]);
    const bool usable = tr.status[k] == MpcSolveStatus::kSolved || tr.status[k] == MpcSolveStatus::kAcceptable;
    if (!usable) CountFailure(tr.status[k], m);
    if (tr.fallback[k]) ++m->fallbacks;
  }
  m->solve_time_median_s = Quantile(times, 0.5);
  m->solve_time_p95_s = Quantile(times, 0.95);
  m->solve_time_max_s = times.empty() ? kNaN : *std::max_element(times.begin(), times.end());
  m->iterations_median = Quantile(iters, 0.5);
}

/// The per-sample fault flags over every completed sample (the observer runs before the start too).
void CountFaultFlags(const ClosedLoopTrace& tr, ClosedLoopMetrics* m) {
  const int T = tr.samples_completed;
  for (int k = 0; k < T; ++k) {
    if (static_cast<std::size_t>(k) < tr.observer_failed.size() && tr.observer_failed[k]) ++m->observer_failures;
    if (static_cast<std::size_t>(k) < tr.input_replaced.size() && tr.input_replaced[k]) ++m->input_replacements;
  }
  for (int k = 0; k < T && static_cast<std::size_t>(k) < tr.target_clamped.size(); ++k)
    m->target_clamps += tr.target_clamped[k];
}

}  // namespace

ClosedLoopMetrics ComputeClosedLoopMetrics(const ClosedLoopTrace& tr, const ClosedLoopSettings& s,
                                           const Eigen::VectorXd& u_min, const Eigen::VectorXd& u_max) {
  ClosedLoopMetrics m;
  ComputeSegments(tr, s, &m);
  CountInputBoundViolations(tr, u_min, u_max, &m);
  ComputeEstimationError(tr, &m);
  ComputeWholeRunEstimation(tr, s, &m);
  ComputeSolveStatistics(tr, &m);
  ComputeObserverTimes(tr, &m);
  CountFaultFlags(tr, &m);
  ComputeIntervals(tr, s, &m);
  CountBandViolations(tr, s, &m);
  return m;
}

}  // namespace issmpc

// The closed loop (paper, Section "Control") and its tracking metrics. See closed_loop.h.
#include "issmpc/closed_loop.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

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
  tr.iterations.setZero(T);
  tr.objective.setConstant(T, kNaN);
  tr.status.assign(static_cast<std::size_t>(T), MpcSolveStatus::kFailed);
  tr.fallback.assign(static_cast<std::size_t>(T), 0);
  tr.observer_failed.assign(static_cast<std::size_t>(T), 0);
  tr.input_replaced.assign(static_cast<std::size_t>(T), 0);
  return tr;
}

/// The first sample of each set-point's segment, and T at the end.
std::vector<int> SegmentStarts(const ClosedLoopSettings& s, int T) {
  const int n_seg = static_cast<int>(s.setpoints.rows());
  std::vector<int> seg_start(static_cast<std::size_t>(n_seg) + 1);
  double t_acc = s.start_time_s;
  for (int i = 0; i < n_seg; ++i) {
    seg_start[i] = static_cast<int>(std::ceil(t_acc / s.sample_time_s - 1e-9));
    t_acc += s.hold_times_s[i];
  }
  seg_start[n_seg] = T;
  return seg_start;
}

}  // namespace

ClosedLoopTrace RunClosedLoop(Plant* plant, Observer* observer, MpcController* controller,
                              const Normalization& norm, const ClosedLoopSettings& s,
                              const Eigen::MatrixXd& output_noise) {
  const int T = s.num_samples();
  const int nu = plant->num_inputs(), ny = plant->num_outputs();
  ClosedLoopTrace tr = EmptyTrace(T, nu, ny);
  const int n_seg = static_cast<int>(s.setpoints.rows());
  const std::vector<int> seg_start = SegmentStarts(s, T);
  const int k_start = seg_start[0];

  // Preallocated per-sample vectors.
  Eigen::VectorXd u_n(nu), u_phys(nu), y_true(ny), y_m(ny), y_m_n(ny), setpoint_n(ny), y_hat_phys(ny);
  Eigen::VectorXd u0_n(nu);
  norm.NormalizeU(s.initial_input, &u0_n);
  Eigen::VectorXd u_prev_phys = s.initial_input;  // the last input applied (finite: Validate)
  Eigen::VectorXd chi_pred(observer->state().size());
  const Eigen::VectorXd& in_min = plant->info().input_min;
  const Eigen::VectorXd& in_max = plant->info().input_max;
  const bool has_range = in_min.size() == nu && in_max.size() == nu;
  MpcStepRecord rec;
  int segment = -1;
  for (int k = 0; k < T; ++k) {
    const double t = k * s.sample_time_s;
    tr.time_s[k] = t;
    y_true = plant->Output();
    y_m = y_true + output_noise.row(k).transpose();
    tr.y.row(k) = y_true.transpose();
    tr.y_measured.row(k) = y_m.transpose();
    norm.DenormalizeY(observer->output(), &y_hat_phys);
    tr.y_hat.row(k) = y_hat_phys.transpose();
    if (k >= k_start) {
      while (segment + 1 < n_seg && k >= seg_start[segment + 1]) {
        ++segment;
        norm.NormalizeY(s.setpoints.row(segment).transpose(), &setpoint_n);
        controller->SetSetpoint(setpoint_n);  // reachability was checked before the run (InputError)
      }
      tr.segment[k] = segment;
      tr.setpoint.row(k) = s.setpoints.row(segment);
      controller->Step(observer->state(), &rec);
      u_n = rec.u;
      tr.solve_time_s[k] = rec.solve_time_s;
      tr.iterations[k] = rec.iterations;
      tr.objective[k] = rec.objective;
      tr.status[k] = rec.status;
      tr.fallback[k] = rec.fallback ? 1 : 0;
      if (rec.fallback) {
        tr.events.push_back("t = " + Seconds(t) + " s: solve not usable (" + std::string(ToString(rec.status)) +
                            ": " + rec.message + "); applied the fallback move");
      }
    } else {
      u_n = u0_n;
    }
    norm.DenormalizeU(u_n, &u_phys);
    // Never a non-finite or out-of-range input on the plant (see the header): the controller's moves
    // are finite and within the normalised bounds, so in practice this only removes the rounding of
    // the normalisation round trip at an active bound.
    bool changed = false;
    if (!u_phys.allFinite()) {
      tr.input_replaced[k] = 1;
      tr.events.push_back("t = " + Seconds(t) + " s: the controller's input is not finite; applied the previous input");
      u_phys = u_prev_phys;
      changed = true;
    }
    for (Eigen::Index j = 0; has_range && j < nu; ++j) {
      if (u_phys[j] < in_min[j] || u_phys[j] > in_max[j]) {
        u_phys[j] = std::min(std::max(u_phys[j], in_min[j]), in_max[j]);
        changed = true;
      }
    }
    if (changed) norm.NormalizeU(u_phys, &u_n);  // the observer sees the input applied
    u_prev_phys = u_phys;
    tr.u.row(k) = u_phys.transpose();
    norm.NormalizeY(y_m, &y_m_n);
    const ObserverResult orr = observer->Update(u_n, y_m_n);
    if (!orr.ok()) {
      // Recovery: χ̂(k+1) = f(χ̂(k), u(k)) from the last finite estimate (the seam kept χ̂(k)), and the
      // observer continues from there (Reset: e.g. an EKF restarts its covariance).
      tr.observer_failed[k] = 1;
      observer->model().Step(observer->state(), u_n, chi_pred);
      const ObserverResult rr = observer->Reset(chi_pred);
      tr.events.push_back("t = " + Seconds(t) + " s: observer update failed (" + std::string(ToString(orr.status)) +
                          ": " + orr.message + "); " +
                          (rr.ok() ? "the estimate was propagated through the model and the observer reset there"
                                   : "the estimate was kept (reset failed: " + rr.message + ")"));
    }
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

ClosedLoopMetrics ComputeClosedLoopMetrics(const ClosedLoopTrace& tr, const ClosedLoopSettings& s,
                                           const Eigen::VectorXd& u_min, const Eigen::VectorXd& u_max) {
  ClosedLoopMetrics m;
  const int T = tr.samples_completed;
  const double Ts = s.sample_time_s;
  const int n_seg = static_cast<int>(s.setpoints.rows());
  double sum_sq_all = 0, sum_abs_all = 0;
  int n_all = 0;
  double est_sq = 0;
  int n_est = 0;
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
      m.segments.push_back(seg);
      continue;
    }
    seg.start_s = tr.time_s[first];
    seg.end_s = tr.time_s[last] + Ts;
    const int n = last - first + 1;
    const int window = std::max(1, std::min(n, static_cast<int>(std::lround(s.offset_window_s / Ts))));
    double off = 0;
    int settled_from = -1;
    for (int k = first; k <= last; ++k) {
      const Eigen::VectorXd e = (tr.y.row(k) - tr.setpoint.row(k)).transpose();
      seg.iae += e.cwiseAbs().sum() * Ts;
      seg.ise += e.squaredNorm() * Ts;
      if (k > last - window) off += e.mean();
      if (e.cwiseAbs().maxCoeff() <= s.settling_band) {
        if (settled_from < 0) settled_from = k;
      } else {
        settled_from = -1;
      }
    }
    seg.rmse = std::sqrt(seg.ise / (Ts * n * seg.setpoint.size()));
    seg.offset = off / window;
    seg.settling_time_s = settled_from >= 0 ? tr.time_s[settled_from] - seg.start_s : kNaN;
    sum_abs_all += seg.iae;
    sum_sq_all += seg.ise;
    n_all += n * static_cast<int>(seg.setpoint.size());
    m.max_abs_offset = std::max(m.max_abs_offset, std::abs(seg.offset));
    m.segments.push_back(seg);
  }
  m.iae = sum_abs_all;
  m.ise = sum_sq_all;
  m.rmse = n_all > 0 ? std::sqrt(sum_sq_all / (Ts * n_all)) : kNaN;

  std::vector<double> times;
  std::vector<double> iters;
  for (int k = 0; k < T; ++k) {
    for (Eigen::Index j = 0; j < tr.u.cols(); ++j) {
      const double tol = 1e-9 * (1.0 + std::abs(u_max[j] - u_min[j]));
      if (tr.u(k, j) < u_min[j] - tol || tr.u(k, j) > u_max[j] + tol) {
        ++m.input_bound_violations;
        break;
      }
    }
    if (tr.segment[k] < 0) continue;
    const double de = (tr.y_hat.row(k) - tr.y.row(k)).cwiseAbs().maxCoeff();
    est_sq += (tr.y_hat.row(k) - tr.y.row(k)).squaredNorm();
    n_est += static_cast<int>(tr.y.cols());
    m.estimation_max_abs = std::max(m.estimation_max_abs, de);
    if (!std::isnan(tr.solve_time_s[k])) {
      ++m.solves;
      times.push_back(tr.solve_time_s[k]);
      iters.push_back(tr.iterations[k]);
      m.iterations_max = std::max(m.iterations_max, tr.iterations[k]);
      const bool usable = tr.status[k] == MpcSolveStatus::kSolved || tr.status[k] == MpcSolveStatus::kAcceptable;
      if (!usable) {
        ++m.failures;
        const std::string name = ToString(tr.status[k]);
        auto it = std::find_if(m.failures_by_status.begin(), m.failures_by_status.end(),
                               [&](const auto& p) { return p.first == name; });
        if (it == m.failures_by_status.end()) {
          m.failures_by_status.emplace_back(name, 1);
        } else {
          ++it->second;
        }
      }
      if (tr.fallback[k]) ++m.fallbacks;
    }
  }
  // The per-sample fault flags over every completed sample (the observer runs before the start too).
  for (int k = 0; k < T; ++k) {
    if (static_cast<std::size_t>(k) < tr.observer_failed.size() && tr.observer_failed[k]) ++m.observer_failures;
    if (static_cast<std::size_t>(k) < tr.input_replaced.size() && tr.input_replaced[k]) ++m.input_replacements;
  }
  m.estimation_rmse = n_est > 0 ? std::sqrt(est_sq / n_est) : kNaN;
  m.solve_time_median_s = Quantile(times, 0.5);
  m.solve_time_p95_s = Quantile(times, 0.95);
  m.solve_time_max_s = times.empty() ? kNaN : *std::max_element(times.begin(), times.end());
  m.iterations_median = Quantile(iters, 0.5);
  return m;
}

}  // namespace issmpc

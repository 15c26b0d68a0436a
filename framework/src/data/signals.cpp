#include "issmpc/signals.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

#include "issmpc/text.h"

namespace issmpc {
namespace {}  // namespace

std::string MprsOptions::Validate() const {
  if (level_min.size() == 0 || level_max.size() == 0) {
    return "MPRS level_min and level_max need one value per input (level_min has " + std::to_string(level_min.size()) +
           ", level_max has " + std::to_string(level_max.size()) + ")";
  }
  if (level_min.size() != level_max.size()) {
    return "MPRS level_min has " + std::to_string(level_min.size()) + " values but level_max has " +
           std::to_string(level_max.size()) + " (one per input)";
  }
  for (Eigen::Index i = 0; i < level_min.size(); ++i) {
    const std::string idx = "[" + std::to_string(i) + "]";
    if (!std::isfinite(level_min(i))) return "MPRS level_min" + idx + " = " + Num(level_min(i)) + " is not finite";
    if (!std::isfinite(level_max(i))) return "MPRS level_max" + idx + " = " + Num(level_max(i)) + " is not finite";
    if (level_max(i) < level_min(i)) {
      return "MPRS level_max" + idx + " = " + Num(level_max(i)) + " is below level_min" + idx + " = " +
             Num(level_min(i)) + " (need level_max >= level_min)";
    }
  }
  if (hold_min_samples < 1) {
    return "MPRS hold_min_samples = " + std::to_string(hold_min_samples) + " must be >= 1";
  }
  if (hold_max_samples < hold_min_samples) {
    return "MPRS hold_max_samples = " + std::to_string(hold_max_samples) +
           " is below hold_min_samples = " + std::to_string(hold_min_samples) +
           " (need hold_max_samples >= hold_min_samples)";
  }
  return {};
}

Eigen::MatrixXd MakeMprs(const MprsOptions& options, int num_samples, Rng* rng) {
  const std::string error = options.Validate();
  if (!error.empty()) throw std::invalid_argument(error);
  if (num_samples < 1) {
    throw std::invalid_argument("MPRS num_samples = " + std::to_string(num_samples) + " must be >= 1");
  }
  if (rng == nullptr) throw std::invalid_argument("MakeMprs: rng must not be null");
  const Eigen::Index n_u = options.level_min.size();
  Eigen::MatrixXd u(num_samples, n_u);
  // Channels are generated one after the other from the same stream, each with its own switching
  // instants, so the channels switch independently (a common switching grid would correlate them).
  for (Eigen::Index j = 0; j < n_u; ++j) {
    int k = 0;
    while (k < num_samples) {
      const double level = rng->Uniform(options.level_min(j), options.level_max(j));
      const int hold = static_cast<int>(rng->UniformInt(options.hold_min_samples, options.hold_max_samples));
      const int end = std::min(num_samples, k + hold);
      u.col(j).segment(k, end - k).setConstant(level);
      k = end;
    }
  }
  return u;
}

Eigen::MatrixXd MakeStep(const Eigen::VectorXd& before, const Eigen::VectorXd& after, int step_sample,
                         int num_samples) {
  if (before.size() != after.size()) {
    throw std::invalid_argument("step signal: 'before' has " + std::to_string(before.size()) +
                                " values but 'after' has " + std::to_string(after.size()) + " (one per input)");
  }
  if (num_samples < 0)
    throw std::invalid_argument("step signal: num_samples = " + std::to_string(num_samples) + " must be >= 0");
  const int k_step = std::clamp(step_sample, 0, num_samples);
  Eigen::MatrixXd u(num_samples, before.size());
  if (k_step > 0) u.topRows(k_step).rowwise() = before.transpose();
  if (num_samples - k_step > 0) u.bottomRows(num_samples - k_step).rowwise() = after.transpose();
  return u;
}

Eigen::MatrixXd MakeConstant(const Eigen::VectorXd& value, int num_samples) {
  if (num_samples < 0) {
    throw std::invalid_argument("constant signal: num_samples = " + std::to_string(num_samples) + " must be >= 0");
  }
  Eigen::MatrixXd u(num_samples, value.size());
  if (num_samples > 0) u.rowwise() = value.transpose();
  return u;
}

}  // namespace issmpc

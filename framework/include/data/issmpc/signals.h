#pragma once
// Excitation signals for identification experiments. All are deterministic for a given seed.
#include <cstdint>
#include <string>

#include <Eigen/Core>

#include "issmpc/rng.h"

namespace issmpc {

/// Multilevel pseudo-random signal (MPRS): piecewise-constant levels drawn uniformly in
/// [level_min, level_max] (per input channel), each held for a number of samples drawn uniformly in
/// [hold_min_samples, hold_max_samples]. Defaults per docs/paper-notes.md#mprs-holds (holds of 30–100 samples).
struct MprsOptions {
  Eigen::VectorXd level_min;   ///< per input, physical units
  Eigen::VectorXd level_max;   ///< per input, physical units, >= level_min
  int hold_min_samples = 30;   ///< >= 1
  int hold_max_samples = 100;  ///< >= hold_min_samples
  /// Empty string when valid, else what is wrong.
  std::string Validate() const;
};

/// T × n_u MPRS. Channels switch independently. Throws std::invalid_argument if the options are invalid.
Eigen::MatrixXd MakeMprs(const MprsOptions& options, int num_samples, Rng* rng);
/// T × n_u signal equal to `before` for k < step_sample and `after` from step_sample on.
Eigen::MatrixXd MakeStep(const Eigen::VectorXd& before, const Eigen::VectorXd& after, int step_sample, int num_samples);
/// T × n_u constant signal.
Eigen::MatrixXd MakeConstant(const Eigen::VectorXd& value, int num_samples);

}  // namespace issmpc

#pragma once
// Sampled simulation of a plant: the one place where the sampling convention lives.
// Convention (docs/paper-notes.md#sampling-convention): y(k) is the output at t_k = k·Ts; u(k) is then held over [t_k,
// t_{k+1}).
#include <string>
#include <vector>

#include <Eigen/Core>

#include "issmpc/plant.h"
#include "issmpc/rng.h"

namespace issmpc {

/// Additive zero-mean Gaussian measurement noise, physical units (docs/paper-notes.md#noise-variance: std 0.02 on
/// the recorded input in mL/s and on the measured pH). Empty vectors mean no noise.
struct MeasurementNoise {
  std::vector<double> input_std;   ///< per input; added to the *recorded* input, the plant gets the clean one
  std::vector<double> output_std;  ///< per output; added to the measured output
};

/// One sampled run.
struct SampledRun {
  Eigen::MatrixXd u_applied;   ///< T × n_u, the input the plant received
  Eigen::MatrixXd u_recorded;  ///< T × n_u, u_applied plus input noise (what a data set records)
  Eigen::MatrixXd y_clean;     ///< T × n_y, noise-free plant output
  Eigen::MatrixXd y_measured;  ///< T × n_y, y_clean plus output noise
  int samples_completed = 0;   ///< rows that are valid (T unless the plant failed)
  PlantResult result;          ///< ok, or what failed and when
};

/// Replays `u` (T × n_u) through `plant` from its current state at `sample_time_s`. Noise is drawn
/// from `rng` (input noise then output noise, sample by sample) when `noise` is given.
/// On a plant failure the run stops; rows before the failure are kept and `result` says why.
SampledRun SimulateSampled(Plant& plant, const Eigen::MatrixXd& u, double sample_time_s,
                           const MeasurementNoise* noise = nullptr, Rng* rng = nullptr);

}  // namespace issmpc

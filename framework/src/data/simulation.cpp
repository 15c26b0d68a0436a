#include "issmpc/simulation.h"

#include <stdexcept>
#include <string>

namespace issmpc {

SampledRun SimulateSampled(Plant& plant, const Eigen::MatrixXd& u, double sample_time_s, const MeasurementNoise* noise,
                           Rng* rng) {
  const int T = static_cast<int>(u.rows());
  const int nu = plant.num_inputs(), ny = plant.num_outputs();
  if (u.cols() != nu) {
    throw std::invalid_argument("input sequence has " + std::to_string(u.cols()) + " column(s), the plant takes " +
                                std::to_string(nu));
  }
  if (!(sample_time_s > 0.0))
    throw std::invalid_argument("sample time must be > 0 s, got " + std::to_string(sample_time_s));
  if (noise && !rng) throw std::logic_error("SimulateSampled: noise given without a random number generator");
  const bool in_noise = noise && !noise->input_std.empty();
  const bool out_noise = noise && !noise->output_std.empty();
  if (in_noise && static_cast<int>(noise->input_std.size()) != nu)
    throw std::invalid_argument("input noise needs one std per input");
  if (out_noise && static_cast<int>(noise->output_std.size()) != ny)
    throw std::invalid_argument("output noise needs one std per output");

  SampledRun run;
  run.u_applied = u;
  run.u_recorded = u;
  run.y_clean.setZero(T, ny);
  run.y_measured.setZero(T, ny);
  for (int k = 0; k < T; ++k) {
    // y(k) = g(x(t_k)); then u(k) is held over [t_k, t_k + Ts).
    const Eigen::VectorXd y = plant.Output();
    run.y_clean.row(k) = y.transpose();
    run.y_measured.row(k) = y.transpose();
    if (in_noise)
      for (int j = 0; j < nu; ++j) run.u_recorded(k, j) += rng->Normal(0.0, noise->input_std[j]);
    if (out_noise)
      for (int j = 0; j < ny; ++j) run.y_measured(k, j) += rng->Normal(0.0, noise->output_std[j]);
    run.samples_completed = k + 1;
    if (k + 1 < T) {
      PlantResult r = plant.Advance(u.row(k).transpose(), sample_time_s);
      if (!r.ok()) {
        run.result = r;
        break;
      }
    }
  }
  if (run.result.ok()) run.result.time_s = plant.time_s();
  return run;
}

}  // namespace issmpc

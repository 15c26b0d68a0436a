#pragma once
// The trainer tests' identification target: a known δISS LSTM (the "teacher", n_x = 3 by default,
// so an LSTM of the same size can fit it exactly) forced by piecewise-constant random inputs (levels
// in [−1, 1] held 10–30 samples), optionally with a little output noise. Everything is seeded; the
// random numbers are drawn in a fixed order (per experiment: the input, then its noise), so a test's
// numbers depend only on the recipe it asks for.
#include <cstdint>

#include "issmpc/certificate.h"
#include "issmpc/dataset.h"
#include "issmpc/lstm.h"
#include "issmpc/rng.h"

namespace issmpc::test {

/// A random LSTM (n_u = n_y = 1) shrunk by 0.9 until r1, r2 < −0.1 (δISS with margin), at most 80
/// times. With `random_output_bias` its output bias is drawn from U(−0.3, 0.3) (stream 5 of `seed`).
inline LstmModel TeacherNetwork(int nx, std::uint64_t seed, bool random_output_bias = true) {
  LstmModel m = LstmModel::Random(nx, 1, 1, seed, 1.0);
  if (random_output_bias) {
    Rng rng(seed, 5);
    m.b_y(0) = rng.Uniform(-0.3, 0.3);
  }
  for (int k = 0; k < 80; ++k) {
    const LstmCertificate c = Certify(m, 1.0);
    if (c.r1 < -0.1 && c.r2 < -0.1) break;
    m.W *= 0.9;
    m.U *= 0.9;
    m.b *= 0.9;
  }
  return m;
}

/// One experiment of `samples` samples: the input, the teacher's free response from rest and, with
/// noise_std > 0, y = y_clean + N(0, noise_std²) noise (y_clean is then kept).
inline Experiment TeacherExperiment(const LstmModel& teacher, int samples, double noise_std, Rng& rng) {
  Experiment ex;
  ex.u.resize(samples, 1);
  for (int k = 0; k < samples;) {
    const int hold = static_cast<int>(rng.UniformInt(10, 30));
    const double level = rng.Uniform(-1.0, 1.0);
    for (int j = 0; j < hold && k < samples; ++j, ++k) ex.u(k, 0) = level;
  }
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(teacher.nx());
  ex.y = teacher.Simulate(ex.u, zero, zero);
  if (noise_std > 0) {
    ex.y_clean = ex.y;
    for (int k = 0; k < samples; ++k) ex.y(k, 0) += rng.Normal(0.0, noise_std);
  }
  return ex;
}

/// What TeacherDataset draws.
struct TeacherRecipe {
  int nx = 3;                       ///< teacher size
  std::uint64_t teacher_seed = 11;  ///< TeacherNetwork's seed
  bool random_output_bias = true;   ///< see TeacherNetwork
  int samples = 300;                ///< per experiment
  double noise_std = 0.0;           ///< output noise (the teacher's output spans about ±0.1)
  std::uint64_t data_seed = 2024;   ///< Rng(data_seed, 1) draws the experiments
  /// The default recipe for a teacher of size nx and experiments of `samples` samples.
  static TeacherRecipe Of(int nx, int samples) {
    TeacherRecipe r;
    r.nx = nx;
    r.samples = samples;
    return r;
  }
};

/// 3 training, 1 validation, 1 test experiment (in this order); sample time 1 s; u already in
/// [−1, 1], y normalised on the training split.
inline Dataset TeacherDataset(const TeacherRecipe& recipe) {
  Dataset d;
  d.sample_time_s = 1.0;
  const LstmModel teacher = TeacherNetwork(recipe.nx, recipe.teacher_seed, recipe.random_output_bias);
  Rng rng(recipe.data_seed, 1);
  for (int e = 0; e < 3; ++e) d.train.push_back(TeacherExperiment(teacher, recipe.samples, recipe.noise_std, rng));
  d.validation.push_back(TeacherExperiment(teacher, recipe.samples, recipe.noise_std, rng));
  d.test.push_back(TeacherExperiment(teacher, recipe.samples, recipe.noise_std, rng));
  d.FitNormalization(Eigen::VectorXd::Constant(1, -1.0), Eigen::VectorXd::Constant(1, 1.0));
  return d;
}

}  // namespace issmpc::test

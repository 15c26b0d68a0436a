#include "check_util.h"

#include <cstring>

#include "issmpc/rng.h"
#include "issmpc/text.h"

namespace issmpc::conformance {

Eigen::MatrixXd StepSequence(const Eigen::VectorXd& lo, const Eigen::VectorXd& hi, int samples, std::uint64_t seed,
                             std::uint64_t stream) {
  Eigen::MatrixXd u(samples, lo.size());
  Rng rng(seed, stream);
  for (Eigen::Index c = 0; c < lo.size(); ++c) {
    for (int k = 0; k < samples;) {
      const int hold = static_cast<int>(rng.UniformInt(5, 15));
      const double level = rng.Uniform(lo[c], hi[c]);
      for (int j = 0; j < hold && k < samples; ++j, ++k) u(k, c) = level;
    }
  }
  return u;
}

bool BitEqual(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  if (a.rows() != b.rows() || a.cols() != b.cols()) return false;
  return a.size() == 0 || std::memcmp(a.data(), b.data(), sizeof(double) * static_cast<std::size_t>(a.size())) == 0;
}

std::string VectorText(const Eigen::VectorXd& v) {
  std::string s = "[";
  for (Eigen::Index i = 0; i < v.size(); ++i) s += (i ? ", " : "") + Num(v[i]);
  return s + "]";
}

}  // namespace issmpc::conformance

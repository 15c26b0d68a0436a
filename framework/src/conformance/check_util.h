#pragma once
// Helpers shared by the plant, observer and trainer checks (internal to the conformance layer).
#include <cstdint>
#include <string>

#include <Eigen/Core>

namespace issmpc::conformance {

/// A piecewise-constant excitation: `samples` rows, one column per channel, each level drawn
/// uniformly in [lo, hi] of its channel and held 5–15 samples, from Rng(seed, stream) (issmpc/rng.h:
/// the same numbers on every machine).
Eigen::MatrixXd StepSequence(const Eigen::VectorXd& lo, const Eigen::VectorXd& hi, int samples, std::uint64_t seed,
                             std::uint64_t stream);

/// Same size and the same bits in every entry (what "deterministic" means: docs/architecture.md).
bool BitEqual(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b);

/// "[1.5, -2]" for messages (6 significant digits).
std::string VectorText(const Eigen::VectorXd& v);

}  // namespace issmpc::conformance

#pragma once
// Helpers shared by the plant, observer and trainer checks (internal to the conformance layer).
#include <cstdint>
#include <exception>
#include <string>

#include <Eigen/Core>

#include "issmpc/conformance.h"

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

/// Runs `call` into *result; an exception is a failure naming `what` (outcomes are values, not
/// exceptions: docs/writing-a-plugin.md). Returns whether the call returned.
template <class Result, class Call>
bool NoThrow(const Call& call, const std::string& what, CheckContext* ctx, Result* result) {
  try {
    *result = call();
    return true;
  } catch (const std::exception& e) {
    ctx->Expect(false, what + " threw: " + e.what());
  } catch (...) {
    ctx->Expect(false, what + " threw a non-standard exception");
  }
  return false;
}

}  // namespace issmpc::conformance

// The mpc_solver conformance checks (docs/writing-a-plugin.md, "Conformance").
#include "checks.h"

namespace issmpc::conformance {

std::vector<ConformanceCheck> MpcSolverChecks() { return {}; }

}  // namespace issmpc::conformance

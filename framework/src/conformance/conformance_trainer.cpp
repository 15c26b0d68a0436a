// The trainer conformance checks (docs/writing-a-plugin.md, "Conformance").
#include "checks.h"

namespace issmpc::conformance {

std::vector<ConformanceCheck> TrainerChecks() { return {}; }

}  // namespace issmpc::conformance

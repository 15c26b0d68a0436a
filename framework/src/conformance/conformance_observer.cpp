// The observer conformance checks (docs/writing-a-plugin.md, "Conformance").
#include "checks.h"

namespace issmpc::conformance {

std::vector<ConformanceCheck> ObserverChecks() { return {}; }

}  // namespace issmpc::conformance

// The plant conformance checks (docs/writing-a-plugin.md, "Conformance").
#include "checks.h"

namespace issmpc::conformance {

std::vector<ConformanceCheck> PlantChecks() { return {}; }

}  // namespace issmpc::conformance

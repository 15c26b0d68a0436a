#pragma once
// The check lists of each category (internal to the conformance layer; conformance.cpp serves them
// through ConformanceChecks). One file per category: conformance_<category>.cpp.
#include <vector>

#include "issmpc/conformance.h"

namespace issmpc::conformance {

std::vector<ConformanceCheck> MpcSolverChecks();
std::vector<ConformanceCheck> PlantChecks();
std::vector<ConformanceCheck> ObserverChecks();
std::vector<ConformanceCheck> TrainerChecks();
std::vector<ConformanceCheck> ModelChecks();

}  // namespace issmpc::conformance

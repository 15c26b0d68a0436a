#pragma once
// Framework-internal, not installed: the fault injection of the robustness tests
// (tests/robustness/divergence_test.cpp) into a TrainingProblem. Plugins never see it; the tests that
// use it get framework/src/model on their include path (tests/CMakeLists.txt).
#include "issmpc/trainer.h"

namespace issmpc::internal {

/// Reaches into TrainingProblem's private state (a friend of it).
struct TrainingProblemAccess {
  /// From the `evaluation`-th evaluation of the training loss on (1-based; a call of Loss,
  /// SmoothedLoss, ExperimentLoss or ExperimentResiduals counts as one), every training loss, gradient
  /// and residual is NaN, as if the iterates had diverged. 0 (the default) = never. The validation
  /// split is untouched. Throws std::invalid_argument if `evaluation` < 0.
  static void InjectNonFiniteLossFrom(TrainingProblem* problem, long long evaluation);
  /// Training-loss evaluations of `problem` so far (the counter InjectNonFiniteLossFrom compares with).
  static long long LossEvaluations(const TrainingProblem& problem);
};

namespace testing {
inline void InjectNonFiniteLossFrom(TrainingProblem* problem, long long evaluation) {
  TrainingProblemAccess::InjectNonFiniteLossFrom(problem, evaluation);
}
inline long long LossEvaluations(const TrainingProblem& problem) {
  return TrainingProblemAccess::LossEvaluations(problem);
}
}  // namespace testing

}  // namespace issmpc::internal

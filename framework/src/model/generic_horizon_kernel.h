#pragma once
// Framework-internal (not installed): the horizon kernel a model class has when it brings none of its
// own (RecurrentModel::DoMakeHorizonKernel's default, horizon_kernel.cpp).
#include <memory>

#include "issmpc/model.h"

namespace issmpc {

/// A kernel on `model`'s Step and StepJacobians (no second-order part: the MPC is Gauss–Newton only);
/// the model must outlive it.
std::unique_ptr<ModelHorizonKernel> MakeGenericHorizonKernel(const RecurrentModel& model, int max_stages);

}  // namespace issmpc

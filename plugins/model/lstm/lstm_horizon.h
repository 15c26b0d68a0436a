#pragma once
// The LSTM's MPC horizon kernel (issmpc/model.h, ModelHorizonKernel): eq. (model:lstm) stage by stage
// on raw arrays, with the adjoint (vector–Jacobian product) and the exact second directional
// derivatives by forward-over-adjoint on dual numbers (docs/models.md#control). Internal to the lstm
// model plugin.
#include <memory>

#include "issmpc/lstm.h"
#include "issmpc/model.h"

namespace issmpc_lstm_plugin {

/// A kernel over `model` (kept by reference: it must outlive the kernel) for up to `max_stages`.
std::unique_ptr<issmpc::ModelHorizonKernel> MakeLstmHorizonKernel(const issmpc::LstmModel& model, int max_stages);

}  // namespace issmpc_lstm_plugin

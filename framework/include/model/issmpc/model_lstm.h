#pragma once
// The paper's LSTM behind the model seam, seen as the LSTM class itself: for code that needs the
// LSTM's own weights (the observer of Prop. 3, the LSTM's certificate figures) given a RecurrentModel
// of class "lstm" (the `lstm` model plugin, whose θ is LstmModel's layout).
#include <string>

#include "issmpc/lstm.h"
#include "issmpc/model.h"

namespace issmpc {

/// Whether `model` is of the class "lstm" (RecurrentModel::class_name()).
bool IsLstm(const RecurrentModel& model);
/// The LstmModel with `model`'s weights (an exact copy through θ). Throws std::invalid_argument
/// naming the class when `model` is not an LSTM.
LstmModel LstmModelOf(const RecurrentModel& model);

}  // namespace issmpc

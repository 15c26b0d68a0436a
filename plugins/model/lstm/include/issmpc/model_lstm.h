#pragma once
// The paper's LSTM behind the model seam (the `lstm` model plugin, whose θ is LstmModel's layout), and
// back: for code that needs the LSTM's own weights (the observer of Prop. 3, the LSTM's certificate
// figures, the ceres trainer's epigraph form of the δISS penalty) given a RecurrentModel of class
// "lstm", and for code that has an LstmModel and needs the seam (tests, the LSTM's model file).
#include <memory>

#include "issmpc/lstm.h"
#include "issmpc/model.h"
#include "issmpc/plugin.h"

namespace issmpc {

/// The name of the LSTM's model plugin: the model file's "class".
inline constexpr char kLstmClass[] = "lstm";

/// Whether `model` is of the class "lstm" (RecurrentModel::class_name()).
bool IsLstm(const RecurrentModel& model);
/// The LstmModel with `model`'s weights (an exact copy through θ). Throws std::invalid_argument
/// naming the class when `model` is not an LSTM.
LstmModel LstmModelOf(const RecurrentModel& model);
/// `model` behind the model seam, exactly as the `lstm` plugin makes it (the same class, θ copied).
std::unique_ptr<RecurrentModel> MakeLstmRecurrentModel(const LstmModel& model);
/// The `lstm` plugin's descriptor and factory: what its module registers (a registry of one's own
/// may add them too, PluginRegistry::Add).
PluginDescriptor LstmPluginDescriptor();
PluginFactory LstmPluginFactory();

}  // namespace issmpc

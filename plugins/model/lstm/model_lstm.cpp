// model_lstm.h: an LSTM model of the seam as the LSTM class itself, through θ (the lstm plugin's θ is
// LstmModel::GetParams's layout, so the copy is exact).
#include "issmpc/model_lstm.h"

#include <stdexcept>

namespace issmpc {

bool IsLstm(const RecurrentModel& model) { return model.class_name() == kLstmClass; }

LstmModel LstmModelOf(const RecurrentModel& model) {
  if (!IsLstm(model)) {
    throw std::invalid_argument("LstmModelOf: the model is of class '" + model.class_name() + "', not 'lstm'");
  }
  const ModelShape& shape = model.shape();
  LstmModel m(shape.layers.at(0), shape.nu, shape.ny);
  if (m.num_params() != model.num_params()) {
    throw std::logic_error("LstmModelOf: the lstm model has " + std::to_string(model.num_params()) +
                           " parameters, LstmModel " + std::to_string(m.num_params()));
  }
  Eigen::VectorXd theta(model.num_params());
  model.GetParams(theta);
  m.SetParams(theta.data());
  return m;
}

}  // namespace issmpc

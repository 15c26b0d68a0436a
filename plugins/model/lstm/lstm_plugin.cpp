// The `lstm` model plugin: registers the paper's LSTM behind the model seam, whose code is the class
// library of this folder (issmpc/model_lstm.h, lstm_recurrent_model.cpp).
#include "issmpc/model_lstm.h"
#include "issmpc/plugin.h"

ISSMPC_PLUGIN_ENTRY(registrar) { registrar.AddFactory(issmpc::LstmPluginDescriptor(), issmpc::LstmPluginFactory()); }

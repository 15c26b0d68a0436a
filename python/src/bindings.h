#pragma once
// The Python module issmpc._issmpc (pybind11): the framework's seams seen from Python. Each
// Bind…() adds one layer's classes and functions; the pure-Python package python/issmpc/ wraps
// them (docs/python.md). Arrays are NumPy float64; Eigen ↔ NumPy conversions copy only where a
// C++ object must own its data (pybind11/eigen.h).
#include <pybind11/pybind11.h>

#include <Eigen/Core>
#include <string>

#include "issmpc/error.h"
#include "issmpc/options.h"
#include "issmpc/plugin.h"

namespace issmpc_python {

/// The module's plugin registry: the build's plugin folder, then $ISSMPC_PLUGIN_PATH, loaded once.
issmpc::PluginRegistry& Registry();

/// A plugin's options from a Python mapping (values: numbers, bools, strings or lists of them),
/// typed and checked against the plugin's schema like a scenario's (InputError naming `where` and
/// the key otherwise); absent keys take their defaults.
issmpc::Options OptionsFromDict(issmpc::PluginCategory category, const std::string& name, const pybind11::dict& options,
                                const std::string& where);

/// InputError unless `got` = `want` entries (sizes the model fixes: state_dim, n_u, n_y).
inline void CheckSize(const char* what, Eigen::Index got, Eigen::Index want) {
  if (got != want) {
    throw issmpc::InputError(std::string(what) + " has " + std::to_string(got) + " entries; the model needs " +
                             std::to_string(want));
  }
}
/// CheckSize, and InputError unless every entry is finite.
template <class Vector>
void CheckVector(const char* what, const Vector& v, Eigen::Index want) {
  CheckSize(what, v.size(), want);
  if (!v.allFinite()) throw issmpc::InputError(std::string(what) + " is not finite");
}

void BindCore(pybind11::module_& m);     // errors, plugins, version
void BindModel(pybind11::module_& m);    // model files, certificate, free run, step and Jacobians
void BindPlant(pybind11::module_& m);    // plant plugins
void BindControl(pybind11::module_& m);  // observers, the MPC controller
void BindRun(pybind11::module_& m);      // scenarios and sweeps

}  // namespace issmpc_python

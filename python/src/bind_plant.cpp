// issmpc._issmpc.Plant: any plant plugin (issmpc/plant.h) by name with its options.
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include <Eigen/Core>
#include <cmath>
#include <memory>
#include <string>

#include "bindings.h"
#include "issmpc/error.h"
#include "issmpc/plant.h"
#include "issmpc/simulation.h"

namespace py = pybind11;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace issmpc_python {
namespace {

struct PyPlant {
  std::string name;
  std::unique_ptr<issmpc::Plant> plant;
};

py::dict ResultDict(const issmpc::PlantResult& r) {
  py::dict d;
  d["ok"] = r.ok();
  d["status"] = issmpc::ToString(r.status);
  d["message"] = r.message;
  d["time_s"] = r.time_s;
  return d;
}

void CheckInput(const PyPlant& p, const VectorXd& u, const char* what) {
  if (u.size() != p.plant->num_inputs()) {
    throw issmpc::InputError(std::string(what) + " has " + std::to_string(u.size()) + " entries; plant '" + p.name +
                             "' has " + std::to_string(p.plant->num_inputs()) + " input(s)");
  }
}

/// The Python class issmpc._issmpc.Plant.
using PyPlantClass = py::class_<PyPlant>;

/// The plant's names, units and input range (PlantInfo), read-only.
void DefInfo(PyPlantClass& c) {
  c.def_property_readonly("name", [](const PyPlant& p) { return p.name; })
      .def_property_readonly("input_names", [](const PyPlant& p) { return p.plant->info().input_names; })
      .def_property_readonly("input_units", [](const PyPlant& p) { return p.plant->info().input_units; })
      .def_property_readonly("output_names", [](const PyPlant& p) { return p.plant->info().output_names; })
      .def_property_readonly("output_units", [](const PyPlant& p) { return p.plant->info().output_units; })
      .def_property_readonly("state_names", [](const PyPlant& p) { return p.plant->info().state_names; })
      .def_property_readonly("input_min", [](const PyPlant& p) { return p.plant->info().input_min; })
      .def_property_readonly("input_max", [](const PyPlant& p) { return p.plant->info().input_max; })
      .def_property_readonly("parameter_names", [](const PyPlant& p) { return p.plant->info().parameter_names; });
}

/// The plant's state: its steady state, reset, advance over a time, output, state and time.
void DefState(PyPlantClass& c) {
  c.def(
       "steady_state",
       [](const PyPlant& p, const VectorXd& u) {
         CheckInput(p, u, "u");
         VectorXd x;
         const issmpc::PlantResult r = p.plant->SteadyState(u, &x);
         if (!r.ok()) throw issmpc::InputError("plant '" + p.name + "': no steady state under u: " + r.message);
         return x;
       },
       py::arg("u"), "The steady state under the constant input u; InputError (the plant's reason) when there is none.")
      .def(
          "reset", [](PyPlant& p, const VectorXd& x, double t) { return ResultDict(p.plant->Reset(x, t)); },
          py::arg("state"), py::arg("time_s") = 0.0, "Sets the state; a dict ok, status, message, time_s.")
      .def(
          "advance",
          [](PyPlant& p, const VectorXd& u, double duration_s) {
            CheckInput(p, u, "u");
            issmpc::PlantResult r;
            {
              py::gil_scoped_release release;
              r = p.plant->Advance(u, duration_s);
            }
            return ResultDict(r);
          },
          py::arg("u"), py::arg("duration_s"),
          "Integrates under the constant input u for duration_s; a failure is a status (dict ok, status, message, "
          "time_s).")
      .def(
          "output",
          [](const PyPlant& p) {
            if (!p.plant->has_state()) throw issmpc::InputError("plant '" + p.name + "' has no state: reset it first");
            return VectorXd(p.plant->Output());
          },
          "y of the current state.")
      .def_property_readonly("state", [](const PyPlant& p) { return VectorXd(p.plant->state()); })
      .def_property_readonly("time_s", [](const PyPlant& p) { return p.plant->time_s(); });
}

/// The plant's parameters (PlantInfo::parameter_names), read and changed.
void DefParameters(PyPlantClass& c) {
  c.def(
       "parameter", [](const PyPlant& p, const std::string& name) { return p.plant->Parameter(name); }, py::arg("name"))
      .def(
          "set_parameter",
          [](PyPlant& p, const std::string& name, double v) { return ResultDict(p.plant->SetParameter(name, v)); },
          py::arg("name"), py::arg("value"), "Changes a parameter (parameter_names); a refused value is a status.");
}

/// A replay of an input sequence sampled at a sample time.
void DefReplay(PyPlantClass& c) {
  c.def(
      "simulate",
      [](PyPlant& p, const MatrixXd& u, double sample_time_s) {
        if (u.cols() != p.plant->num_inputs()) {
          throw issmpc::InputError("u must have shape (T, " + std::to_string(p.plant->num_inputs()) + "), got (" +
                                   std::to_string(u.rows()) + ", " + std::to_string(u.cols()) + ")");
        }
        if (!(sample_time_s > 0) || !std::isfinite(sample_time_s)) {
          throw issmpc::InputError("sample_time_s must be a finite number > 0");
        }
        if (!p.plant->has_state()) throw issmpc::InputError("plant '" + p.name + "' has no state: reset it first");
        issmpc::SampledRun run;
        {
          py::gil_scoped_release release;
          run = issmpc::SimulateSampled(*p.plant, u, sample_time_s);
        }
        py::dict d = ResultDict(run.result);
        d["y"] = MatrixXd(run.y_clean.topRows(run.samples_completed));
        d["samples_completed"] = run.samples_completed;
        return d;
      },
      py::arg("u"), py::arg("sample_time_s"),
      "Replays u (T × n_u) from the current state, y(k) sampled before u(k) is applied; a dict y, "
      "samples_completed and the status (the rows before a failure are kept).");
}

}  // namespace

void BindPlant(py::module_& m) {
  PyPlantClass c(m, "Plant", "A plant plugin (physical units), created by name with its options");
  c.def(py::init([](const std::string& name, const py::dict& options) {
          auto p = std::make_unique<PyPlant>();
          p->name = name;
          p->plant = Registry().Create<issmpc::Plant>(
              name, OptionsFromDict(issmpc::PluginCategory::kPlant, name, options, "issmpc.Plant('" + name + "')"));
          return p;
        }),
        py::arg("name"), py::arg("options") = py::dict());
  DefInfo(c);
  DefState(c);
  DefParameters(c);
  DefReplay(c);
}

}  // namespace issmpc_python

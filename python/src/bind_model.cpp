// issmpc._issmpc.Model: a model file of any class (issmpc/model_file.h) and its network.
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include <Eigen/Core>
#include <cmath>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>

#include "bindings.h"
#include "issmpc/error.h"
#include "issmpc/model_file.h"
#include "issmpc/mpc.h"
#include "python_model.h"

namespace py = pybind11;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace issmpc_python {
namespace {

/// Writes the issmpc-model format whatever format the model was read from (docs/python.md).
void SaveGeneric(PyModel* pm, const std::string& path) {
  const std::string read_as = pm->file.format;
  pm->file.format = "issmpc-model";
  try {
    issmpc::SaveAnyModelFile(pm->file, path);
  } catch (...) {
    pm->file.format = read_as;
    throw;
  }
  pm->file.format = read_as;
}

/// The model's certificate; InputError when its class offers none.
issmpc::ModelCertificate CertificateOf(const PyModel& pm, double u_max) {
  const std::string lacks = pm.file.model->Lacks(issmpc::ModelCapability::kCertificate, "certify");
  if (!lacks.empty()) throw issmpc::InputError(lacks);
  return pm.file.model->Certify(u_max);
}

/// What `issmpc certify --json FILE` prints for this model (a JSON object as text).
std::string CertificateText(const PyModel& pm, double u_max) {
  if (!(u_max > 0) || !std::isfinite(u_max)) throw issmpc::InputError("certify: u_max must be a finite number > 0");
  const issmpc::ModelCertificate c = CertificateOf(pm, u_max);
  nlohmann::json figures = nlohmann::json::parse(c.json);
  figures["class"] = pm.file.model_class;
  return figures.dump(2);
}

py::dict CertificateSummary(const PyModel& pm, double u_max) {
  if (!(u_max > 0) || !std::isfinite(u_max)) throw issmpc::InputError("certify: u_max must be a finite number > 0");
  const issmpc::ModelCertificate c = CertificateOf(pm, u_max);
  py::dict residuals;
  for (Eigen::Index i = 0; i < c.residuals.size(); ++i) residuals[py::str(c.residual_names[i])] = c.residuals[i];
  py::dict d;
  d["iss"] = c.iss;
  d["delta_iss"] = c.delta_iss;
  d["residuals"] = residuals;
  d["u_max"] = c.u_max;
  return d;
}

py::dict NormalizationDict(const issmpc::Normalization& n) {
  py::dict d;
  d["u_min"] = n.u_min;
  d["u_max"] = n.u_max;
  d["y_min"] = n.y_min;
  d["y_max"] = n.y_max;
  return d;
}

MatrixXd AsMatrix(const MatrixXd& a, Eigen::Index cols, const char* what) {
  if (a.cols() != cols) {
    throw issmpc::InputError(std::string(what) + " must have " + std::to_string(cols) +
                             " column(s) (one per channel), got " + std::to_string(a.cols()) + " (shape (T, " +
                             std::to_string(cols) + "))");
  }
  if (!a.allFinite()) throw issmpc::InputError(std::string(what) + " is not finite");
  return a;
}

/// The Python class issmpc._issmpc.Model.
using PyModelClass = py::class_<PyModel, std::shared_ptr<PyModel>>;

/// load, from_json, save: the model file (issmpc/model_file.h).
void DefFiles(PyModelClass& c) {
  c.def_static(
       "load",
       [](const std::string& path) { return std::make_shared<PyModel>(issmpc::LoadAnyModelFile(path, Registry())); },
       py::arg("path"), "Reads a model file (issmpc-lstm or issmpc-model); InputError names the file and field.")
      .def_static(
          "from_json",
          [](const std::string& text, const std::string& source) {
            return std::make_shared<PyModel>(issmpc::ParseAnyModelFile(text, source, Registry()));
          },
          py::arg("text"), py::arg("source") = "<string>", "Parses a model file's text (source names it in messages).")
      .def(
          "save", [](PyModel& pm, const std::string& path) { SaveGeneric(&pm, path); }, py::arg("path"),
          "Writes the issmpc-model format atomically, with its certificate (u_max = 1).");
}

/// The model file's data and the network's sizes, read-only.
void DefProperties(PyModelClass& c) {
  c.def_property_readonly("model_class", [](const PyModel& pm) { return pm.file.model_class; })
      .def_property_readonly("format", [](const PyModel& pm) { return pm.file.format; })
      .def_property_readonly("layers", [](const PyModel& pm) { return pm.file.model->shape().layers; })
      .def_property_readonly("nu", [](const PyModel& pm) { return pm.file.model->nu(); })
      .def_property_readonly("ny", [](const PyModel& pm) { return pm.file.model->ny(); })
      .def_property_readonly("state_dim", [](const PyModel& pm) { return pm.file.model->state_dim(); })
      .def_property_readonly("num_params", [](const PyModel& pm) { return pm.file.model->num_params(); })
      .def_property_readonly("sample_time_s", [](const PyModel& pm) { return pm.file.sample_time_s; })
      .def_property_readonly("input_names", [](const PyModel& pm) { return pm.file.input_names; })
      .def_property_readonly("output_names", [](const PyModel& pm) { return pm.file.output_names; })
      .def_property_readonly("metadata", [](const PyModel& pm) { return pm.file.metadata; })
      .def_property_readonly("normalization",
                             [](const PyModel& pm) { return NormalizationDict(pm.file.normalization); });
}

/// θ in the class's order, and the model file's weights object.
void DefParameters(PyModelClass& c) {
  c.def_property(
       "params",
       [](const PyModel& pm) {
         VectorXd theta(pm.file.model->num_params());
         pm.file.model->GetParams(theta);
         return theta;
       },
       [](PyModel& pm, const VectorXd& theta) {
         CheckVector("params", theta, pm.file.model->num_params());
         pm.file.model->SetParams(theta);
       },
       "θ in the class's documented order (docs/models.md)")
      .def(
          "weights_json", [](const PyModel& pm) { return pm.file.model->WeightsJson(); },
          "The model file's \"weights\" object as JSON text.");
}

/// The class's certificate, as `issmpc certify` reports it.
void DefCertificate(PyModelClass& c) {
  c.def("certificate_json", &CertificateText, py::arg("u_max") = 1.0,
        "What `issmpc certify --json` prints for this model, as JSON text.")
      .def("certificate_summary", &CertificateSummary, py::arg("u_max") = 1.0,
           "iss, delta_iss, the residuals by name (negative: the condition holds), u_max.");
}

/// The free run on normalised inputs.
void DefFreeRun(PyModelClass& c) {
  c.def(
      "simulate_normalized",
      [](const PyModel& pm, const MatrixXd& u, const VectorXd& chi0) {
        const auto& model = *pm.file.model;
        CheckVector("chi0", chi0, model.state_dim());
        const MatrixXd uu = AsMatrix(u, model.nu(), "u");
        py::gil_scoped_release release;
        return MatrixXd(model.Simulate(uu, chi0));
      },
      py::arg("u"), py::arg("chi0"), "Free run on normalised inputs u (T × n_u): y (T × n_y), y(k) = g(χ(k)).");
}

/// The model file's normalisation of u and y and its inverse.
void DefNormalization(PyModelClass& c) {
  c.def(
       "normalize_u",
       [](const PyModel& pm, const MatrixXd& u) {
         return MatrixXd(pm.file.normalization.NormalizeU(AsMatrix(u, pm.file.model->nu(), "u")));
       },
       py::arg("u"))
      .def(
          "denormalize_u",
          [](const PyModel& pm, const MatrixXd& u) {
            return MatrixXd(pm.file.normalization.DenormalizeU(AsMatrix(u, pm.file.model->nu(), "u")));
          },
          py::arg("u_n"))
      .def(
          "normalize_y",
          [](const PyModel& pm, const MatrixXd& y) {
            return MatrixXd(pm.file.normalization.NormalizeY(AsMatrix(y, pm.file.model->ny(), "y")));
          },
          py::arg("y"))
      .def(
          "denormalize_y",
          [](const PyModel& pm, const MatrixXd& y) {
            return MatrixXd(pm.file.normalization.DenormalizeY(AsMatrix(y, pm.file.model->ny(), "y")));
          },
          py::arg("y_n"));
}

/// One step χ⁺ = f(χ, u), its Jacobians, the output y = g(χ) and the steady state.
void DefStepping(PyModelClass& c) {
  c.def(
       "step",
       [](const PyModel& pm, const VectorXd& chi, const VectorXd& u) {
         const auto& model = *pm.file.model;
         CheckVector("chi", chi, model.state_dim());
         CheckVector("u", u, model.nu());
         VectorXd next(model.state_dim());
         model.Step(chi, u, next);
         return next;
       },
       py::arg("chi"), py::arg("u"), "χ⁺ = f(χ, u) (normalised u).")
      .def(
          "step_jacobians",
          [](const PyModel& pm, const VectorXd& chi, const VectorXd& u) {
            const auto& model = *pm.file.model;
            CheckVector("chi", chi, model.state_dim());
            CheckVector("u", u, model.nu());
            VectorXd next(model.state_dim());
            MatrixXd a(model.state_dim(), model.state_dim()), b(model.state_dim(), model.nu());
            model.StepJacobians(chi, u, next, a, b);
            return py::make_tuple(next, a, b);
          },
          py::arg("chi"), py::arg("u"), "(χ⁺, ∂χ⁺/∂χ, ∂χ⁺/∂u).")
      .def(
          "output",
          [](const PyModel& pm, const VectorXd& chi) {
            const auto& model = *pm.file.model;
            CheckVector("chi", chi, model.state_dim());
            VectorXd y(model.ny());
            model.Output(chi, y);
            return y;
          },
          py::arg("chi"), "y = g(χ) (normalised).")
      .def(
          "steady_state",
          [](const PyModel& pm, const VectorXd& u) {
            CheckVector("u", u, pm.file.model->nu());
            const issmpc::SteadyStateResult r = issmpc::SolveSteadyState(*pm.file.model, u);
            if (!r.ok()) throw issmpc::InputError("no steady state of the model under u: " + r.message);
            return r.chi;
          },
          py::arg("u"), "The model's steady state χ̄ under the constant normalised input u.");
}

}  // namespace

void BindModel(py::module_& m) {
  PyModelClass c(m, "Model", "A recurrent network of any model class with its model file's data");
  DefFiles(c);
  DefProperties(c);
  DefParameters(c);
  DefCertificate(c);
  DefFreeRun(c);
  DefNormalization(c);
  DefStepping(c);
}

}  // namespace issmpc_python

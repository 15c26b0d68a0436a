// issmpc._issmpc.Observer and .Mpc: an observer plugin and the receding-horizon controller
// (issmpc/observer.h, issmpc/mpc.h) for a Model, stepped from Python.
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include <Eigen/Core>
#include <chrono>
#include <limits>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "bindings.h"
#include "issmpc/error.h"
#include "issmpc/mpc.h"
#include "issmpc/observer.h"
#include "python_model.h"

namespace py = pybind11;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using VectorRef = Eigen::Ref<const VectorXd>;

namespace issmpc_python {
namespace {

struct PyObserver {
  std::shared_ptr<PyModel> model;
  std::string name;
  std::unique_ptr<issmpc::Observer> observer;
  VectorXd u_n, y_n;  // work buffers of the physical update

  const char* UpdateNormalized(const VectorRef& u, const VectorRef& y) {
    CheckSize("u", u.size(), model->file.model->nu());
    CheckSize("y", y.size(), model->file.model->ny());
    u_n = u;
    y_n = y;
    return issmpc::ToString(observer->Update(u_n, y_n).status);
  }
};

struct PyMpc {
  std::shared_ptr<PyModel> model;
  std::unique_ptr<issmpc::MpcSolver> solver;
  std::unique_ptr<issmpc::MpcController> controller;
  issmpc::MpcStepRecord record;
  VectorXd chi, setpoint_n, setpoint_phys, u_phys;
  bool has_setpoint = false;

  /// Moves the target when the (normalised) set-point changed since the last step.
  void UseSetpoint() {
    try {
      controller->SetSetpoint(setpoint_n);
    } catch (const issmpc::InputError&) {
      throw;
    } catch (const std::runtime_error& e) {  // no equilibrium: the reachable range, as the message says
      throw issmpc::InputError(std::string("Mpc: set-point out of the model's reach: ") + e.what());
    }
    has_setpoint = true;
  }
  const VectorXd& StepNormalized(const VectorRef& chi_hat, const VectorRef& y_bar_n) {
    CheckVector("chi_hat", chi_hat, model->file.model->state_dim());
    CheckVector("setpoint", y_bar_n, model->file.model->ny());
    if (!has_setpoint || y_bar_n != setpoint_n) {
      has_setpoint = false;  // until the new target exists: a refused set-point is never steered to
      setpoint_n = y_bar_n;
      UseSetpoint();
    }
    chi = chi_hat;
    py::gil_scoped_release release;
    controller->Step(chi, &record);
    return record.u;
  }
  const VectorXd& Step(const VectorRef& chi_hat, const VectorRef& y_bar) {
    CheckVector("setpoint", y_bar, model->file.model->ny());
    const issmpc::Normalization& norm = model->file.normalization;
    if (!has_setpoint || setpoint_phys.size() != y_bar.size() || y_bar != setpoint_phys) {
      setpoint_phys = y_bar;
      norm.NormalizeY(setpoint_phys, &setpoint_n);
      has_setpoint = false;
    }
    StepNormalized(chi_hat, setpoint_n);
    norm.DenormalizeU(record.u, &u_phys);
    return u_phys;
  }
};

/// A diagonal weight from None (the default), one number (for all) or one per entry.
MatrixXd Diagonal(const std::optional<std::vector<double>>& d, int n, const char* what) {
  if (!d) return {};
  if (d->size() != 1 && static_cast<int>(d->size()) != n) {
    throw issmpc::InputError(std::string(what) + " has " + std::to_string(d->size()) + " entries; give 1 or " +
                             std::to_string(n));
  }
  VectorXd v(n);
  for (int i = 0; i < n; ++i) v[i] = (*d)[d->size() == 1 ? 0 : static_cast<std::size_t>(i)];
  return v.asDiagonal();
}

/// Physical bounds (None: none/default) into normalised ones through `normalize`.
template <class F>
VectorXd Bound(const std::optional<VectorXd>& v, int n, const char* what, F normalize) {
  if (!v) return {};
  CheckSize(what, v->size(), n);
  VectorXd out;
  normalize(*v, &out);
  return out;
}

std::unique_ptr<PyMpc> MakeMpc(std::shared_ptr<PyModel> model, const std::string& solver,
                               const py::dict& solver_options, int horizon_steps,
                               const std::optional<std::vector<double>>& q_diagonal,
                               const std::optional<std::vector<double>>& r_diagonal,
                               const std::optional<VectorXd>& u_min, const std::optional<VectorXd>& u_max,
                               const std::optional<VectorXd>& output_min, const std::optional<VectorXd>& output_max,
                               int max_iterations, double max_solve_time_s, double tolerance) {
  if (!model) throw issmpc::InputError("Mpc: model must be an issmpc.Model");
  const issmpc::RecurrentModel& net = *model->file.model;
  const issmpc::Normalization& norm = model->file.normalization;
  if (horizon_steps < 1 || horizon_steps > 10000) {  // the scenario key mpc.horizon_steps' range
    throw issmpc::InputError("Mpc: horizon_steps = " + std::to_string(horizon_steps) + ": allowed 1 to 10000");
  }
  issmpc::MpcSettings s;
  s.horizon_steps = horizon_steps;
  s.Q = Diagonal(q_diagonal, net.state_dim(), "q_diagonal");
  s.R = Diagonal(r_diagonal, net.nu(), "r_diagonal");
  auto nu_map = [&](const VectorXd& a, VectorXd* b) { norm.NormalizeU(a, b); };
  auto ny_map = [&](const VectorXd& a, VectorXd* b) { norm.NormalizeY(a, b); };
  s.u_min = Bound(u_min, net.nu(), "u_min", nu_map);
  s.u_max = Bound(u_max, net.nu(), "u_max", nu_map);
  const double inf = std::numeric_limits<double>::infinity();
  if (output_min || output_max) {
    s.y_min = output_min ? Bound(output_min, net.ny(), "output_min", ny_map) : VectorXd::Constant(net.ny(), -inf);
    s.y_max = output_max ? Bound(output_max, net.ny(), "output_max", ny_map) : VectorXd::Constant(net.ny(), inf);
  }
  issmpc::MpcSolverBudget budget;
  budget.max_iterations = max_iterations;
  budget.max_time_s = max_solve_time_s;
  budget.tolerance = tolerance;
  const std::string bad = budget.Validate();
  if (!bad.empty()) throw issmpc::InputError("Mpc: " + bad);
  auto p = std::make_unique<PyMpc>();
  p->model = std::move(model);
  p->solver = Registry().Create<issmpc::MpcSolver>(
      solver, OptionsFromDict(issmpc::PluginCategory::kMpcSolver, solver, solver_options,
                              "issmpc.Mpc(solver='" + solver + "')"));
  if (s.y_min.size() > 0) {
    const std::string refusal = p->solver->CheckConstraintSupport(net.ny() * horizon_steps);
    if (!refusal.empty()) throw issmpc::InputError("Mpc: output bounds: " + refusal);
  }
  p->controller = std::make_unique<issmpc::MpcController>(net, s, p->solver.get(), budget);
  return p;
}

py::dict RecordDict(const issmpc::MpcStepRecord& r) {
  py::dict d;
  d["u_normalized"] = r.u;
  d["status"] = issmpc::ToString(r.status);
  d["fallback"] = r.fallback;
  d["iterations"] = r.iterations;
  d["objective"] = r.objective;
  d["solve_time_s"] = r.solve_time_s;
  d["message"] = r.message;
  return d;
}

void BindObserver(py::module_& m) {
  py::class_<PyObserver>(m, "Observer", "An observer plugin designed for a Model (normalised units inside)")
      .def(py::init([](const std::string& name, std::shared_ptr<PyModel> model, const std::optional<VectorXd>& chi0,
                       const py::dict& options) {
             if (!model) throw issmpc::InputError("Observer: model must be an issmpc.Model");
             auto o = std::make_unique<PyObserver>();
             o->model = std::move(model);
             o->name = name;
             o->observer = Registry().Create<issmpc::Observer>(
                 name,
                 OptionsFromDict(issmpc::PluginCategory::kObserver, name, options, "issmpc.Observer('" + name + "')"));
             const int n = o->model->file.model->state_dim();
             const VectorXd start = chi0 ? *chi0 : VectorXd::Zero(n);
             CheckSize("chi0", start.size(), n);
             const issmpc::ObserverResult r = o->observer->Initialize(*o->model->file.model, start);
             if (!r.ok()) {
               throw issmpc::InputError("observer '" + name + "' refused the model (" + issmpc::ToString(r.status) +
                                        "): " + r.message);
             }
             return o;
           }),
           py::arg("name"), py::arg("model"), py::arg("chi0") = py::none(), py::arg("options") = py::dict())
      .def("update_normalized", &PyObserver::UpdateNormalized, py::arg("u_n"), py::arg("y_n"),
           "χ̂(k) → χ̂(k+1) from the normalised u(k) and measurement y_m(k); the status ('ok', or why the estimate was "
           "kept).")
      .def(
          "update",
          [](PyObserver& o, const VectorRef& u, const VectorRef& y) {
            const issmpc::Normalization& norm = o.model->file.normalization;
            CheckSize("u", u.size(), o.model->file.model->nu());
            CheckSize("y", y.size(), o.model->file.model->ny());
            VectorXd un, yn;
            norm.NormalizeU(VectorXd(u), &un);
            norm.NormalizeY(VectorXd(y), &yn);
            return o.UpdateNormalized(un, yn);
          },
          py::arg("u"), py::arg("y"), "update_normalized from physical u(k) and y_m(k).")
      .def(
          "reset",
          [](PyObserver& o, const VectorXd& chi0) {
            const issmpc::ObserverResult r = o.observer->Reset(chi0);
            if (!r.ok()) throw issmpc::InputError("observer reset: " + r.message);
          },
          py::arg("chi0"))
      .def(
          "enable_output_disturbance",
          [](PyObserver& o) { return std::string(issmpc::ToString(o.observer->EnableOutputDisturbance().status)); },
          "Offset-free: the observer estimates an output disturbance itself ('ok'), or 'not_applicable'.")
      .def_property_readonly("output_disturbance",
                             [](const PyObserver& o) { return VectorXd(o.observer->output_disturbance()); })
      .def_property_readonly("state", [](const PyObserver& o) { return VectorXd(o.observer->state()); })
      .def_property_readonly("output", [](const PyObserver& o) { return VectorXd(o.observer->output()); })
      .def_property_readonly("name", [](const PyObserver& o) { return o.name; });
}

void BindMpc(py::module_& m) {
  py::class_<PyMpc>(m, "Mpc", "The receding-horizon MPC of the paper on a Model, with any solver plugin")
      .def(py::init(&MakeMpc), py::arg("model"), py::arg("solver") = "ipopt", py::arg("solver_options") = py::dict(),
           py::arg("horizon_steps") = 10, py::arg("q_diagonal") = py::none(), py::arg("r_diagonal") = py::none(),
           py::arg("u_min") = py::none(), py::arg("u_max") = py::none(), py::arg("output_min") = py::none(),
           py::arg("output_max") = py::none(), py::arg("max_iterations") = issmpc::MpcSolverBudget{}.max_iterations,
           py::arg("max_solve_time_s") = issmpc::MpcSolverBudget{}.max_time_s,
           py::arg("tolerance") = issmpc::MpcSolverBudget{}.tolerance)
      .def(
          "step",
          [](PyMpc& p, const VectorRef& chi_hat, const VectorRef& setpoint) {
            return VectorXd(p.Step(chi_hat, setpoint));
          },
          py::arg("chi_hat"), py::arg("setpoint"),
          "One receding-horizon step: the physical input u(k) for the estimate χ̂(k) and the physical set-point. "
          "A solve that is not usable is a status (last['fallback']): the previous plan's next move is applied.")
      .def(
          "step_normalized",
          [](PyMpc& p, const VectorRef& chi_hat, const VectorRef& setpoint_n) {
            p.setpoint_phys.resize(0);  // the physical cache no longer describes the set-point
            return VectorXd(p.StepNormalized(chi_hat, setpoint_n));
          },
          py::arg("chi_hat"), py::arg("setpoint_n"), "step() in normalised units.")
      .def(
          "set_output_disturbance",
          [](PyMpc& p, const VectorXd& d_hat_n) {
            CheckVector("d_hat", d_hat_n, p.model->file.model->ny());
            if (!p.has_setpoint) throw issmpc::InputError("set_output_disturbance: step once (a set-point) first");
            std::string msg;
            const auto st = p.controller->SetOutputDisturbance(d_hat_n, &msg);
            return st == issmpc::EquilibriumResult::Status::kFound ? std::string("found") : msg;
          },
          py::arg("d_hat_n"), "Offset-free: the target for ȳ − d̂ (normalised); 'found', or why the target stays.")
      .def(
          "_cxx_step_times_ns",
          [](PyMpc& p, const VectorXd& chi_hat, const VectorXd& setpoint, int repetitions) {
            // The same step() as from Python (physical set-point, the same controller), timed in a C++
            // loop: benchmarks/python_mpc_step.py compares the two to measure the binding's overhead.
            if (repetitions < 1) throw issmpc::InputError("repetitions must be >= 1");
            VectorXd times(repetitions);
            for (int i = 0; i < repetitions; ++i) {
              const auto t0 = std::chrono::steady_clock::now();
              const VectorXd& u = p.Step(chi_hat, setpoint);
              const auto t1 = std::chrono::steady_clock::now();
              if (!u.allFinite()) throw std::runtime_error("non-finite input");
              times[i] = static_cast<double>(std::chrono::duration_cast<std::chrono::nanoseconds>(t1 - t0).count());
            }
            return times;
          },
          py::arg("chi_hat"), py::arg("setpoint"), py::arg("repetitions"))
      .def_property_readonly(
          "last", [](const PyMpc& p) { return RecordDict(p.record); },
          "What the last step did: u_normalized, status, fallback, iterations, objective, "
          "solve_time_s, message.")
      .def_property_readonly("plan", [](const PyMpc& p) { return VectorXd(p.controller->plan()); })
      .def_property_readonly("equilibrium", [](const PyMpc& p) {
        const issmpc::ModelEquilibrium& e = p.controller->equilibrium();
        py::dict d;
        d["u"] = e.u;
        d["chi"] = e.chi;
        d["y"] = e.y;
        return d;
      });
}

}  // namespace

void BindControl(py::module_& m) {
  BindObserver(m);
  BindMpc(m);
}

}  // namespace issmpc_python

// issmpc._issmpc: the module entry, the plugin registry, options from Python mappings, errors.
#include <dlfcn.h>
#include <pybind11/stl.h>

#include <cstdlib>
#include <filesystem>
#include <map>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "bindings.h"
#include "issmpc/error.h"
#include "issmpc/version.h"

namespace py = pybind11;

namespace issmpc_python {

namespace {
/// The plugin folder of an installed package (pip install): lib/issmpc/plugins next to this module's
/// file, as `cmake --install` lays it out; "" in a build tree, where it does not exist.
std::string PackagePluginFolder() {
  Dl_info info{};
  if (::dladdr(reinterpret_cast<void*>(&PackagePluginFolder), &info) == 0 || info.dli_fname == nullptr) return "";
  const std::filesystem::path folder = std::filesystem::path(info.dli_fname).parent_path() / "lib/issmpc/plugins";
  std::error_code ec;
  return std::filesystem::is_directory(folder, ec) ? folder.string() : "";
}
}  // namespace

issmpc::PluginRegistry& Registry() {
  static issmpc::PluginRegistry* reg = [] {
    auto* r = new issmpc::PluginRegistry();  // never destroyed: plugin objects may outlive the module's teardown
    const std::string installed = PackagePluginFolder();
    if (installed.empty()) {
      r->LoadFolder(ISSMPC_PYTHON_PLUGIN_DIR, "the issmpc build's plugin folder");
    } else {
      r->LoadFolder(installed, "the installed package's plugin folder");
    }
    if (const char* env = std::getenv("ISSMPC_PLUGIN_PATH")) {
      std::stringstream folders(env);
      for (std::string f; std::getline(folders, f, ':');) {
        if (!f.empty()) r->LoadFolder(f, "ISSMPC_PLUGIN_PATH");
      }
    }
    return r;
  }();
  return *reg;
}

namespace {

/// One scalar as the scenario loader would have read it from YAML.
std::string ScalarText(const py::handle& v, const std::string& where) {
  if (py::isinstance<py::bool_>(v)) return v.cast<bool>() ? "true" : "false";
  if (py::isinstance<py::int_>(v)) return py::str(v).cast<std::string>();
  if (py::isinstance<py::float_>(v)) return py::repr(v).cast<std::string>();  // repr round-trips a double
  if (py::isinstance<py::str>(v)) return v.cast<std::string>();
  // NumPy scalars and other numbers: through float() when they have it.
  if (py::hasattr(v, "__float__") && !py::hasattr(v, "__len__")) {
    return py::repr(py::float_(py::reinterpret_borrow<py::object>(v))).cast<std::string>();
  }
  throw issmpc::InputError(where + ": a " + py::str(v.get_type().attr("__name__")).cast<std::string>() +
                           " is not an option value (allowed: a number, a bool, a string, or a list of them)");
}

}  // namespace

issmpc::Options OptionsFromDict(issmpc::PluginCategory category, const std::string& name, const py::dict& options,
                                const std::string& where) {
  const issmpc::PluginDescriptor& d = Registry().Descriptor(category, name);  // InputError naming the known ones
  std::map<std::string, issmpc::RawValue> raw;
  for (const auto& [key_obj, value] : options) {
    if (!py::isinstance<py::str>(key_obj)) throw issmpc::InputError(where + ": option names are strings");
    const auto key = key_obj.cast<std::string>();
    issmpc::RawValue r;
    r.location = where;
    if (py::isinstance<py::list>(value) || py::isinstance<py::tuple>(value) || py::hasattr(value, "tolist")) {
      py::object seq =
          py::hasattr(value, "tolist") ? value.attr("tolist")() : py::reinterpret_borrow<py::object>(value);
      if (py::isinstance<py::list>(seq) || py::isinstance<py::tuple>(seq)) {
        r.is_list = true;
        for (const auto& item : seq) r.items.push_back(ScalarText(item, r.location));
      } else {
        r.text = ScalarText(seq, r.location);
      }
    } else if (py::isinstance<py::dict>(value)) {
      r.is_map = true;
    } else {
      r.text = ScalarText(value, r.location);
    }
    raw[key] = std::move(r);
  }
  return issmpc::ParseOptions(d.options, raw, "options");
}

namespace {

py::object OptionValueToPython(const issmpc::OptionValue& v) {
  return std::visit([](const auto& x) -> py::object { return py::cast(x); }, v);
}

py::list PluginList() {
  py::list out;
  for (const issmpc::PluginDescriptor& d : Registry().List()) {
    py::list options;
    for (const issmpc::OptionSpec& o : d.options) {
      py::dict od;
      od["name"] = o.name;
      od["type"] = issmpc::ToString(o.type);
      od["default"] = o.required ? py::none() : OptionValueToPython(o.default_value);
      od["allowed"] = o.AllowedText();
      od["doc"] = o.doc;
      options.append(od);
    }
    py::dict pd;
    pd["category"] = issmpc::ToString(d.category);
    pd["name"] = d.name;
    pd["description"] = d.description;
    pd["options"] = options;
    out.append(pd);
  }
  return out;
}

void BindCoreImpl(py::module_& m) {
  // InputError → issmpc.InputError (a ValueError: bad input, with the framework's message).
  static py::exception<issmpc::InputError> input_error(m, "InputError", PyExc_ValueError);
  // pybind11's translator type takes the pointer by value.
  py::register_exception_translator([](std::exception_ptr p) {  // NOLINT(performance-unnecessary-value-param)
    try {
      if (p) std::rethrow_exception(p);
    } catch (const issmpc::InputError& e) {
      input_error(e.what());
    } catch (const std::invalid_argument& e) {  // the framework's checks of sizes and values: bad input too
      input_error(e.what());
    }
  });
  m.attr("__version__") = ISSMPC_VERSION_STRING;
  m.def("plugins", &PluginList,
        "Every loaded plugin: a list of dicts with category, name, description and options (name, type, default, "
        "allowed, doc), as `issmpc plugins --json`.");
  m.def(
      "plugin_load_problems",
      [] {
        std::vector<std::string> all = Registry().warnings();
        for (const auto& e : Registry().load_errors()) all.push_back(e);
        return all;
      },
      "Problems met while loading plugins (folders that do not exist, modules refused), one line each.");
}

}  // namespace

void BindCore(py::module_& m) { BindCoreImpl(m); }

}  // namespace issmpc_python

PYBIND11_MODULE(_issmpc, m) {
  m.doc() = "issmpc's C++ core (see the issmpc package and docs/python.md)";
  issmpc_python::BindCore(m);
  issmpc_python::BindModel(m);
  issmpc_python::BindPlant(m);
  issmpc_python::BindControl(m);
  issmpc_python::BindRun(m);
}

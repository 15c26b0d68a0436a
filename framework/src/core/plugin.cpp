#include "issmpc/plugin.h"

#include <dlfcn.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <mutex>

#include "issmpc/error.h"

namespace issmpc {
namespace fs = std::filesystem;

const char* ToString(PluginCategory category) {
  switch (category) {
    case PluginCategory::kPlant: return "plant";
    case PluginCategory::kTrainer: return "trainer";
    case PluginCategory::kObserver: return "observer";
    case PluginCategory::kMpcSolver: return "mpc_solver";
  }
  return "?";
}

const std::vector<PluginCategory>& AllPluginCategories() {
  static const std::vector<PluginCategory> all = {PluginCategory::kPlant, PluginCategory::kTrainer,
                                                  PluginCategory::kObserver, PluginCategory::kMpcSolver};
  return all;
}

struct PluginRegistry::Impl {
  struct Entry {
    PluginDescriptor descriptor;
    PluginFactory factory;
  };
  std::map<std::pair<int, std::string>, Entry> entries;
  std::vector<void*> handles;  // modules stay loaded for the life of the registry
};

PluginRegistry::PluginRegistry() : impl_(std::make_unique<Impl>()) {}
PluginRegistry::~PluginRegistry() {
  // Factories and descriptors hold code from the modules: drop them before unloading. Modules are
  // deliberately not dlclose()d: plugin objects may outlive the registry in user code.
  impl_->entries.clear();
}

std::vector<std::string> PluginRegistry::DefaultSearchPath() {
  std::vector<std::string> dirs;
  char buf[4096];
  const ssize_t n = ::readlink("/proc/self/exe", buf, sizeof(buf) - 1);
  if (n > 0) {
    buf[n] = '\0';
    const fs::path exe_dir = fs::path(buf).parent_path();
    dirs.push_back((exe_dir.parent_path() / ISSMPC_PLUGIN_SUBDIR).lexically_normal().string());
  }
  if (const char* env = std::getenv("ISSMPC_PLUGIN_PATH")) {
    std::string s = env;
    std::size_t start = 0;
    while (start <= s.size()) {
      const std::size_t end = s.find(':', start);
      const std::string d = s.substr(start, end == std::string::npos ? std::string::npos : end - start);
      if (!d.empty()) dirs.push_back(d);
      if (end == std::string::npos) break;
      start = end + 1;
    }
  }
  return dirs;
}

void PluginRegistry::LoadDefault() {
  for (const auto& d : DefaultSearchPath()) LoadFolder(d);
}

void PluginRegistry::LoadFolder(const std::string& folder) {
  std::error_code ec;
  if (!fs::is_directory(folder, ec)) return;
  std::vector<std::string> modules;
  for (const auto& e : fs::directory_iterator(folder, ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("issmpc_plugin_", 0) == 0 && e.path().extension() == ".so") modules.push_back(e.path().string());
  }
  std::sort(modules.begin(), modules.end());
  for (const auto& m : modules) LoadModule(m);
}

namespace {
class CollectingRegistrar : public Registrar {
 public:
  void AddFactory(PluginDescriptor descriptor, PluginFactory factory) override {
    items.emplace_back(std::move(descriptor), std::move(factory));
  }
  std::vector<std::pair<PluginDescriptor, PluginFactory>> items;
};

using RegisterFn = void (*)(Registrar&);

/// The module's registration function if its entry points match this framework, else null with the
/// reason in *why. Nothing of the module is called but the two functions that return its fingerprint
/// and framework version (both plain string literals, see ISSMPC_PLUGIN_ENTRY).
RegisterFn CheckedEntry(void* handle, const std::string& path, std::string* why) {
  using TextFn = const char* (*)();
  using IntFn = int (*)();
  auto fingerprint = reinterpret_cast<TextFn>(::dlsym(handle, "issmpc_plugin_abi_fingerprint"));
  auto version = reinterpret_cast<TextFn>(::dlsym(handle, "issmpc_plugin_framework_version"));
  auto reg = reinterpret_cast<RegisterFn>(::dlsym(handle, "issmpc_register_plugins"));
  const std::string self = std::string("this is issmpc ") + ISSMPC_VERSION_STRING + " with plugin ABI fingerprint " +
                           ISSMPC_PLUGIN_ABI + ": rebuild the module against this framework";
  const char* built_for = version ? version() : nullptr;
  const std::string module_version = built_for ? built_for : "?";
  if (!fingerprint && reg) {
    // Modules of issmpc versions before the fingerprint carried a hand-kept integer.
    auto integer_abi = reinterpret_cast<IntFn>(::dlsym(handle, "issmpc_plugin_abi_version"));
    *why = "plugin module " + path + " was built against issmpc " + module_version + " with the old integer plugin ABI" +
           (integer_abi ? " " + std::to_string(integer_abi()) : std::string()) + " and no ABI fingerprint, but " + self;
    return nullptr;
  }
  if (!fingerprint || !reg) {
    *why = "plugin module " + path +
           " has no issmpc entry point (issmpc_plugin_abi_fingerprint/issmpc_register_plugins); "
           "write one with ISSMPC_PLUGIN_ENTRY from issmpc/plugin.h";
    return nullptr;
  }
  const char* module_abi = fingerprint();
  if (module_abi == nullptr || std::string(module_abi) != ISSMPC_PLUGIN_ABI) {
    *why = "plugin module " + path + " was built against issmpc " + module_version + " with plugin ABI fingerprint " +
           (module_abi ? module_abi : "(null)") + " (other public headers), but " + self;
    return nullptr;
  }
  return reg;
}
}  // namespace

bool PluginRegistry::LoadModule(const std::string& path) {
  void* handle = ::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (!handle) {
    const char* err = ::dlerror();
    load_errors_.push_back("plugin module " + path + " cannot be loaded: " + (err ? err : "unknown error"));
    return false;
  }
  std::string why;
  const RegisterFn reg = CheckedEntry(handle, path, &why);
  if (!reg) {
    load_errors_.push_back(why);
    ::dlclose(handle);
    return false;
  }
  CollectingRegistrar r;
  try {
    reg(r);
  } catch (const std::exception& e) {
    load_errors_.push_back("plugin module " + path + " failed to register: " + e.what());
    return false;
  }
  for (auto& [d, f] : r.items) {
    const auto key = std::make_pair(static_cast<int>(d.category), d.name);
    auto it = impl_->entries.find(key);
    if (it != impl_->entries.end()) {
      load_errors_.push_back(std::string(ToString(d.category)) + " plugin '" + d.name + "' from " + path +
                             " ignored: already loaded from " + it->second.descriptor.module_path);
      continue;
    }
    d.module_path = path;
    impl_->entries[key] = {std::move(d), std::move(f)};
  }
  impl_->handles.push_back(handle);
  return true;
}

void PluginRegistry::Add(PluginDescriptor descriptor, PluginFactory factory) {
  const auto key = std::make_pair(static_cast<int>(descriptor.category), descriptor.name);
  if (descriptor.module_path.empty()) descriptor.module_path = "(built in)";
  impl_->entries[key] = {std::move(descriptor), std::move(factory)};
}

std::vector<PluginDescriptor> PluginRegistry::List() const {
  std::vector<PluginDescriptor> out;
  for (const auto& [k, e] : impl_->entries) out.push_back(e.descriptor);
  return out;
}

std::vector<std::string> PluginRegistry::Names(PluginCategory category) const {
  std::vector<std::string> out;
  for (const auto& [k, e] : impl_->entries)
    if (e.descriptor.category == category) out.push_back(e.descriptor.name);
  return out;
}

bool PluginRegistry::Has(PluginCategory category, const std::string& name) const {
  return impl_->entries.count({static_cast<int>(category), name}) != 0;
}

const PluginDescriptor& PluginRegistry::Descriptor(PluginCategory category, const std::string& name) const {
  auto it = impl_->entries.find({static_cast<int>(category), name});
  if (it == impl_->entries.end()) {
    const auto names = Names(category);
    std::string known;
    for (std::size_t i = 0; i < names.size(); ++i) known += (i ? ", " : "") + names[i];
    std::string msg = std::string("unknown ") + ToString(category) + " plugin '" + name + "' (known: " +
                      (known.empty() ? "none loaded" : known) + ")";
    const std::string near = ClosestName(name, names);
    if (!near.empty()) msg += "; did you mean '" + near + "'?";
    throw InputError(msg);
  }
  return it->second.descriptor;
}

std::unique_ptr<PluginObject> PluginRegistry::CreateObject(PluginCategory category, const std::string& name,
                                                           const Options& options) const {
  Descriptor(category, name);  // throws with the known names
  return impl_->entries.at({static_cast<int>(category), name}).factory(options);
}

}  // namespace issmpc

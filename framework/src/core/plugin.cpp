#include "issmpc/plugin.h"

#include <dlfcn.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <mutex>
#include <stdexcept>

#include "issmpc/error.h"
#include "issmpc/text.h"

namespace issmpc {
namespace fs = std::filesystem;

const char* ToString(PluginCategory category) {
  switch (category) {
    case PluginCategory::kPlant:
      return "plant";
    case PluginCategory::kTrainer:
      return "trainer";
    case PluginCategory::kObserver:
      return "observer";
    case PluginCategory::kMpcSolver:
      return "mpc_solver";
    case PluginCategory::kModel:
      return "model";
  }
  return "?";
}

const std::vector<PluginCategory>& AllPluginCategories() {
  static const std::vector<PluginCategory> all = {PluginCategory::kPlant, PluginCategory::kTrainer,
                                                  PluginCategory::kObserver, PluginCategory::kMpcSolver,
                                                  PluginCategory::kModel};
  return all;
}

struct PluginRegistry::Impl {
  struct Entry {
    PluginDescriptor descriptor;
    PluginFactory factory;
  };
  std::map<std::pair<int, std::string>, Entry> entries;
  std::vector<void*> handles;  // modules stay loaded for the life of the registry
  // Objects created per plugin (CreatedCount); pairs of a closed loop create them from threads.
  mutable std::mutex created_mutex;
  mutable std::map<std::pair<int, std::string>, std::size_t> created;
};

PluginRegistry::PluginRegistry() : impl_(std::make_unique<Impl>()) {}
PluginRegistry::~PluginRegistry() {
  // Factories and descriptors hold code from the modules: drop them before unloading. Modules are
  // deliberately not dlclose()d: plugin objects may outlive the registry in user code.
  impl_->entries.clear();
}

namespace {
const char* const kOriginExecutable = "next to the executable";
const char* const kOriginEnvironment = "ISSMPC_PLUGIN_PATH";

/// The default search path with where each folder came from: <exe>/../lib/issmpc/plugins, then each
/// ':'-separated entry of $ISSMPC_PLUGIN_PATH (empty entries skipped; an entry with ';' kept whole, so
/// the loader can warn about it).
std::vector<std::pair<std::string, std::string>> SearchEntries() {
  std::vector<std::pair<std::string, std::string>> dirs;
  char buf[4096];
  const ssize_t n = ::readlink("/proc/self/exe", buf, sizeof(buf) - 1);
  if (n > 0) {
    buf[n] = '\0';
    const fs::path exe_dir = fs::path(buf).parent_path();
    dirs.emplace_back((exe_dir.parent_path() / ISSMPC_PLUGIN_SUBDIR).lexically_normal().string(), kOriginExecutable);
  }
  if (const char* env = std::getenv("ISSMPC_PLUGIN_PATH")) {
    std::string s = env;
    std::size_t start = 0;
    while (start <= s.size()) {
      const std::size_t end = s.find(':', start);
      const std::string d = s.substr(start, end == std::string::npos ? std::string::npos : end - start);
      if (!d.empty()) dirs.emplace_back(d, kOriginEnvironment);
      if (end == std::string::npos) break;
      start = end + 1;
    }
  }
  return dirs;
}

/// The modules issmpc_plugin_*.so in `folder`, sorted.
std::vector<std::string> ModulesIn(const std::string& folder) {
  std::vector<std::string> modules;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(folder, ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("issmpc_plugin_", 0) == 0 && e.path().extension() == ".so") modules.push_back(e.path().string());
  }
  std::sort(modules.begin(), modules.end());
  return modules;
}

/// What is wrong with a search-path entry, "" when nothing is.
std::string FolderProblem(const std::string& folder, std::size_t num_modules) {
  std::error_code ec;
  if (folder.find(';') != std::string::npos) {
    return "contains ';': ISSMPC_PLUGIN_PATH separates folders with ':' "
           "(e.g. ISSMPC_PLUGIN_PATH=/a/plugins:/b/plugins)";
  }
  if (!fs::exists(folder, ec)) return "does not exist";
  if (!fs::is_directory(folder, ec)) {
    const std::string parent = fs::path(folder).parent_path().string();
    return "is a file, not a folder: the search path lists folders; give the folder that holds it ('" +
           (parent.empty() ? std::string(".") : parent) + "')";
  }
  if (num_modules == 0) return "holds no plugin module (issmpc_plugin_*.so)";
  return "";
}

/// Two spellings of one folder ("a/b", "a/b/", "./a/b") compare equal.
std::string SameFolderKey(const std::string& folder) {
  std::error_code ec;
  const fs::path p = fs::weakly_canonical(fs::path(folder), ec);
  return ec ? fs::path(folder).lexically_normal().string() : p.string();
}
}  // namespace

std::vector<std::string> PluginRegistry::DefaultSearchPath() {
  std::vector<std::string> dirs;
  for (const auto& [folder, origin] : SearchEntries()) dirs.push_back(folder);
  return dirs;
}

void PluginRegistry::LoadDefault() {
  for (const auto& [folder, origin] : SearchEntries()) LoadFolder(folder, origin);
}

void PluginRegistry::LoadFolder(const std::string& folder, const std::string& origin) {
  PluginSearchFolder record;
  record.folder = folder;
  record.origin = origin;
  std::error_code ec;
  const bool is_dir = fs::is_directory(folder, ec);
  for (const PluginSearchFolder& seen : search_path_) {
    if (is_dir && seen.problem.empty() && SameFolderKey(seen.folder) == SameFolderKey(folder)) {
      record.problem = "is already on the search path (as '" + seen.folder + "'): searched once";
      search_path_.push_back(record);
      return;
    }
  }
  const std::vector<std::string> modules = is_dir ? ModulesIn(folder) : std::vector<std::string>{};
  record.modules = static_cast<int>(modules.size());
  record.problem = FolderProblem(folder, modules.size());
  search_path_.push_back(record);
  for (const auto& m : modules) LoadModule(m);
}

std::vector<std::string> PluginRegistry::warnings() const {
  std::vector<std::string> out;
  for (const PluginSearchFolder& f : search_path_) {
    if (f.problem.empty()) continue;
    out.push_back("plugin folder '" + f.folder + "'" + (f.origin.empty() ? std::string() : " (" + f.origin + ")") +
                  " " + f.problem);
  }
  return out;
}

const PluginModuleRecord* PluginRegistry::Module(const std::string& path) const {
  for (const PluginModuleRecord& m : modules_)
    if (m.path == path) return &m;
  return nullptr;
}

namespace {
class CollectingRegistrar : public Registrar {
 public:
  explicit CollectingRegistrar(const PluginRegistry& registry) : registry_(registry) {}
  const PluginRegistry& registry() const override { return registry_; }
  void AddFactory(PluginDescriptor descriptor, PluginFactory factory) override {
    items.emplace_back(std::move(descriptor), std::move(factory));
  }
  std::vector<std::pair<PluginDescriptor, PluginFactory>> items;

 private:
  const PluginRegistry& registry_;
};

using RegisterFn = void (*)(Registrar&);
using TextFn = const char* (*)();

/// "this is issmpc <v> with plugin ABI fingerprint <f>: rebuild the module against this framework".
std::string ThisFramework() {
  return std::string("this is issmpc ") + ISSMPC_VERSION_STRING + " with plugin ABI fingerprint " + ISSMPC_PLUGIN_ABI +
         ": rebuild the module against this framework";
}

/// The refusal of a module that exports no fingerprint: one of an issmpc before the fingerprint (it
/// carried a hand-kept integer), or no issmpc module at all.
std::string NoFingerprint(void* handle, const std::string& path, bool has_register, const std::string& version) {
  if (!has_register) {
    return "plugin module " + path +
           " has no issmpc entry point (issmpc_plugin_abi_fingerprint/issmpc_register_plugins); "
           "write one with ISSMPC_PLUGIN_ENTRY from issmpc/plugin.h";
  }
  using IntFn = int (*)();
  auto integer_abi = reinterpret_cast<IntFn>(::dlsym(handle, "issmpc_plugin_abi_version"));
  return "plugin module " + path + " was built against issmpc " + version + " with the old integer plugin ABI" +
         (integer_abi ? " " + std::to_string(integer_abi()) : std::string()) + " and no ABI fingerprint, but " +
         ThisFramework();
}

/// The module's registration function if its entry points match this framework (same ABI
/// fingerprint, same framework version), else null with the reason in *why. What the module says it
/// was built against goes into *record. Nothing of the module is called but the two functions that
/// return its fingerprint and framework version (both plain string literals, see ISSMPC_PLUGIN_ENTRY).
RegisterFn CheckedEntry(void* handle, const std::string& path, PluginModuleRecord* record, std::string* why) {
  auto fingerprint = reinterpret_cast<TextFn>(::dlsym(handle, "issmpc_plugin_abi_fingerprint"));
  auto version = reinterpret_cast<TextFn>(::dlsym(handle, "issmpc_plugin_framework_version"));
  auto reg = reinterpret_cast<RegisterFn>(::dlsym(handle, "issmpc_register_plugins"));
  const char* built_for = version ? version() : nullptr;
  record->framework_version = built_for ? built_for : "";
  const std::string module_version = built_for ? built_for : "?";
  if (!fingerprint || !reg) {
    *why = NoFingerprint(handle, path, reg != nullptr, module_version);
    return nullptr;
  }
  const char* module_abi = fingerprint();
  record->abi_fingerprint = module_abi ? module_abi : "";
  if (module_abi == nullptr || std::string(module_abi) != ISSMPC_PLUGIN_ABI) {
    *why = "plugin module " + path + " was built against issmpc " + module_version + " with plugin ABI fingerprint " +
           (module_abi ? module_abi : "(null)") + " (other public headers), but " + ThisFramework();
    return nullptr;
  }
  if (!built_for || module_version != ISSMPC_VERSION_STRING) {
    // The fingerprint covers the version (cmake/issmpcAbi.cmake), so only a hand-written entry gets
    // here; the README promises that a module of another framework version is refused.
    *why = "plugin module " + path + " was built against issmpc " +
           (built_for ? module_version : std::string("(no issmpc_plugin_framework_version)")) +
           ", another framework version (with this framework's plugin ABI fingerprint), but " + ThisFramework();
    return nullptr;
  }
  return reg;
}

/// The first option of `d` whose default cannot be read back (DefaultValueProblem), as
/// "<category> plugin '<name>' option '<option>': default ... (allowed)", or "".
std::string SchemaProblem(const PluginDescriptor& d) {
  for (const OptionSpec& spec : d.options) {
    const std::string problem = DefaultValueProblem(spec);
    if (!problem.empty()) {
      return std::string(ToString(d.category)) + " plugin '" + d.name + "' option '" + spec.name + "': " + problem;
    }
  }
  return "";
}
}  // namespace

bool PluginRegistry::RegisterFromModule(const std::string& path, void (*reg)(Registrar&), PluginModuleRecord* record,
                                        std::string* why) {
  CollectingRegistrar r(*this);
  try {
    reg(r);
  } catch (const std::exception& e) {
    *why = "plugin module " + path + " failed to register: " + e.what();
    return false;
  } catch (...) {
    *why = "plugin module " + path + " failed to register: it threw something that is not a std::exception";
    return false;
  }
  for (const auto& [d, f] : r.items) {
    const std::string problem = SchemaProblem(d);
    if (problem.empty()) continue;
    *why = "plugin module " + path + " is refused: " + problem +
           ": a run's scenario.yaml writes every default and must read back; fix the schema and rebuild the module";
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
    record->plugins.push_back(std::string(ToString(d.category)) + " " + d.name);
    d.module_path = path;
    impl_->entries[key] = {std::move(d), std::move(f)};
  }
  return true;
}

bool PluginRegistry::LoadModule(const std::string& path) {
  PluginModuleRecord record;
  record.path = path;
  const auto refuse = [&](std::string why) {
    record.reason = why;
    load_errors_.push_back(std::move(why));
    modules_.push_back(std::move(record));
    return false;
  };
  void* handle = ::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (!handle) {
    const char* err = ::dlerror();
    return refuse("plugin module " + path + " cannot be loaded: " + (err ? err : "unknown error"));
  }
  std::string why;
  const RegisterFn reg = CheckedEntry(handle, path, &record, &why);
  if (!reg) {
    ::dlclose(handle);
    return refuse(why);
  }
  // From here on the module's code has run: it stays loaded even when refused (its static objects
  // may be referenced from what it registered).
  impl_->handles.push_back(handle);
  if (!RegisterFromModule(path, reg, &record, &why)) return refuse(why);
  record.loaded = true;
  modules_.push_back(std::move(record));
  return true;
}

void PluginRegistry::Add(PluginDescriptor descriptor, PluginFactory factory) {
  const std::string problem = SchemaProblem(descriptor);
  if (!problem.empty()) throw std::invalid_argument("PluginRegistry::Add: " + problem);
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

std::size_t PluginRegistry::CreatedCount(PluginCategory category, const std::string& name) const {
  const std::lock_guard<std::mutex> lock(impl_->created_mutex);
  auto it = impl_->created.find({static_cast<int>(category), name});
  return it == impl_->created.end() ? 0 : it->second;
}

std::string PluginRegistry::UnknownPluginMessage(PluginCategory category, const std::string& name) const {
  const auto names = Names(category);
  std::string msg = std::string("unknown ") + ToString(category) + " plugin '" + name +
                    "' (known: " + (names.empty() ? std::string("none loaded") : Join(names)) + ")";
  const std::string near = ClosestName(name, names);
  if (!near.empty()) msg += "; did you mean '" + near + "'?";
  // Where the loader looked and what it refused: a missing plugin is often a wrong path or a
  // module built against another framework.
  std::vector<std::string> folders;
  for (const PluginSearchFolder& f : search_path_) {
    folders.push_back(f.folder + (f.problem.empty() ? "" : " (" + f.problem + ")"));
  }
  if (!folders.empty()) msg += "; plugin folders searched: " + Join(folders);
  std::vector<std::string> refused;
  for (const PluginModuleRecord& m : modules_)
    if (!m.loaded) refused.push_back(m.reason);
  if (!refused.empty()) msg += "; refused: " + Join(refused, "; ");
  return msg;
}

const PluginDescriptor& PluginRegistry::Descriptor(PluginCategory category, const std::string& name) const {
  auto it = impl_->entries.find({static_cast<int>(category), name});
  if (it == impl_->entries.end()) throw InputError(UnknownPluginMessage(category, name));
  return it->second.descriptor;
}

std::unique_ptr<PluginObject> PluginRegistry::CreateObject(PluginCategory category, const std::string& name,
                                                           const Options& options) const {
  Descriptor(category, name);  // throws with the known names
  {
    const std::lock_guard<std::mutex> lock(impl_->created_mutex);
    ++impl_->created[{static_cast<int>(category), name}];
  }
  return impl_->entries.at({static_cast<int>(category), name}).factory(options);
}

}  // namespace issmpc

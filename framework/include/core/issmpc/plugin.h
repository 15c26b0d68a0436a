#pragma once
// The plugin seam. A plugin module is a shared library that exports three C symbols, written for it by
// ISSMPC_PLUGIN_ENTRY: issmpc_plugin_abi_fingerprint(), issmpc_plugin_framework_version() and
// issmpc_register_plugins(Registrar&). The loader compares the module's ABI fingerprint (a hash of
// the public headers it was compiled against, issmpc/version.h) with its own before it calls anything
// else, so a module built against other headers is refused with a message instead of crashing; a
// module of another framework version, or whose option schema has a default outside its own range,
// is refused too. The registry keeps a record of what it searched and loaded (search_path(),
// modules(), warnings()) for `issmpc plugins` and for the "unknown plugin" message.
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "issmpc/options.h"
#include "issmpc/version.h"

namespace issmpc {

enum class PluginCategory { kPlant, kTrainer, kObserver, kMpcSolver, kModel };
/// "plant", "trainer", "observer", "mpc_solver", "model".
const char* ToString(PluginCategory category);
/// All categories, in display order.
const std::vector<PluginCategory>& AllPluginCategories();

/// Base of every plugin object; category bases (Plant, ...) derive from it.
class PluginObject {
 public:
  virtual ~PluginObject() = default;
};

/// What a plugin says about itself.
struct PluginDescriptor {
  PluginCategory category = PluginCategory::kPlant;
  std::string name;                 ///< the name scenarios use, e.g. "ph_reactor"
  std::string description;          ///< one line for `issmpc plugins`
  std::vector<OptionSpec> options;  ///< plugin-specific options (scenario key `<section>.options`)
  std::string module_path;          ///< filled by the loader
  /// false: two objects of this plugin must not work at the same time in different threads (e.g. a
  /// solver over a library with global state); the framework then never runs two of them in parallel
  /// (control.parallel_pairs is refused when two pairs share the plugin).
  bool thread_safe = true;
  /// mpc_solver only: true claims that a Solve of the same problem size after the first one makes no
  /// heap allocation (work arrays sized once, messages within their capacity), so a controller step
  /// allocates nothing; the conformance check `allocation_free_after_first_solve` tests the claim.
  bool allocation_free_after_first_solve = false;
};

using PluginFactory = std::function<std::unique_ptr<PluginObject>(const Options&)>;

/// One plugin module the loader tried (PluginRegistry::modules()): what it says it was built against
/// and what became of it.
struct PluginModuleRecord {
  std::string path;
  std::string framework_version;     ///< issmpc version the module was built against; "" when it has no entry point
  std::string abi_fingerprint;       ///< its plugin ABI fingerprint; "" when it exports none
  bool loaded = false;               ///< false: refused, none of its plugins is registered
  std::string reason;                ///< why it was refused ("" when loaded); the same text is in load_errors()
  std::vector<std::string> plugins;  ///< what it registered, as "<category> <name>"
};

/// One folder of the plugin search path (PluginRegistry::search_path()), in the order searched.
struct PluginSearchFolder {
  std::string folder;  ///< as given
  std::string origin;  ///< where it came from: "next to the executable", "ISSMPC_PLUGIN_PATH"; "" for LoadFolder()
  int modules = 0;     ///< issmpc_plugin_*.so found in it
  /// "" or what is wrong with the entry ("does not exist", "is a file, not a folder ...", "holds no
  /// plugin module ...", "contains ';' ..."): a warning, never an error (PluginRegistry::warnings()).
  std::string problem;
};

class PluginRegistry;

/// Handed to a module's issmpc_register_plugins(); collects its plugins.
class Registrar {
 public:
  virtual ~Registrar() = default;
  /// Registers a plugin of category Base::kCategory. `make` builds it from validated options.
  template <class Base, class Impl>
  void Add(PluginDescriptor descriptor) {
    descriptor.category = Base::kCategory;
    AddFactory(std::move(descriptor), [](const Options& o) -> std::unique_ptr<PluginObject> {
      return std::unique_ptr<PluginObject>(static_cast<Base*>(new Impl(o)));
    });
  }
  virtual void AddFactory(PluginDescriptor descriptor, PluginFactory factory) = 0;
  /// The registry the module registers into, for a factory that builds its plugin out of other
  /// plugins (a stack of model layers, issmpc/stacked_model.h): the registry owns its factories and
  /// outlives them, so a factory may keep this address and create other plugins through it when it
  /// runs (by then the other plugin's module may have loaded too).
  virtual const PluginRegistry& registry() const = 0;
};

/// All plugins known to this process: loaded from plugin folders, or added directly (tests).
class PluginRegistry {
 public:
  PluginRegistry();
  ~PluginRegistry();
  PluginRegistry(const PluginRegistry&) = delete;
  PluginRegistry& operator=(const PluginRegistry&) = delete;

  /// The folders searched by LoadDefault(): the build's/installation's plugin folder (next to the
  /// executable: <exe>/../lib/issmpc/plugins), then each folder of $ISSMPC_PLUGIN_PATH (':'-separated).
  static std::vector<std::string> DefaultSearchPath();

  /// Loads every module issmpc_plugin_*.so in the default folders. Problems with single modules are
  /// collected in load_errors(), problems with folders in warnings(); nothing is thrown.
  void LoadDefault();
  /// Loads every module issmpc_plugin_*.so in `folder` and records the folder in search_path() with
  /// `origin`. A folder that does not exist, is a file, holds no module, contains ';' or was searched
  /// already is a warning (warnings()), not an error; a folder searched already is not searched again.
  void LoadFolder(const std::string& folder, const std::string& origin = "");
  /// Loads one module and records it in modules(); returns false and records the reason in
  /// load_errors() when it is refused (not loadable, no entry point, another framework version or ABI
  /// fingerprint, an option default outside its own range, a registration that throws). A plugin name
  /// that is already loaded is ignored with a message in load_errors(); its module still loads.
  bool LoadModule(const std::string& path);

  /// Registers a factory directly (used by tests and by statically linked plugins). Throws
  /// std::invalid_argument when an option default lies outside its own range (DefaultValueProblem).
  void Add(PluginDescriptor descriptor, PluginFactory factory);

  const std::vector<std::string>& load_errors() const { return load_errors_; }
  /// The folders searched, in order, each with what was found there.
  const std::vector<PluginSearchFolder>& search_path() const { return search_path_; }
  /// Every module tried, in the order tried, loaded or refused.
  const std::vector<PluginModuleRecord>& modules() const { return modules_; }
  /// The record of the module at `path`, or null (a plugin added directly, or a path never tried).
  const PluginModuleRecord* Module(const std::string& path) const;
  /// One line per search-path folder with a problem: "plugin folder '<f>' (<origin>) does not exist", ...
  std::vector<std::string> warnings() const;
  /// How many objects of the plugin this registry has created (Create, CreateWithDefaults) so far; a
  /// run compares two counts to record the plugins it used (summary.json `plugins`).
  std::size_t CreatedCount(PluginCategory category, const std::string& name) const;
  std::vector<PluginDescriptor> List() const;                     ///< sorted by category, name
  std::vector<std::string> Names(PluginCategory category) const;  ///< sorted
  bool Has(PluginCategory category, const std::string& name) const;
  /// Throws InputError with UnknownPluginMessage() when absent.
  const PluginDescriptor& Descriptor(PluginCategory category, const std::string& name) const;
  /// "unknown <category> plugin 'x' (known: a, b); did you mean 'y'?", followed by the folders searched
  /// (with their problems) and every refused module with its reason.
  std::string UnknownPluginMessage(PluginCategory category, const std::string& name) const;

  /// Creates a plugin from already validated options (see ParseOptions with Descriptor().options).
  template <class Base>
  std::unique_ptr<Base> Create(const std::string& name, const Options& options) const {
    std::unique_ptr<PluginObject> obj = CreateObject(Base::kCategory, name, options);
    return std::unique_ptr<Base>(static_cast<Base*>(obj.release()));
  }
  /// Creates with every option at its default.
  template <class Base>
  std::unique_ptr<Base> CreateWithDefaults(const std::string& name) const {
    return Create<Base>(name, Options::Defaults(Descriptor(Base::kCategory, name).options));
  }

 private:
  std::unique_ptr<PluginObject> CreateObject(PluginCategory category, const std::string& name,
                                             const Options& options) const;
  /// The module's plugins into the registry; false (with the reason in *why) when one is refused.
  bool RegisterFromModule(const std::string& path, void (*reg)(Registrar&), PluginModuleRecord* record,
                          std::string* why);
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::vector<std::string> load_errors_;
  std::vector<PluginSearchFolder> search_path_;
  std::vector<PluginModuleRecord> modules_;
};

}  // namespace issmpc

#define ISSMPC_PLUGIN_EXPORT extern "C" __attribute__((visibility("default")))

/// Writes a module's entry points. Use once per module:
///   ISSMPC_PLUGIN_ENTRY(registrar) { registrar.Add<issmpc::Plant, MyPlant>({...}); }
#define ISSMPC_PLUGIN_ENTRY(registrar)                                                                 \
  ISSMPC_PLUGIN_EXPORT const char* issmpc_plugin_abi_fingerprint() { return ISSMPC_PLUGIN_ABI; }       \
  ISSMPC_PLUGIN_EXPORT const char* issmpc_plugin_framework_version() { return ISSMPC_VERSION_STRING; } \
  ISSMPC_PLUGIN_EXPORT void issmpc_register_plugins(                                                   \
      ::issmpc::Registrar& registrar)  // NOLINT(bugprone-macro-parentheses): a parameter name, not an expression

#pragma once
// The plugin seam. A plugin module is a shared library that exports three C symbols, written for it by
// ISSMPC_PLUGIN_ENTRY: issmpc_plugin_abi_fingerprint(), issmpc_plugin_framework_version() and
// issmpc_register_plugins(Registrar&). The loader compares the module's ABI fingerprint (a hash of
// the public headers it was compiled against, issmpc/version.h) with its own before it calls anything
// else, so a module built against other headers is refused with a message instead of crashing.
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "issmpc/options.h"
#include "issmpc/version.h"

namespace issmpc {

enum class PluginCategory { kPlant, kTrainer, kObserver, kMpcSolver };
/// "plant", "trainer", "observer", "mpc_solver".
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
  /// collected in load_errors(), not thrown.
  void LoadDefault();
  /// Loads every module issmpc_plugin_*.so in `folder` (a missing folder is not an error).
  void LoadFolder(const std::string& folder);
  /// Loads one module; returns false and records the reason in load_errors() when it is refused
  /// (not loadable, no entry point, another ABI fingerprint, duplicate plugin name).
  bool LoadModule(const std::string& path);

  /// Registers a factory directly (used by tests and by statically linked plugins).
  void Add(PluginDescriptor descriptor, PluginFactory factory);

  const std::vector<std::string>& load_errors() const { return load_errors_; }
  std::vector<PluginDescriptor> List() const;                       ///< sorted by category, name
  std::vector<std::string> Names(PluginCategory category) const;    ///< sorted
  bool Has(PluginCategory category, const std::string& name) const;
  /// Throws InputError "unknown <category> plugin 'x' (known: a, b)" when absent.
  const PluginDescriptor& Descriptor(PluginCategory category, const std::string& name) const;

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
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::vector<std::string> load_errors_;
};

}  // namespace issmpc

#define ISSMPC_PLUGIN_EXPORT extern "C" __attribute__((visibility("default")))

/// Writes a module's entry points. Use once per module:
///   ISSMPC_PLUGIN_ENTRY(registrar) { registrar.Add<issmpc::Plant, MyPlant>({...}); }
#define ISSMPC_PLUGIN_ENTRY(registrar)                                                                \
  ISSMPC_PLUGIN_EXPORT const char* issmpc_plugin_abi_fingerprint() { return ISSMPC_PLUGIN_ABI; }      \
  ISSMPC_PLUGIN_EXPORT const char* issmpc_plugin_framework_version() { return ISSMPC_VERSION_STRING; } \
  ISSMPC_PLUGIN_EXPORT void issmpc_register_plugins(::issmpc::Registrar& registrar)  // NOLINT(bugprone-macro-parentheses): a parameter name, not an expression

// What a plugin (a shared library given to `idm train / eval / annotate --plugin FILE.so`)
// includes: the registry it adds its DFA extractors, models and encoders to, and its entry point.
//
//   #include "libidm/models/plugin_api.h"
//   IDM_PLUGIN(registry) {
//     registry.AddExtractor("my_op", [](const idm::DirectionalExtractorOptions& o) {
//       return std::make_shared<MyOpImpl>(o);
//     });
//   }
//
// The host (the idm executable, a test) dlopens the file with RTLD_NOW | RTLD_GLOBAL and calls
// idm_register_plugin once; the library stays loaded until the process exits (the modules it
// made hold its code). A name (model, encoder type, DFA extractor) is registered once: a plugin
// cannot replace a built-in (such as the extractor "line") or another plugin's name. Why an
// explicit entry point and not static initialisers: the host decides
// when registration happens (after its own tables exist, never during dlopen), an exception the
// plugin throws becomes an InputError naming the file instead of std::terminate inside dlopen,
// the host learns exactly which names each file added (recorded in the run's train.json, so that
// an eval without the plugin names the file it needs), and a missing or mismatched entry point is
// a clear error rather than a plugin that silently registered nothing.
//
// Build a plugin as a MODULE library that includes these headers and links libtorch only, never
// the idm static libraries: the idm symbols it uses (MakeEncoder, MaskedAveragePool, the
// IdmModelImpl base, ...) resolve against the host, which exports them (ENABLE_EXPORTS on the idm
// executable). A plugin with its own copy of libidm would have its own registries: the names it
// registered would be invisible to the host. tests/libidm/CMakeLists.txt (idm_test_plugin) is the
// template; docs/EXTENDING.md has the recipe.
#pragma once

#include <memory>
#include <string>

#include "libidm/models/dfa.h"
#include "libidm/models/module_registry.h"

namespace idm {

/// Bumped when this interface changes; a plugin built against another version is refused.
inline constexpr int kPluginApiVersion = 1;

/// The host's registries, as the plugin sees them (virtual calls: registering needs no idm symbol
/// to resolve). Names are registered once: an Add whose name a built-in, another plugin or this
/// plugin already registered throws InputError(this plugin's file, "Add...", ..., "'name', already
/// registered by <the other file, or built-in>") and the load fails (even if the plugin catches
/// it). Each Add is kept and registered into the process-wide tables when the entry point has
/// returned, so a plugin that fails to load registers nothing. Anything the entry point or a
/// registered function (factory, preset, check) throws that is not a std::exception becomes an
/// InputError naming the plugin file.
class PluginRegistry {
 public:
  virtual ~PluginRegistry() = default;
  /// A DFA operator for dfa.extractor = name (RegisterDirectionalExtractor, owner: the plugin).
  virtual void AddExtractor(const std::string& name, DirectionalExtractorFactory factory) = 0;
  /// RegisterModel(info, factory); info.plugin is set to the plugin's file.
  virtual void AddModel(ModelInfo info, ModelModuleFactory factory) = 0;
  /// RegisterEncoder(info, factory); info.plugin is set to the plugin's file.
  virtual void AddEncoder(EncoderInfo info, EncoderFactory factory) = 0;
  /// The plugin's file as the host opened it.
  virtual const std::string& path() const = 0;
};

}  // namespace idm

/// The two symbols every plugin exports (C linkage, so their names are not mangled).
#define IDM_PLUGIN_ENTRY_SYMBOL "idm_register_plugin"
#define IDM_PLUGIN_VERSION_SYMBOL "idm_plugin_api_version"

/// Defines the plugin's entry point; the body follows the macro (see the top of this file).
#define IDM_PLUGIN(registry_var)                                                   \
  extern "C" __attribute__((visibility("default"))) int idm_plugin_api_version() { \
    return ::idm::kPluginApiVersion;                                               \
  }                                                                                \
  extern "C" __attribute__((visibility("default"))) void idm_register_plugin(      \
      ::idm::PluginRegistry& registry_var)

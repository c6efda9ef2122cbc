// Loading plugins (shared libraries that register DFA extractors, models and encoders; written
// against libidm/models/plugin_api.h) and the record of them a run keeps. No torch in this header:
// the CLI's `--plugin FILE.so` of train, eval and annotate calls LoadPlugin before any model is
// built.
//
// A run trained with plugins lists them in its train.json ("plugins": [{"path", "models",
// "encoders", "extractors"}, ...]); CheckRunPlugins, called by LoadRun, turns a name of the run's
// model.json that nothing registered into an InputError naming that name and the plugin file the
// run was trained with.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

namespace idm {

/// One loaded plugin: its file and the names it registered.
struct PluginRecord {
  std::string path;  ///< absolute path of the shared library
  std::vector<std::string> models, encoders, extractors;
};

/// dlopen(path, RTLD_NOW | RTLD_GLOBAL), checks idm_plugin_api_version() against
/// kPluginApiVersion and calls idm_register_plugin once. Loading the same file again returns its
/// record without registering twice. Throws InputError(path, ...): a file dlopen refuses (the
/// field "dlopen", dlerror()'s text as found), a missing entry point or version symbol (the
/// symbol's name as field), another API version, anything the entry point throws (a
/// std::exception or not), or a name that is already registered (the field "AddModel",
/// "AddEncoder" or "AddExtractor"; found "'name', already registered by <the other plugin's file,
/// or built-in>"). A plugin that fails to load registers nothing.
PluginRecord LoadPlugin(const std::string& path);
/// LoadPlugin for each path, in order.
void LoadPlugins(const std::vector<std::string>& paths);
/// The plugins loaded in this process, in load order.
std::vector<PluginRecord> LoadedPlugins();

nlohmann::json PluginsToJson(const std::vector<PluginRecord>& plugins);
/// Reads PluginsToJson's array; throws InputError(source, "plugins", ...) for another shape.
std::vector<PluginRecord> PluginsFromJson(const nlohmann::json& j, const std::string& source);

/// The registered DFA extractors (dfa.h's DirectionalExtractorNames, for torch-free callers).
std::vector<std::string> RegisteredExtractorNames();

/// Before a run's model is built: every name RUN/model.json uses (model, encoder.type,
/// dfa.extractor) that a plugin of RUN/train.json provided must be registered in this process,
/// else InputError(RUN/model.json, field, "... registered by plugin FILE (pass --plugin FILE)",
/// "'name', not registered"). Names no recorded plugin provided are left to the config reader's
/// own errors. A run without train.json or without "plugins" passes.
void CheckRunPlugins(const std::string& run_dir);

}  // namespace idm

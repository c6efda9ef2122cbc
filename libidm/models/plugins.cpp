#include "libidm/models/plugins.h"

#include <dlfcn.h>

#include <algorithm>
#include <filesystem>
#include <functional>
#include <mutex>
#include <optional>
#include <utility>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"
#include "libidm/models/plugin_api.h"

namespace idm {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// `f`, a function of the plugin, with anything it throws that is not a std::exception turned into
// an InputError naming the plugin file (a bare `throw 1` would otherwise end in std::terminate).
template <class R, class... A>
std::function<R(A...)> Guarded(std::function<R(A...)> f, const std::string& path,
                               const std::string& what) {
  if (!f) return f;
  return [f = std::move(f), path, what](A... a) -> R {
    try {
      return f(std::forward<A>(a)...);
    } catch (const std::exception&) {
      throw;
    } catch (...) {
      ThrowInputError(path, what, "a plugin function that returns or throws a std::exception",
                      "an exception of another type");
    }
  };
}

// The host's side of PluginRegistry. Each Add checks the name against the registries and the
// plugin's own earlier names and keeps the registration; Commit registers them all once the entry
// point has returned, so a plugin that fails to load registers nothing. A clash is an InputError
// naming both files; it is also kept, so that a plugin that catches it still fails to load.
class HostRegistry : public PluginRegistry {
 public:
  explicit HostRegistry(PluginRecord* record) : record_(record) {}
  void AddExtractor(const std::string& name, DirectionalExtractorFactory factory) override {
    if (name.empty()) ThrowInputError(record_->path, "AddExtractor", "an extractor name", "''");
    if (!factory) ThrowInputError(record_->path, "AddExtractor", "a factory", "none");
    Claim("AddExtractor", "DFA extractor", name, DirectionalExtractorOwner(name),
          &record_->extractors);
    factory = Guarded(std::move(factory), record_->path, "DFA extractor '" + name + "'");
    commits_.push_back([name, factory, path = record_->path] {
      RegisterDirectionalExtractor(name, factory, path);
    });
  }
  void AddModel(ModelInfo info, ModelModuleFactory factory) override {
    const std::string name = info.name, what = "model '" + info.name + "'";
    if (name.empty()) ThrowInputError(record_->path, "AddModel", "a model name", "''");
    Claim("AddModel", "model", name, ModelOwner(name), &record_->models);
    info.plugin = record_->path;
    info.preset = Guarded(std::move(info.preset), record_->path, what + " preset");
    info.check = Guarded(std::move(info.check), record_->path, what + " check");
    factory = Guarded(std::move(factory), record_->path, what);
    commits_.push_back([info, factory] { RegisterModel(info, factory); });
  }
  void AddEncoder(EncoderInfo info, EncoderFactory factory) override {
    const std::string type = info.type, what = "encoder '" + info.type + "'";
    if (type.empty()) ThrowInputError(record_->path, "AddEncoder", "an encoder type", "''");
    Claim("AddEncoder", "encoder", type, EncoderOwner(type), &record_->encoders);
    info.plugin = record_->path;
    info.check = Guarded(std::move(info.check), record_->path, what + " check");
    factory = Guarded(std::move(factory), record_->path, what);
    commits_.push_back([info, factory] { RegisterEncoder(info, factory); });
  }
  const std::string& path() const override { return record_->path; }

  /// The first clash an Add reported, if any.
  const std::optional<InputError>& clash() const { return clash_; }
  void Commit() {
    for (const auto& c : commits_) c();
  }

 private:
  void Claim(const char* field, const std::string& kind, const std::string& name,
             const std::string& owner, std::vector<std::string>* names) {
    std::string by = owner;
    if (by.empty() && std::find(names->begin(), names->end(), name) != names->end()) {
      by = "this plugin (twice)";
    }
    if (!by.empty()) {
      InputError e(record_->path, field,
                   "a " + kind + " name not registered yet (a name is registered once)",
                   "'" + name + "', already registered by " + by);
      if (!clash_) clash_ = e;
      throw e;
    }
    names->push_back(name);
  }

  PluginRecord* record_;
  std::vector<std::function<void()>> commits_;
  std::optional<InputError> clash_;
};

struct Loaded {
  std::recursive_mutex mutex;  // held for a whole load (recursive: an entry point may load another)
  std::vector<PluginRecord> records;
};

Loaded& TheLoaded() {
  static Loaded l;
  return l;
}

std::string Absolute(const std::string& path) {
  std::error_code ec;
  const fs::path p = fs::weakly_canonical(fs::absolute(path), ec);
  return ec ? fs::absolute(path).string() : p.string();
}

std::string JoinedNames(const std::vector<std::string>& v) {
  std::string r;
  for (size_t i = 0; i < v.size(); ++i) r += (i ? ", " : "") + v[i];
  return r.empty() ? "none" : r;
}

}  // namespace

PluginRecord LoadPlugin(const std::string& path) {
  const std::string abs = Absolute(path);
  Loaded& l = TheLoaded();
  std::lock_guard<std::recursive_mutex> lock(l.mutex);
  for (const PluginRecord& r : l.records)
    if (r.path == abs) return r;
  if (!fs::is_regular_file(abs)) {
    ThrowInputError(path, "--plugin", "a shared library (.so) to load",
                    fs::exists(abs) ? "not a regular file" : "missing");
  }
  dlerror();
  // RTLD_NOW: an unresolved symbol fails here, naming it, not at the first call. RTLD_GLOBAL: the
  // plugin's symbols (type info of its modules) are visible to what is loaded after it.
  void* handle = dlopen(abs.c_str(), RTLD_NOW | RTLD_GLOBAL);
  if (!handle) {
    const char* err = dlerror();
    ThrowInputError(path, "dlopen", "a shared library the idm executable can load",
                    err ? err : "dlopen failed");
  }
  // Never dlclose: modules, factories and their vtables live in the library's code.
  using VersionFn = int (*)();
  using EntryFn = void (*)(PluginRegistry&);
  auto* version = reinterpret_cast<VersionFn>(dlsym(handle, IDM_PLUGIN_VERSION_SYMBOL));
  if (!version) {
    ThrowInputError(path, IDM_PLUGIN_VERSION_SYMBOL,
                    "the plugin's exported symbols (define them with IDM_PLUGIN, "
                    "libidm/models/plugin_api.h)",
                    "no symbol " IDM_PLUGIN_VERSION_SYMBOL);
  }
  if (version() != kPluginApiVersion) {
    ThrowInputError(path, IDM_PLUGIN_VERSION_SYMBOL,
                    "plugin API version " + ToString(kPluginApiVersion) +
                        " (rebuild the plugin against these headers)",
                    "version " + ToString(version()));
  }
  auto* entry = reinterpret_cast<EntryFn>(dlsym(handle, IDM_PLUGIN_ENTRY_SYMBOL));
  if (!entry) {
    ThrowInputError(path, IDM_PLUGIN_ENTRY_SYMBOL,
                    "the plugin's entry point extern \"C\" void " IDM_PLUGIN_ENTRY_SYMBOL
                    "(idm::PluginRegistry&) (IDM_PLUGIN, libidm/models/plugin_api.h)",
                    "no symbol " IDM_PLUGIN_ENTRY_SYMBOL);
  }
  PluginRecord record;
  record.path = abs;
  HostRegistry registry(&record);
  const char* expected = "an entry point that registers and returns";
  try {
    entry(registry);
  } catch (const std::exception& e) {
    if (registry.clash()) throw *registry.clash();
    ThrowInputError(abs, IDM_PLUGIN_ENTRY_SYMBOL, expected, e.what());
  } catch (...) {
    if (registry.clash()) throw *registry.clash();
    ThrowInputError(abs, IDM_PLUGIN_ENTRY_SYMBOL, expected,
                    "an exception that is not a std::exception");
  }
  if (registry.clash()) throw *registry.clash();  // caught by the plugin: still a failed load
  registry.Commit();
  l.records.push_back(record);
  return record;
}

void LoadPlugins(const std::vector<std::string>& paths) {
  for (const std::string& p : paths) LoadPlugin(p);
}

std::vector<PluginRecord> LoadedPlugins() {
  Loaded& l = TheLoaded();
  std::lock_guard<std::recursive_mutex> lock(l.mutex);
  return l.records;
}

json PluginsToJson(const std::vector<PluginRecord>& plugins) {
  json a = json::array();
  for (const PluginRecord& r : plugins) {
    a.push_back({{"path", r.path},
                 {"models", r.models},
                 {"encoders", r.encoders},
                 {"extractors", r.extractors}});
  }
  return a;
}

std::vector<PluginRecord> PluginsFromJson(const json& j, const std::string& source) {
  if (!j.is_array()) ThrowInputError(source, "plugins", "an array", j.type_name());
  std::vector<PluginRecord> out;
  const auto strings = [&](const json& e, const char* key, std::vector<std::string>* out) {
    if (!e.contains(key)) return;
    const json& a = e.at(key);
    if (!a.is_array())
      ThrowInputError(source, std::string("plugins[].") + key, "an array", a.type_name());
    for (const json& s : a) {
      if (!s.is_string())
        ThrowInputError(source, std::string("plugins[].") + key, "names", s.type_name());
      out->push_back(s.get<std::string>());
    }
  };
  for (const json& e : j) {
    if (!e.is_object() || !e.contains("path") || !e.at("path").is_string()) {
      ThrowInputError(source, "plugins[].path", "the plugin's file", e.dump());
    }
    PluginRecord r;
    r.path = e.at("path").get<std::string>();
    strings(e, "models", &r.models);
    strings(e, "encoders", &r.encoders);
    strings(e, "extractors", &r.extractors);
    out.push_back(std::move(r));
  }
  return out;
}

std::vector<std::string> RegisteredExtractorNames() { return DirectionalExtractorNames(); }

void CheckRunPlugins(const std::string& run_dir) {
  const fs::path root(run_dir);
  const std::string train_path = (root / "train.json").string();
  const std::string model_path = (root / "model.json").string();
  if (!fs::exists(train_path) || !fs::exists(model_path)) return;
  const json train = ReadJsonFile(train_path);
  if (!train.is_object() || !train.contains("plugins")) return;
  const std::vector<PluginRecord> plugins = PluginsFromJson(train.at("plugins"), train_path);
  const json model = ReadJsonFile(model_path);
  if (!model.is_object()) return;  // the config reader reports it
  const auto str = [&](const json& obj, const char* key) -> std::string {
    return obj.is_object() && obj.contains(key) && obj.at(key).is_string()
               ? obj.at(key).get<std::string>()
               : "";
  };
  struct Use {
    const char* field;
    const char* kind;
    std::string name;
    std::vector<std::string> PluginRecord::*provided;
    bool registered;
  };
  const std::string model_name = str(model, "model");
  const std::string encoder = model.contains("encoder") ? str(model.at("encoder"), "type") : "";
  const std::string extractor = model.contains("dfa") ? str(model.at("dfa"), "extractor") : "";
  const std::vector<Use> uses = {
      {"model", "model", model_name, &PluginRecord::models,
       model_name.empty() || FindModelInfo(model_name).has_value()},
      {"encoder.type", "encoder", encoder, &PluginRecord::encoders,
       encoder.empty() || FindEncoderInfo(encoder).has_value()},
      {"dfa.extractor", "DFA extractor", extractor, &PluginRecord::extractors,
       extractor.empty() || IsDirectionalExtractorRegistered(extractor)}};
  for (const Use& u : uses) {
    if (u.registered) continue;
    for (const PluginRecord& p : plugins) {
      const auto& provided = p.*(u.provided);
      if (std::find(provided.begin(), provided.end(), u.name) == provided.end()) continue;
      ThrowInputError(model_path, u.field,
                      std::string("a registered ") + u.kind + ": this run was trained with the " +
                          u.kind + " '" + u.name + "' of plugin " + p.path + " (pass --plugin " +
                          p.path + "; loaded plugins: " + JoinedNames([] {
                            std::vector<std::string> v;
                            for (const auto& r : LoadedPlugins()) v.push_back(r.path);
                            return v;
                          }()) +
                          ")",
                      "'" + u.name + "', not registered in this process");
    }
  }
}

}  // namespace idm

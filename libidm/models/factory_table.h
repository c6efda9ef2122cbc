// The name -> factory table behind the model and encoder registries (factory.cpp, encoders.cpp):
// thread-safe, filled with the built-ins on first use. Internal to libidm/models.
#pragma once

#include <map>
#include <mutex>
#include <string>
#include <utility>

namespace idm::detail {

template <class Factory>
class FactoryTable {
 public:
  /// `builtins` fills the table once, before its first use.
  explicit FactoryTable(std::map<std::string, Factory> builtins) : by_name_(std::move(builtins)) {}

  /// Adds or replaces the factory of `name`.
  void Set(const std::string& name, Factory factory) {
    std::lock_guard<std::mutex> lock(mutex_);
    by_name_[name] = std::move(factory);
  }
  /// A copy of the factory of `name`; an empty one when there is none.
  Factory Find(const std::string& name) const {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = by_name_.find(name);
    return it == by_name_.end() ? Factory() : it->second;
  }

 private:
  mutable std::mutex mutex_;
  std::map<std::string, Factory> by_name_;
};

}  // namespace idm::detail

// Strict reading of JSON config objects: every key must be known and every value of the right
// type, else InputError(source, "section.field", expected, found). Used by the model, training and
// diagnostics configs.
#pragma once

#include <cstdint>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/error.h"

namespace idm::json_fields {

using nlohmann::json;

inline std::string TypeName(const json& v) {
  if (v.is_boolean()) return "a boolean";
  if (v.is_number_integer() || v.is_number_unsigned()) return "an integer";
  if (v.is_number()) return "a number";
  if (v.is_string()) return "a string";
  if (v.is_array()) return "an array";
  if (v.is_object()) return "an object";
  return "null";
}

// Strict reader of one JSON object: every key must be consumed, every value typed.
class StrictObject {
 public:
  StrictObject(const json& j, std::string source, std::string prefix)
      : j_(j), source_(std::move(source)), prefix_(std::move(prefix)) {
    if (!j_.is_object()) ThrowInputError(source_, Field(""), "an object", TypeName(j_));
  }
  std::string Field(const std::string& key) const {
    if (prefix_.empty()) return key;
    return key.empty() ? prefix_ : prefix_ + "." + key;
  }
  const json* Find(const std::string& key) {
    seen_.insert(key);
    auto it = j_.find(key);
    return it == j_.end() ? nullptr : &*it;
  }
  void Get(const std::string& key, int* out) {
    if (const json* v = Find(key)) {
      if (!(v->is_number_integer() || v->is_number_unsigned()))
        ThrowInputError(source_, Field(key), "an integer", TypeName(*v));
      *out = v->get<int>();
    }
  }
  void Get(const std::string& key, uint64_t* out) {
    if (const json* v = Find(key)) {
      if (!(v->is_number_unsigned() || (v->is_number_integer() && v->get<int64_t>() >= 0)))
        ThrowInputError(source_, Field(key), "a non-negative integer", TypeName(*v));
      *out = v->get<uint64_t>();
    }
  }
  void Get(const std::string& key, double* out) {
    if (const json* v = Find(key)) {
      if (!v->is_number()) ThrowInputError(source_, Field(key), "a number", TypeName(*v));
      *out = v->get<double>();
    }
  }
  void Get(const std::string& key, bool* out) {
    if (const json* v = Find(key)) {
      if (!v->is_boolean()) ThrowInputError(source_, Field(key), "a boolean", TypeName(*v));
      *out = v->get<bool>();
    }
  }
  void Get(const std::string& key, std::string* out) {
    if (const json* v = Find(key)) {
      if (!v->is_string()) ThrowInputError(source_, Field(key), "a string", TypeName(*v));
      *out = v->get<std::string>();
    }
  }
  void Get(const std::string& key, std::vector<int>* out) {
    if (const json* v = Find(key)) {
      if (!v->is_array())
        ThrowInputError(source_, Field(key), "an array of integers", TypeName(*v));
      std::vector<int> r;
      for (const json& e : *v) {
        if (!(e.is_number_integer() || e.is_number_unsigned()))
          ThrowInputError(source_, Field(key), "an array of integers",
                          "an element that is " + TypeName(e));
        r.push_back(e.get<int>());
      }
      *out = r;
    }
  }
  void Get(const std::string& key, std::vector<double>* out) {
    if (const json* v = Find(key)) {
      if (!v->is_array()) ThrowInputError(source_, Field(key), "an array of numbers", TypeName(*v));
      std::vector<double> r;
      for (const json& e : *v) {
        if (!e.is_number())
          ThrowInputError(source_, Field(key), "an array of numbers",
                          "an element that is " + TypeName(e));
        r.push_back(e.get<double>());
      }
      *out = r;
    }
  }
  StrictObject Sub(const std::string& key, bool* present) {
    const json* v = Find(key);
    *present = v != nullptr;
    static const json kEmpty = json::object();
    return StrictObject(v ? *v : kEmpty, source_, Field(key));
  }
  void Finish() const {
    for (auto it = j_.begin(); it != j_.end(); ++it) {
      if (!seen_.count(it.key()))
        ThrowInputError(source_, Field(it.key()), "a known field", "an unknown field");
    }
  }

 private:
  const json& j_;
  std::string source_, prefix_;
  std::set<std::string> seen_;
};

}  // namespace idm::json_fields

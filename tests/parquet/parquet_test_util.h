// Test tables for tests/parquet: one column of every type the writer takes, flat and as lists,
// with and without nulls; deterministic values (no RNG).
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <type_traits>
#include <vector>

#include "datasets/parquet/parquet.h"

namespace idm::parquet::test {

inline std::string StringValue(int64_t i) {
  // Repeats (dictionary hits), an empty string and non-ASCII UTF-8 bytes.
  if (i % 11 == 0) return "";
  if (i % 5 == 0) return "caf\xc3\xa9 " + std::to_string(i % 3);
  return "row " + std::to_string(i % 17);
}

/// Flat column values of row i.
template <typename T>
T FlatValue(int64_t i) {
  if constexpr (std::is_same_v<T, bool>) {
    return (i % 3) != 0;
  } else if constexpr (std::is_same_v<T, int32_t>) {
    return static_cast<int32_t>((i * 7919) % 2001) - 1000 +
           (i == 3 ? std::numeric_limits<int32_t>::min() : 0);
  } else if constexpr (std::is_same_v<T, int64_t>) {
    return i * 1000003LL - 5 + (i == 4 ? std::numeric_limits<int64_t>::max() / 2 : 0);
  } else if constexpr (std::is_same_v<T, float>) {
    return static_cast<float>(std::sin(0.1 * static_cast<double>(i)) * 10.0) +
           (i % 4 == 0 ? 0.0f : 0.5f);
  } else if constexpr (std::is_same_v<T, double>) {
    return i % 9 == 0 ? 0.25 : std::cos(0.37 * static_cast<double>(i)) * 1e3;
  } else {
    return StringValue(i);
  }
}

/// Row i is null in the nullable flat columns when this is false.
inline bool FlatValid(int64_t i) { return i % 7 != 2; }

/// List column row i: its length (0 for some rows), null rows, null elements.
inline int64_t ListLength(int64_t i) { return i % 6 == 5 ? 0 : 1 + (i * 3) % 5; }
inline bool ListValid(int64_t i) { return i % 13 != 7; }
inline bool ElementValid(int64_t k) { return k % 17 != 3; }

template <typename T>
T ListValue(int64_t k) {
  if constexpr (std::is_same_v<T, float>) {
    return static_cast<float>(k % 23) * 0.5f - 3.0f;
  } else if constexpr (std::is_same_v<T, double>) {
    return static_cast<double>(k) * 1e-3 - 0.1;
  } else if constexpr (std::is_same_v<T, bool>) {
    return k % 3 == 1;
  } else if constexpr (std::is_same_v<T, std::string>) {
    return StringValue(k * 3);
  } else {
    return static_cast<T>(k * 31 % 97) - 40;
  }
}

/// A list column of `rows` rows: with_nulls false leaves list_valid and value_valid empty.
template <typename T>
struct ListInput {
  std::vector<T> values;
  std::vector<int64_t> offsets{0};
  std::vector<uint8_t> list_valid, value_valid;
};

template <typename T>
ListInput<T> MakeList(int64_t rows, bool with_nulls) {
  ListInput<T> in;
  for (int64_t i = 0; i < rows; ++i) {
    const bool list_ok = !with_nulls || ListValid(i);
    if (with_nulls) in.list_valid.push_back(list_ok ? 1 : 0);
    const int64_t n = list_ok ? ListLength(i) : 0;
    for (int64_t j = 0; j < n; ++j) {
      const int64_t k = static_cast<int64_t>(in.values.size());
      in.values.push_back(ListValue<T>(k));
      if (with_nulls) in.value_valid.push_back(ElementValid(k) ? 1 : 0);
    }
    in.offsets.push_back(static_cast<int64_t>(in.values.size()));
  }
  return in;
}

template <typename T>
std::vector<T> FlatValues(int64_t rows) {
  std::vector<T> v;
  for (int64_t i = 0; i < rows; ++i) v.push_back(FlatValue<T>(i));
  return v;
}

inline std::vector<uint8_t> FlatValidity(int64_t rows) {
  std::vector<uint8_t> v;
  for (int64_t i = 0; i < rows; ++i) v.push_back(FlatValid(i) ? 1 : 0);
  return v;
}

/// Adds the whole test table: for each type T a nullable column "T" with nulls, a required
/// column "T_req", and for the list types "list_T" (nulls at both levels) and "list_T_req".
inline void AddTestTable(Writer* w, int64_t rows) {
  const std::vector<uint8_t> valid = FlatValidity(rows);
  w->AddColumn<bool>("bool", FlatValues<bool>(rows), valid);
  w->AddColumn<bool>("bool_req", FlatValues<bool>(rows), {}, false);
  w->AddColumn<int32_t>("int32", FlatValues<int32_t>(rows), valid);
  w->AddColumn<int32_t>("int32_req", FlatValues<int32_t>(rows), {}, false);
  w->AddColumn<int64_t>("int64", FlatValues<int64_t>(rows), valid);
  w->AddColumn<int64_t>("int64_req", FlatValues<int64_t>(rows), {}, false);
  w->AddColumn<float>("float", FlatValues<float>(rows), valid);
  w->AddColumn<float>("float_req", FlatValues<float>(rows), {}, false);
  w->AddColumn<double>("double", FlatValues<double>(rows), valid);
  w->AddColumn<double>("double_req", FlatValues<double>(rows), {}, false);
  w->AddColumn<std::string>("string", FlatValues<std::string>(rows), valid);
  w->AddColumn<std::string>("string_req", FlatValues<std::string>(rows), {}, false);
  auto add_list = [&](auto tag, const std::string& name) {
    using T = decltype(tag);
    ListInput<T> a = MakeList<T>(rows, true);
    w->AddListColumn<T>("list_" + name, a.values, a.offsets, a.list_valid, a.value_valid);
    ListInput<T> b = MakeList<T>(rows, false);
    w->AddListColumn<T>("list_" + name + "_req", b.values, b.offsets, {}, {}, false);
  };
  add_list(int32_t{}, "int32");
  add_list(int64_t{}, "int64");
  add_list(float{}, "float");
  add_list(double{}, "double");
  add_list(bool{}, "bool");
  add_list(std::string{}, "string");
}

inline const char* CodecLabel(Codec c) {
  switch (c) {
    case Codec::kUncompressed:
      return "uncompressed";
    case Codec::kSnappy:
      return "snappy";
    case Codec::kGzip:
      return "gzip";
    case Codec::kZstd:
      return "zstd";
    default:
      return "other";
  }
}

}  // namespace idm::parquet::test

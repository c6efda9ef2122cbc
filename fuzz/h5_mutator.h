// Structure-aware mutation of HDF5 files for the fuzz targets that read HDF5 (proprio, masks,
// predictions).
//
// Mutating the bytes of an HDF5 file mostly exercises libhdf5's own decoder, which is third-party
// code (and known to crash on corrupt metadata); what our readers can get wrong is what a
// well-formed file holds: missing or extra datasets, other dtypes, ranks and shapes, zero-length
// data, NaN / inf / extreme values, strings where numbers belong. So the fuzzer's inputs are
// always valid HDF5 files: the custom mutator below reads a file into an H5Model (every dataset:
// key, dtype, shape, values, layout), changes it (values, shapes, dtypes, keys) and writes it
// back through libhdf5 (via a scratch file). Seeds are real files (scripts/fuzz.sh); every crashing
// input is a small valid .h5 file that a regression test can read directly.
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace idm::fuzz {

enum class H5Kind {
  kInt8,
  kUint8,
  kInt16,
  kUint16,
  kInt32,
  kUint32,
  kInt64,
  kUint64,
  kFloat32,
  kFloat64,
  kString
};

struct H5Dataset {
  H5Kind kind = H5Kind::kFloat64;
  std::vector<int64_t> shape;        ///< empty = scalar
  std::vector<long double> values;   ///< numeric kinds (long double holds every int64/uint64)
  std::vector<std::string> strings;  ///< kString
  bool fixed_length_strings = false;
  int64_t chunk_rows = 0;  ///< > 0: chunked along the first dimension
  bool gzip = false;       ///< with chunking
};

/// key ("state/joint/position") -> dataset.
using H5Model = std::map<std::string, H5Dataset>;

/// Reads an HDF5 file image (bytes in memory). False when it is not an HDF5 file; datasets of
/// other classes (compound, enum, ...) or of more than kMaxElements elements are left out.
bool LoadH5Image(const uint8_t* data, size_t size, H5Model* model);
/// Writes the model as an HDF5 file image ("" when libhdf5 refuses it, e.g. a key that is both
/// a dataset and a group).
std::string SaveH5Image(const H5Model& model);

/// One LLVMFuzzerCustomMutator step: loads data[0, size) (an empty model when it is not HDF5),
/// applies 1-3 random mutations (keys are drawn from `known_keys` and the file's own), writes it
/// back into data and returns its size (<= max_size; the input unchanged when no mutation fits).
size_t MutateH5(uint8_t* data, size_t size, size_t max_size, unsigned int seed,
                const std::vector<std::string>& known_keys);

inline constexpr int64_t kMaxElements = int64_t{1} << 18;

}  // namespace idm::fuzz

/// Defines LLVMFuzzerCustomMutator for a target whose inputs are HDF5 files.
#define IDM_FUZZ_H5_MUTATOR(...)                                                         \
  extern "C" size_t LLVMFuzzerCustomMutator(uint8_t* data, size_t size, size_t max_size, \
                                            unsigned int seed) {                         \
    static const std::vector<std::string> kKeys = {__VA_ARGS__};                         \
    return idm::fuzz::MutateH5(data, size, max_size, seed, kKeys);                       \
  }

// Minimal HDF5 access for the episode files (HDF5 C API behind a small RAII class; hdf5.h stays
// out of this header so users of datasets/ need no HDF5 include paths).
//
// Keys are slash-separated paths from the root group ("state/joint/position"). Reads convert any
// integer or float dataset to the requested C type (HDF5 type conversion). Writes are
// deterministic: fixed library version bounds (v1.8 object format, readable by HDF5 >= 1.8 and
// h5py), no object modification times, groups created explicitly with the same properties, so
// the same calls produce the same bytes.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "common/bounds.h"

namespace idm::h5 {

enum class Type { kFloat64, kFloat32, kInt64, kUint8 };

/// What a dataset holds, as "float64", "float32", "int64", "uint8", ... or "string", "compound".
struct DatasetInfo {
  std::vector<int64_t> shape;  ///< empty for a scalar dataset
  std::string dtype;
  bool numeric = false;      ///< integer or float class
  int64_t stored_bytes = 0;  ///< bytes the file holds for it (H5Dget_storage_size)
  int64_t NumElements() const;
};

/// A declared size is trusted only as far as the file can hold it: a dataset may declare up to
/// kMaxExpansion times its stored bytes (deflate's limit is about 1032x), or kAlwaysAllowedBytes
/// whatever it stores. A 40 KB file declaring 10^7 rows (chunked, nothing written) would
/// otherwise make a reader allocate gigabytes.
/// (common/bounds.h: the same rule as the Parquet reader's.)
using idm::kAlwaysAllowedBytes;
using idm::kMaxExpansion;
/// Throws InputError(path, key, "a dataset no larger than its file can hold ...", "declared
/// SHAPE (N bytes) with S bytes stored") when reading all of `info` as elements of
/// `element_bytes` would pass that bound.
void CheckDeclaredSize(const DatasetInfo& info, int64_t element_bytes, const std::string& path,
                       const std::string& key);

/// Formats a shape as "[1990, 14]".
std::string ShapeString(const std::vector<int64_t>& shape);

class File {
 public:
  struct MemoryImage;  ///< a file being written (hdf5_util.cpp)

  /// Opens read-only. Throws InputError(path, "", "an HDF5 file", ...) for a missing, truncated
  /// or non-HDF5 file.
  static File Open(const std::string& path);
  /// Creates (truncates) a file for writing with the deterministic properties above. The file is
  /// built in memory and written to `path` by Close() (nothing is on disk before it).
  static File Create(const std::string& path);

  File(File&& other) noexcept;
  File& operator=(File&& other) noexcept;
  File(const File&) = delete;
  File& operator=(const File&) = delete;
  ~File();

  const std::string& path() const { return path_; }
  /// True when `key` names a dataset (false for a group or nothing).
  bool HasDataset(const std::string& key) const;
  /// True when `key` names a group.
  bool HasGroup(const std::string& key) const;
  /// Shape and type of a dataset; throws InputError(path, key, "a dataset", "missing") if absent.
  DatasetInfo Info(const std::string& key) const;

  /// Whole dataset in row-major order, converted. Throws InputError for a missing or non-numeric
  /// dataset.
  std::vector<double> ReadDouble(const std::string& key) const;
  std::vector<int64_t> ReadInt64(const std::string& key) const;
  std::vector<float> ReadFloat(const std::string& key) const;
  std::vector<uint8_t> ReadUint8(const std::string& key) const;
  /// Rows [row0, row0 + rows) along the first dimension (e.g. some frames of [T,H,W] masks).
  std::vector<uint8_t> ReadUint8Rows(const std::string& key, int64_t row0, int64_t rows) const;

  struct WriteOptions {
    std::vector<int64_t> chunk;  ///< chunk shape (empty: contiguous)
    int gzip_level = 0;          ///< 1..9 with chunking; 0 = no compression
  };
  /// Writes a dataset of `shape` (empty = scalar) stored as `type`; `data` holds the values in
  /// row-major order as the C type of `type` (double, float, int64_t, uint8_t). Missing parent
  /// groups are created; `data` nullptr only creates the dataset (fill it with WriteRows).
  /// Throws InputError(path, key, ...) on failure.
  void Write(const std::string& key, const std::vector<int64_t>& shape, Type type, const void* data,
             const WriteOptions& options);
  void Write(const std::string& key, const std::vector<int64_t>& shape, Type type,
             const void* data) {
    Write(key, shape, type, data, WriteOptions{});
  }

  /// Variable-length UTF-8 string datasets (h5py reads them as str / bytes): a 1-D dataset of
  /// `values`, or a scalar one for WriteString. Throws InputError(path, key, ...) on failure.
  void WriteStrings(const std::string& key, const std::vector<std::string>& values);
  void WriteString(const std::string& key, const std::string& value);
  /// Reads a string dataset (scalar or 1-D, variable or fixed length). Throws InputError naming
  /// the key for a missing or non-string dataset.
  std::vector<std::string> ReadStrings(const std::string& key) const;
  std::string ReadString(const std::string& key) const;

  /// Writes rows [row0, row0 + rows) along the first dimension of an existing dataset.
  void WriteRows(const std::string& key, int64_t row0, int64_t rows, Type type, const void* data);

  /// Closes; a file from Create() is then written to its path with every write checked: throws
  /// IoError(path, ...) when that fails (disk full, file too large), InputError when HDF5 reports
  /// a failure. The destructor closes silently and, for a file from Create(), writes nothing.
  void Close();

 private:
  File(int64_t id, std::string path);
  void EnsureGroup(const std::string& group);
  template <typename T>
  std::vector<T> Read(const std::string& key, int64_t mem_type) const;

  int64_t id_ = -1;  ///< hid_t
  std::string path_;
  std::unique_ptr<MemoryImage> image_;  ///< from Create(): the bytes Close() writes to path_
};

/// True when the file starts with the HDF5 signature.
bool IsHdf5File(const std::string& path);

}  // namespace idm::h5

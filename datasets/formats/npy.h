// NumPy .npy files (format versions 1.0, 2.0 and 3.0): the AgiBot / Genie-Envisioner calibration
// files intrinsic_<camera>.npy [3,3] and extrinsic_<camera>.npy [T,4,4].
//
// Supported: little-endian float32 ('<f4') and float64 ('<f8'), C order. Anything else (big
// endian, integers, Fortran order, object arrays, a truncated payload) is refused with an
// InputError naming the file and the header field.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace idm {

/// An array read from a .npy file: its shape (empty for a scalar) and its values as double in C
/// (row-major) order.
struct NpyArray {
  std::vector<int64_t> shape;
  std::vector<double> values;
  int64_t NumElements() const;
};

/// Reads a .npy file. Throws InputError(path, field, expected, found).
NpyArray ReadNpy(const std::string& path);
/// Parses .npy bytes; `source` names them in errors.
NpyArray ParseNpy(const std::string& bytes, const std::string& source);

/// Writes a float64 ('<f8', version 1.0, C order) .npy file atomically; values.size() must equal
/// the product of shape.
void WriteNpy(const std::string& path, const std::vector<int64_t>& shape,
              const std::vector<double>& values);

}  // namespace idm

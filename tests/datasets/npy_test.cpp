// The .npy reader: versions, dtypes, and clear errors for what it does not support.
#include <cstring>
#include <fstream>

#include <gtest/gtest.h>

#include "common/error.h"
#include "datasets/formats/npy.h"
#include "episode_test_util.h"

namespace idm {
namespace {
using testing::TempDir;

// A .npy file with the given header dict and raw payload (version `major`).
std::string NpyBytes(const std::string& dict, const std::string& payload, int major = 1) {
  std::string header = dict;
  const size_t len_bytes = major == 1 ? 2 : 4;
  const size_t total = 8 + len_bytes + header.size() + 1;
  header += std::string((64 - total % 64) % 64, ' ') + "\n";
  std::string out = "\x93NUMPY";
  out += static_cast<char>(major);
  out += '\0';
  for (size_t i = 0; i < len_bytes; ++i)
    out += static_cast<char>((header.size() >> (8 * i)) & 0xff);
  return out + header + payload;
}

template <typename T>
std::string Payload(const std::vector<T>& v) {
  return std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
}

std::string ErrorOf(const std::string& bytes) {
  try {
    ParseNpy(bytes, "x.npy");
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(Npy, WriteThenReadRoundTrips) {
  TempDir dir;
  const std::vector<double> v = {1.5, -2.25, 3.0, 4e-9, 5, 6};
  WriteNpy(dir / "a.npy", {2, 3}, v);
  const NpyArray a = ReadNpy(dir / "a.npy");
  EXPECT_EQ(a.shape, (std::vector<int64_t>{2, 3}));
  EXPECT_EQ(a.values, v);
  WriteNpy(dir / "b.npy", {6}, v);
  EXPECT_EQ(ReadNpy(dir / "b.npy").shape, (std::vector<int64_t>{6}));
  EXPECT_EQ(testing::FileBytes(dir / "a.npy").size() % 16, 0u);
}

TEST(Npy, ReadsFloat32AndVersion2Headers) {
  const std::vector<float> f = {0.5f, 1.25f, -3.0f};
  const NpyArray a = ParseNpy(
      NpyBytes("{'descr': '<f4', 'fortran_order': False, 'shape': (3,), }", Payload(f)), "f");
  EXPECT_EQ(a.values, (std::vector<double>{0.5, 1.25, -3.0}));
  const std::vector<double> d = {7.0, 8.0, 9.0, 10.0};
  const NpyArray b =
      ParseNpy(NpyBytes("{\"shape\": (2, 1, 2), \"fortran_order\": False, \"descr\": \"<f8\"}",
                        Payload(d), 2),
               "d");
  EXPECT_EQ(b.shape, (std::vector<int64_t>{2, 1, 2}));
  EXPECT_EQ(b.values, d);
  const NpyArray s = ParseNpy(NpyBytes("{'descr': '<f8', 'fortran_order': False, 'shape': (), }",
                                       Payload(std::vector<double>{42.0})),
                              "s");
  EXPECT_TRUE(s.shape.empty());
  EXPECT_EQ(s.values, (std::vector<double>{42.0}));
}

TEST(Npy, RefusesWhatItDoesNotSupport) {
  const std::string p8 = Payload(std::vector<double>{1, 2, 3, 4});
  EXPECT_NE(ErrorOf(NpyBytes("{'descr': '>f8', 'fortran_order': False, 'shape': (4,), }", p8))
                .find("'>f8'"),
            std::string::npos);
  EXPECT_NE(ErrorOf(NpyBytes("{'descr': '<i8', 'fortran_order': False, 'shape': (4,), }", p8))
                .find("'<i8'"),
            std::string::npos);
  EXPECT_NE(ErrorOf(NpyBytes("{'descr': '<f8', 'fortran_order': True, 'shape': (2, 2), }", p8))
                .find("fortran_order"),
            std::string::npos);
  const std::string truncated =
      ErrorOf(NpyBytes("{'descr': '<f8', 'fortran_order': False, 'shape': (3, 3), }", p8));
  EXPECT_NE(truncated.find("truncated"), std::string::npos) << truncated;
  EXPECT_NE(truncated.find("x.npy"), std::string::npos) << truncated;
  EXPECT_NE(ErrorOf("PK\x03\x04 not numpy").find("magic"), std::string::npos);
  EXPECT_NE(ErrorOf(NpyBytes("{'descr': '<f8', 'shape': (4,), }", p8)).find("fortran_order"),
            std::string::npos);
  EXPECT_NE(ErrorOf(NpyBytes("{'descr': '<f8', 'fortran_order': False, 'shape': (a,), }", p8))
                .find("npy header"),
            std::string::npos);
}

}  // namespace
}  // namespace idm

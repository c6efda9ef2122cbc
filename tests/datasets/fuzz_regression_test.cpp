// Inputs that the fuzz targets (fuzz/, scripts/fuzz.sh) or the sanitizer build found to crash
// a reader: each must now be refused with InputError. HDF5 inputs are kept as small files under
// tests/datasets/data/fuzz/.
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "common/error.h"
#include "datasets/formats/episode.h"
#include "datasets/formats/hdf5_util.h"
#include "datasets/formats/npy.h"
#include "datasets/formats/predictions.h"
#include "episode_test_util.h"

namespace idm {
namespace {

std::string NpyHeaderOnly(const std::string& dict) {
  std::string header = dict;
  header += std::string((64 - (10 + header.size() + 1) % 64) % 64, ' ') + "\n";
  std::string out = "\x93NUMPY";
  out += '\x01';
  out += '\x00';
  out += static_cast<char>(header.size() & 0xff);
  out += static_cast<char>((header.size() >> 8) & 0xff);
  return out + header;
}

// fuzz_npy: the element count of (2**48 - 1, 2**48 - 1) overflowed int64 (UBSan: signed integer
// overflow in NpyArray::NumElements) and wrapped to a small count.
TEST(FuzzRegression, NpyShapeWhoseElementCountOverflows) {
  const std::string bytes = NpyHeaderOnly(
      "{'descr': '<f8', 'fortran_order': False, 'shape': (281474976710655, 281474976710655), }");
  try {
    ParseNpy(bytes, "big.npy");
    FAIL() << "accepted a shape of 2**96 elements";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "data");
    EXPECT_NE(e.found().find("truncated"), std::string::npos) << e.what();
  }
  // Overflowing to exactly 0 (2**32 * 2**32 = 2**64) must not pass as an empty array either.
  EXPECT_THROW(ParseNpy(NpyHeaderOnly("{'descr': '<f4', 'fortran_order': False, 'shape': "
                                      "(4294967296, 4294967296), }"),
                        "zero.npy"),
               InputError);
  // A genuinely empty array with a huge other dimension stays readable.
  const NpyArray empty = ParseNpy(
      NpyHeaderOnly("{'descr': '<f8', 'fortran_order': False, 'shape': (281474976710655, 0), }"),
      "empty.npy");
  EXPECT_TRUE(empty.values.empty());
  EXPECT_EQ(empty.NumElements(), 0);
  // fuzz_npy: an empty array whose non-zero dimensions overflow when multiplied first
  // (85899345920 * 28147497671 * 0) made NumElements() overflow.
  const NpyArray empty3 = ParseNpy(NpyHeaderOnly("{'descr': '<f8', 'fortran_order': False, "
                                                 "'shape': (85899345920, 28147497671, 0), }"),
                                   "empty3.npy");
  EXPECT_EQ(empty3.NumElements(), 0);
  EXPECT_TRUE(empty3.values.empty());
}

// Found reviewing fuzz_proprio_h5's reader: the frame rate from the timestamp span subtracted
// int64 stamps, which overflows (UB) for a first stamp of INT64_MIN and a positive last one; the
// stamps are non-decreasing, so nothing refused them before.
TEST(FuzzRegression, ProprioTimestampSpanOverflow) {
  testing::TempDir dir;
  const std::string path = dir.path() + "/proprio_stats.h5";
  {
    h5::File f = h5::File::Create(path);
    const std::vector<int64_t> ts = {std::numeric_limits<int64_t>::min(), 1000};
    f.Write("timestamp", {2}, h5::Type::kInt64, ts.data());
    const std::vector<double> joints(2 * 14, 0.1), grippers(2 * 2, 0.5);
    f.Write("state/joint/position", {2, 14}, h5::Type::kFloat64, joints.data());
    f.Write("state/effector/position", {2, 2}, h5::Type::kFloat64, grippers.data());
    f.Close();
  }
  const Episode ep = ReadProprio(path);
  ASSERT_EQ(ep.NumFrames(), 2);
  EXPECT_GT(ep.fps, 0.0);
  EXPECT_LT(ep.fps, 1e-9);  // one interval of ~9.2e18 ns
}

// Found reviewing fuzz_predictions' reader: frame and episode indices are stored as int64 and
// held as int32; 2**32 + 1 wrapped to 1 and passed every check.
TEST(FuzzRegression, PredictionsIndexBeyondInt32) {
  testing::TempDir dir;
  const std::string path = dir.path() + "/p.h5";
  Predictions p;
  p.episode_task = {"1"};
  p.episode_id = {"2"};
  const std::vector<float> a(16, 0.f);
  p.AddRow(0, 0, 0.1f, false, a.data(), a.data(), nullptr);
  p.AddRow(0, 1, 0.1f, false, a.data(), a.data(), nullptr);
  WritePredictions(path, p);
  ASSERT_EQ(ReadPredictions(path).NumFrames(), 2);
  // Rewrite frames/frame as {0, 2**32 + 1} (a fresh file with the same other datasets).
  const std::string bad = dir.path() + "/bad.h5";
  {
    const h5::File in = h5::File::Open(path);
    h5::File out = h5::File::Create(bad);
    for (const char* key : {"format", "model", "run", "dataset", "split"})
      out.WriteString(key, in.ReadString(key));
    out.Write("version", {}, h5::Type::kInt64, in.ReadInt64("version").data());
    for (const char* key : {"action_names", "episodes/task", "episodes/id"})
      out.WriteStrings(key, in.ReadStrings(key));
    out.Write("dfa_angles_deg", {0}, h5::Type::kFloat64, nullptr);
    const std::vector<int64_t> frames = {0, (int64_t{1} << 32) + 1};
    out.Write("frames/episode", {2}, h5::Type::kInt64, in.ReadInt64("frames/episode").data());
    out.Write("frames/frame", {2}, h5::Type::kInt64, frames.data());
    out.Write("frames/occupancy", {2}, h5::Type::kFloat32, in.ReadFloat("frames/occupancy").data());
    for (const char* key : {"frames/mask_corrupted", "frames/has_gt"})
      out.Write(key, {2}, h5::Type::kUint8, in.ReadUint8(key).data());
    for (const char* key : {"frames/gt", "frames/pred"})
      out.Write(key, {2, 16}, h5::Type::kFloat32, in.ReadFloat(key).data());
    out.Write("frames/dfa_weights", {2, 0}, h5::Type::kFloat32, nullptr);
    out.Close();
  }
  try {
    ReadPredictions(bad);
    FAIL() << "frame 2**32 + 1 read as a valid index";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "frames/frame[1]") << e.what();
  }
}

}  // namespace
}  // namespace idm

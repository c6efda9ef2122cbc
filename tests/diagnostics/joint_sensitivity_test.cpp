// `idm sensitivity` in-process (diagnostics/joint_sensitivity.h AnalyzeSensitivity) on a tiny
// synth dataset: a shoulder step changes mask pixels, more of them at 256x256 than at 64x64; a zero
// step changes none; pixel size and EE displacement scale with the image size; bad input names
// its field; same options, same bytes.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <string>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"
#include "datasets/formats/episode_source.h"
#include "datasets/formats/hdf5_util.h"
#include "datasets/synth/synth.h"
#include "diagnostics/joint_sensitivity.h"
#include "geometry/action_layout.h"
#include "tests/support/input_error.h"
#include "tests/support/temp_dir.h"

namespace {

namespace fs = std::filesystem;
namespace dx = idm::diagnostics;
using idm::testing::ErrorOf;

class JointSensitivity : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new idm::testing::TempDir("joint_sensitivity");
    data_ = *dir_ / "data";
    idm::SynthOptions o;
    o.out = data_;
    o.episodes = 2;
    o.tasks = 2;
    o.width = 64;
    o.height = 64;
    o.fps = 6;
    o.eval_fraction = 0.5;
    o.corrupt_fraction = 0;
    idm::RunSynth(o);
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static dx::SensitivityOptions Options(const std::string& out) {
    dx::SensitivityOptions o;
    o.data = data_;
    o.split = "";
    o.frames_per_episode = 2;
    o.sizes = {{64, 64}, {256, 256}};
    o.out = *dir_ / out;
    return o;
  }
  // Sum of a column over the rows of one dimension and size.
  static int64_t Sum(const dx::SensitivityResult& r, int dimension, int size, bool binary) {
    int64_t s = 0;
    for (const dx::SensitivityRow& row : r.rows) {
      if (row.dimension == dimension && row.size == size) {
        s += binary ? row.binary_pixels : row.id_pixels;
      }
    }
    return s;
  }
  static idm::testing::TempDir* dir_;
  static std::string data_;
};
idm::testing::TempDir* JointSensitivity::dir_ = nullptr;
std::string JointSensitivity::data_;

TEST_F(JointSensitivity, AShoulderStepChangesPixelsAndMoreAtHigherResolution) {
  const dx::SensitivityResult r = dx::AnalyzeSensitivity(Options("visible"));
  EXPECT_EQ(r.frames, 4);
  EXPECT_EQ(r.used_dimensions.size(), 16u);
  EXPECT_EQ(r.rows.size(), 4u * 16u * 2u);
  EXPECT_EQ(r.renders, 4 * 2 * 17);
  EXPECT_EQ(r.light_frames + r.heavy_frames, r.frames);
  // Joint 1 of each arm swings the whole arm: visible in a frame that shows the arm.
  for (int d : {0, 8}) {
    const int64_t at64 = Sum(r, d, 0, false), at256 = Sum(r, d, 1, false);
    EXPECT_GT(at64, 0) << r.dimensions[d];
    EXPECT_GT(at256, at64) << r.dimensions[d];
    EXPECT_GT(Sum(r, d, 1, true), Sum(r, d, 0, true)) << r.dimensions[d];
  }
  for (const dx::SensitivityRow& row : r.rows) {
    // A pixel that turns robot / background changes its link id too.
    EXPECT_LE(row.binary_pixels, row.id_pixels);
    EXPECT_GT(row.joint_change, 0) << r.dimensions[row.dimension] << " frame " << row.frame;
    EXPECT_NEAR(std::abs(row.delta), idm::ActionLayout::IsGripper(row.dimension) ? 0.5 : 0.1,
                1e-12);
  }
  // The outputs, and summary keys the docs name.
  ASSERT_TRUE(fs::is_regular_file(r.csv_path));
  const nlohmann::json s = idm::ReadJsonFile(r.summary_path);
  EXPECT_EQ(s["format"], "idm-sensitivity");
  EXPECT_EQ(s["frames"]["all"], 4);
  const nlohmann::json& joint1 = s["sizes"]["256x256"]["dimensions"]["left_joint1"]["all"];
  EXPECT_EQ(joint1["id_pixels"]["n"], 4);
  EXPECT_GE(joint1["id_pixels"]["p90"].get<double>(), joint1["id_pixels"]["median"].get<double>());
  EXPECT_GE(joint1["id_pixels"]["median"].get<double>(), joint1["id_pixels"]["p10"].get<double>());
  EXPECT_TRUE(s["sizes"]["64x64"]["mm_per_px"]["left"]["median"].is_number());
  // One csv line per row plus the header.
  const std::string csv = idm::ReadTextFile(r.csv_path);
  EXPECT_EQ(static_cast<size_t>(std::count(csv.begin(), csv.end(), '\n')), r.rows.size() + 1);
}

TEST_F(JointSensitivity, AZeroStepChangesNothing) {
  dx::SensitivityOptions o = Options("zero");
  o.delta = 0;
  o.gripper_delta = 0;
  const dx::SensitivityResult r = dx::AnalyzeSensitivity(o);
  ASSERT_FALSE(r.rows.empty());
  int64_t robot = 0;
  for (const dx::SensitivityRow& row : r.rows) {
    robot += row.robot_pixels;
    EXPECT_EQ(row.id_pixels, 0);
    EXPECT_EQ(row.binary_pixels, 0);
    EXPECT_EQ(row.joint_change, 0);
    if (row.ee_px) {
      EXPECT_EQ(*row.ee_px, 0);
    }
  }
  EXPECT_GT(robot, 0);  // the robot is in view: zero changes are the step's, not an empty mask
}

TEST_F(JointSensitivity, PixelSizeHalvesAndDisplacementDoublesWhenTheSizeDoubles) {
  dx::SensitivityOptions o = Options("scale");
  o.sizes = {{64, 64}, {128, 128}};
  const dx::SensitivityResult r = dx::AnalyzeSensitivity(o);
  std::map<std::tuple<std::string, int, int>, const dx::SensitivityRow*> at64;
  for (const dx::SensitivityRow& row : r.rows) {
    if (row.size == 0) at64[{row.episode, row.frame, row.dimension}] = &row;
  }
  int compared = 0;
  for (const dx::SensitivityRow& row : r.rows) {
    if (row.size != 1) continue;
    const dx::SensitivityRow* small = at64.at({row.episode, row.frame, row.dimension});
    ASSERT_TRUE(row.mm_per_px && small->mm_per_px);
    EXPECT_NEAR(*row.mm_per_px * 2, *small->mm_per_px, 1e-9 * *small->mm_per_px);
    ASSERT_TRUE(row.ee_px && small->ee_px);
    EXPECT_NEAR(*row.ee_px, 2 * *small->ee_px, 1e-6);
    ++compared;
  }
  EXPECT_EQ(compared, 4 * 16);
  const nlohmann::json& s = r.summary["sizes"];
  EXPECT_NEAR(s["64x64"]["mm_per_px"]["right"]["median"].get<double>(),
              2 * s["128x128"]["mm_per_px"]["right"]["median"].get<double>(), 1e-9);
}

TEST_F(JointSensitivity, BadInputNamesTheField) {
  dx::SensitivityOptions o = Options("bad");
  o.split = "no_such_split";
  idm::InputError e = ErrorOf([&] { dx::AnalyzeSensitivity(o); });
  EXPECT_EQ(e.field(), "split") << e.what();
  EXPECT_NE(std::string(e.what()).find("eval"), std::string::npos) << e.what();
  EXPECT_NE(std::string(e.what()).find("no_such_split"), std::string::npos) << e.what();

  e = ErrorOf([&] { dx::ParseImageSizes("64x64,0x64"); });
  EXPECT_EQ(e.field(), "--sizes") << e.what();
  EXPECT_NE(std::string(e.what()).find("0x64"), std::string::npos) << e.what();
  for (const char* bad : {"", "64", "x64", "64x", "64x64x2", "-1x64", "99999x64", "a x b"}) {
    EXPECT_THROW(dx::ParseImageSizes(bad), idm::InputError) << "'" << bad << "'";
  }
  EXPECT_EQ(dx::ParseImageSizes("32x16,8x8").size(), 2u);
  EXPECT_EQ(dx::ParseImageSizes("32x16")[0].height, 16);

  o = Options("bad");
  o.sizes = {{0, 64}};
  e = ErrorOf([&] { dx::AnalyzeSensitivity(o); });
  EXPECT_EQ(e.field(), "sizes") << e.what();
  EXPECT_NE(std::string(e.what()).find("0x64"), std::string::npos) << e.what();

  o = Options("bad");
  o.frames_per_episode = 0;
  EXPECT_EQ(ErrorOf([&] { dx::AnalyzeSensitivity(o); }).field(), "frames_per_episode");

  // A dataset whose episode holds no joint states (timestamps and grippers only).
  const idm::testing::TempDir copy("joint_sensitivity_nostate");
  const std::string root = copy / "data";
  fs::copy(data_, root, fs::copy_options::recursive);
  const auto source = idm::OpenDataset(root);
  const idm::EpisodeRef ref = source->Episodes()[0];
  const idm::Episode labels = source->ReadLabels(ref);
  {
    idm::h5::File f = idm::h5::File::Create(ref.proprio_path);
    const int64_t T = labels.NumFrames();
    f.Write("timestamp", {T}, idm::h5::Type::kInt64, labels.timestamp_ns.data());
    std::vector<double> eff(static_cast<size_t>(T) * 2, 0.0);
    f.Write("state/effector/position", {T, 2}, idm::h5::Type::kFloat64, eff.data());
    f.Close();
  }
  o = Options("bad");
  o.data = root;
  e = ErrorOf([&] { dx::AnalyzeSensitivity(o); });
  EXPECT_NE(std::string(e.what()).find("state/joint/position"), std::string::npos) << e.what();
  EXPECT_NE(e.file().find("proprio_stats"), std::string::npos) << e.what();
}

TEST_F(JointSensitivity, SameOptionsSameBytesAnotherSeedAnotherSample) {
  dx::SensitivityOptions o = Options("det_a");
  o.sizes = {{64, 64}};
  const dx::SensitivityResult a = dx::AnalyzeSensitivity(o);
  o.out = *dir_ / "det_b";
  const dx::SensitivityResult b = dx::AnalyzeSensitivity(o);
  EXPECT_EQ(idm::ReadTextFile(a.summary_path), idm::ReadTextFile(b.summary_path));
  EXPECT_EQ(idm::ReadTextFile(a.csv_path), idm::ReadTextFile(b.csv_path));
  o.out = *dir_ / "det_c";
  o.seed = 7;
  const dx::SensitivityResult c = dx::AnalyzeSensitivity(o);
  EXPECT_NE(idm::ReadTextFile(a.csv_path), idm::ReadTextFile(c.csv_path));
  // The eval split (synth: one of the two episodes) and max_episodes select episodes.
  o.out = *dir_ / "det_d";
  o.split = "eval";
  EXPECT_EQ(dx::AnalyzeSensitivity(o).summary["episodes"], 1);
  o.split = "";
  o.max_episodes = 1;
  EXPECT_EQ(dx::AnalyzeSensitivity(o).summary["episodes"], 1);
}

}  // namespace

// idm pretrain (libidm/pretrain): segmentation classes, the TorchScript export contract, the
// exported encoder inside StableIDM, and a tiny end-to-end run (files, validation numbers,
// quality figure, determinism, resume after a kill, bad input).
#include "libidm/pretrain/pretrain.h"

#include <filesystem>
#include <fstream>
#include <set>

#include <gtest/gtest.h>
#include <torch/script.h>
#include <torch/torch.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/error.h"
#include "common/io.h"
#include "datasets/formats/episode.h"
#include "geometry/builtin_robot.h"
#include "libidm/models/idm_model.h"
#include "libidm/models/model_factory.h"
#include "libidm/pretrain/pretrain_net.h"
#include "tests/datasets/episode_test_util.h"
#include "tests/libidm/test_models_util.h"
#include "tests/support/temp_dir.h"

namespace idm {
namespace {

namespace fs = std::filesystem;

::testing::Environment* const kSingleThread =
    ::testing::AddGlobalTestEnvironment(new testing_util::SingleThreadEnvironment);

RobotModel Builtin() {
  UrdfLoadOptions o;
  o.load_meshes = false;
  return LoadRobot("builtin", o);
}

int ClassOf(const SegmentationClasses& c, const RobotModel& m, const std::string& link) {
  return c.of_value[static_cast<size_t>(m.LinkIndex(link) + 1)];
}

std::string ClassName(const SegmentationClasses& c, const RobotModel& m, const std::string& link) {
  return c.names[static_cast<size_t>(ClassOf(c, m, link))];
}

TEST(PretrainClasses, BuiltinRobotPartsAlongTheChain) {
  const RobotModel m = Builtin();
  const ActionLayout layout = DetectActionLayout(m);
  const SegmentationClasses c8 = MakeSegmentationClasses(m, layout, 8);
  ASSERT_EQ(c8.num_classes(), 18);
  EXPECT_EQ(c8.of_value[0], 0);
  EXPECT_EQ(ClassName(c8, m, "body_link1"), "robot");
  EXPECT_EQ(ClassName(c8, m, "head_camera_link"), "robot");
  EXPECT_EQ(ClassName(c8, m, "arm_l_base_link"), "robot");  // mount above joint 1
  EXPECT_EQ(ClassName(c8, m, "arm_l_link1"), "left_j1");
  EXPECT_EQ(ClassName(c8, m, "arm_l_link4"), "left_j4");
  EXPECT_EQ(ClassName(c8, m, "arm_l_end_link"), "left_j7");
  EXPECT_EQ(ClassName(c8, m, "gripper_l_base_link"), "left_gripper");
  EXPECT_EQ(ClassName(c8, m, "gripper_l_finger2"), "left_gripper");
  EXPECT_EQ(ClassName(c8, m, "arm_r_link2"), "right_j2");
  EXPECT_EQ(ClassName(c8, m, "gripper_r_center_link"), "right_gripper");
  EXPECT_EQ(c8.of_value[250], 1);  // a value past the links: robot

  const SegmentationClasses c4 = MakeSegmentationClasses(m, layout, 4);
  ASSERT_EQ(c4.num_classes(), 10);
  EXPECT_EQ(ClassName(c4, m, "arm_l_link1"), "left_shoulder");
  EXPECT_EQ(ClassName(c4, m, "arm_r_link3"), "right_elbow");
  EXPECT_EQ(ClassName(c4, m, "arm_r_end_link"), "right_wrist");
  EXPECT_EQ(ClassName(c4, m, "gripper_r_finger1"), "right_gripper");
  const SegmentationClasses c1 = MakeSegmentationClasses(m, layout, 1);
  ASSERT_EQ(c1.num_classes(), 4);
  EXPECT_EQ(ClassName(c1, m, "gripper_l_finger1"), "left");
  EXPECT_EQ(ClassName(c1, m, "arm_r_link6"), "right");
  EXPECT_THROW(MakeSegmentationClasses(m, layout, 3), InputError);
}

TEST(PretrainExport, TorchScriptEqualsTheCppModule) {
  torch::manual_seed(3);
  PretrainNetOptions o;
  o.stem_width = 8;
  o.channels = 16;
  o.decoder_width = 8;
  o.classes = 5;
  PretrainNet net(o);
  net->eval();
  testing::TempDir dir("export");
  const std::string path = dir.path() + "/enc.pt";
  net->ExportEncoder().save(path);
  torch::jit::Module loaded = torch::jit::load(path);
  for (const auto& size : std::vector<std::pair<int64_t, int64_t>>{{32, 48}, {24, 24}}) {
    const torch::Tensor x = torch::randn({3, 3, size.first, size.second});
    torch::NoGradGuard ng;
    const PretrainNetOutput ref = net->Forward(x, /*decode=*/false);
    const auto out = loaded.forward({x}).toTuple()->elements();
    ASSERT_EQ(out.size(), 2u);
    const torch::Tensor tokens = out[0].toTensor(), global = out[1].toTensor();
    const int64_t h = size.first / 8, w = size.second / 8;
    ASSERT_EQ(tokens.sizes(), (std::vector<int64_t>{3, h * w, 18}));
    ASSERT_EQ(global.sizes(), (std::vector<int64_t>{3, 36}));
    const torch::Tensor expect_tokens = ref.grid.flatten(2).transpose(1, 2);
    EXPECT_LT((tokens - expect_tokens).abs().max().item<double>(), 1e-5);
    EXPECT_LT((global - ref.global).abs().max().item<double>(), 1e-5);
    // Coordinate channels: x then y at cell centres, row-major tokens.
    EXPECT_NEAR(tokens[0][0][16].item<double>(), 1.0 / w - 1, 1e-6);
    EXPECT_NEAR(tokens[0][0][17].item<double>(), 1.0 / h - 1, 1e-6);
    EXPECT_NEAR(tokens[1][h * w - 1][16].item<double>(), 1 - 1.0 / w, 1e-6);
    EXPECT_NEAR(tokens[1][h * w - 1][17].item<double>(), 1 - 1.0 / h, 1e-6);
    EXPECT_NEAR(tokens[2][1][16].item<double>(), 3.0 / w - 1, 1e-6);  // second cell of row 0
  }
  for (const auto& p : loaded.parameters()) EXPECT_FALSE(p.requires_grad());
}

TEST(PretrainExport, StableIdmCpuPresetRunsOnTheExport) {
  torch::manual_seed(0);
  PretrainNet net(PretrainNetOptions{});  // the defaults of idm pretrain: W 32, C 64
  testing::TempDir dir("stableidm");
  const std::string path = dir.path() + "/encoder.pt";
  net->ExportEncoder().save(path);
  ModelConfig c = MakePresetConfig("stableidm", "cpu");
  c.encoder.type = "torchscript";
  c.encoder.path = path;
  c.encoder.channels = 66;
  c.encoder.global_channels = 132;
  c.encoder.grid = 12;
  c.image_width = c.image_height = 96;
  ModelHandle h = MakeModel(c);
  h.module->eval();
  torch::Tensor images, masks;
  testing_util::RandomClip(1, c.window, 96, 96, &images, &masks);
  torch::NoGradGuard ng;
  const ModelOutput out = h.module->Forward(images, masks);
  ASSERT_EQ(out.actions.sizes(), (std::vector<int64_t>{1, c.window, 16}));
  EXPECT_TRUE(torch::isfinite(out.actions).all().item<bool>());
}

// ------------------------------------------------------------------ a tiny link-ID dataset

constexpr int kEpisodes = 8;

/// Frames with coloured blobs whose mask values are builtin link IDs; an eval-split episode whose
/// masks hold a value no robot link has (reading it would fail).
void WriteLinkDataset(const std::string& root, bool binary = false) {
  const RobotModel m = Builtin();
  struct Blob {
    const char* link;
    cv::Scalar bgr;
    int r;
  };
  const std::vector<Blob> blobs = {
      {"body_link2", {90, 90, 90}, 9},    {"arm_l_link2", {20, 20, 230}, 6},
      {"arm_l_link4", {20, 200, 230}, 5}, {"gripper_l_finger1", {230, 230, 20}, 4},
      {"arm_r_link2", {230, 20, 20}, 6},  {"arm_r_end_link", {20, 230, 20}, 5}};
  EpisodeWriter writer(root);
  std::vector<EpisodeRef> refs;
  for (int e = 0; e <= kEpisodes; ++e) {
    const bool eval = e == kEpisodes;
    const Episode ep = testing::MakeEpisode("3", std::to_string(200 + e));
    std::vector<cv::Mat> frames, masks;
    for (int t = 0; t < testing::kT; ++t) {
      cv::Mat f(testing::kH, testing::kW, CV_8UC3, cv::Scalar(120 + 5 * e, 140, 100 + 3 * t));
      cv::Mat mk = cv::Mat::zeros(testing::kH, testing::kW, CV_8UC1);
      for (size_t b = 0; b < blobs.size(); ++b) {
        const int x = static_cast<int>((7 + 11 * b + 2 * t + 5 * e) % testing::kW);
        const int y = static_cast<int>((9 + 7 * b + t + 3 * e) % testing::kH);
        const int value = binary ? 1 : eval ? 250 : m.LinkIndex(blobs[b].link) + 1;
        cv::circle(f, {x, y}, blobs[b].r, blobs[b].bgr, cv::FILLED);
        cv::circle(mk, {x, y}, blobs[b].r, cv::Scalar(value), cv::FILLED);
      }
      frames.push_back(f);
      masks.push_back(mk);
    }
    writer.Write(ep, frames, masks);
    EpisodeRef r;
    r.task = ep.task;
    r.episode = ep.episode;
    r.split = eval ? "eval" : "train";
    refs.push_back(r);
  }
  writer.WriteIndex(refs);
}

std::string Bytes(const std::string& path) { return testing::FileBytes(path); }

class PretrainRun : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir("pretrain");
    WriteLinkDataset(dir_->path() + "/data");
  }
  static void TearDownTestSuite() { delete dir_; }
  static PretrainOptions Tiny(const std::string& name) {
    PretrainOptions o;
    o.data = dir_->path() + "/data";
    o.out = dir_->path() + "/" + name + "/encoder.pt";
    o.width = 32;
    o.height = 24;
    o.channels = 16;
    o.stem_width = 8;
    o.epochs = 3;
    o.batch_size = 8;
    o.lr = 1e-2;
    o.checkpoint_every = 10;
    o.threads = 1;
    o.workers = 1;
    o.figure_frames = 3;
    return o;
  }
  static testing::TempDir* dir_;
};
testing::TempDir* PretrainRun::dir_ = nullptr;

TEST_F(PretrainRun, WritesEncoderJsonAndFigureFromTheTrainSplitOnly) {
  const PretrainOptions o = Tiny("a");
  const PretrainResult r = Pretrain(o);  // the eval episode's masks (value 250) are never read
  EXPECT_EQ(r.train_episodes, 7);
  EXPECT_EQ(r.val_episodes, 1);
  EXPECT_EQ(r.train_frames, 7 * testing::kT);
  EXPECT_EQ(r.val_frames, testing::kT);
  EXPECT_EQ(r.total_steps, 3 * (7 * testing::kT / 8));
  EXPECT_EQ(r.steps_done, r.total_steps);
  EXPECT_EQ(r.channels, 18);
  EXPECT_EQ(r.global_channels, 36);
  EXPECT_EQ(r.grid_height, 3);
  EXPECT_EQ(r.grid_width, 4);
  ASSERT_EQ(r.classes.size(), 18u);
  ASSERT_TRUE(fs::exists(r.encoder_path));
  ASSERT_TRUE(fs::exists(r.json_path));
  ASSERT_TRUE(fs::exists(r.figure_path));
  EXPECT_EQ(fs::path(r.figure_path).filename(), "encoder.quality.png");
  EXPECT_GT(r.train_frames_per_s, 0);
  EXPECT_GT(r.encode_frames_per_s, 0);
  // Classes present in validation (background, robot, 5 arm parts) have numbers; absent ones NaN.
  int present = 0;
  for (double v : r.val_iou) present += std::isfinite(v);
  EXPECT_EQ(present, 7);
  EXPECT_GE(r.mean_iou, 0.0);
  EXPECT_LE(r.mean_iou, 1.0);
  // Better than the constant predictor (all background: mIoU = IoU_bg / 7 < 0.15).
  EXPECT_GT(r.mean_iou, 0.25) << r.mean_iou;
  EXPECT_GT(r.val_iou[0], 0.8);

  const nlohmann::json j = ReadJsonFile(r.json_path);
  EXPECT_EQ(j["encoder"]["type"], "torchscript");
  EXPECT_EQ(j["encoder"]["channels"], 18);
  EXPECT_EQ(j["encoder"]["global_channels"], 36);
  EXPECT_EQ(j["encoder"]["grid"], 3);
  EXPECT_EQ(j["image"]["width"], 32);
  EXPECT_EQ(j["dataset"]["split"], "train");
  EXPECT_EQ(j["dataset"]["val_episodes"].size(), 1u);
  EXPECT_EQ(j["classes"].size(), 18u);
  EXPECT_EQ(j["quality_figure"], "encoder.quality.png");
  EXPECT_TRUE(j["validation"]["mean_iou"].is_number());
  EXPECT_TRUE(j["validation"]["iou"]["left_j7"].is_null());  // absent from the data
  EXPECT_EQ(j["training"]["steps"], r.total_steps);
  EXPECT_EQ(std::string(j["dataset"]["episodes_hash"]).rfind("fnv1a64:", 0), 0u);

  // The figure: 3 rows x 4 columns, with the class colours of the arm parts in it.
  const cv::Mat png = cv::imread(r.figure_path, cv::IMREAD_COLOR);
  ASSERT_FALSE(png.empty());
  EXPECT_GT(png.cols, 4 * 32 * 4);
  EXPECT_GT(png.rows, 3 * 24 * 4);
  std::set<uint32_t> colours;
  for (int y = 0; y < png.rows; ++y)
    for (int x = 0; x < png.cols; ++x) {
      const cv::Vec3b p = png.at<cv::Vec3b>(y, x);
      colours.insert(p[0] << 16 | p[1] << 8 | p[2]);
    }
  EXPECT_GT(colours.size(), 20u);
  const nlohmann::json left2 = j["class_colors"][3];  // left_j2: true column shows it
  EXPECT_TRUE(colours.count(static_cast<uint32_t>(left2[2]) << 16 |
                            static_cast<uint32_t>(left2[1]) << 8 |
                            static_cast<uint32_t>(left2[0])));

  // StableIDM (cpu preset settings) on the export at the encoder's image size.
  ModelConfig c = MakePresetConfig("stableidm", "cpu");
  c.encoder.type = "torchscript";
  c.encoder.path = j["encoder"]["path"];
  c.encoder.channels = j["encoder"]["channels"];
  c.encoder.global_channels = j["encoder"]["global_channels"];
  c.encoder.grid = j["encoder"]["grid"];
  c.image_width = 32;
  c.image_height = 24;
  ModelHandle h = MakeModel(c);
  torch::Tensor images, masks;
  testing_util::RandomClip(2, c.window, 24, 32, &images, &masks);
  torch::NoGradGuard ng;
  EXPECT_EQ(h.module->Forward(images, masks).actions.sizes(),
            (std::vector<int64_t>{2, c.window, 16}));

  // A second run into the same output needs --resume; resuming a finished run does nothing.
  EXPECT_THROW(Pretrain(o), InputError);
  PretrainOptions again = o;
  again.resume = true;
  const PretrainResult done = Pretrain(again);
  EXPECT_TRUE(done.already_complete);
  EXPECT_NEAR(done.mean_iou, r.mean_iou, 1e-12);
  // Other options on resume: refused.
  again.lr = 5e-3;
  EXPECT_THROW(Pretrain(again), InputError);
}

TEST_F(PretrainRun, SameSeedSameBytesAndResumeAfterAKillEqualsAnUninterruptedRun) {
  PretrainOptions o = Tiny("full");
  o.epochs = 2;
  Pretrain(o);
  const std::string full = Bytes(o.out);
  ASSERT_FALSE(full.empty());

  PretrainOptions same = o;
  same.out = dir_->path() + "/same/encoder.pt";
  Pretrain(same);
  EXPECT_TRUE(Bytes(same.out) == full) << "same seed, other bytes";

  PretrainOptions other = o;
  other.out = dir_->path() + "/other/encoder.pt";
  other.seed = 1;
  Pretrain(other);
  EXPECT_FALSE(Bytes(other.out) == full) << "another seed, same bytes";

  PretrainOptions killed = o;
  killed.out = dir_->path() + "/killed/encoder.pt";
  PretrainCallbacks cb;
  int stopped_at = 0;
  cb.after_checkpoint = [&](int step) {
    stopped_at = step;
    return false;
  };
  const PretrainResult part = Pretrain(killed, cb);
  EXPECT_EQ(stopped_at, 10);
  EXPECT_EQ(part.steps_done, 10);
  EXPECT_FALSE(fs::exists(killed.out));
  killed.resume = true;
  killed.threads = 1;
  const PretrainResult resumed = Pretrain(killed);
  EXPECT_EQ(resumed.resumed_from, 10);
  EXPECT_EQ(resumed.steps_done, resumed.total_steps);
  EXPECT_TRUE(Bytes(killed.out) == full) << "resumed run differs";
  EXPECT_TRUE(Bytes(resumed.figure_path) ==
              Bytes((fs::path(o.out).parent_path() / "encoder.quality.png").string()));
}

TEST(PretrainInput, BinaryMasksAndBadOptionsAreInputErrors) {
  testing::TempDir dir("binary");
  WriteLinkDataset(dir.path() + "/data", /*binary=*/true);
  PretrainOptions o;
  o.data = dir.path() + "/data";
  o.out = dir.path() + "/enc.pt";
  o.width = o.height = 32;
  o.workers = 1;
  try {
    Pretrain(o);
    FAIL() << "binary masks accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("link-ID"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(o.out));
  PretrainOptions bad = o;
  bad.width = 30;
  EXPECT_THROW(Pretrain(bad), InputError);
  bad = o;
  bad.split = "eval";
  EXPECT_THROW(Pretrain(bad), InputError);
  bad = o;
  bad.split = "";
  EXPECT_THROW(Pretrain(bad), InputError);
  bad = o;
  bad.parts_per_arm = 5;
  EXPECT_THROW(Pretrain(bad), InputError);
}

}  // namespace
}  // namespace idm

// The dataset interface (datasets/formats/episode_source.h): OpenDataset on a written AgiBot
// dataset, its errors, and a format of the test's own registered beside AgiBot and read by the
// training window pipeline (the recipe "A new dataset format" in docs/EXTENDING.md).
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "common/error.h"
#include "datasets/formats/dataset_summary.h"
#include "datasets/formats/episode.h"
#include "datasets/formats/episode_source.h"
#include "datasets/training/window_dataset.h"
#include "tests/datasets/episode_test_util.h"

namespace idm {
namespace {

namespace fs = std::filesystem;

std::string Message(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no InputError)";
}

// Two episodes with splits, written as `idm synth` writes them.
std::string WriteAgibot(const testing::TempDir& dir) {
  const std::string root = dir / "data";
  EpisodeWriter writer(root);
  writer.Write(testing::MakeEpisode("327", "1"), testing::MakeFrames(), testing::MakeMasks());
  writer.Write(testing::MakeEpisode("327", "2"), testing::MakeFrames(), testing::MakeMasks());
  std::vector<EpisodeRef> index(2);
  index[0].task = index[1].task = "327";
  index[0].episode = "1";
  index[0].split = "train";
  index[1].episode = "2";
  index[1].split = "eval";
  writer.WriteIndex(index);
  return root;
}

TEST(EpisodeSource, OpensAWrittenAgibotDataset) {
  testing::TempDir dir;
  const std::string root = WriteAgibot(dir);
  const std::unique_ptr<EpisodeSource> source = OpenDataset(root);
  EXPECT_EQ(source->Format(), "agibot");
  EXPECT_EQ(source->Root(), root);
  ASSERT_EQ(source->Episodes().size(), 2u);
  EXPECT_EQ(source->Episodes()[0].split, "train");
  EXPECT_EQ(source->InSplit("eval").size(), 1u);
  EXPECT_EQ(source->CompleteInSplit("train").size(), 1u);
  EXPECT_EQ(source->CompleteInSplit("").size(), 2u);
  const EpisodeRef& ref = source->Find("327", "2");
  EXPECT_EQ(ref.episode, "2");
  EXPECT_NE(Message([&] { source->Find("327", "9"); }).find("327/9"), std::string::npos);

  // Read is the reader's ReadEpisode; ReadLabels the labels without the camera.
  const Episode read = source->Read(ref);
  const Episode direct = ReadEpisode(EpisodeRefFor(root, "327", "2"));
  EXPECT_EQ(read.timestamp_ns, direct.timestamp_ns);
  EXPECT_EQ(testing::MaxAbsDiff(read.state_joint, direct.state_joint), 0.0);
  EXPECT_EQ(read.occupancy, direct.occupancy);
  ASSERT_TRUE(read.camera.has_value());
  const Episode labels = source->ReadLabels(ref);
  EXPECT_DOUBLE_EQ(labels.fps, 30.0);
  EXPECT_EQ(labels.task, "327");
  EXPECT_EQ(labels.episode, "2");
  EXPECT_FALSE(labels.camera.has_value());
  EXPECT_EQ(testing::MaxAbsDiff(labels.action_joint, direct.action_joint), 0.0);

  // OpenFrames decodes the frames ReadFrames gives, front to back.
  const std::vector<cv::Mat> frames = source->ReadFrames(ref);
  ASSERT_EQ(static_cast<int>(frames.size()), testing::kT);
  const std::unique_ptr<FrameStream> stream = source->OpenFrames(ref);
  for (int t = 0; t < testing::kT; t += 3) {
    EXPECT_EQ(cv::norm(stream->Frame(t), frames[t], cv::NORM_INF), 0.0) << t;
  }
  EXPECT_EQ(source->ReadMasks(ref).size(), frames.size());
  EXPECT_TRUE(source->ReadCamera(ref).has_value());

  // Where names the AgiBot files; Has says they are there.
  const EpisodeRef paths = EpisodeRefFor(root, "327", "2");
  EXPECT_EQ(source->Where(ref, EpisodePart::kLabels), paths.proprio_path);
  EXPECT_EQ(source->Where(ref, EpisodePart::kFrames), paths.video_path);
  EXPECT_EQ(source->Where(ref, EpisodePart::kMasks), paths.mask_dir);
  EXPECT_EQ(source->Where(ref, EpisodePart::kCamera), paths.camera_path);
  EXPECT_EQ(source->VideoFile(ref), paths.video_path);
  for (EpisodePart part :
       {EpisodePart::kLabels, EpisodePart::kFrames, EpisodePart::kMasks, EpisodePart::kCamera}) {
    EXPECT_TRUE(source->Has(ref, part));
  }
  EXPECT_TRUE(source->Check(ref).empty());

  // Other mask folder: none there.
  DatasetOptions other;
  other.masks = "masks_corrupted";
  const auto source2 = OpenDataset(root, other);
  EXPECT_FALSE(source2->Has(source2->Episodes()[0], EpisodePart::kMasks));
  EXPECT_TRUE(source2->ReadMasks(source2->Episodes()[0]).empty());

  // The summary `idm dataset info` prints.
  const DatasetSummary s = DescribeDataset(*source, 0.15);
  EXPECT_EQ(s.episodes, 2);
  EXPECT_EQ(s.frames, 2 * testing::kT);
  EXPECT_EQ(s.splits.at("train"), 1);
  EXPECT_EQ(s.light_frames + s.heavy_frames, 2 * testing::kT);
  EXPECT_NE(s.Text().find("episodes 2 (0 incomplete), tasks 1, frames 40"), std::string::npos)
      << s.Text();
  const DatasetCheck c = CheckDataset(*source);
  EXPECT_TRUE(c.Ok());
  EXPECT_EQ(c.Lines().back(), "2 episodes checked, 0 with problems (0 problems)");
}

TEST(EpisodeSource, AFolderInNoFormatIsAnErrorSayingWhatItHolds) {
  testing::TempDir dir;
  const std::string root = dir / "notes";
  fs::create_directories(root + "/images");
  std::ofstream(root + "/readme.txt") << "not a dataset";
  const std::string m = Message([&] { OpenDataset(root); });
  EXPECT_NE(m.find(root), std::string::npos) << m;
  EXPECT_NE(m.find("task_info/"), std::string::npos) << m;           // what was looked for
  EXPECT_NE(m.find("images/, readme.txt"), std::string::npos) << m;  // what was found
  fs::create_directories(dir / "empty");
  EXPECT_NE(Message([&] { OpenDataset(dir / "empty"); }).find("an empty folder"),
            std::string::npos);
  EXPECT_NE(Message([&] { OpenDataset(dir / "missing"); }).find("no such folder"),
            std::string::npos);
  // The training pipeline opens through OpenDataset too.
  WindowOptions wo;
  EXPECT_NE(Message([&] { WindowDataset::Load(root, "", wo); }).find("readme.txt"),
            std::string::npos);
}

TEST(EpisodeSource, AnUnknownFormatNamesTheKnownOnes) {
  testing::TempDir dir;
  const std::string root = WriteAgibot(dir);
  const std::string m = Message([&] { OpenDataset(root, {}, "lerobot2"); });
  EXPECT_NE(m.find("lerobot2"), std::string::npos) << m;
  EXPECT_NE(m.find("agibot"), std::string::npos) << m;
  EXPECT_EQ(OpenDataset(root, {}, "agibot")->Episodes().size(), 2u);
  EXPECT_THROW(RegisterDatasetFormat({"agibot", "again", [](const std::string&) { return false; },
                                      [](const std::string& r, const DatasetOptions& o) {
                                        return OpenAgibotDataset(r, o);
                                      }}),
               InputError);
}

// ---- A dataset format of the test's own: <root>/png_csv/<episode>/<frame>.png + actions.csv
// (one row of 16 action values per frame, grippers in [0,1]), 10 fps, no masks, no camera.

class PngCsvSource final : public EpisodeSource {
 public:
  PngCsvSource(const std::string& root, const DatasetOptions& options)
      : EpisodeSource(root, options, List(root)) {}
  static std::vector<EpisodeRef> List(const std::string& root) {
    std::vector<EpisodeRef> refs;
    for (const auto& e : fs::directory_iterator(fs::path(root) / "png_csv")) {
      EpisodeRef r;
      r.task = "png";
      r.episode = e.path().filename().string();
      refs.push_back(r);
    }
    std::sort(refs.begin(), refs.end(),
              [](const EpisodeRef& a, const EpisodeRef& b) { return a.episode < b.episode; });
    return refs;
  }
  std::string Format() const override { return "png_csv"; }
  std::string Dir(const EpisodeRef& ref) const { return Root() + "/png_csv/" + ref.episode; }
  Episode ReadLabels(const EpisodeRef& ref) const override {
    std::ifstream in(Dir(ref) + "/actions.csv");
    std::vector<std::vector<double>> rows;
    for (std::string line; std::getline(in, line);) {
      std::istringstream is(line);
      std::vector<double> row;
      for (std::string v; std::getline(is, v, ',');) row.push_back(std::stod(v));
      if (row.size() != kActionDim) ThrowInputError(Dir(ref) + "/actions.csv", "row", "16", line);
      rows.push_back(row);
    }
    Episode e;
    e.task = ref.task;
    e.episode = ref.episode;
    e.fps = 10.0;
    const int T = static_cast<int>(rows.size());
    e.state_joint.resize(T, 14);
    e.state_effector.resize(T, 2);
    for (int t = 0; t < T; ++t) {
      e.timestamp_ns.push_back(static_cast<int64_t>(t) * 100000000);
      for (int j = 0; j < 7; ++j) {
        e.state_joint(t, j) = rows[t][j];
        e.state_joint(t, 7 + j) = rows[t][8 + j];
      }
      e.state_effector(t, 0) = Options().gripper.Raw(rows[t][7]);
      e.state_effector(t, 1) = Options().gripper.Raw(rows[t][15]);
    }
    return e;
  }
  Episode Read(const EpisodeRef& ref) const override { return ReadLabels(ref); }
  std::vector<cv::Mat> ReadFrames(const EpisodeRef& ref) const override {
    std::vector<cv::Mat> frames;
    for (int t = 0; fs::exists(Png(ref, t)); ++t) frames.push_back(cv::imread(Png(ref, t)));
    return frames;
  }
  std::unique_ptr<FrameStream> OpenFrames(const EpisodeRef& ref) const override {
    struct Stream : FrameStream {
      std::string dir;
      cv::Mat frame;
      const cv::Mat& Frame(int t) override {
        return frame = cv::imread(dir + "/" + std::to_string(t) + ".png");
      }
    };
    auto s = std::make_unique<Stream>();
    s->dir = Dir(ref);
    return s;
  }
  std::vector<cv::Mat> ReadMasks(const EpisodeRef&) const override { return {}; }
  bool Has(const EpisodeRef& ref, EpisodePart part) const override {
    return part == EpisodePart::kLabels || part == EpisodePart::kFrames
               ? fs::exists(Where(ref, part))
               : false;
  }
  std::string Where(const EpisodeRef& ref, EpisodePart part) const override {
    if (part == EpisodePart::kLabels) return Dir(ref) + "/actions.csv";
    return part == EpisodePart::kFrames ? Dir(ref) : "";
  }
  std::string Png(const EpisodeRef& ref, int t) const {
    return Dir(ref) + "/" + std::to_string(t) + ".png";
  }
};

void RegisterPngCsv() {
  static const bool registered = [] {
    RegisterDatasetFormat(
        {"png_csv", "png_csv/<episode>/ with actions.csv and <frame>.png (the test's format)",
         [](const std::string& root) { return fs::is_directory(fs::path(root) / "png_csv"); },
         [](const std::string& root, const DatasetOptions& o) -> std::unique_ptr<EpisodeSource> {
           return std::make_unique<PngCsvSource>(root, o);
         }});
    return true;
  }();
  (void)registered;
}

TEST(EpisodeSource, AFormatRegisteredByTheTestIsReadByTheWindowPipeline) {
  RegisterPngCsv();
  const std::vector<std::string> names = DatasetFormatNames();
  ASSERT_EQ(names.front(), "agibot");
  EXPECT_NE(std::find(names.begin(), names.end(), "png_csv"), names.end());

  testing::TempDir dir;
  const std::string root = dir / "mine";
  const std::vector<cv::Mat> frames = testing::MakeFrames(6);
  for (const std::string id : {"a", "b"}) {
    const std::string ep = root + "/png_csv/" + id;
    fs::create_directories(ep);
    std::ofstream csv(ep + "/actions.csv");
    for (int t = 0; t < 6; ++t) {
      cv::imwrite(ep + "/" + std::to_string(t) + ".png", frames[t]);
      for (int d = 0; d < kActionDim; ++d) {
        csv << (d ? "," : "") << (d % 8 == 7 ? (t % 2) * 1.0 : 0.1 * t + 0.01 * d);
      }
      csv << "\n";
    }
  }
  // Detection picks the test's format; naming agibot opens it without detection (no episodes).
  EXPECT_TRUE(OpenDataset(root, {}, "agibot")->Episodes().empty());
  const std::unique_ptr<EpisodeSource> source = OpenDataset(root);
  ASSERT_EQ(source->Format(), "png_csv");
  ASSERT_EQ(source->Episodes().size(), 2u);

  // A real consumer: the training windows (no masks: zero masks, occupancy unknown).
  WindowOptions wo;
  wo.window = 3;
  wo.use_masks = true;
  const WindowDataset d = WindowDataset::Load(*source, "", wo);
  ASSERT_EQ(d.episodes().size(), 2u);
  EXPECT_EQ(d.NumFrames(), 12u);
  EXPECT_EQ(d.NumWindows(), 12u);
  const CachedEpisode& b = d.episodes()[1];
  EXPECT_EQ(b.episode, "b");
  EXPECT_EQ(b.width, testing::kW);
  for (int t = 0; t < 6; ++t) {
    for (int dim = 0; dim < kActionDim; ++dim) {
      const double want = dim % 8 == 7 ? (t % 2) * 1.0 : 0.1 * t + 0.01 * dim;
      EXPECT_NEAR(b.actions[static_cast<size_t>(t) * kActionDim + dim], want, 1e-6);
    }
  }
  // Pixels: the PNG's BGR as RGB (lossless).
  const cv::Vec3b bgr = frames[4].at<cv::Vec3b>(5, 7);
  const size_t px = (static_cast<size_t>(4) * testing::kH * testing::kW + 5 * testing::kW + 7) * 3;
  EXPECT_EQ(b.rgb[px + 0], bgr[2]);
  EXPECT_EQ(b.rgb[px + 2], bgr[0]);
  // The root overload detects it as well; the summary reads it.
  EXPECT_EQ(WindowDataset::Load(root, "", wo).NumFrames(), 12u);
  const DatasetSummary s = DescribeDataset(*source, 0.15);
  EXPECT_EQ(s.format, "png_csv");
  EXPECT_EQ(s.frames, 12);
  EXPECT_NE(s.Text().find("no masks or stored occupancy"), std::string::npos);
  EXPECT_TRUE(CheckDataset(*source).Ok());
}

}  // namespace
}  // namespace idm

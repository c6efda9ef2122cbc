#include "libidm/annotate/annotate.h"

#include <filesystem>

#include <gtest/gtest.h>
#include <torch/torch.h>
#include <opencv2/core.hpp>

#include "common/error.h"
#include "datasets/formats/agibot_layout.h"
#include "datasets/formats/episode.h"
#include "datasets/formats/episode_source.h"
#include "datasets/formats/predictions.h"
#include "libidm/train/trainer.h"
#include "tests/libidm/test_models_util.h"
#include "tests/libidm/tiny_dataset.h"
#include "tests/support/temp_dir.h"

namespace idm {
namespace {

namespace fs = std::filesystem;

::testing::Environment* const kSingleThread =
    ::testing::AddGlobalTestEnvironment(new testing_util::SingleThreadEnvironment);

TEST(Shards, ParseAndRefuse) {
  int i = 0, n = 0;
  ParseShard("3/10", &i, &n);
  EXPECT_EQ(i, 3);
  EXPECT_EQ(n, 10);
  for (const char* bad : {"10/10", "-1/4", "1/0", "1", "a/b", "1/2x"}) {
    EXPECT_THROW(ParseShard(bad, &i, &n), InputError) << bad;
  }
}

TEST(Annotate, ShardsLabelEveryGoodEpisodeOnceAndListTheBadOnes) {
  testing::TempDir dir("annotate");
  const std::string data = dir.path() + "/data";
  testing_util::WriteTinyDataset(data, 3);
  // Episode 102 loses its masks: it must fail with a reason, the others go on.
  fs::remove_all(fs::path(agibot::ObservationDir(data, "7", "102")) / "masks");
  TrainOptions o;
  o.data = data;
  o.steps = 2;
  o.batch_size = 4;
  o.workers = 1;
  o.device = "cpu";
  Train(testing_util::TinyConfig("stableidm"), o, dir.path() + "/run", false);

  AnnotateOptions a;
  a.run = dir.path() + "/run";
  a.input = data;
  a.out = dir.path() + "/out";
  a.device = "cpu";
  a.num_shards = 2;
  a.shard = 0;  // episodes 100 and 102
  const AnnotateResult r0 = Annotate(a);
  a.shard = 1;  // episode 101
  const AnnotateResult r1 = Annotate(a);
  EXPECT_EQ(r0.written, std::vector<std::string>({"7/100"}));
  ASSERT_EQ(r0.failed.size(), 1u);
  EXPECT_EQ(r0.failed[0].episode, "102");
  EXPECT_NE(r0.failed[0].reason.find("masks"), std::string::npos) << r0.failed[0].reason;
  EXPECT_EQ(r1.written, std::vector<std::string>({"7/101"}));
  EXPECT_TRUE(r1.failed.empty());

  // The output is a dataset: the labels are the predictions, the video is the input's.
  const std::unique_ptr<EpisodeSource> out = OpenDataset(a.out);
  const std::vector<EpisodeRef>& refs = out->Episodes();
  ASSERT_EQ(refs.size(), 2u);
  for (const auto& ref : refs) {
    const Episode ep = out->Read(ref);
    const Predictions p = ReadPredictions(
        (fs::path(agibot::ParametersDir(a.out, ref.task, ref.episode)) / "idm_predictions.h5")
            .string());
    ASSERT_EQ(p.NumFrames(), ep.NumFrames());
    EXPECT_EQ(ep.NumFrames(), testing::kT);
    for (int t = 0; t < ep.NumFrames(); ++t) {
      EXPECT_NEAR(ep.state_joint(t, 0), p.pred[t * 16 + 0], 1e-6);
      EXPECT_NEAR(ep.state_joint(t, 7), p.pred[t * 16 + 8], 1e-6);
      EXPECT_EQ(p.has_gt[t], 1);  // the input had proprio: it is the ground truth
    }
    EXPECT_EQ(testing::FileBytes(out->VideoFile(ref)),
              testing::FileBytes(agibot::VideoPath(data, ref.task, ref.episode, "head")));
    EXPECT_EQ(out->ReadMasks(ref).size(), static_cast<size_t>(testing::kT));
  }
  const Predictions shard1 = ReadPredictions(r1.predictions);
  EXPECT_EQ(shard1.episode_id, std::vector<std::string>({"101"}));

  // A rerun resumes: complete episodes are skipped, the shard file is the same.
  const std::string before = testing::FileBytes(r1.predictions);
  const AnnotateResult again = Annotate(a);
  EXPECT_TRUE(again.written.empty());
  EXPECT_EQ(again.skipped, std::vector<std::string>({"7/101"}));
  EXPECT_EQ(testing::FileBytes(again.predictions), before);
  // An episode killed before its COMPLETE marker is labelled again, to the same bytes.
  const std::string proprio = agibot::ProprioPath(a.out, "7", "101");
  const std::string proprio_bytes = testing::FileBytes(proprio);
  fs::remove(agibot::CompletePath(a.out, "7", "101"));
  const AnnotateResult redo = Annotate(a);
  EXPECT_EQ(redo.written, std::vector<std::string>({"7/101"}));
  EXPECT_EQ(testing::FileBytes(proprio), proprio_bytes);

  a.out = data;
  EXPECT_THROW(Annotate(a), InputError);  // never into the input
}

// The AgiBot layout read as a format whose frames are no video file of their own and whose masks
// are no folder (as in a LeRobot dataset): annotate re-encodes the frames and writes the masks.
class NoFilesSource final : public EpisodeSource {
 public:
  NoFilesSource(const std::string& root, const DatasetOptions& o)
      : EpisodeSource(root, o, OpenAgibotDataset(root, o)->Episodes()),
        agibot_(OpenAgibotDataset(root, o)) {}
  std::string Format() const override { return "agibot_no_files"; }
  Episode Read(const EpisodeRef& r) const override { return agibot_->Read(r); }
  Episode ReadLabels(const EpisodeRef& r) const override { return agibot_->ReadLabels(r); }
  std::vector<cv::Mat> ReadFrames(const EpisodeRef& r) const override {
    return agibot_->ReadFrames(r);
  }
  std::unique_ptr<FrameStream> OpenFrames(const EpisodeRef& r) const override {
    return agibot_->OpenFrames(r);
  }
  std::vector<cv::Mat> ReadMasks(const EpisodeRef& r) const override {
    return agibot_->ReadMasks(r);
  }
  bool Has(const EpisodeRef& r, EpisodePart part) const override { return agibot_->Has(r, part); }
  std::string Where(const EpisodeRef& r, EpisodePart part) const override {
    return part == EpisodePart::kMasks ? agibot_->Where(r, part) + "#in-a-file"
                                       : agibot_->Where(r, part);
  }

 private:
  std::unique_ptr<EpisodeSource> agibot_;
};

TEST(Annotate, FramesThatAreNoVideoFileAreReencoded) {
  static const bool registered = [] {
    RegisterDatasetFormat(
        {"agibot_no_files", "(only by name)", [](const std::string&) { return false; },
         [](const std::string& root, const DatasetOptions& o) -> std::unique_ptr<EpisodeSource> {
           return std::make_unique<NoFilesSource>(root, o);
         }});
    return true;
  }();
  ASSERT_TRUE(registered);
  testing::TempDir dir("annotate_reencode");
  const std::string data = dir.path() + "/data";
  testing_util::WriteTinyDataset(data, 1);
  TrainOptions o;
  o.data = data;
  o.steps = 1;
  o.batch_size = 4;
  o.workers = 1;
  o.device = "cpu";
  Train(testing_util::TinyConfig("stableidm"), o, dir.path() + "/run", false);
  AnnotateOptions a;
  a.run = dir.path() + "/run";
  a.input = data;
  a.format = "agibot_no_files";
  a.out = dir.path() + "/out";
  a.device = "cpu";
  const AnnotateResult r = Annotate(a);
  ASSERT_EQ(r.written.size(), 1u) << (r.failed.empty() ? "" : r.failed[0].reason);
  const std::unique_ptr<EpisodeSource> in = OpenDataset(data), out = OpenDataset(a.out);
  const EpisodeRef& ref = out->Episodes().at(0);
  // A new video (not the input's bytes) of the same frames, up to the codec; the masks exact.
  const std::vector<cv::Mat> frames = out->ReadFrames(ref), original = in->ReadFrames(ref);
  ASSERT_EQ(frames.size(), original.size());
  EXPECT_LT(cv::norm(frames[3], original[3], cv::NORM_L1) / frames[3].total(), 12.0);
  const std::vector<cv::Mat> masks = out->ReadMasks(ref), in_masks = in->ReadMasks(ref);
  ASSERT_EQ(masks.size(), in_masks.size());
  EXPECT_EQ(cv::norm(masks[2], in_masks[2], cv::NORM_INF), 0.0);
  EXPECT_TRUE(out->Check(ref).empty());
}

}  // namespace
}  // namespace idm

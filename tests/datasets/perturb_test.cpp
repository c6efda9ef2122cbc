// idm perturb (datasets/perturb/perturb.h): every kind changes frames by the amount its severity
// says and not at 0; masks follow warps and frame drops; drops keep the labels aligned; the
// dataset job is deterministic, resumes, copies labels and calibration byte for byte; bad input.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "common/error.h"
#include "common/io.h"
#include "datasets/formats/episode_source.h"
#include "datasets/perturb/perturb.h"
#include "tests/datasets/episode_test_util.h"

namespace fs = std::filesystem;

namespace idm {
namespace {

using testing::FileBytes;
using testing::TempDir;

// Textured frames (gradients, a checker and a moving square), 128x128 by default.
std::vector<cv::Mat> TexturedFrames(int T, int w = 128, int h = 128) {
  std::vector<cv::Mat> frames;
  for (int t = 0; t < T; ++t) {
    cv::Mat f(h, w, CV_8UC3);
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        const uint8_t c = ((x / 8 + y / 8) % 2) ? 180 : 60;
        f.at<cv::Vec3b>(y, x) = cv::Vec3b(c, static_cast<uint8_t>(x + t), static_cast<uint8_t>(y));
      }
    }
    cv::rectangle(f, cv::Rect(20 + t, 30, 24, 24), cv::Scalar(250, 250, 250), cv::FILLED);
    frames.push_back(f);
  }
  return frames;
}

double MeanAbsDiff(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat d;
  cv::absdiff(a, b, d);
  const cv::Scalar m = cv::mean(d);
  return (m[0] + m[1] + m[2] + m[3]) / a.channels();
}

bool Same(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0;
}

// The largest distance between two non-zero pixels of a single-channel image.
double Extent(const cv::Mat& gray) {
  std::vector<cv::Point> pts;
  cv::findNonZero(gray, pts);
  double best = 0;
  for (size_t i = 0; i < pts.size(); ++i) {
    for (size_t j = i + 1; j < pts.size(); ++j) best = std::max(best, cv::norm(pts[i] - pts[j]));
  }
  return best;
}

TEST(Perturb, EveryKindIsIdentityAtSeverityZeroAndChangesFramesAbove) {
  const auto frames = TexturedFrames(6);
  std::vector<cv::Mat> masks;
  for (const cv::Mat& f : frames) {
    cv::Mat m;
    cv::cvtColor(f, m, cv::COLOR_BGR2GRAY);
    masks.push_back(m > 200);
  }
  for (const std::string& name : PerturbKindNames()) {
    SCOPED_TRACE(name);
    const PerturbKind kind = ParsePerturbKind(name);
    const PerturbedEpisode zero = PerturbEpisode(kind, 0.0, 7, frames, {masks});
    ASSERT_EQ(zero.frames.size(), frames.size());
    for (size_t t = 0; t < frames.size(); ++t) {
      EXPECT_TRUE(Same(zero.frames[t], frames[t]));
      EXPECT_TRUE(Same(zero.mask_sets[0][t], masks[t]));
    }
    const PerturbedEpisode some = PerturbEpisode(kind, 1.0, 7, frames, {masks});
    double change = 0;
    for (size_t t = 0; t < frames.size(); ++t) change += MeanAbsDiff(some.frames[t], frames[t]);
    EXPECT_GT(change / frames.size(), 0.1) << "severity 1 changes the frames";
    // Photometric kinds keep the masks.
    if (!IsGeometric(kind)) {
      for (size_t t = 0; t < frames.size(); ++t) EXPECT_TRUE(Same(some.mask_sets[0][t], masks[t]));
    }
  }
}

TEST(Perturb, FlickerGainStaysWithinItsBoundsAndGrowsWithSeverity) {
  // A uniform grey 128 frame: channel k becomes 128 g c_k + o with |g - 1| <= 0.4 s,
  // |c_k - 1| <= 0.2 s, |o| <= 25 s.
  std::vector<cv::Mat> frames(40, cv::Mat(32, 32, CV_8UC3, cv::Scalar(128, 128, 128)));
  double dev[2] = {0, 0};
  const double sev[2] = {0.3, 1.0};
  for (int k = 0; k < 2; ++k) {
    const double s = sev[k];
    const double lo = 128 * (1 - 0.4 * s) * (1 - 0.2 * s) - 25 * s;
    const double hi = 128 * (1 + 0.4 * s) * (1 + 0.2 * s) + 25 * s;
    const PerturbedEpisode p = PerturbEpisode(PerturbKind::kFlicker, s, 3, frames);
    std::set<int> values;
    for (const cv::Mat& f : p.frames) {
      const cv::Scalar m = cv::mean(f);
      for (int c = 0; c < 3; ++c) {
        EXPECT_GE(m[c], std::max(0.0, lo) - 0.5);
        EXPECT_LE(m[c], std::min(255.0, hi) + 0.5);
        dev[k] += std::abs(m[c] - 128) / (3 * frames.size());
        values.insert(static_cast<int>(m[c]));
      }
    }
    EXPECT_GT(values.size(), 20u) << "independent draws per frame and channel";
  }
  EXPECT_GT(dev[0], 3.0);
  EXPECT_GT(dev[1], 2.5 * dev[0]) << "the deviation scales with the severity";
}

TEST(Perturb, MotionBlurSpreadsAnImpulseOverTheKernelLength) {
  for (double s : {0.5, 1.0}) {
    SCOPED_TRACE(s);
    cv::Mat f = cv::Mat::zeros(128, 128, CV_8UC3);
    f.at<cv::Vec3b>(64, 64) = cv::Vec3b(255, 255, 255);
    const PerturbedEpisode p = PerturbEpisode(PerturbKind::kMotionBlur, s, 11, {f});
    cv::Mat g;
    cv::cvtColor(p.frames[0], g, cv::COLOR_BGR2GRAY);
    const double length = PerturbParameterAt(PerturbKind::kMotionBlur, s, 128, 128).value;
    EXPECT_NEAR(length, 1 + 0.12 * s * 128, 1e-9);
    EXPECT_GE(Extent(g), length - 2.5);
    EXPECT_LE(Extent(g), length + 2.0);
  }
}

TEST(Perturb, DefocusSpreadsAnImpulseOverTheDiscRadius) {
  cv::Mat f = cv::Mat::zeros(128, 128, CV_8UC3);
  f.at<cv::Vec3b>(64, 64) = cv::Vec3b(255, 255, 255);
  const PerturbedEpisode p = PerturbEpisode(PerturbKind::kDefocus, 1.0, 11, {f});
  cv::Mat g;
  cv::cvtColor(p.frames[0], g, cv::COLOR_BGR2GRAY);
  const double r = PerturbParameterAt(PerturbKind::kDefocus, 1.0, 128, 128).value;
  EXPECT_NEAR(r, 3.84, 1e-9);
  EXPECT_GE(Extent(g) / 2, r - 1.5);
  EXPECT_LE(Extent(g) / 2, r + 1.0);
  // Round: the blurred spot is as wide as it is tall.
  cv::Rect box = cv::boundingRect(g);
  EXPECT_EQ(box.width, box.height);
}

TEST(Perturb, JpegLosesMoreAtHigherSeverityAndKeepsTheMeanColour) {
  const auto frames = TexturedFrames(3);
  double err[3];
  const double sev[3] = {0.1, 0.5, 1.0};
  for (int k = 0; k < 3; ++k) {
    const PerturbedEpisode p = PerturbEpisode(PerturbKind::kJpeg, sev[k], 0, frames);
    err[k] = MeanAbsDiff(p.frames[0], frames[0]);
    const cv::Scalar a = cv::mean(p.frames[0]), b = cv::mean(frames[0]);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(a[c], b[c], 4.0);
  }
  EXPECT_GT(err[0], 0.1);
  EXPECT_LT(err[0], err[1]);
  EXPECT_LT(err[1], err[2]);
  EXPECT_EQ(PerturbParameterAt(PerturbKind::kJpeg, 1.0, 128, 128).value, 5);
}

TEST(Perturb, GhostBlendsTheNeighbouringFrames) {
  // Frames alternate 0 / 200; a = 0.5 s = 0.3: frame 0 (neighbours itself and 200) becomes
  // 0.7 * 0 + 0.15 * 0 + 0.15 * 200 = 30, frame 1 (neighbours 0 and 0) 0.7 * 200 = 140.
  std::vector<cv::Mat> frames;
  for (int t = 0; t < 5; ++t) frames.emplace_back(8, 8, CV_8UC3, cv::Scalar::all(t % 2 ? 200 : 0));
  const PerturbedEpisode p = PerturbEpisode(PerturbKind::kGhost, 0.6, 0, frames);
  EXPECT_NEAR(cv::mean(p.frames[0])[0], 30, 0.51);
  EXPECT_NEAR(cv::mean(p.frames[1])[0], 140, 0.51);
  EXPECT_NEAR(cv::mean(p.frames[2])[0], 60, 0.51);  // 0.3 * 200
  EXPECT_NEAR(cv::mean(p.frames[4])[0], 30, 0.51);
}

TEST(Perturb, MasksFollowTheWarp) {
  // A white square on black with its mask: after the warp the square's pixels in the image and in
  // the mask are the same pixels, the square moved, by no more than the amplitude, smoothly in t.
  const int T = 30;
  std::vector<cv::Mat> frames, masks;
  for (int t = 0; t < T; ++t) {
    cv::Mat f = cv::Mat::zeros(128, 128, CV_8UC3), m = cv::Mat::zeros(128, 128, CV_8UC1);
    cv::rectangle(f, cv::Rect(44, 44, 40, 40), cv::Scalar::all(255), cv::FILLED);
    cv::rectangle(m, cv::Rect(44, 44, 40, 40), cv::Scalar(3), cv::FILLED);
    frames.push_back(f);
    masks.push_back(m);
  }
  const double amp = PerturbParameterAt(PerturbKind::kWarp, 1.0, 128, 128).value;
  const PerturbedEpisode p = PerturbEpisode(PerturbKind::kWarp, 1.0, 5, frames, {masks});
  int moved = 0;
  cv::Point2d last;
  for (int t = 0; t < T; ++t) {
    cv::Mat g;
    cv::cvtColor(p.frames[t], g, cv::COLOR_BGR2GRAY);
    const cv::Mat image_sq = g > 127, mask_sq = p.mask_sets[0][t] == 3;
    const double inter = cv::countNonZero(image_sq & mask_sq);
    const double uni = cv::countNonZero(image_sq | mask_sq);
    EXPECT_GT(inter / uni, 0.97) << "frame " << t;
    EXPECT_EQ(cv::countNonZero((p.mask_sets[0][t] != 0) & (p.mask_sets[0][t] != 3)), 0)
        << "nearest neighbour: no new label values";
    moved += cv::countNonZero(mask_sq != (masks[t] == 3)) > 0;
    // Within the square grown by the amplitude.
    cv::Mat grown = cv::Mat::zeros(128, 128, CV_8UC1);
    const int a = static_cast<int>(std::ceil(amp)) + 1;
    cv::rectangle(grown, cv::Rect(44 - a, 44 - a, 40 + 2 * a, 40 + 2 * a), cv::Scalar(255),
                  cv::FILLED);
    EXPECT_EQ(cv::countNonZero(mask_sq & ~grown), 0);
    const cv::Moments mo = cv::moments(mask_sq, true);
    const cv::Point2d c(mo.m10 / mo.m00, mo.m01 / mo.m00);
    if (t > 0) {
      EXPECT_LT(cv::norm(c - last), 0.5) << "coherent over time, frame " << t;
    }
    last = c;
  }
  EXPECT_GT(moved, T / 2);
}

TEST(Perturb, FrameDropsRepeatAndSkipContentAndMasksFollow) {
  const int T = 60;
  std::vector<cv::Mat> frames, masks;
  for (int t = 0; t < T; ++t) {
    frames.emplace_back(4, 4, CV_8UC3, cv::Scalar::all(t * 4));
    masks.emplace_back(4, 4, CV_8UC1, cv::Scalar(t + 1));
  }
  const PerturbedEpisode p = PerturbEpisode(PerturbKind::kFrameDrop, 1.0, 9, frames, {masks});
  ASSERT_EQ(p.frames.size(), static_cast<size_t>(T));
  ASSERT_EQ(p.source_frame.size(), static_cast<size_t>(T));
  int repeats = 0, skips = 0;
  for (int t = 0; t < T; ++t) {
    const int s = p.source_frame[t];
    EXPECT_LE(std::abs(s - t), 2);
    EXPECT_TRUE(Same(p.frames[t], frames[s]));
    EXPECT_TRUE(Same(p.mask_sets[0][t], masks[s])) << "the mask of the frame shown";
    if (t > 0) {
      EXPECT_GE(s, p.source_frame[t - 1]) << "never backwards";
      repeats += s == p.source_frame[t - 1];
      skips += s == p.source_frame[t - 1] + 2;
    }
  }
  EXPECT_GT(repeats, 3);
  EXPECT_GT(skips, 3);
}

TEST(Perturb, BadInput) {
  try {
    ParsePerturbKind("sparkle");
    FAIL() << "no error";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("sparkle"), std::string::npos) << m;
    for (const std::string& k : PerturbKindNames()) EXPECT_NE(m.find(k), std::string::npos) << m;
  }
  const auto frames = TexturedFrames(2, 16, 16);
  EXPECT_THROW(PerturbEpisode(PerturbKind::kWarp, 1.5, 0, frames), InputError);
  EXPECT_THROW(PerturbEpisode(PerturbKind::kWarp, -0.1, 0, frames), InputError);
  EXPECT_THROW(PerturbEpisode(PerturbKind::kWarp, std::nan(""), 0, frames), InputError);
  // A mask set of another length.
  EXPECT_THROW(
      PerturbEpisode(PerturbKind::kWarp, 0.5, 0, frames, {{cv::Mat::zeros(16, 16, CV_8UC1)}}),
      InputError);
  PerturbOptions o;
  o.data = "x";
  o.out = "y";
  o.kind = "warp";
  o.severity = 2;
  try {
    o.Check();
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("[0, 1]"), std::string::npos) << e.what();
  }
  // A folder that is no dataset.
  TempDir dir("perturb_nodata");
  fs::create_directories(fs::path(dir.path()) / "images");
  o.data = dir.path();
  o.out = (fs::path(dir.path()) / "out").string();
  o.severity = 0.5;
  try {
    RunPerturb(o);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(dir.path()), std::string::npos) << e.what();
  }
}

// ---- The dataset job ----------------------------------------------------------------------

// A 3-episode dataset (two eval, one train) with masks and masks_corrupted.
std::string WriteSource(const std::string& root) {
  EpisodeWriter writer(root);
  std::vector<EpisodeRef> refs;
  for (int i = 0; i < 3; ++i) {
    const Episode ep = testing::MakeEpisode("t" + std::to_string(i % 2), std::to_string(100 + i));
    auto masks = testing::MakeMasks();
    std::vector<cv::Mat> bad;
    for (const cv::Mat& m : masks) bad.push_back(cv::Mat((m > 0) / 255));
    writer.Write(ep, testing::MakeFrames(), masks, {{"masks_corrupted", bad}});
    EpisodeRef r;
    r.task = ep.task;
    r.episode = ep.episode;
    r.split = i == 1 ? "train" : "eval";
    refs.push_back(r);
  }
  writer.WriteIndex(refs);
  return root;
}

std::vector<std::pair<std::string, std::string>> AllFiles(const std::string& root) {
  std::vector<std::pair<std::string, std::string>> files;
  for (const auto& e : fs::recursive_directory_iterator(root)) {
    if (!e.is_regular_file()) continue;
    const std::string rel = fs::relative(e.path(), root).generic_string();
    if (rel.find(".idm_lock") != std::string::npos || rel.rfind(".", 0) == 0) continue;
    files.emplace_back(rel, FileBytes(e.path().string()));
  }
  std::sort(files.begin(), files.end());
  return files;
}

TEST(PerturbDataset, SameSeedSameBytesLabelsCopiedAndResume) {
  TempDir dir("perturb_ds");
  const std::string src = WriteSource((fs::path(dir.path()) / "src").string());
  PerturbOptions o;
  o.data = src;
  o.kind = "warp";
  o.severity = 0.8;
  o.seed = 4;
  o.out = (fs::path(dir.path()) / "a").string();
  const PerturbSummary sa = RunPerturb(o);
  EXPECT_EQ(sa.episodes_written, 2);  // the eval split
  o.out = (fs::path(dir.path()) / "b").string();
  RunPerturb(o);
  const auto a = AllFiles((fs::path(dir.path()) / "a").string());
  const auto b = AllFiles((fs::path(dir.path()) / "b").string());
  ASSERT_FALSE(a.empty());
  EXPECT_EQ(a.size(), b.size());
  for (size_t i = 0; i < std::min(a.size(), b.size()); ++i) {
    EXPECT_EQ(a[i].first, b[i].first);
    EXPECT_TRUE(a[i].second == b[i].second) << a[i].first << " differs between two runs";
  }
  // Labels and calibration byte for byte; frames and both mask folders perturbed.
  const auto in = OpenDataset(src);
  const auto out = OpenDataset((fs::path(dir.path()) / "a").string());
  ASSERT_EQ(out->Episodes().size(), 2u);
  for (const EpisodeRef& r : out->Episodes()) {
    EXPECT_EQ(r.split, "eval");
    const EpisodeRef& s = in->Find(r.task, r.episode);
    EXPECT_EQ(FileBytes(s.proprio_path), FileBytes(r.proprio_path));
    EXPECT_EQ(FileBytes(s.camera_path), FileBytes(r.camera_path));
    const auto f_in = in->ReadFrames(s), f_out = out->ReadFrames(r);
    ASSERT_EQ(f_in.size(), f_out.size());
    EXPECT_GT(MeanAbsDiff(f_in[5], f_out[5]), 0.5);
    const auto m_in = in->ReadMasks(s), m_out = out->ReadMasks(r);
    ASSERT_EQ(m_in.size(), m_out.size());
    int moved = 0;
    for (size_t t = 0; t < m_in.size(); ++t) moved += !Same(m_in[t], m_out[t]);
    EXPECT_GT(moved, 0) << "masks follow the warp";
    EXPECT_TRUE(
        fs::exists(fs::path(r.mask_dir).parent_path() / "masks_corrupted" / "robot_mask.h5"));
    EXPECT_TRUE(out->Check(r).empty());
  }
  // Another seed, other frames.
  o.seed = 5;
  o.out = (fs::path(dir.path()) / "c").string();
  RunPerturb(o);
  const auto c = OpenDataset(o.out);
  EXPECT_FALSE(Same(c->ReadFrames(c->Episodes()[0])[5], out->ReadFrames(out->Episodes()[0])[5]));
  // Resume: an episode without its record is rewritten, the other skipped, same bytes.
  o.seed = 4;
  o.out = (fs::path(dir.path()) / "a").string();
  const EpisodeRef& r0 = out->Episodes()[0];
  fs::remove(fs::path(r0.video_path).parent_path().parent_path() / "perturb_episode.json");
  fs::remove(r0.video_path);
  const PerturbSummary resumed = RunPerturb(o);
  EXPECT_EQ(resumed.episodes_skipped, 1);
  EXPECT_EQ(resumed.episodes_written, 1);
  EXPECT_TRUE(AllFiles(o.out) == a);
  // A rerun with other options is refused.
  o.severity = 0.3;
  EXPECT_THROW(RunPerturb(o), InputError);
}

TEST(PerturbDataset, FrameDropsKeepLabelsAligned) {
  TempDir dir("perturb_drop");
  const std::string src = WriteSource((fs::path(dir.path()) / "src").string());
  PerturbOptions o;
  o.data = src;
  o.kind = "frame_drop";
  o.severity = 1.0;
  o.split = "";
  o.out = (fs::path(dir.path()) / "out").string();
  EXPECT_EQ(RunPerturb(o).episodes_written, 3);
  const auto in = OpenDataset(src), out = OpenDataset(o.out);
  for (const EpisodeRef& r : out->Episodes()) {
    const Episode a = in->ReadLabels(in->Find(r.task, r.episode)), b = out->ReadLabels(r);
    EXPECT_EQ(a.timestamp_ns, b.timestamp_ns);
    EXPECT_EQ(testing::MaxAbsDiff(a.state_joint, b.state_joint), 0);
    const auto mi = in->ReadMasks(in->Find(r.task, r.episode)), mo = out->ReadMasks(r);
    ASSERT_EQ(mo.size(), mi.size());
    EXPECT_EQ(out->ReadFrames(r).size(), static_cast<size_t>(b.NumFrames()));
    // The record says which frame each t shows; the mask written is that frame's.
    const nlohmann::json rec = ReadJsonFile(
        (fs::path(r.video_path).parent_path().parent_path() / "perturb_episode.json").string());
    const auto src_frame = rec.at("source_frame").get<std::vector<int>>();
    ASSERT_EQ(src_frame.size(), mi.size());
    int differs = 0;
    for (size_t t = 0; t < mi.size(); ++t) {
      EXPECT_TRUE(Same(mo[t], mi[src_frame[t]])) << t;
      differs += src_frame[t] != static_cast<int>(t);
    }
    EXPECT_GT(differs, 0);
  }
}

TEST(PerturbDataset, CorruptMasksTheSamLikeWay) {
  TempDir dir("perturb_corrupt");
  const std::string src = WriteSource((fs::path(dir.path()) / "src").string());
  PerturbOptions o;
  o.data = src;
  o.kind = "flicker";
  o.severity = 0.2;
  o.corrupt_masks = true;
  o.out = (fs::path(dir.path()) / "out").string();
  RunPerturb(o);
  const auto in = OpenDataset(src), out = OpenDataset(o.out);
  for (const EpisodeRef& r : out->Episodes()) {
    const Episode e = out->ReadLabels(r);
    const auto mi = in->ReadMasks(in->Find(r.task, r.episode)), mo = out->ReadMasks(r);
    ASSERT_EQ(e.mask_corrupted.size(), mo.size());
    int flagged = 0;
    for (size_t t = 0; t < mo.size(); ++t) {
      flagged += e.mask_corrupted[t] != 0;
      EXPECT_EQ(e.mask_corrupted[t] != 0, !Same(mi[t], mo[t])) << t;
    }
    EXPECT_GT(flagged, 0);
    const Episode a = in->ReadLabels(in->Find(r.task, r.episode));
    EXPECT_EQ(testing::MaxAbsDiff(a.state_joint, e.state_joint), 0);
  }
}

}  // namespace
}  // namespace idm

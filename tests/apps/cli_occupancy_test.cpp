// End-to-end tests of `idm occupancy` and `idm smooth`.
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "datasets/formats/episode.h"
#include "datasets/formats/predictions.h"
#include "geometry/action_layout.h"
#include "geometry/smoothness.h"
#include "tests/apps/cli_util.h"
#include "tests/datasets/episode_test_util.h"

namespace {

namespace fs = std::filesystem;

using idm::testing::CmdResult;
using idm::testing::Contains;
using idm::testing::Idm;

using idm::testing::ReadCsv;

nlohmann::json ReadJson(const std::string& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

TEST(CliOccupancy, SynthDatasetMatchesStoredOccupancyAndGeometryTracksIt) {
  idm::testing::TempDir dir("occ");
  const std::string data = dir / "data", out = dir / "out";
  // 4 episodes: with 2, one episode's arm motion decides the correlation below (with the synth
  // format 2 labels the right arm's pixel share and in-image surface share hardly correlate in
  // episode 1 of seed 0: the gripper reaching down and away shrinks in the image).
  CmdResult r = Idm("synth --out " + data + " --episodes 4 --tasks 2 --size 96x96");
  ASSERT_EQ(r.code, 0) << r.out;
  r = Idm("occupancy --data " + data + " --out " + out);
  ASSERT_EQ(r.code, 0) << r.out;
  const auto rows = ReadCsv(out + "/occupancy.csv");
  const nlohmann::json s = ReadJson(out + "/summary.json");
  ASSERT_EQ(static_cast<int64_t>(rows.size()), s["frames"].get<int64_t>());
  EXPECT_EQ(s["episodes"], 4);
  EXPECT_EQ(s["mask_kinds"]["ids"], 4);

  // Pixel occupancy equals what synth stored per frame (same link-ID masks, same arm links).
  idm::DatasetOptions o;
  std::map<std::pair<std::string, std::string>, std::vector<float>> stored;
  for (const idm::EpisodeRef& ref : idm::ListEpisodes(data, o)) {
    stored[{ref.task, ref.episode}] = idm::ReadEpisode(ref, o).occupancy;
  }
  int64_t heavy = 0, geo_rows = 0;
  for (const auto& row : rows) {
    const std::vector<float>& occ = stored.at({row.at("task"), row.at("episode")});
    const int t = std::stoi(row.at("frame"));
    const double v = std::stod(row.at("occupancy"));
    EXPECT_NEAR(v, occ.at(t), 1e-5);
    EXPECT_NEAR(std::stod(row.at("left_occupancy")) + std::stod(row.at("right_occupancy")), v,
                1e-5);
    EXPECT_EQ(row.at("label"), v <= 0.15 ? "heavy" : "light");
    heavy += row.at("label") == "heavy";
    const double in_l = std::stod(row.at("geo_left_in_image"));
    const double vis_l = std::stod(row.at("geo_left_visible"));
    EXPECT_GE(in_l, vis_l);
    EXPECT_GE(vis_l, 0.0);
    EXPECT_LE(in_l, 1.0);
    ++geo_rows;
    // A border touched has a contact length and the reverse.
    for (const char* b : {"top", "bottom", "left", "right"}) {
      EXPECT_EQ(row.at(std::string("touch_") + b) == "1",
                std::stoi(row.at(std::string("contact_") + b + "_px")) > 0);
    }
  }
  EXPECT_EQ(s["heavy_frames"].get<int64_t>(), heavy);
  EXPECT_EQ(geo_rows, static_cast<int64_t>(rows.size()));
  int64_t hist_total = 0;
  for (const auto& b : s["histograms"]["occupancy"]) hist_total += b["count"].get<int64_t>();
  EXPECT_EQ(hist_total, static_cast<int64_t>(rows.size()));
  // Each arm's share of surface inside the image moves with its pixel share (0.86 and 0.74 for
  // this seed; seeds 1 and 2: 0.92 / 0.87 and 0.87 / 0.86).
  const nlohmann::json& c = s["geometry"]["correlation_with_pixel_occupancy"];
  EXPECT_GT(c["left_in_image"].get<double>(), 0.3) << c.dump();
  EXPECT_GT(c["right_in_image"].get<double>(), 0.3) << c.dump();

  // --no-geometry --mask-kind binary: no robot needed, empty geometry columns.
  r = Idm("occupancy --data " + data + " --out " + out + "2 --no-geometry --mask-kind binary" +
          " --heavy-threshold 0.3 --split train");
  ASSERT_EQ(r.code, 0) << r.out;
  const auto rows2 = ReadCsv(out + "2/occupancy.csv");
  ASSERT_FALSE(rows2.empty());
  for (const auto& row : rows2) {
    EXPECT_EQ(row.at("geo_left_visible"), "");
    EXPECT_EQ(row.at("mask_kind"), "binary");
    EXPECT_EQ(row.at("split"), "train");
    EXPECT_EQ(row.at("label"), std::stod(row.at("occupancy")) <= 0.3 ? "heavy" : "light");
  }
  EXPECT_FALSE(ReadJson(out + "2/summary.json").contains("geometry"));
}

TEST(CliOccupancy, EpisodesWithoutMasksFailWithAHint) {
  idm::testing::TempDir dir("nomask");
  idm::EpisodeWriter writer(dir.path());
  writer.Write(idm::testing::MakeEpisode(), idm::testing::MakeFrames(), {});
  CmdResult r = Idm("occupancy --data " + dir.path() + " --out " + (dir / "out"));
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "masks")) << r.out;
  EXPECT_TRUE(Contains(r.out, "--masks")) << r.out;
  EXPECT_FALSE(fs::exists(dir / "out/occupancy.csv"));

  // The real AgiBot proprioception sample has no masks either.
  const std::string sample =
      std::string(IDM_SHARED_DIR) + "/agibot_samples/soul667_DatasetTools/scripts/proprio_stats.h5";
  if (!fs::exists(sample)) GTEST_SKIP() << "shared test data not found: " << sample;
  idm::testing::TempDir real("agibot");
  fs::create_directories(real / "proprio_stats/605/43");
  fs::copy_file(sample, real / "proprio_stats/605/43/proprio_stats.h5");
  r = Idm("occupancy --data " + real.path() + " --out " + (real / "out") + " --no-geometry");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_TRUE(Contains(r.out, "no masks")) << r.out;
}

TEST(CliSmooth, PredictionsFileGivesPerEpisodePerDimensionMeasures) {
  idm::testing::TempDir dir("smooth");
  idm::Predictions p;
  p.model = "hand-made";
  p.episode_task = {"t", "t"};
  p.episode_id = {"1", "2"};
  const double kFs = 30;
  std::vector<float> gt(idm::kActionDim), pred(idm::kActionDim);
  for (int e = 0; e < 2; ++e) {
    for (int f = 0; f < 90; ++f) {
      const double t = f / kFs;
      for (int d = 0; d < idm::kActionDim; ++d) {
        gt[d] = static_cast<float>(0.5 * std::sin(2 * M_PI * 0.5 * t + d));
        // Prediction = GT plus a 9 Hz wobble on every dimension.
        pred[d] = gt[d] + static_cast<float>(0.02 * std::sin(2 * M_PI * 9 * t));
      }
      p.AddRow(e, f, 0.2f, false, gt.data(), pred.data(), nullptr);
    }
  }
  const std::string path = dir / "pred.h5";
  idm::WritePredictions(path, p);
  CmdResult r = Idm("smooth --pred " + path + " --fs 30 --out " + (dir / "out"));
  ASSERT_EQ(r.code, 0) << r.out;
  const auto rows = ReadCsv(dir / "out/smoothness.csv");
  ASSERT_EQ(rows.size(), 2u * 2u * idm::kActionDim);
  // One value checked against the library directly: episode 1, GT, dimension 3.
  Eigen::VectorXd x(90);
  for (int f = 0; f < 90; ++f) {
    x[f] = static_cast<float>(0.5 * std::sin(2 * M_PI * 0.5 * (f / kFs) + 3));
  }
  const idm::Smoothness expect = idm::MeasureSmoothness(x, kFs);
  bool found = false;
  for (const auto& row : rows) {
    if (row.at("episode") == "1" && row.at("source") == "gt" && row.at("dim") == "3") {
      found = true;
      EXPECT_NEAR(std::stod(row.at("sparc")), expect.sparc, 1e-5);
      EXPECT_NEAR(std::stod(row.at("ldlj")), expect.ldlj, 1e-5);
      EXPECT_NEAR(std::stod(row.at("rms_jerk")), expect.rms_jerk, 1e-4 * expect.rms_jerk);
      EXPECT_EQ(row.at("name"), idm::ActionLayout::Labels()[3]);
      EXPECT_EQ(row.at("frames"), "90");
    }
  }
  EXPECT_TRUE(found);
  // The wobbly prediction is less smooth than the GT on every dimension.
  const nlohmann::json s = ReadJson(dir / "out/summary.json");
  const auto& dims = s["per_dimension_mean_over_trajectories"];
  ASSERT_EQ(dims.size(), static_cast<size_t>(idm::kActionDim));
  for (const auto& d : dims) {
    EXPECT_EQ(d["pred"]["trajectories"], 2);
    EXPECT_GT(d["pred"]["jitter"].get<double>(), d["gt"]["jitter"].get<double>()) << d.dump();
    EXPECT_GT(d["pred"]["rms_jerk"].get<double>(), d["gt"]["rms_jerk"].get<double>());
    EXPECT_LT(d["pred"]["ldlj"].get<double>(), d["gt"]["ldlj"].get<double>());
  }
  // No --fs and no dataset: 30 Hz with a warning.
  r = Idm("smooth --pred " + path + " --out " + (dir / "out2"));
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(ReadJson(dir / "out2/summary.json")["fs_source"], "default 30 Hz");
}

TEST(CliSmooth, CsvTrajectoriesWithAndWithoutHeader) {
  idm::testing::TempDir dir("smoothcsv");
  {
    std::ofstream a(dir / "a.csv"), b(dir / "b.csv");
    a << "x, y\n";
    for (int i = 0; i < 50; ++i) {
      a << i * 0.01 << ", " << std::sin(i * 0.1) << "\n";
      b << i * 0.01 << "," << std::sin(i * 0.1) << "\n";
    }
    std::ofstream bad(dir / "bad.csv");
    bad << "1,2\n3,4\n5\n6,7\n";
  }
  CmdResult r = Idm("smooth --csv " + (dir / "a.csv") + " --fs 50 --out " + (dir / "oa"));
  ASSERT_EQ(r.code, 0) << r.out;
  r = Idm("smooth --csv " + (dir / "b.csv") + " --fs 50 --out " + (dir / "ob"));
  ASSERT_EQ(r.code, 0) << r.out;
  const auto ra = ReadCsv(dir / "oa/smoothness.csv");
  const auto rb = ReadCsv(dir / "ob/smoothness.csv");
  ASSERT_EQ(ra.size(), 2u);
  ASSERT_EQ(rb.size(), 2u);
  EXPECT_EQ(ra[0].at("name"), "x");
  EXPECT_EQ(rb[1].at("name"), "dim1");
  EXPECT_EQ(ra[1].at("source"), "csv");
  EXPECT_EQ(ra[1].at("frames"), "50");
  EXPECT_EQ(ra[1].at("sparc"), rb[1].at("sparc"));
  // A constant-speed ramp: RMS jerk 0 (printed to 7 digits), jitter undefined.
  EXPECT_NEAR(std::stod(ra[0].at("rms_jerk")), 0.0, 1e-6);
  EXPECT_EQ(ra[0].at("jitter"), "");

  r = Idm("smooth --csv " + (dir / "bad.csv") + " --fs 50 --out " + (dir / "oc"));
  EXPECT_EQ(r.code, 1);
  EXPECT_TRUE(Contains(r.out, "line 3")) << r.out;
  r = Idm("smooth --csv " + (dir / "a.csv") + " --out " + (dir / "od"));
  EXPECT_EQ(r.code, 1);
  EXPECT_TRUE(Contains(r.out, "--fs")) << r.out;
  r = Idm("smooth --out " + (dir / "oe"));
  EXPECT_EQ(r.code, 2);  // neither --csv nor --pred: a usage error
  r = Idm("smooth --csv " + (dir / "a.csv") + " --fs 50 --jitter-cutoff 30 --out " + (dir / "of"));
  EXPECT_EQ(r.code, 1);
  EXPECT_TRUE(Contains(r.out, "Nyquist") || Contains(r.out, "fs/2")) << r.out;
  EXPECT_EQ(Idm("smooth --help").code, 0);
  EXPECT_EQ(Idm("occupancy --help").code, 0);
}

}  // namespace

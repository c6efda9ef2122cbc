// The figure builders of diagnostics/figures.h called in-process on small generated evals: the
// numbers in their data blocks, the series and labels of their scripts, the notes for what they
// leave out. No gnuplot needed (builders write nothing).
#include "diagnostics/figures.h"

#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "common/error.h"
#include "tests/diagnostics/eval_fixture.h"

namespace {

using idm::InputError;
using idm::Predictions;
using idm::diagnostics::EvalInput;
using idm::diagnostics::Figure;
using idm::testing::MakeEval;
using idm::testing::MakePredictions;

bool Contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

std::vector<EvalInput> TwoMethods() {
  std::vector<EvalInput> evals = {MakeEval(MakePredictions("alpha", 0.2f, 4), "/evals/a"),
                                  MakeEval(MakePredictions("beta", 0.05f), "/evals/b")};
  idm::diagnostics::AssignLabels(&evals);
  return evals;
}

TEST(DiagnosticsFigures, LabelsAreUniqueAndSlugsFileSafe) {
  const Predictions p = MakePredictions("stable idm", 0.1f);
  std::vector<EvalInput> evals = {MakeEval(p, "/x/run_a"), MakeEval(p, "/y/run_b/"),
                                  MakeEval(p, "/z/run_a"),
                                  MakeEval(MakePredictions("", 0.1f), "/w")};
  evals[3].metrics.model = "";
  idm::diagnostics::AssignLabels(&evals);
  EXPECT_EQ(evals[0].label, "stable idm (run_a)");
  EXPECT_EQ(evals[1].label, "stable idm (run_b)");
  EXPECT_EQ(evals[2].label, "stable idm (run_a) #3");
  EXPECT_EQ(evals[3].label, "model");
  EXPECT_EQ(evals[0].slug, "stable_idm__run_a_");
  EXPECT_EQ(evals[2].slug, "stable_idm__run_a___3");
  for (const EvalInput& e : evals) {
    for (char c : e.slug) EXPECT_TRUE(std::isalnum(static_cast<unsigned char>(c)) || c == '_');
  }
}

TEST(DiagnosticsFigures, TeaserHoldsEachMethodsBuckets) {
  const std::vector<EvalInput> evals = TwoMethods();
  const Figure f = idm::diagnostics::TeaserFigure(evals);
  EXPECT_EQ(f.spec.name, "teaser");
  ASSERT_EQ(f.spec.blocks.size(), 1u);
  const auto& b = f.spec.blocks[0];
  ASSERT_EQ(b.rows.size(), 2u);  // one row per method
  ASSERT_EQ(b.columns.size(), 13u);
  EXPECT_EQ(b.columns[1], "light_l1");
  for (size_t i = 0; i < 2; ++i) {
    const idm::EvalMetrics& m = evals[i].metrics;
    EXPECT_EQ(b.rows[i][0], static_cast<double>(i));
    EXPECT_DOUBLE_EQ(b.rows[i][1], m.light.l1);
    EXPECT_DOUBLE_EQ(b.rows[i][2], m.heavy.l1);
    EXPECT_DOUBLE_EQ(b.rows[i][5], 100 * m.light.acc);
    EXPECT_EQ(b.rows[i][9], 8.0);   // light frames
    EXPECT_EQ(b.rows[i][10], 8.0);  // heavy frames
    // No per-arm occupancy: the heavy parts are n/a (NaN, no bar).
    EXPECT_TRUE(std::isnan(b.rows[i][3])) << i;
    EXPECT_TRUE(std::isnan(b.rows[i][8])) << i;
  }
  EXPECT_NEAR(b.rows[0][1], 0.2, 1e-6);   // alpha: L1 = the offset
  EXPECT_NEAR(b.rows[1][1], 0.05, 1e-6);  // beta
  EXPECT_EQ(b.rows[0][5], 0.0);           // alpha misses the 0.1 rad tolerance on every frame
  EXPECT_EQ(b.rows[1][5], 100.0);         // beta meets it
  EXPECT_TRUE(Contains(b.notes[1], "method 1 = beta (/evals/b)"));
  EXPECT_TRUE(Contains(f.spec.body, "'alpha' 0")) << f.spec.body;
  EXPECT_TRUE(Contains(f.spec.body, "'beta' 1"));
  EXPECT_TRUE(
      Contains(f.caption, "n/a (no per-arm occupancy in the predictions) for: alpha, beta"));
  // Four bar series in each of the two panels (light, heavy, visible, absent).
  size_t boxes = 0;
  for (size_t at = 0; (at = f.spec.body.find("with boxes", at)) != std::string::npos; ++at) ++boxes;
  EXPECT_EQ(boxes, 8u);
  EXPECT_NO_THROW(idm::viz::FormatData(f.spec.title, f.spec.blocks));

  // With per-arm occupancy, the absent bucket holds the frames with an arm at 0 (frame 0 of each
  // episode, both heavy).
  std::vector<EvalInput> arms = {MakeEval(MakePredictions("arms", 0.2f, 0, true), "/evals/c")};
  idm::diagnostics::AssignLabels(&arms);
  const Figure g = idm::diagnostics::TeaserFigure(arms);
  EXPECT_EQ(g.spec.blocks[0].rows[0][12], 2.0);  // absent frames
  EXPECT_EQ(g.spec.blocks[0].rows[0][11], 6.0);  // heavy, arms visible
  EXPECT_FALSE(Contains(g.caption, "n/a"));
}

TEST(DiagnosticsFigures, OccupancyHistogramCountsFramesPerBin) {
  const std::vector<EvalInput> evals = TwoMethods();  // same frames: one series
  const Figure f = idm::diagnostics::OccupancyFigure(evals, 0.05);
  EXPECT_EQ(f.spec.name, "occupancy_histogram");
  const auto& b = f.spec.blocks[0];
  ASSERT_EQ(b.columns.size(), 4u);  // from, to, centre, frames_0
  // Bins of 5 % up to the last non-empty one (40 % -> bin 8).
  ASSERT_EQ(b.rows.size(), 9u);
  EXPECT_EQ(b.rows[1][0], 5.0);
  EXPECT_EQ(b.rows[1][3], 8.0);  // 8 frames at 5 %
  EXPECT_EQ(b.rows[8][3], 8.0);  // 8 frames at 40 %
  double total = 0;
  for (const auto& row : b.rows) total += row[3];
  EXPECT_EQ(total, 16.0);
  EXPECT_TRUE(Contains(f.caption, "all evals hold the same frames"));

  // Other frames: a second series, drawn as a titled line.
  std::vector<EvalInput> two = TwoMethods();
  two[1].preds.occupancy[0] = 0.99f;
  const Figure g = idm::diagnostics::OccupancyFigure(two, 0.05);
  ASSERT_EQ(g.spec.blocks[0].columns.size(), 5u);
  EXPECT_EQ(g.spec.blocks[0].rows.size(), 20u);  // up to the bin of 99 % (the last includes 1)
  EXPECT_EQ(g.spec.blocks[0].rows[19][4], 1.0);
  EXPECT_TRUE(Contains(g.spec.body, "title 'beta'"));
}

TEST(DiagnosticsFigures, ErrorVsOccupancyIsTheMeanL1PerBin) {
  const std::vector<EvalInput> evals = TwoMethods();
  const Figure f = idm::diagnostics::ErrorVsOccupancyFigure(evals, 0.1);
  ASSERT_EQ(f.spec.blocks.size(), 2u);  // one per method
  for (size_t i = 0; i < 2; ++i) {
    const auto& b = f.spec.blocks[i];
    EXPECT_EQ(b.title, evals[i].label);
    ASSERT_EQ(b.rows.size(), 5u);  // bins 0..4 (40 % is bin 4)
    EXPECT_NEAR(b.rows[0][1], i == 0 ? 0.2 : 0.05, 1e-6);
    EXPECT_NEAR(b.rows[0][2], 0.0, 1e-6);  // every frame has the same L1
    EXPECT_EQ(b.rows[0][3], 8.0);
    EXPECT_TRUE(std::isnan(b.rows[2][1]));  // an empty bin
    EXPECT_EQ(b.rows[2][3], 0.0);
  }
  EXPECT_TRUE(Contains(f.spec.body, "'' index 1 using 1:2"));
}

TEST(DiagnosticsFigures, DfaOrientationTableFromAReport) {
  const std::vector<EvalInput> evals = TwoMethods();
  idm::OrientReport report;
  report.angles_deg = {0, 45, 90, 135};
  auto frame = [](int dominant, std::vector<double> w) {
    idm::OrientFrame fr;
    fr.mask.dominant_bin = dominant;
    fr.weights = std::move(w);
    return fr;
  };
  report.frames = {frame(0, {0.7, 0.1, 0.1, 0.1}), frame(0, {0.5, 0.3, 0.1, 0.1}),
                   frame(2, {0.1, 0.1, 0.8, 0.0}), frame(-1, {0.25, 0.25, 0.25, 0.25})};
  const Figure f = idm::diagnostics::DfaOrientationFigure(evals[0], report);
  EXPECT_EQ(f.spec.name, "dfa_orientation_alpha");
  ASSERT_EQ(f.spec.blocks.size(), 2u);
  const auto& table = f.spec.blocks[0];
  ASSERT_EQ(table.rows.size(), 16u);           // A x A
  EXPECT_NEAR(table.rows[0][2], 0.6, 1e-12);   // dominant 0, theta 0: (0.7 + 0.5) / 2
  EXPECT_NEAR(table.rows[1][2], 0.2, 1e-12);   // dominant 0, theta 45
  EXPECT_EQ(table.rows[0][3], 2.0);            // frames with dominant 0
  EXPECT_TRUE(std::isnan(table.rows[4][2]));   // dominant 45: no frame
  EXPECT_NEAR(table.rows[10][2], 0.8, 1e-12);  // dominant 90, theta 90
  const auto& counts = f.spec.blocks[1];
  ASSERT_EQ(counts.rows.size(), 4u);
  EXPECT_EQ(counts.rows[2][1], 1.0);
  EXPECT_TRUE(Contains(f.caption, "(1 frames without a visible link left out)")) << f.caption;
  EXPECT_TRUE(Contains(f.caption, "uniform weights are 1/4"));
}

TEST(DiagnosticsFigures, DfaOrientationIsLeftOutWithAReason) {
  const std::vector<EvalInput> evals = TwoMethods();
  const idm::OrientOptions options;
  const Figure no_data = idm::diagnostics::DfaOrientationFigure(evals[0], "", nullptr, options);
  EXPECT_FALSE(no_data.made());
  ASSERT_EQ(no_data.notes.size(), 1u);
  EXPECT_TRUE(Contains(no_data.notes[0], "dfa_orientation_alpha skipped: needs --data"));
}

TEST(DiagnosticsFigures, SmoothnessPerMethodPredictedAndTrue) {
  const std::vector<EvalInput> evals = TwoMethods();
  int calls = 0;
  int64_t last_done = -1, last_total = -1;
  const Figure f = idm::diagnostics::SmoothnessFigure(
      evals, {{{"pick", "0"}, 20.0}}, "test fps",
      [&](const std::string& label, const std::string& unit, int64_t done, int64_t total) {
        EXPECT_EQ(label, "smoothness");
        EXPECT_EQ(unit, "episodes");
        ++calls, last_done = done, last_total = total;
      });
  EXPECT_GT(calls, 1);
  EXPECT_EQ(last_done, 4);  // two episodes per method
  EXPECT_EQ(last_total, 4);
  const auto& b = f.spec.blocks[0];
  ASSERT_EQ(b.rows.size(), 2u);
  for (const auto& row : b.rows) {
    // A constant offset does not change the shape: predicted and true trajectories are equally
    // smooth, and both were measured on the same number of trajectories.
    EXPECT_NEAR(row[1], row[3], 1e-6);  // SPARC pred vs gt
    EXPECT_NEAR(row[5], row[7], 1e-6);  // LDLJ pred vs gt
    EXPECT_LT(row[1], 0.0);
    EXPECT_GT(row[9], 0.0);
    EXPECT_EQ(row[9], row[10]);
  }
  EXPECT_TRUE(Contains(f.caption, "fps from test fps"));
  EXPECT_TRUE(Contains(f.spec.body, "'predicted'"));
}

TEST(DiagnosticsFigures, SmoothnessOfLowFrameRateEpisodes) {
  // 10 fps and below (LeRobot datasets often have 10): the default jitter cut-off of 5 Hz is not
  // below fs / 2, but the figure does not show jitter, so such episodes are measured too.
  const std::vector<EvalInput> evals = TwoMethods();
  for (const double fps : {10.0, 5.0}) {
    idm::diagnostics::FpsMap fpsmap = {{{"pick", "0"}, fps}, {{"place", "1"}, fps}};
    const Figure f = idm::diagnostics::SmoothnessFigure(evals, fpsmap, "test fps");
    ASSERT_EQ(f.spec.blocks[0].rows.size(), 2u) << fps;
    for (const auto& row : f.spec.blocks[0].rows) {
      EXPECT_TRUE(std::isfinite(row[1])) << fps;
      EXPECT_NEAR(row[1], row[3], 1e-6) << fps;
    }
  }
}

TEST(DiagnosticsFigures, TrajectoriesOfTheChosenEpisode) {
  std::vector<EvalInput> evals = TwoMethods();
  // Default: the episode with the most heavy frames (pick/0: 5 against 3).
  EXPECT_EQ(idm::diagnostics::ChooseEpisode(evals[0], ""),
            (std::pair<std::string, std::string>{"pick", "0"}));
  EXPECT_EQ(idm::diagnostics::ChooseEpisode(evals[0], "place/1"),
            (std::pair<std::string, std::string>{"place", "1"}));
  EXPECT_EQ(idm::diagnostics::ChooseEpisode(evals[0], "1").first, "place");
  try {
    idm::diagnostics::ChooseEpisode(evals[0], "pick/9");
    FAIL() << "no error for an unknown episode";
  } catch (const InputError& e) {
    EXPECT_TRUE(Contains(e.what(), "--episode")) << e.what();
    EXPECT_TRUE(Contains(e.what(), "pick/0, place/1")) << e.what();
  }

  const Figure f = idm::diagnostics::TrajectoryFigure(evals, "", {}, "the default 30 fps");
  EXPECT_EQ(f.spec.title, "Per-joint trajectories, predicted vs ground truth: pick/0");
  ASSERT_EQ(f.spec.blocks.size(), 3u);  // ground truth + two methods
  const auto& gt = f.spec.blocks[0];
  ASSERT_EQ(gt.columns.size(), 3u + 16u);
  EXPECT_EQ(gt.rows.size(), 10u);
  EXPECT_EQ(gt.rows[0][2], 1.0);  // heavy
  EXPECT_EQ(gt.rows[9][2], 0.0);
  EXPECT_NEAR(gt.rows[3][1], 3.0 / 30.0, 1e-12);  // time at 30 fps
  const auto& alpha = f.spec.blocks[1];
  EXPECT_NEAR(alpha.rows[2][2] - gt.rows[2][3], 0.2, 1e-6);  // dimension 0 is off by 0.2
  EXPECT_NEAR(alpha.rows[2][3], gt.rows[2][4], 1e-6);        // dimension 1 is exact
  EXPECT_TRUE(Contains(f.spec.body, "# panel 15:"));
  EXPECT_TRUE(Contains(f.spec.body, "'beta' at screen"));
  EXPECT_TRUE(f.notes.empty());

  // A method without the episode is left out with a note.
  Predictions other = MakePredictions("gamma", 0.1f);
  other.episode_id = {"7", "8"};
  evals.push_back(MakeEval(other, "/evals/g"));
  idm::diagnostics::AssignLabels(&evals);
  const Figure g = idm::diagnostics::TrajectoryFigure(evals, "pick/0", {}, "x");
  EXPECT_EQ(g.spec.blocks.size(), 3u);
  ASSERT_EQ(g.notes.size(), 1u);
  EXPECT_EQ(g.notes[0], "trajectories: gamma has no predictions for pick/0");
}

}  // namespace

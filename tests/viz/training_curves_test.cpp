// Training curves (viz/training_curves.h): reading idm train's log.jsonl, binning, the figure,
// and the errors for a bad log.
#include "viz/training_curves.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "common/error.h"
#include "tests/support/temp_dir.h"

namespace {
namespace fs = std::filesystem;
using idm::viz::CurvePoint;
using idm::viz::TrainingCurve;

// A log like idm train's: 100 steps per epoch, a step line every 10 steps with loss 1/step^0.5,
// validation after epochs 1-3 (0.5, 0.4, 0.45) and at the end.
fs::path WriteLog(const fs::path& run, bool with_val = true) {
  fs::create_directories(run);
  std::ofstream out(run / "log.jsonl");
  out.precision(17);
  for (int step = 10; step <= 300; step += 10) {
    out << "{\"loss\":" << 1.0 / std::sqrt(step) << ",\"lr\":0.001,\"step\":" << step << "}\n";
    if (with_val && step % 100 == 0) {
      const double v = step == 100 ? 0.5 : step == 200 ? 0.4 : 0.45;
      out << "{\"epoch\":" << step / 100 << ".0,\"step\":" << step << ",\"val_loss\":" << v
          << "}\n";
    }
  }
  return run;
}

TEST(TrainingCurves, ReadsStepAndValidationLinesAndTheEpochs) {
  idm::testing::TempDir dir("curves_read");
  const TrainingCurve c =
      idm::viz::ReadTrainingCurve(WriteLog(fs::path(dir.path()) / "stableidm").string());
  EXPECT_EQ(c.label, "stableidm");
  ASSERT_EQ(c.train.size(), 30u);
  EXPECT_DOUBLE_EQ(c.train[0].step, 10);
  EXPECT_NEAR(c.train[0].loss, 1.0 / std::sqrt(10.0), 1e-12);
  ASSERT_EQ(c.val.size(), 3u);
  EXPECT_DOUBLE_EQ(c.steps_per_epoch, 100);
  EXPECT_DOUBLE_EQ(c.best_val, 0.4);
  EXPECT_DOUBLE_EQ(c.best_val_step, 200);
  // RUN/train is labelled by RUN, a label given wins.
  const TrainingCurve t =
      idm::viz::ReadTrainingCurve(WriteLog(fs::path(dir.path()) / "resnet" / "train").string());
  EXPECT_EQ(t.label, "resnet");
  EXPECT_EQ(idm::viz::ReadTrainingCurve(
                (fs::path(dir.path()) / "resnet" / "train" / "log.jsonl").string(), "R")
                .label,
            "R");
}

TEST(TrainingCurves, BinsAverageConsecutiveSteps) {
  const std::vector<CurvePoint> p = {{10, 1}, {20, 3}, {110, 5}, {120, 7}, {130, 9}, {350, 2}};
  const std::vector<CurvePoint> b = idm::viz::BinnedCurve(p, 100);
  ASSERT_EQ(b.size(), 3u);  // [0,100), [100,200), [300,400); the empty bin is skipped
  EXPECT_DOUBLE_EQ(b[0].step, 15);
  EXPECT_DOUBLE_EQ(b[0].loss, 2);
  EXPECT_DOUBLE_EQ(b[1].step, 120);
  EXPECT_DOUBLE_EQ(b[1].loss, 7);
  EXPECT_DOUBLE_EQ(b[2].loss, 2);
}

TEST(TrainingCurves, FigureHasATrainAndAValidationBlockPerRunAndDraws) {
  idm::testing::TempDir dir("curves_figure");
  std::vector<TrainingCurve> curves = {
      idm::viz::ReadTrainingCurve(WriteLog(fs::path(dir.path()) / "a").string()),
      idm::viz::ReadTrainingCurve(WriteLog(fs::path(dir.path()) / "b").string())};
  const idm::viz::FigureSpec f = idm::viz::TrainingCurvesFigure(curves, "loss_curves", 0.5);
  ASSERT_EQ(f.blocks.size(), 4u);
  // Train: bins of 50 steps over epochs 0.1..3.0: 7 bins ([0,50) .. [300,350)).
  EXPECT_EQ(f.blocks[0].rows.size(), 7u);
  EXPECT_NEAR(f.blocks[0].rows[0][0], 0.25, 1e-12);  // steps 10..40: mean 25 = epoch 0.25
  ASSERT_EQ(f.blocks[1].rows.size(), 3u);
  EXPECT_DOUBLE_EQ(f.blocks[1].rows[1][0], 2.0);
  EXPECT_DOUBLE_EQ(f.blocks[1].rows[1][2], 0.4);  // the best one is marked
  EXPECT_TRUE(std::isnan(f.blocks[1].rows[0][2]));
  EXPECT_NE(f.body.find("set xlabel 'epoch' offset"), std::string::npos);
  idm::viz::PlotOptions plot;
  plot.formats = {"png"};
  const idm::viz::FigureFiles files =
      idm::viz::WriteFigure(f, (fs::path(dir.path()) / "fig").string(), plot);
  const cv::Mat png = cv::imread((fs::path(dir.path()) / "fig" / files.png).string());
  ASSERT_FALSE(png.empty());
  EXPECT_GT(png.cols, 500);
  // A run without validation lines: the figure falls back to steps.
  curves.push_back(
      idm::viz::ReadTrainingCurve(WriteLog(fs::path(dir.path()) / "c", false).string()));
  EXPECT_EQ(curves.back().steps_per_epoch, 0);
  EXPECT_NE(idm::viz::TrainingCurvesFigure(curves).body.find("set xlabel 'step' offset"),
            std::string::npos);
}

TEST(TrainingCurves, BadLogsNameTheFileLineAndField) {
  idm::testing::TempDir dir("curves_bad");
  EXPECT_THROW(idm::viz::ReadTrainingCurve((fs::path(dir.path()) / "missing").string()),
               idm::InputError);
  auto write = [&](const std::string& name, const std::string& text) {
    fs::create_directories(fs::path(dir.path()) / name);
    std::ofstream(fs::path(dir.path()) / name / "log.jsonl") << text;
    return (fs::path(dir.path()) / name).string();
  };
  try {
    idm::viz::ReadTrainingCurve(write("garbage", "{\"loss\":1,\"step\":10}\nnot json\n"));
    FAIL() << "no error";
  } catch (const idm::InputError& e) {
    EXPECT_NE(e.file().find("log.jsonl"), std::string::npos);
    EXPECT_EQ(e.field(), "line 2");
  }
  try {
    idm::viz::ReadTrainingCurve(write("nan", "{\"loss\":\"x\",\"step\":10}\n"));
    FAIL() << "no error";
  } catch (const idm::InputError& e) {
    EXPECT_EQ(e.field(), "line 1 \"loss\"");
  }
  EXPECT_THROW(idm::viz::ReadTrainingCurve(write("empty", "\n")), idm::InputError);
  EXPECT_THROW(idm::viz::TrainingCurvesFigure({}), idm::InputError);
}

}  // namespace

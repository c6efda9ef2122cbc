// diagnostics/robustness.h: LoadRobustness reads the layout bench/reproduce_tables.sh writes, the
// figure holds every method's curve per kind with the shared severity-0 point, the tables carry
// the constant reference's row and each cell's numbers; drawn with gnuplot when it is installed.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "common/error.h"
#include "common/io.h"
#include "diagnostics/robustness.h"
#include "tests/support/temp_dir.h"

namespace fs = std::filesystem;

namespace idm::diagnostics {
namespace {

EvalMetrics Metrics(double acc, double l1) {
  EvalMetrics m;
  m.all.frames = 100;
  m.all.acc = acc;
  m.all.acc_per_dim = acc + 0.5;
  m.all.l1 = l1;
  return m;
}

void WriteEval(const fs::path& dir, const EvalMetrics& m) {
  fs::create_directories(dir);
  WriteJsonFile((dir / "metrics.json").string(), MetricsToJson(m));
}

TEST(Robustness, LoadsTheLayoutAndBuildsCurvesAndTables) {
  testing::TempDir tmp("robustness");
  const fs::path root = tmp.path();
  WriteEval(root / "s0" / "stableidm", Metrics(0.10, 1.3));
  WriteEval(root / "s0" / "resnet", Metrics(0.05, 1.6));
  WriteEval(root / "warp-s0.5" / "stableidm", Metrics(0.08, 1.5));
  WriteEval(root / "warp-s1" / "stableidm", Metrics(0.04, 1.95));
  WriteEval(root / "warp-s1" / "resnet", Metrics(0.02, 2.0));
  WriteEval(root / "flicker-s1" / "stableidm", Metrics(0.10, 1.3));
  fs::create_directories(root / "not-a-point" / "stableidm");  // ignored
  const std::vector<RobustnessPoint> points = LoadRobustness(root.string());
  ASSERT_EQ(points.size(), 6u);
  EXPECT_EQ(points[0].kind, "");  // the shared severity-0 points sort first
  EXPECT_EQ(points[0].severity, 0);

  const EvalMetrics constant = Metrics(0.01, 2.5);
  const Figure fig = RobustnessFigure(points, constant, {{"stableidm", "StableIDM"}});
  ASSERT_TRUE(fig.made());
  // Blocks per (method, kind), kinds in name order: flicker, warp; methods resnet, stableidm.
  ASSERT_EQ(fig.spec.blocks.size(), 4u);
  const auto& stable_warp = fig.spec.blocks[3];
  ASSERT_EQ(stable_warp.rows.size(), 3u);  // s0, 0.5, 1
  EXPECT_EQ(stable_warp.rows[0][0], 0);
  EXPECT_DOUBLE_EQ(stable_warp.rows[0][3], 1.3);
  EXPECT_DOUBLE_EQ(stable_warp.rows[2][0], 1.0);
  EXPECT_DOUBLE_EQ(stable_warp.rows[2][1], 4.0);  // acc in %
  EXPECT_DOUBLE_EQ(stable_warp.rows[2][3], 1.95);
  EXPECT_EQ(fig.spec.blocks[0].rows.size(), 1u) << "resnet on flicker: only the s0 point";
  EXPECT_NE(fig.spec.body.find("StableIDM"), std::string::npos);
  EXPECT_NE(fig.spec.body.find("constant"), std::string::npos);
  // A given method order puts stableidm's blocks first.
  const Figure ordered =
      RobustnessFigure(points, constant, {{"stableidm", "StableIDM"}}, {"stableidm"});
  ASSERT_EQ(ordered.spec.blocks.size(), 4u);
  EXPECT_EQ(ordered.spec.blocks[1].rows.size(), 3u) << "stableidm on warp: s0, 0.5, 1";
  EXPECT_EQ(ordered.spec.blocks[2].rows.size(), 1u) << "resnet on flicker: only s0";

  const std::string md = RobustnessTables(points, constant, {{"stableidm", "StableIDM"}},
                                          {"stableidm", "resnet", "stableidm"});
  EXPECT_NE(md.find("**warp**"), std::string::npos) << md;
  EXPECT_NE(
      md.find("| *Constant (mean training pose)* | 1.0 / 2.500 | 1.0 / 2.500 | 1.0 / 2.500 |"),
      std::string::npos)
      << md;
  EXPECT_NE(md.find("| StableIDM | 10.0 / 1.300 | 8.0 / 1.500 | 4.0 / 1.950 |"), std::string::npos)
      << md;
  EXPECT_NE(md.find("| resnet | 5.0 / 1.600 | – | 2.0 / 2.000 |"), std::string::npos) << md;
  EXPECT_NE(md.find("StableIDM +50 %"), std::string::npos) << md;
  EXPECT_LT(md.find("| StableIDM |"), md.find("| resnet |")) << "the given order";
  const size_t first = md.find("| StableIDM |");
  EXPECT_EQ(md.find("| StableIDM |", first + 1), md.find("| StableIDM | 10.0 / 1.300 | 8.0"))
      << "a method named twice in the order is one row";

  // Drawn when gnuplot is there.
  try {
    viz::PlotOptions po;
    po.formats = {"png"};
    const viz::FigureFiles files = viz::WriteFigure(fig.spec, (root / "fig").string(), po);
    EXPECT_TRUE(fs::exists(root / "fig" / files.png));
  } catch (const InputError& e) {
    if (std::string(e.what()).find("not found or not executable") == std::string::npos) throw;
    GTEST_SKIP() << "no gnuplot: " << e.what();
  }
}

TEST(Robustness, RanksKindsByTheirHarmAtTheLargestSeverity) {
  std::vector<RobustnessPoint> points;
  auto add = [&](const std::string& method, const std::string& kind, double sev, double l1) {
    RobustnessPoint p;
    p.method = method;
    p.kind = kind;
    p.severity = sev;
    p.metrics = Metrics(0.1, l1);
    points.push_back(p);
  };
  add("a", "", 0, 1.0);
  add("b", "", 0, 2.0);
  add("a", "blur", 0.5, 5.0);  // not the largest severity of blur: ignored
  add("a", "blur", 1, 1.2);
  add("b", "blur", 1, 2.8);    // ratios 1.2 and 1.4: mean 1.3
  add("a", "warp", 0.7, 2.0);  // 2.0 from a alone (b has no warp point)
  add("c", "jpeg", 1, 9.0);    // c has no s = 0 point: jpeg cannot be ranked
  const std::vector<KindHarm> ranked = RankKindsByHarm(points);
  ASSERT_EQ(ranked.size(), 2u);
  EXPECT_EQ(ranked[0].kind, "warp");
  EXPECT_DOUBLE_EQ(ranked[0].l1_ratio, 2.0);
  EXPECT_EQ(ranked[0].methods, 1);
  EXPECT_EQ(ranked[0].point(), "warp-s0.7");
  EXPECT_EQ(ranked[1].kind, "blur");
  EXPECT_NEAR(ranked[1].l1_ratio, 1.3, 1e-12);
  EXPECT_EQ(ranked[1].methods, 2);
  EXPECT_EQ(ranked[1].point(), "blur-s1");
}

TEST(Robustness, NothingToShow) {
  EXPECT_TRUE(RankKindsByHarm({}).empty());
  EXPECT_TRUE(LoadRobustness("/nonexistent/robustness").empty());
  const Figure fig = RobustnessFigure({}, std::nullopt);
  EXPECT_FALSE(fig.made());
  EXPECT_FALSE(fig.notes.empty());
}

}  // namespace
}  // namespace idm::diagnostics

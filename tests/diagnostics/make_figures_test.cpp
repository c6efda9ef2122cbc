// MakeFigures (the driver of `idm figures`) in-process on generated eval folders: index.json, the
// files it lists, the notes for the figures that need a dataset, the files equal to what the
// builders give, and the errors (missing eval, locked folder, missing gnuplot). Needs gnuplot.
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/output_lock.h"
#include "diagnostics/figures.h"
#include "tests/diagnostics/eval_fixture.h"
#include "tests/support/temp_dir.h"

namespace {

namespace fs = std::filesystem;
using idm::diagnostics::FiguresOptions;

std::string Read(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}
bool Contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

TEST(DiagnosticsMakeFigures, WritesEveryFigureWithoutADataset) {
  idm::testing::TempDir dir("make_figures");
  idm::testing::WriteEvalFolder(idm::testing::MakePredictions("alpha", 0.2f, 4), dir / "eval_a");
  idm::testing::WriteEvalFolder(idm::testing::MakePredictions("beta", 0.05f), dir / "eval_b");
  FiguresOptions o;
  o.evals = {dir / "eval_a", dir / "eval_b"};
  o.out = dir / "figs";
  o.plot.formats = {"png"};
  std::ostringstream log;
  o.log = &log;
  const nlohmann::json index = idm::diagnostics::MakeFigures(o);

  EXPECT_EQ(index, nlohmann::json::parse(Read(dir / "figs/index.json")));
  EXPECT_EQ(index["format"], "idm-figures");
  std::vector<std::string> names;
  for (const nlohmann::json& f : index["figures"]) {
    names.push_back(f["name"]);
    EXPECT_TRUE(f["pdf"].is_null());
    for (const char* key : {"png", "dat", "gp"}) {
      ASSERT_TRUE(f[key].is_string()) << f.dump();
      EXPECT_GT(fs::file_size(dir / ("figs/" + f[key].get<std::string>())), 0u);
    }
  }
  EXPECT_EQ(names, (std::vector<std::string>{"teaser", "occupancy_histogram", "error_vs_occupancy",
                                             "smoothness", "trajectories"}));
  ASSERT_EQ(index["evals"].size(), 2u);
  EXPECT_EQ(index["evals"][1]["label"], "beta");
  // Without a dataset: each method's orientation figure and gallery are notes.
  ASSERT_EQ(index["notes"].size(), 4u) << index["notes"].dump();
  EXPECT_TRUE(Contains(index["notes"][0], "dfa_orientation_alpha skipped: needs --data"));
  EXPECT_TRUE(Contains(index["notes"][3], "gallery_heavy_beta skipped: needs --data"));
  EXPECT_TRUE(Contains(log.str(), "figures: 2 evals (alpha, beta) -> " + o.out)) << log.str();
  EXPECT_TRUE(Contains(log.str(), "[7/7] gallery of the worst heavy cases\n"));
  EXPECT_TRUE(Contains(log.str(), "  teaser: teaser.png\n"));

  // The files are the builders' figures, byte for byte.
  const std::vector<idm::diagnostics::EvalInput> evals = idm::diagnostics::LoadEvals(o.evals);
  const std::string fps = "the default 30 fps (no --data)";
  for (const idm::diagnostics::Figure& f :
       {idm::diagnostics::TeaserFigure(evals), idm::diagnostics::OccupancyFigure(evals, 0.025),
        idm::diagnostics::ErrorVsOccupancyFigure(evals, 0.025),
        idm::diagnostics::SmoothnessFigure(evals, {}, fps),
        idm::diagnostics::TrajectoryFigure(evals, "", {}, fps)}) {
    EXPECT_EQ(Read(dir / ("figs/" + f.spec.name + ".dat")),
              idm::viz::FormatData(f.spec.title, f.spec.blocks))
        << f.spec.name;
    EXPECT_EQ(Read(dir / ("figs/" + f.spec.name + ".gp")), idm::viz::FigureScript(f.spec))
        << f.spec.name;
  }

  // A rerun into the same folder gives the same files.
  const std::string dat = Read(dir / "figs/trajectories.dat");
  idm::diagnostics::MakeFigures(o);
  EXPECT_EQ(Read(dir / "figs/trajectories.dat"), dat);
}

TEST(DiagnosticsMakeFigures, Errors) {
  idm::testing::TempDir dir("make_figures_errors");
  idm::testing::WriteEvalFolder(idm::testing::MakePredictions("alpha", 0.2f), dir / "eval_a");
  FiguresOptions o;
  o.evals = {dir / "eval_a", dir / "missing"};
  o.out = dir / "figs";
  o.plot.formats = {"png"};
  try {
    idm::diagnostics::MakeFigures(o);
    FAIL() << "no error for a missing eval folder";
  } catch (const idm::InputError& e) {
    EXPECT_TRUE(Contains(e.what(), dir / "missing")) << e.what();
    EXPECT_TRUE(Contains(e.what(), "--eval")) << e.what();
  }
  EXPECT_FALSE(fs::exists(dir / "figs/index.json"));

  o.evals = {dir / "eval_a"};
  {
    const idm::OutputLock other(o.out, "another job");
    try {
      idm::diagnostics::MakeFigures(o);
      FAIL() << "no error for a locked folder";
    } catch (const idm::InputError& e) {
      EXPECT_TRUE(Contains(e.what(), "another job")) << e.what();
    }
  }
  o.plot.gnuplot = dir / "no_gnuplot_here";
  EXPECT_THROW(idm::diagnostics::MakeFigures(o), idm::InputError);
  o.evals.clear();
  EXPECT_THROW(idm::diagnostics::MakeFigures(o), idm::InputError);
}

}  // namespace

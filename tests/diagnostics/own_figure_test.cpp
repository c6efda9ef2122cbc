// docs/EXTENDING.md, recipe 3 "A figure of your own": exactly what the recipe does. Read eval
// folders' data (here made in memory as the other diagnostics tests do; a program calls
// LoadEvals on `idm eval` folders), put one number per method and action dimension in a data
// block, give gnuplot a body, and write it with viz::WriteFigure beside the paper's figures.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "diagnostics/figures.h"
#include "tests/diagnostics/eval_fixture.h"
#include "tests/support/temp_dir.h"
#include "viz/plots.h"

namespace {

using idm::diagnostics::EvalInput;

// The recipe's figure: mean |pred - GT| per action dimension, one line per method.
idm::viz::FigureSpec PerDimensionError(const std::vector<EvalInput>& evals) {
  idm::viz::FigureSpec f;
  f.name = "per_dimension_error";
  f.title = "Mean absolute error per action dimension, per method";
  idm::viz::DataBlock b;
  b.title = "dimension, then one column per method";
  b.columns = {"dim"};
  for (const EvalInput& ev : evals) b.columns.push_back(ev.slug);
  const int D = evals.front().preds.action_dim;
  for (int d = 0; d < D; ++d) {
    std::vector<double> row = {static_cast<double>(d)};
    for (const EvalInput& ev : evals) {
      const idm::Predictions& p = ev.preds;
      double sum = 0;
      int64_t n = 0;
      for (int64_t r = 0; r < p.NumFrames(); ++r) {
        if (!p.has_gt[r]) continue;
        sum += std::abs(p.pred[r * D + d] - p.gt[r * D + d]);
        ++n;
      }
      row.push_back(n ? sum / n : std::nan(""));
    }
    b.rows.push_back(row);
  }
  f.blocks = {b};
  std::ostringstream s;
  s << "set xlabel 'action dimension'; set ylabel 'mean |pred - GT|'\nplot ";
  for (size_t i = 0; i < evals.size(); ++i) {
    s << (i ? ", " : "") << "datafile using 1:" << i + 2 << " with linespoints lc rgb "
      << idm::viz::PaletteColour(i) << " title '" << evals[i].label << "'";
  }
  f.body = s.str() + "\n";
  return f;
}

TEST(OwnFigure, PerDimensionErrorFromEvalFolders) {
  std::vector<EvalInput> evals = {
      idm::testing::MakeEval(idm::testing::MakePredictions("alpha", 0.2f), "/evals/a"),
      idm::testing::MakeEval(idm::testing::MakePredictions("beta", 0.05f), "/evals/b")};
  idm::diagnostics::AssignLabels(&evals);
  const idm::viz::FigureSpec f = PerDimensionError(evals);
  // The numbers: the fixture offsets dimension 0 only, by each method's offset.
  ASSERT_EQ(f.blocks[0].rows.size(), 16u);
  EXPECT_NEAR(f.blocks[0].rows[0][1], 0.2, 1e-6);
  EXPECT_NEAR(f.blocks[0].rows[0][2], 0.05, 1e-6);
  for (int d = 1; d < 16; ++d) {
    EXPECT_NEAR(f.blocks[0].rows[d][1], 0.0, 1e-6) << d;
    EXPECT_NEAR(f.blocks[0].rows[d][2], 0.0, 1e-6) << d;
  }
  // Drawn like the paper's figures (gnuplot): the .dat holds the block, the .png exists.
  idm::testing::TempDir dir("own_figure");
  idm::viz::PlotOptions po;
  po.formats = {"png"};
  const idm::viz::FigureFiles files = idm::viz::WriteFigure(f, dir.path(), po);
  ASSERT_FALSE(files.png.empty());
  EXPECT_GT(std::filesystem::file_size(std::filesystem::path(dir.path()) / files.png), 1000u);
  std::ifstream dat(std::filesystem::path(dir.path()) / files.dat);
  const std::string text((std::istreambuf_iterator<char>(dat)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find(evals[0].slug), std::string::npos) << text;
}

}  // namespace

// The gnuplot figure writer: data file, script, PNG / PDF / SVG, quoting of hostile strings and
// the errors for a missing or failing gnuplot.
#include "viz/plots.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <tinyxml.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/error.h"
#include "tests/support/temp_dir.h"

namespace {
namespace fs = std::filesystem;
using idm::viz::DataBlock;
using idm::viz::FigureSpec;

std::string Read(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

FigureSpec LineFigure(const std::string& name, const std::string& title) {
  FigureSpec f;
  f.name = name;
  f.title = title;
  DataBlock a{"sine", {"t_s", "value_rad"}, {}, {"method 0 = first"}};
  DataBlock b{"cosine", {"t_s", "value_rad"}, {}, {}};
  for (int i = 0; i <= 20; ++i) {
    const double t = 0.1 * i;
    a.rows.push_back({t, std::sin(t)});
    b.rows.push_back({t, i == 5 ? NAN : std::cos(t)});
  }
  f.blocks = {a, b};
  f.body = "set title " + idm::viz::GnuplotQuote(title) +
           "\nset xlabel 'time [s]'\nset ylabel 'angle [rad]'\n"
           "plot datafile index 0 using 1:2 with lines title 'sin', \\\n"
           "     datafile index 1 using 1:2 with linespoints title 'cos'\n";
  return f;
}

// Parses a data file: per block (two blank lines apart) the column count of its header
// comment and the rows; every row must have that many numbers (or NaN).
struct ParsedBlock {
  size_t columns = 0;
  std::vector<std::vector<double>> rows;
};
std::vector<ParsedBlock> ParseDat(const std::string& text) {
  std::vector<ParsedBlock> blocks(1);
  std::istringstream in(text);
  std::string line, last_comment;
  int blank = 0;
  while (std::getline(in, line)) {
    if (line.empty()) {
      if (++blank == 2) blocks.emplace_back();
      continue;
    }
    blank = 0;
    if (line[0] == '#') {
      last_comment = line.substr(1);
      continue;
    }
    ParsedBlock& b = blocks.back();
    if (b.columns == 0) {
      std::istringstream h(last_comment);
      std::string name;
      while (h >> name) ++b.columns;
    }
    std::istringstream fields(line);
    std::vector<double> row;
    std::string f;
    while (fields >> f) {
      size_t used = 0;
      const double v = f == "NaN" ? NAN : std::stod(f, &used);
      if (f != "NaN") {
        EXPECT_EQ(used, f.size()) << line;
      }
      row.push_back(v);
    }
    EXPECT_EQ(row.size(), b.columns) << line;
    b.rows.push_back(row);
  }
  return blocks;
}

TEST(Plots, QuoteIsLiteral) {
  EXPECT_EQ(idm::viz::GnuplotQuote("plain"), "'plain'");
  EXPECT_EQ(idm::viz::GnuplotQuote("a'b"), "'a''b'");
  EXPECT_EQ(idm::viz::GnuplotQuote("two\nlines\t"), "'two lines '");
  EXPECT_EQ(idm::viz::GnuplotQuote("a\"b`c$d\\n"), "'a\"b`c$d\\n'");
  EXPECT_EQ(idm::viz::DatNumber(NAN), "NaN");
  EXPECT_EQ(idm::viz::DatNumber(0.25), "0.25");
}

TEST(Plots, WritesDataScriptAndThreeFormats) {
  idm::testing::TempDir dir("plots");
  const idm::viz::FigureFiles files =
      idm::viz::WriteFigure(LineFigure("lines", "Two curves"), dir.path());
  EXPECT_EQ(files.dat, "lines.dat");
  EXPECT_EQ(files.gp, "lines.gp");

  // Data: two blocks of 21 rows x 2 columns, the NaN kept as NaN.
  const std::vector<ParsedBlock> blocks = ParseDat(Read(dir / files.dat));
  ASSERT_EQ(blocks.size(), 2u);
  for (const ParsedBlock& b : blocks) {
    EXPECT_EQ(b.columns, 2u);
    ASSERT_EQ(b.rows.size(), 21u);
  }
  EXPECT_NEAR(blocks[0].rows[10][1], std::sin(1.0), 1e-8);
  EXPECT_TRUE(std::isnan(blocks[1].rows[5][1]));

  // PNG at 300 dpi of 3.5 x 2.4 in, not blank.
  const cv::Mat png = cv::imread(dir / files.png, cv::IMREAD_COLOR);
  ASSERT_FALSE(png.empty());
  EXPECT_EQ(png.cols, 1050);
  EXPECT_EQ(png.rows, 720);
  cv::Mat gray;
  cv::cvtColor(png, gray, cv::COLOR_BGR2GRAY);
  EXPECT_GT(png.total() - static_cast<size_t>(cv::countNonZero(gray > 250)), 1000u);

  EXPECT_EQ(Read(dir / files.pdf).substr(0, 5), "%PDF-");

  TiXmlDocument svg;
  const std::string svg_text = Read(dir / files.svg);
  svg.Parse(svg_text.c_str());
  ASSERT_FALSE(svg.Error()) << svg.ErrorDesc();
  ASSERT_NE(svg.RootElement(), nullptr);
  EXPECT_STREQ(svg.RootElement()->Value(), "svg");
  EXPECT_NE(svg_text.find("<svg"), std::string::npos);
  EXPECT_NE(svg_text.find("time [s]"), std::string::npos);

  // The script runs standalone, as a researcher would rerun it, and names its data file.
  const std::string gp = Read(dir / files.gp);
  EXPECT_NE(gp.find("datafile = 'lines.dat'"), std::string::npos);
  EXPECT_NE(gp.find("pdfcairo"), std::string::npos);
  idm::viz::RunGnuplot(dir.path(), {"-e", "term='svg'; out='again.svg'", "lines.gp"}, "lines.gp");
  EXPECT_GT(fs::file_size(dir / "again.svg"), 100u);
  idm::viz::RunGnuplot(dir.path(), {"lines.gp"}, "lines.gp");  // default: PNG beside it
  EXPECT_FALSE(cv::imread(dir / "lines.png").empty());

  // No temporary files left.
  for (const auto& entry : fs::directory_iterator(dir.path())) {
    EXPECT_EQ(entry.path().filename().string().find(".tmp"), std::string::npos) << entry.path();
  }
}

TEST(Plots, HostileTitlesAreLiteral) {
  idm::testing::TempDir dir("plots_hostile");
  const std::string title = "a\"b`c$d 'q' `touch PWNED` @x \\n";
  const idm::viz::FigureFiles files =
      idm::viz::WriteFigure(LineFigure("hostile", title), dir.path());
  EXPECT_FALSE(fs::exists(dir / "PWNED"));
  const std::string svg = Read(dir / files.svg);
  TiXmlDocument doc;
  doc.Parse(svg.c_str());
  ASSERT_FALSE(doc.Error()) << doc.ErrorDesc();
  // The title's text reaches the SVG unchanged (XML escapes the double quote).
  EXPECT_TRUE(svg.find("a&quot;b`c$d 'q' `touch PWNED` @x \\n") != std::string::npos ||
              svg.find("a\"b`c$d 'q' `touch PWNED` @x \\n") != std::string::npos)
      << svg.substr(0, 2000);
  EXPECT_FALSE(cv::imread(dir / files.png).empty());
  // The data file's comment keeps the title on one line.
  EXPECT_EQ(Read(dir / files.dat).substr(0, title.size() + 3), "# " + title + "\n");
}

TEST(Plots, Errors) {
  idm::testing::TempDir dir("plots_err");
  // Missing gnuplot: names the package.
  idm::viz::PlotOptions missing;
  missing.gnuplot = (fs::path(dir.path()) / "no-such-gnuplot").string();
  try {
    idm::viz::WriteFigure(LineFigure("m", "t"), dir.path(), missing);
    FAIL() << "no error for a missing gnuplot";
  } catch (const idm::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("gnuplot-nox"), std::string::npos) << e.what();
  }
  // A failing script: gnuplot's own message, no image and no temporary file left.
  FigureSpec bad = LineFigure("bad", "t");
  bad.body = "plot no_such_function(x)\n";
  try {
    idm::viz::WriteFigure(bad, dir.path());
    FAIL() << "no error for a failing script";
  } catch (const idm::InputError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("bad.gp"), std::string::npos) << msg;
    EXPECT_NE(msg.find("undefined function"), std::string::npos) << msg;
  }
  EXPECT_FALSE(fs::exists(dir / "bad.png"));
  for (const auto& entry : fs::directory_iterator(dir.path())) {
    EXPECT_EQ(entry.path().filename().string().find(".tmp"), std::string::npos) << entry.path();
  }
  // Names and formats.
  EXPECT_THROW(idm::viz::WriteFigure(LineFigure("../x", "t"), dir.path()), idm::InputError);
  idm::viz::PlotOptions eps;
  eps.formats = {"eps"};
  EXPECT_THROW(idm::viz::WriteFigure(LineFigure("e", "t"), dir.path(), eps), idm::InputError);
  // A row of the wrong size is a bug of the caller.
  DataBlock wrong{"w", {"a", "b"}, {{1.0}}, {}};
  EXPECT_THROW(idm::viz::FormatData("t", {wrong}), idm::InternalError);
}

}  // namespace

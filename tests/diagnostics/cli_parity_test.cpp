// `idm figures` writes what diagnostics::MakeFigures writes: the same .dat, .gp and index.json
// bytes for the same eval folders (the command is option parsing plus that one call).
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "diagnostics/figures.h"
#include "tests/apps/cli_util.h"
#include "tests/diagnostics/eval_fixture.h"
#include "tests/support/temp_dir.h"

namespace {

namespace fs = std::filesystem;

std::string Read(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

TEST(DiagnosticsCliParity, IdmFiguresWritesTheLibrarysBytes) {
  idm::testing::TempDir dir("figures_parity");
  idm::testing::WriteEvalFolder(idm::testing::MakePredictions("alpha", 0.2f, 4, true),
                                dir / "eval_a");
  idm::testing::WriteEvalFolder(idm::testing::MakePredictions("beta", 0.05f), dir / "eval_b");
  const idm::testing::CmdResult r =
      idm::testing::Idm("figures --eval " + (dir / "eval_a") + " " + (dir / "eval_b") + " --out " +
                        (dir / "cli") + " --formats png --bin-width 5");
  ASSERT_EQ(r.code, 0) << r.out;

  idm::diagnostics::FiguresOptions o;
  o.evals = {dir / "eval_a", dir / "eval_b"};
  o.out = dir / "lib";
  o.plot.formats = {"png"};
  o.bin_width = 0.05;
  idm::diagnostics::MakeFigures(o);

  int compared = 0;
  for (const auto& entry : fs::directory_iterator(dir / "cli")) {
    const std::string name = entry.path().filename().string();
    const std::string ext = entry.path().extension().string();
    if (ext != ".dat" && ext != ".gp" && ext != ".json") continue;
    ASSERT_TRUE(fs::exists(dir / ("lib/" + name))) << name;
    EXPECT_EQ(Read(entry.path().string()), Read(dir / ("lib/" + name))) << name;
    ++compared;
  }
  EXPECT_EQ(compared, 5 * 2 + 1);  // five figures' .dat and .gp, index.json
}

}  // namespace

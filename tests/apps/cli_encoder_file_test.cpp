// `idm train --encoder ENCODER.pt` with a corrupt file (issue 32): garbage or a truncated module,
// probed (no ENCODER.json) or loaded by the model (ENCODER.json beside it): exit 1, one line
// naming the file, never libtorch's C++ stack trace.
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "tests/apps/cli_util.h"
#include "tests/support/temp_dir.h"

namespace {
namespace fs = std::filesystem;
using idm::testing::CmdResult;
using idm::testing::Contains;
using idm::testing::Idm;

TEST(CliEncoderFile, CorruptEncoderIsOneLineNamingTheFile) {
  idm::testing::TempDir dir("cli_encoder_file");
  const std::string d = dir.path();
  fs::create_directories(d + "/data");
  std::ofstream(d + "/garbage.pt") << std::string(4096, 'x');
  std::ofstream(d + "/sidecar.pt") << "PK\x03\x04 truncated zip";
  std::ofstream(d + "/sidecar.pt.json") << R"({"channels": 8, "global_channels": 16})";
  for (const std::string name : {"garbage.pt", "sidecar.pt"}) {
    SCOPED_TRACE(name);
    const std::string path = d + "/" + name;
    const CmdResult r = Idm("train --model stableidm --encoder " + path + " --data " + d +
                            "/data --out " + d + "/run --device cpu --steps 1");
    EXPECT_EQ(r.code, 1) << r.out;
    EXPECT_TRUE(Contains(r.out, "error: " + path + ": ")) << r.out;
    EXPECT_FALSE(Contains(r.out, "Exception raised from")) << r.out;
    EXPECT_FALSE(Contains(r.out, "frame #")) << r.out;
    EXPECT_FALSE(fs::exists(d + "/run/train.json"));
  }
}

}  // namespace

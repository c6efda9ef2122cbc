#include "libidm/torch_runtime.h"

#include <gtest/gtest.h>

#include "common/error.h"

namespace idm {
namespace {

TEST(TorchRuntime, ReportsVersionAndThreads) {
  const TorchRuntimeInfo info = QueryTorchRuntime();
  EXPECT_FALSE(info.version.empty());
  EXPECT_GE(info.intra_op_threads, 1);
  EXPECT_EQ(info.cuda_devices > 0, info.cuda_available);
}

TEST(TorchRuntime, ResolvesDevices) {
  EXPECT_EQ(ResolveDevice("cpu"), "cpu");
  const bool cuda = QueryTorchRuntime().cuda_available;
  EXPECT_EQ(ResolveDevice("auto"), cuda ? "cuda:0" : "cpu");
  EXPECT_THROW(ResolveDevice("gpu"), InputError);
  EXPECT_THROW(ResolveDevice("cuda:x"), InputError);
  EXPECT_THROW(ResolveDevice("cuda:99"), InputError);  // no machine has 100 GPUs here
  if (!cuda) {
    try {
      ResolveDevice("cuda");
      FAIL();
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("Torch_DIR"), std::string::npos);
    }
  }
}

}  // namespace
}  // namespace idm

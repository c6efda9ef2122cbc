// Tiny configs and inputs shared by the model tests.
#pragma once

#include <torch/torch.h>

#include "libidm/models/model_config.h"

#include <gtest/gtest.h>

namespace idm {
namespace testing_util {

/// Tiny tensors: one intra-op thread is fastest and keeps CTest's parallel runs from
/// oversubscribing the machine.
class SingleThreadEnvironment : public ::testing::Environment {
 public:
  void SetUp() override { torch::set_num_threads(1); }
};

/// The tiny preset of `name` (32x32 px, K = 4, a few channels) so every test runs in ms.
inline ModelConfig TinyConfig(const std::string& name) { return MakePresetConfig(name, "tiny"); }

/// Random images [B,K,3,H,W] and block masks [B,K,1,H,W] (a random rectangle of 1s per frame).
inline void RandomClip(int64_t b, int64_t k, int64_t h, int64_t w, torch::Tensor* images,
                       torch::Tensor* masks) {
  *images = torch::randn({b, k, 3, h, w});
  *masks = torch::zeros({b, k, 1, h, w});
  auto acc = masks->accessor<float, 5>();
  for (int64_t i = 0; i < b; ++i)
    for (int64_t j = 0; j < k; ++j) {
      const int64_t y0 = torch::randint(0, h / 2, {1}).item<int64_t>();
      const int64_t x0 = torch::randint(0, w / 2, {1}).item<int64_t>();
      for (int64_t y = y0; y < y0 + h / 2; ++y)
        for (int64_t x = x0; x < x0 + w / 2; ++x) acc[i][j][0][y][x] = 1.0f;
    }
}

}  // namespace testing_util
}  // namespace idm

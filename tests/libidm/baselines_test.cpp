// Every model name: shapes, gradients, single-frame baselines; deformable conv; cpu preset report.
#include "libidm/models/baselines.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>

#include "datasets/training/window_dataset.h"
#include "libidm/models/model_factory.h"
#include "libidm/models/stableidm.h"
#include "test_models_util.h"

namespace idm {
namespace {

using testing_util::RandomClip;
using testing_util::TinyConfig;

TEST(AllModels, ShapesAndGradientsReachEveryParameter) {
  for (const std::string& name : ModelNames()) {
    SCOPED_TRACE(name);
    torch::manual_seed(11);
    const ModelConfig c = TinyConfig(name);
    ModelHandle h = MakeModel(c);
    ASSERT_TRUE(h.module);
    EXPECT_GT(h.NumParameters(), 0);
    h.module->train();
    // K = 9 > 8: every TCN tap (dilation 8 included) reaches a frame of the clip.
    torch::Tensor images, masks;
    RandomClip(2, 9, 32, 32, &images, &masks);
    const ModelOutput out = h.module->Forward(images, masks);
    EXPECT_EQ(out.actions.sizes(), (std::vector<int64_t>{2, 9, 16}));
    EXPECT_TRUE(torch::isfinite(out.actions).all().item<bool>());
    if (c.IsStableIdmFamily() && c.use_dfa) {
      ASSERT_TRUE(out.dfa_weights.defined());
      EXPECT_EQ(out.dfa_weights.sizes(), (std::vector<int64_t>{2, 9, 4}));
      EXPECT_TRUE(torch::allclose(out.dfa_weights.sum(2), torch::ones({2, 9}), 1e-5, 1e-6));
    } else {
      EXPECT_FALSE(out.dfa_weights.defined());
    }
    torch::Tensor loss = (out.actions - torch::randn({2, 9, 16})).pow(2).mean();
    for (const auto& kv : out.aux_losses) loss = loss + kv.second;
    loss.backward();
    for (const auto& p : h.module->named_parameters()) {
      SCOPED_TRACE(p.key());
      ASSERT_TRUE(p.value().grad().defined());
      EXPECT_GT(p.value().grad().abs().sum().item<double>(), 0.0);
    }
  }
}

TEST(Baselines, AreSingleFrame) {
  for (const std::string name : {"resnet", "anypos", "vidar"}) {
    SCOPED_TRACE(name);
    torch::manual_seed(12);
    auto model = MakeModel(TinyConfig(name)).module;
    model->eval();
    torch::NoGradGuard ng;
    torch::Tensor images, masks;
    RandomClip(1, 4, 32, 32, &images, &masks);
    const ModelOutput a = model->Forward(images, masks);
    torch::Tensor images2 = images.clone();
    images2.select(1, 2).normal_();
    const ModelOutput b = model->Forward(images2, masks);
    for (int k = 0; k < 4; ++k) {
      EXPECT_EQ(torch::allclose(a.actions.select(1, k), b.actions.select(1, k), 1e-5, 1e-6), k != 2)
          << k;
    }
  }
}

TEST(Vidar, ExposesTheMaskSparsityLoss) {
  torch::manual_seed(13);
  ModelConfig c = TinyConfig("vidar");
  c.vidar.sparsity_weight = 0.5;
  auto model = MakeModel(c).module;
  torch::Tensor images, masks;
  RandomClip(2, 4, 32, 32, &images, &masks);
  const ModelOutput out = model->Forward(images, masks);
  ASSERT_EQ(out.aux_losses.count("mask_sparsity"), 1u);
  const double s = out.aux_losses.at("mask_sparsity").item<double>();
  EXPECT_GT(s, 0.0);
  EXPECT_LE(s, 0.5);
  EXPECT_EQ(out.extras.at("mask_ratio").sizes(), (std::vector<int64_t>{2, 4}));
}

TEST(DeformConv, ZeroOffsetsIsAPlainConv) {
  torch::manual_seed(14);
  DeformConv2d dc(3, 5, 3);
  const torch::Tensor x = torch::randn({2, 3, 7, 6});
  const torch::Tensor y = dc->forward(x);  // offsets start at zero
  // weight_conv input channels are ordered [tap j][channel c].
  const torch::Tensor w =
      dc->weight_conv()->weight.view({5, 9, 3}).permute({0, 2, 1}).reshape({5, 3, 3, 3});
  const torch::Tensor ref = torch::conv2d(x, w, dc->weight_conv()->bias, 1, 1);
  EXPECT_TRUE(torch::allclose(y, ref, 1e-4, 1e-5));
  // An integer offset of +1 px in x on every tap is the conv of the image shifted left by one.
  torch::Tensor off = torch::zeros({2, 18, 7, 6});
  for (int j = 0; j < 9; ++j) off.select(1, 2 * j + 1).fill_(1.0);
  const torch::Tensor shifted = dc->Apply(x, off);
  const torch::Tensor xs = torch::cat({x.slice(3, 1), torch::zeros({2, 3, 7, 1})}, 3);
  const torch::Tensor shifted_ref = torch::conv2d(xs, w, dc->weight_conv()->bias, 1, 1);
  // Interior columns (at the left border the plain conv reads padding, deform conv reads x[0]).
  EXPECT_TRUE(torch::allclose(shifted.slice(3, 1), shifted_ref.slice(3, 1), 1e-4, 1e-5));
}

TEST(ClipTensors, FromWindowBatch) {
  WindowBatch b;
  b.batch = 1;
  b.window = 2;
  b.height = 2;
  b.width = 3;
  b.rgb.assign(1 * 2 * 2 * 3 * 3, 0);
  b.rgb[0] = 255;                // frame 0, pixel (0,0), red
  b.rgb[(6 + 4) * 3 + 2] = 255;  // frame 1, pixel (1,1), blue
  b.mask.assign(12, 0);
  b.mask[1] = 1;  // frame 0, pixel (0,1)
  b.actions.assign(32, 0.25f);
  b.actions[16] = 1.0f;
  b.valid = {0, 1};
  const ClipTensors t = ClipTensorsFromBatch(b);
  EXPECT_EQ(t.images.sizes(), (std::vector<int64_t>{1, 2, 3, 2, 3}));
  EXPECT_EQ(t.masks.sizes(), (std::vector<int64_t>{1, 2, 1, 2, 3}));
  EXPECT_EQ(t.actions.sizes(), (std::vector<int64_t>{1, 2, 16}));
  EXPECT_NEAR(t.images[0][0][0][0][0].item<float>(), (1 - 0.485) / 0.229, 1e-5);
  EXPECT_NEAR(t.images[0][0][1][0][0].item<float>(), (0 - 0.456) / 0.224, 1e-5);
  EXPECT_NEAR(t.images[0][1][2][1][1].item<float>(), (1 - 0.406) / 0.225, 1e-5);
  EXPECT_EQ(t.masks[0][0][0][0][1].item<float>(), 1.0f);
  EXPECT_EQ(t.masks.sum().item<float>(), 1.0f);
  EXPECT_EQ(t.actions[0][1][0].item<float>(), 1.0f);
  EXPECT_FALSE(t.valid[0][0].item<bool>());
  EXPECT_TRUE(t.valid[0][1].item<bool>());
}

// Run with --gtest_also_run_disabled_tests: parameter counts and forward time of the cpu presets.
TEST(AllModels, DISABLED_CpuPresetReport) {
  torch::manual_seed(15);
  for (const std::string& name : ModelNames()) {
    ModelConfig c = MakePresetConfig(name, "cpu");
    ModelHandle h = MakeModel(c);
    h.module->eval();
    torch::NoGradGuard ng;
    torch::Tensor images, masks;
    RandomClip(1, c.window, c.image_height, c.image_width, &images, &masks);
    h.module->Forward(images, masks);  // warm up
    const int reps = 5;
    const auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < reps; ++i) h.module->Forward(images, masks);
    const double ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() /
        reps;
    std::printf("%-26s %9.3f M params  %8.1f ms / clip (B=1, K=%d, %dx%d, %d threads)\n",
                name.c_str(), h.NumParameters() / 1e6, ms, c.window, c.image_height, c.image_width,
                torch::get_num_threads());
  }
}

}  // namespace
}  // namespace idm

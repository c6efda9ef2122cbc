#include "libidm/models/stableidm.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>

#include <torch/script.h>

#include "common/error.h"
#include "libidm/models/model_factory.h"
#include "test_models_util.h"

namespace idm {
namespace {

using testing_util::RandomClip;
using testing_util::TinyConfig;

::testing::Environment* const kSingleThread =
    ::testing::AddGlobalTestEnvironment(new testing_util::SingleThreadEnvironment);

std::shared_ptr<IdmModelImpl> Build(const ModelConfig& c) { return MakeModel(c).module; }

TEST(MaskedPool, IgnoresMaskedOutCellsAndEmptyMask) {
  torch::manual_seed(1);
  torch::Tensor x = torch::randn({2, 5, 6, 6});
  torch::Tensor m = (torch::rand({2, 1, 6, 6}) > 0.5).to(torch::kFloat32);
  const torch::Tensor p = MaskedAveragePool(x, m);
  torch::Tensor x2 = x + 100.0 * (1 - m) * torch::randn({2, 5, 6, 6});
  EXPECT_TRUE(torch::allclose(MaskedAveragePool(x2, m), p));
  // Hand computed for one channel.
  const float expect = ((x[0][0] * m[0][0]).sum() / m[0][0].sum()).item<float>();
  EXPECT_NEAR(p[0][0].item<float>(), expect, 1e-5);
  // Empty mask: zeros, no NaN, finite gradient.
  torch::Tensor xe = torch::randn({1, 5, 6, 6}, torch::requires_grad());
  const torch::Tensor pe = MaskedAveragePool(xe, torch::zeros({1, 1, 6, 6}));
  EXPECT_TRUE(torch::all(pe == 0).item<bool>());
  pe.sum().backward();
  EXPECT_TRUE(torch::isfinite(xe.grad()).all().item<bool>());
}

TEST(RegionPool, OneRegionIsTheMaskedMeanPlusCoverage) {
  torch::manual_seed(2);
  const torch::Tensor x = torch::randn({3, 4, 6, 6});
  const torch::Tensor m = (torch::rand({3, 1, 6, 6}) > 0.4).to(torch::kFloat32);
  const torch::Tensor r = RegionMaskedPool(x, m, 1);
  ASSERT_EQ(r.size(1), RegionPoolWidth(4, 1));
  EXPECT_TRUE(torch::allclose(r.slice(1, 0, 4), MaskedAveragePool(x, m), 1e-5, 1e-6));
  EXPECT_TRUE(torch::allclose(r.slice(1, 4, 5), m.mean({2, 3}), 1e-6, 1e-7));
}

TEST(RegionPool, HandComputedTwoByTwoRegionsAndEmptyRegion) {
  // 4x4 grid, 2x2 regions of 4 cells. Channel value = 10 * row + col.
  torch::Tensor x = torch::zeros({1, 1, 4, 4});
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) x[0][0][r][c] = 10.0 * r + c;
  torch::Tensor m = torch::zeros({1, 1, 4, 4});
  m[0][0][0][0] = 1;    // top-left region: one cell (0,0) fully -> mean 0
  m[0][0][0][1] = 1;    //                 and (0,1) -> mean (0 + 1) / 2
  m[0][0][3][3] = 0.5;  // bottom-right region: half a cell: below one cell of support
  const torch::Tensor r = RegionMaskedPool(x, m, 2);  // [1, 4 + 4]
  ASSERT_EQ(r.size(1), 8);
  EXPECT_NEAR(r[0][0].item<float>(), 0.5f, 1e-5);       // (0 + 1) / 2
  EXPECT_NEAR(r[0][1].item<float>(), 0.0f, 1e-6);       // top-right: no mask
  EXPECT_NEAR(r[0][2].item<float>(), 0.0f, 1e-6);       // bottom-left: no mask
  EXPECT_NEAR(r[0][3].item<float>(), 33 * 0.5f, 1e-4);  // 33 * 0.5 / max(0.5, 1 cell)
  EXPECT_NEAR(r[0][4].item<float>(), 2.0f / 4, 1e-6);   // coverages
  EXPECT_NEAR(r[0][7].item<float>(), 0.5f / 4, 1e-6);
  // Gradients stay finite on an empty mask.
  torch::Tensor xe = torch::randn({1, 3, 4, 4}, torch::requires_grad());
  RegionMaskedPool(xe, torch::zeros({1, 1, 4, 4}), 2).sum().backward();
  EXPECT_TRUE(torch::isfinite(xe.grad()).all().item<bool>());
}

TEST(RegionPool, DescriptorSeesWhereTheArmIsOnlyWithRegions) {
  // The same blob in two places of an otherwise empty grid: the global masked pool of a
  // translation-equivariant map cannot tell them apart; the region pool can.
  torch::Tensor a = torch::zeros({1, 2, 8, 8}), b = torch::zeros({1, 2, 8, 8});
  torch::Tensor ma = torch::zeros({1, 1, 8, 8}), mb = torch::zeros({1, 1, 8, 8});
  a.slice(2, 1, 3).slice(3, 1, 3).fill_(1.5);
  ma.slice(2, 1, 3).slice(3, 1, 3).fill_(1);
  b.slice(2, 5, 7).slice(3, 5, 7).fill_(1.5);
  mb.slice(2, 5, 7).slice(3, 5, 7).fill_(1);
  EXPECT_TRUE(torch::allclose(MaskedAveragePool(a, ma), MaskedAveragePool(b, mb)));
  EXPECT_GT((RegionMaskedPool(a, ma, 4) - RegionMaskedPool(b, mb, 4)).abs().max().item<float>(),
            1.0f);
}

TEST(RegionPool, ModelsWithPoolGridOneAndFourBuildAndRun) {
  for (const char* name : {"stableidm", "stableidm-no-dfa", "stableidm-no-refinement"}) {
    for (int s : {1, 2}) {
      ModelConfig c = TinyConfig(name);
      c.dfa.pool_grid = s;
      auto model = Build(c);
      torch::Tensor images, masks;
      RandomClip(2, c.window, c.image_height, c.image_width, &images, &masks);
      const ModelOutput out = model->Forward(images, masks);
      EXPECT_EQ(out.actions.size(2), c.action_dim) << name << " pool_grid " << s;
      EXPECT_TRUE(torch::isfinite(out.actions).all().item<bool>());
    }
  }
  ModelConfig bad = TinyConfig("stableidm");
  bad.dfa.pool_grid = 0;
  EXPECT_THROW(bad.Check(), InputError);
}

TEST(Dfa, WeightsSumToOneAndMaskedCellsDoNotMatter) {
  torch::manual_seed(2);
  for (const std::string ext : {"line", "rotate_pool"}) {
    SCOPED_TRACE(ext);
    Dfa dfa(16, 12, 4, 8, ext, 3, 0.7);
    torch::Tensor g = torch::randn({3, 16, 8, 8}), glob = torch::randn({3, 12});
    torch::Tensor m = torch::zeros({3, 1, 8, 8});
    m.slice(2, 2, 6).slice(3, 1, 5).fill_(1.0);
    const DfaOutput a = dfa->forward(g, glob, m);
    EXPECT_EQ(a.z.sizes(), (std::vector<int64_t>{3, 32}));
    EXPECT_EQ(a.weights.sizes(), (std::vector<int64_t>{3, 4}));
    EXPECT_TRUE(torch::allclose(a.weights.sum(1), torch::ones({3}), 1e-5, 1e-6));
    // Features under mask = 0 change nothing (the map is masked before the extractor).
    const DfaOutput b = dfa->forward(g + (1 - m) * torch::randn({3, 16, 8, 8}) * 10, glob, m);
    EXPECT_TRUE(torch::allclose(a.z, b.z, 1e-5, 1e-6));
    // An empty mask (arm out of view) stays finite.
    const DfaOutput e = dfa->forward(g, glob, torch::zeros({3, 1, 8, 8}));
    EXPECT_TRUE(torch::isfinite(e.z).all().item<bool>());
  }
}

TEST(Dfa, LineKernelLiesOnTheLine) {
  DirectionalExtractorOptions o;
  o.channels = 2;
  o.kernel_size = 5;
  o.angle_deg = 0;
  const torch::Tensor k0 =
      LineExtractorImpl(o).Kernel().abs().sum(std::vector<int64_t>{0, 1});  // [5,5]
  EXPECT_GT(k0[2].sum().item<float>(), 0);
  EXPECT_NEAR((k0.sum() - k0[2].sum()).item<float>(), 0, 1e-6);
  o.angle_deg = 90;
  const torch::Tensor k90 = LineExtractorImpl(o).Kernel().abs().sum(std::vector<int64_t>{0, 1});
  EXPECT_NEAR((k90.sum() - k90.select(1, 2).sum()).item<float>(), 0, 1e-5);
  o.angle_deg = 45;  // anti-diagonal (y down): (0,4), (1,3), ...
  const torch::Tensor k45 = LineExtractorImpl(o).Kernel().abs().sum(std::vector<int64_t>{0, 1});
  float off = 0;
  for (int y = 0; y < 5; ++y)
    for (int x = 0; x < 5; ++x)
      if (x + y != 4) off += k45[y][x].item<float>();
  EXPECT_NEAR(off, 0, 1e-5);
}

TEST(Dfa, LineConvEqualsTheDepthwiseConvolution) {
  torch::manual_seed(3);
  namespace F = torch::nn::functional;
  for (const double angle : {0.0, 45.0, 90.0, 135.0, 30.0, 112.5}) {
    for (const int64_t k : {3, 7}) {
      // The CPU kernel (LineConv) and the device-agnostic tensor ops (LineConvShifted), on a grid
      // smaller than the kernel in one side (shifts past the border), in float and double.
      for (const auto dtype : {torch::kFloat, torch::kDouble}) {
        SCOPED_TRACE(::testing::Message() << angle << " deg, k " << k << ", " << dtype);
        DirectionalExtractorOptions o;
        o.channels = 3;
        o.kernel_size = k;
        o.angle_deg = angle;
        LineExtractorImpl line(o);
        line.to(dtype);
        const torch::Tensor x =
            torch::randn({2, 3, 9, 5}, torch::TensorOptions(dtype).requires_grad(true));
        const torch::Tensor ref =
            F::conv2d(x, line.Kernel(), F::Conv2dFuncOptions().padding(k / 2).groups(3));
        const torch::Tensor g = torch::randn_like(ref);
        const auto ref_grads = torch::autograd::grad({ref}, {x, line.parameters()[0]}, {g});
        ASSERT_EQ(line.parameters()[0].sizes(), (std::vector<int64_t>{3, k}));  // taps
        for (const bool cpu_kernel : {true, false}) {
          SCOPED_TRACE(cpu_kernel ? "LineConv" : "LineConvShifted");
          const torch::Tensor fast = cpu_kernel ? line.LineConv(x) : line.LineConvShifted(x);
          EXPECT_LT((fast - ref).abs().max().item<double>(), 1e-5);
          // Same gradients w.r.t. the input and the taps.
          const auto grads = torch::autograd::grad({fast}, {x, line.parameters()[0]}, {g});
          EXPECT_LT((grads[0] - ref_grads[0]).abs().max().item<double>(), 1e-5);
          EXPECT_LT((grads[1] - ref_grads[1]).abs().max().item<double>(), 1e-4);
        }
      }
    }
  }
  // No input gradient requested (a frozen grid): only the taps get one.
  DirectionalExtractorOptions o;
  o.channels = 4;
  o.angle_deg = 60;
  LineExtractorImpl line(o);
  const torch::Tensor y = line.LineConv(torch::randn({1, 4, 6, 6}));
  y.sum().backward();
  EXPECT_TRUE(line.parameters()[0].grad().defined());
  EXPECT_GT(line.parameters()[0].grad().abs().sum().item<float>(), 0);
}

TEST(Dfa, RotateGridRoundTrips) {
  torch::Tensor x = torch::zeros({1, 1, 9, 9});
  x[0][0][4].fill_(1.0);  // horizontal line through the centre
  const torch::Tensor r = RotateGrid(x, 3.14159265358979 / 2);
  // A quarter turn makes it vertical.
  EXPECT_NEAR(r[0][0].select(1, 4).sum().item<float>(), 9, 1e-3);
  EXPECT_NEAR(r.sum().item<float>(), 9, 1e-3);
}

TEST(Fusion, BetaZeroIsIdentity) {
  torch::manual_seed(3);
  FusionConfig fc;
  fc.hidden = 4;
  fc.beta_init = 0;
  fc.beta_learnable = false;
  TemporalFusion f(6, fc);
  const torch::Tensor g = torch::randn({2, 3, 6, 5, 5}), m = torch::rand({2, 3, 1, 5, 5});
  const FusionOutput o = f->forward(g, m);
  EXPECT_TRUE(torch::equal(o.grid, g));
  EXPECT_TRUE(torch::equal(o.mask, m));
  // With beta > 0 the first position (no predecessor) is unchanged, later ones are not.
  fc.beta_init = 1.0;
  fc.beta_learnable = true;
  TemporalFusion f1(6, fc);
  const FusionOutput o1 = f1->forward(g, m);
  EXPECT_TRUE(torch::equal(o1.grid.select(1, 0), g.select(1, 0)));
  EXPECT_FALSE(torch::allclose(o1.grid.select(1, 1), g.select(1, 1)));
  EXPECT_NEAR(f1->beta()->forward().item<float>(), 1.0, 1e-5);
  EXPECT_TRUE((o1.gate >= 0).all().item<bool>() && (o1.gate <= 1).all().item<bool>());
}

TEST(Tcn, IsCausal) {
  torch::manual_seed(4);
  TcnConfig tc;
  tc.hidden = 8;
  CausalTcn tcn(5, 3, tc);
  EXPECT_EQ(tcn->receptive_field(), 16);
  torch::Tensor z = torch::randn({2, 10, 5});
  const torch::Tensor a = tcn->forward(z);
  EXPECT_EQ(a.sizes(), (std::vector<int64_t>{2, 10, 3}));
  torch::Tensor z2 = z.clone();
  z2.slice(1, 6).normal_();
  const torch::Tensor b = tcn->forward(z2);
  EXPECT_TRUE(torch::allclose(a.slice(1, 0, 6), b.slice(1, 0, 6)));
  EXPECT_FALSE(torch::allclose(a.slice(1, 6), b.slice(1, 6)));
}

TEST(StableIdm, ForwardIsCausalAndEqualsEncodeFramePlusHead) {
  for (const std::string name : {"stableidm", "stableidm-no-dfa"}) {
    SCOPED_TRACE(name);
    torch::manual_seed(5);
    ModelConfig c = TinyConfig(name);
    c.window = 5;
    auto model = Build(c);
    model->eval();
    torch::NoGradGuard ng;
    torch::Tensor images, masks;
    RandomClip(2, 5, 32, 32, &images, &masks);
    const ModelOutput out = model->Forward(images, masks);
    // Streaming: one frame at a time, then Head on the stacked window.
    std::vector<FrameFeatures> frames;
    for (int k = 0; k < 5; ++k)
      frames.push_back(model->EncodeFrame(images.select(1, k), masks.select(1, k)));
    const ModelOutput streamed = model->Head(StackWindow(frames));
    EXPECT_TRUE(torch::allclose(out.actions, streamed.actions, 1e-4, 1e-5));
    // Causal: changing frames after t = 2 leaves positions 0..2 unchanged.
    torch::Tensor images2 = images.clone(), masks2 = masks.clone();
    images2.slice(1, 3).normal_();
    masks2.slice(1, 3).fill_(1.0);
    const ModelOutput out2 = model->Forward(images2, masks2);
    EXPECT_TRUE(
        torch::allclose(out.actions.slice(1, 0, 3), out2.actions.slice(1, 0, 3), 1e-5, 1e-6));
    EXPECT_FALSE(torch::allclose(out.actions.slice(1, 3), out2.actions.slice(1, 3)));
  }
}

TEST(StableIdm, HeadEqualsRegressOfPerFrameStepDescriptors) {
  // What StreamingIdm caches: one DescribeStep per frame (fused with its predecessor), then
  // Regress over the window, must equal Head on the window, for every switch combination.
  for (const std::string name :
       {"stableidm", "stableidm-no-dfa", "stableidm-no-tdr", "stableidm-no-refinement"}) {
    for (const int k : {1, 2, 5}) {
      SCOPED_TRACE(::testing::Message() << name << ", K " << k);
      torch::manual_seed(11);
      ModelConfig c = TinyConfig(name);
      c.window = k;
      auto model = std::dynamic_pointer_cast<StableIdmImpl>(Build(c));
      ASSERT_TRUE(model);
      model->eval();
      torch::NoGradGuard ng;
      torch::Tensor images, masks;
      RandomClip(2, k, 32, 32, &images, &masks);
      const ModelOutput head = model->Forward(images, masks);
      std::vector<FrameFeatures> frames;
      for (int t = 0; t < k; ++t)
        frames.push_back(model->EncodeFrame(images.select(1, t), masks.select(1, t)));
      std::vector<torch::Tensor> z, w;
      for (int t = 0; t < k; ++t) {
        // Position 0 has no predecessor in the window: any prev gives the same z_first.
        const auto s = model->DescribeStep(frames[t > 0 ? t - 1 : 1 % k], frames[t]);
        z.push_back(t == 0 ? s.z_first : s.z);
        if (s.weights.defined()) w.push_back(s.weights);
      }
      const ModelOutput step =
          model->Regress(torch::stack(z, 1), w.empty() ? torch::Tensor() : torch::stack(w, 1));
      EXPECT_LT((step.actions - head.actions).abs().max().item<float>(), 1e-5);
      ASSERT_EQ(step.dfa_weights.defined(), head.dfa_weights.defined());
      if (head.dfa_weights.defined()) {
        EXPECT_LT((step.dfa_weights - head.dfa_weights).abs().max().item<float>(), 1e-6);
      }
      if (c.use_fusion && k > 1) {  // fusion changes the descriptor after position 0
        const auto s = model->DescribeStep(frames[0], frames[1]);
        EXPECT_FALSE(torch::allclose(s.z, s.z_first));
      }
    }
  }
}

TEST(StableIdm, ParameterNamesAndOrderAreStable) {
  // Checkpoints and the Python peer load weights by name: the DFA speed-ups must not move them.
  auto model = Build(TinyConfig("stableidm"));
  std::vector<std::string> names;
  for (const auto& p : model->named_parameters(true)) {
    if (p.key().rfind("dfa.", 0) == 0) names.push_back(p.key());
  }
  const std::vector<std::string> expect = {"dfa.extractor0.taps",
                                           "dfa.extractor0.pointwise.weight",
                                           "dfa.extractor0.pointwise.bias",
                                           "dfa.projection0.weight",
                                           "dfa.projection0.bias",
                                           "dfa.extractor1.taps",
                                           "dfa.extractor1.pointwise.weight",
                                           "dfa.extractor1.pointwise.bias",
                                           "dfa.projection1.weight",
                                           "dfa.projection1.bias",
                                           "dfa.extractor2.taps",
                                           "dfa.extractor2.pointwise.weight",
                                           "dfa.extractor2.pointwise.bias",
                                           "dfa.projection2.weight",
                                           "dfa.projection2.bias",
                                           "dfa.extractor3.taps",
                                           "dfa.extractor3.pointwise.weight",
                                           "dfa.extractor3.pointwise.bias",
                                           "dfa.projection3.weight",
                                           "dfa.projection3.bias",
                                           "dfa.context.weight",
                                           "dfa.context.bias"};
  EXPECT_EQ(names, expect);
}

TEST(StableIdm, MaskGatesTheInputAndEmptyMaskIsFinite) {
  torch::manual_seed(6);
  auto model = Build(TinyConfig("stableidm"));
  model->eval();
  torch::Tensor images, masks;
  RandomClip(1, 4, 32, 32, &images, &masks);
  const ModelOutput a = model->Forward(images, masks);
  // Pixels outside the mask do not matter.
  const ModelOutput b = model->Forward(images + (1 - masks) * torch::randn_like(images), masks);
  EXPECT_TRUE(torch::allclose(a.actions, b.actions, 1e-5, 1e-6));
  // Arm fully out of view.
  model->train();
  const ModelOutput e = model->Forward(images, torch::zeros_like(masks));
  EXPECT_TRUE(torch::isfinite(e.actions).all().item<bool>());
  e.actions.sum().backward();
  for (const auto& p : model->parameters()) {
    if (p.grad().defined()) {
      EXPECT_TRUE(torch::isfinite(p.grad()).all().item<bool>());
    }
  }
  // Without the mask switch the background matters.
  auto nomask = Build(TinyConfig("stableidm-no-mask"));
  nomask->eval();
  EXPECT_FALSE(torch::allclose(
      nomask->Forward(images, masks).actions,
      nomask->Forward(images + (1 - masks) * torch::randn_like(images), masks).actions));
}

// A bar through the image centre; its orientation theta is the regressed value.
void BarClips(int64_t n, int64_t k, int64_t size, torch::Tensor* images, torch::Tensor* targets) {
  *images = torch::full({n, k, 3, size, size}, -1.0);
  *targets = torch::zeros({n, k, 16});
  auto img = images->accessor<float, 5>();
  auto tgt = targets->accessor<float, 3>();
  for (int64_t i = 0; i < n; ++i)
    for (int64_t j = 0; j < k; ++j) {
      const double th = torch::rand({1}).item<double>() * 3.14159265358979;
      const double cx = size / 2.0 + (torch::rand({1}).item<double>() - 0.5) * 6;
      const double cy = size / 2.0 + (torch::rand({1}).item<double>() - 0.5) * 6;
      for (int64_t y = 0; y < size; ++y)
        for (int64_t x = 0; x < size; ++x) {
          const double dx = x - cx, dy = y - cy;
          const double dist = std::abs(-dx * std::sin(th) - dy * std::cos(th));
          if (dist < 1.5 && dx * dx + dy * dy < 0.16 * size * size)
            for (int ch = 0; ch < 3; ++ch) img[i][j][ch][y][x] = 1.0f;
        }
      for (int d = 0; d < 16; ++d)
        tgt[i][j][d] = static_cast<float>(std::cos(2 * th + d * 3.14159265358979 / 8));
    }
}

TEST(StableIdm, OverfitsATinyBarProblem) {
  torch::manual_seed(7);
  ModelConfig c = TinyConfig("stableidm");
  c.window = 2;
  auto model = Build(c);
  torch::Tensor images, targets;
  BarClips(16, 2, 32, &images, &targets);
  const torch::Tensor masks = torch::ones({16, 2, 1, 32, 32});
  torch::optim::AdamW opt(model->parameters(), torch::optim::AdamWOptions(3e-3).weight_decay(1e-4));
  double first = 0, last = 0;
  for (int step = 0; step < 300; ++step) {
    opt.zero_grad();
    const torch::Tensor loss = torch::mse_loss(model->Forward(images, masks).actions, targets);
    loss.backward();
    opt.step();
    if (step == 0) first = loss.item<double>();
    last = loss.item<double>();
  }
  std::printf("overfit: loss %.4f -> %.4f\n", first, last);
  EXPECT_LT(last, first / 10);
}

TEST(TorchScriptEncoder, LoadsATinyModuleSavedHere) {
  torch::manual_seed(8);
  const std::string dir = (std::filesystem::temp_directory_path() / "idm_ts_encoder_test").string();
  std::filesystem::create_directories(dir);
  // A stand-in for an exported DINOv2: 4x4 patches -> 12 channels, tuple output.
  const std::string tuple_path = dir + "/tuple.pt", dict_path = dir + "/dict.pt";
  {
    torch::jit::Module m("TinyVit");
    m.register_parameter("proj", torch::randn({3, 12}), false);
    m.define(R"(
def forward(self, x):
    p = x[:, :, ::4, ::4]
    tokens = p.flatten(2).transpose(1, 2).matmul(self.proj)
    return (tokens, tokens.mean(1))
)");
    m.save(tuple_path);
    torch::jit::Module d("TinyVitDict");
    d.register_parameter("proj", torch::randn({3, 12}), false);
    d.define(R"(
def forward(self, x):
    p = x[:, :, ::4, ::4]
    tokens = p.flatten(2).transpose(1, 2).matmul(self.proj)
    cls = tokens.mean(1)
    out = {"x_norm_patchtokens": tokens, "x_norm_clstoken": cls, "x_norm_regtokens": tokens[:, 0:4, :]}
    return out
)");
    d.save(dict_path);
  }
  ModelConfig c = TinyConfig("stableidm");
  c.encoder.type = "torchscript";
  c.encoder.path = tuple_path;
  c.encoder.channels = 12;
  c.encoder.global_channels = 12;
  c.encoder.grid = 0;  // 64 tokens -> 8x8
  ModelHandle h = MakeModel(c);
  torch::Tensor images, masks;
  RandomClip(2, 4, 32, 32, &images, &masks);
  ModelOutput out = h.module->Forward(images, masks);
  EXPECT_EQ(out.actions.sizes(), (std::vector<int64_t>{2, 4, 16}));
  const FrameFeatures f = h.module->EncodeFrame(images.select(1, 0), masks.select(1, 0));
  EXPECT_EQ(f.grid.sizes(), (std::vector<int64_t>{2, 12, 8, 8}));
  // Frozen: the encoder adds no parameters, and the rest trains.
  ModelHandle trainable = [&] {
    ModelConfig t = c;
    t.encoder.trainable = true;
    return MakeModel(t);
  }();
  EXPECT_EQ(trainable.NumParameters() - h.NumParameters(), 36);
  // Dict output (DINOv2 forward_features): g = [CLS, mean(registers)].
  c.encoder.path = dict_path;
  c.encoder.global_channels = 24;
  out = MakeModel(c).module->Forward(images, masks);
  EXPECT_EQ(out.actions.sizes(), (std::vector<int64_t>{2, 4, 16}));
  // Wrong declared channels and a missing file are input errors naming the field.
  c.encoder.global_channels = 12;
  try {
    MakeModel(c).module->Forward(images, masks);
    ADD_FAILURE();
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "encoder.global_channels");
  }
  c.encoder.path = dir + "/missing.pt";
  try {
    MakeModel(c);
    ADD_FAILURE();
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "encoder.path");
  }
  std::filesystem::remove_all(dir);
}

// A researcher's extractor: a k x 1 vertical average at every angle (just to prove the API).
class MyExtractorImpl : public DirectionalExtractorImpl {
 public:
  explicit MyExtractorImpl(const DirectionalExtractorOptions& o) {
    conv_ = register_module("conv",
                            torch::nn::Conv2d(torch::nn::Conv2dOptions(o.channels, o.channels, 1)));
    angle_ = o.angle_deg;
  }
  torch::Tensor forward(const torch::Tensor& grid, const torch::Tensor& mask) override {
    return torch::relu(conv_->forward(grid));
  }
  double angle_ = 0;

 private:
  torch::nn::Conv2d conv_{nullptr};
};

TEST(Dfa, CustomRegisteredExtractorBuildsAModel) {
  torch::manual_seed(9);
  ModelConfig c = TinyConfig("stableidm");
  c.dfa.extractor = "my_extractor_test";
  EXPECT_FALSE(IsDirectionalExtractorRegistered(c.dfa.extractor));
  try {
    MakeModel(c);
    ADD_FAILURE();
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "dfa.extractor");
  }
  auto angles = std::make_shared<std::vector<double>>();
  RegisterDirectionalExtractor("my_extractor_test", [angles](const DirectionalExtractorOptions& o) {
    angles->push_back(o.angle_deg);
    return std::make_shared<MyExtractorImpl>(o);
  });
  ModelHandle h = MakeModel(c);
  EXPECT_EQ(*angles, (std::vector<double>{0, 45, 90, 135}));
  torch::Tensor images, masks;
  RandomClip(1, 4, 32, 32, &images, &masks);
  const ModelOutput out = h.module->Forward(images, masks);
  EXPECT_EQ(out.actions.sizes(), (std::vector<int64_t>{1, 4, 16}));
  EXPECT_EQ(out.dfa_weights.sizes(), (std::vector<int64_t>{1, 4, 4}));
  const auto names = DirectionalExtractorNames();
  EXPECT_NE(std::find(names.begin(), names.end(), "line"), names.end());
  EXPECT_NE(std::find(names.begin(), names.end(), "rotate_pool"), names.end());
}

}  // namespace
}  // namespace idm

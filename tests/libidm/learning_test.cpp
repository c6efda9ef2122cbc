// The learning test: does the toolkit's default path (synth -> idm pretrain -> head trained from
// the cached features of the frozen encoder -> eval) still produce models that learn? On a small
// generated benchmark and a fixed step budget and seed (never a wall-clock bound), StableIDM and
// the ResNet baseline must beat the constant reference predictor (the mean training pose) by a set
// margin in distance on the eval split. It fails when a change breaks learning anywhere on that
// path (labels, pretraining, cache, heads, optimiser, metrics). About a minute of CPU.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include <torch/torch.h>

#include "datasets/synth/synth.h"
#include "diagnostics/metrics.h"
#include "libidm/eval/evaluate.h"
#include "libidm/eval/reference.h"
#include "libidm/models/model_config.h"
#include "libidm/pretrain/pretrain.h"
#include "libidm/train/feature_cache.h"
#include "libidm/train/trainer.h"
#include "tests/support/temp_dir.h"

namespace idm {
namespace {

namespace fs = std::filesystem;

// Bounds on a model's distance over the constant predictor's (all eval frames and light). Measured
// when this was written (2 threads, x86-64): see docs/MODELS.md "The learning test". They leave
// room for BLAS and platform differences but fail when a model falls back towards the constant.
constexpr double kStableIdmMaxRatio = 0.8;
constexpr double kResNetMaxRatio = 0.92;

struct Learned {
  double all = 0, light = 0;
};

Learned TrainAndEval(const std::string& name, const std::string& data, const std::string& encoder,
                     const std::string& root) {
  ModelConfig c = MakePresetConfig(name, "cpu");
  UseFrozenEncoder(&c, encoder);
  // The input size comes from ENCODER.json beside the file (idm pretrain's layout).
  EXPECT_EQ(c.image_width, 48);
  EXPECT_EQ(c.image_height, 48);
  TrainOptions o;
  o.data = data;
  o.steps = 300;
  o.batch_size = 16;
  o.window_stride = 4;
  o.warmup_steps = 25;
  o.checkpoint_every = 500;
  o.log_every = 50;
  o.threads = 2;
  o.workers = 2;
  o.seed = 0;
  o.feature_cache = root + "/cache";
  const std::string run = root + "/" + name;
  Train(c, o, run, /*resume=*/false);
  EvalOptions e;
  e.run = run;
  e.data = data;
  e.out = root + "/eval_" + name;
  e.threads = 2;
  const EvalResult r = Evaluate(e);
  return {r.metrics.all.l1, r.metrics.light.l1};
}

TEST(Learning, StableIdmAndResNetBeatTheConstantPredictor) {
  testing::TempDir dir("learning");
  torch::set_num_threads(2);
  SynthOptions so;
  so.out = dir.path() + "/data";
  so.episodes = 30;
  so.tasks = 10;
  so.width = so.height = 48;
  so.seed = 3;
  RunSynth(so);

  PretrainOptions po;
  po.data = so.out;
  po.out = dir.path() + "/enc.pt";
  po.width = po.height = 48;
  po.epochs = 3;
  po.threads = 2;
  po.checkpoint_every = 1000;
  const PretrainResult pr = Pretrain(po);
  // Background alone scores about 1 / (classes present) ~ 0.06.
  EXPECT_GT(pr.mean_iou, 0.15) << "the pretext task did not learn";

  ReferenceOptions ro;
  ro.data = so.out;
  ro.out = dir.path() + "/constant";
  const EvalResult constant = EvaluateConstantReference(ro);
  ASSERT_GT(constant.metrics.all.frames, 100);

  for (const char* name : {"stableidm", "resnet"}) {
    const Learned m = TrainAndEval(name, so.out, po.out, dir.path());
    std::printf("%s: distance all %.3f light %.3f; constant %.3f / %.3f\n", name, m.all, m.light,
                constant.metrics.all.l1, constant.metrics.light.l1);
    const double bound = std::string(name) == "stableidm" ? kStableIdmMaxRatio : kResNetMaxRatio;
    EXPECT_LT(m.all, bound * constant.metrics.all.l1) << name;
    EXPECT_LT(m.light, bound * constant.metrics.light.l1) << name;
  }
}

}  // namespace
}  // namespace idm

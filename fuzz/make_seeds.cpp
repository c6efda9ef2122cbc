// Writes seed inputs for the fuzz targets with the toolkit's own writers: fuzz_make_seeds OUT
// creates OUT/<target>/ (proprio, masks, predictions, npy, config). scripts/fuzz.sh adds URDFs
// and `idm synth` output.
#include <cmath>
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "common/io.h"
#include "datasets/formats/episode.h"
#include "datasets/formats/npy.h"
#include "datasets/formats/predictions.h"
#include "datasets/parquet/parquet.h"
#include "libidm/models/model_config.h"
#include "libidm/train/train_options.h"

namespace fs = std::filesystem;
using namespace idm;

namespace {

Episode MakeEpisode(int T, bool with_action, bool with_extras) {
  Episode ep;
  ep.fps = 30.0;
  ep.state_joint.resize(T, 14);
  ep.state_effector.resize(T, 2);
  if (with_action) {
    ep.action_joint.resize(T, 14);
    ep.action_effector.resize(T, 2);
  }
  for (int t = 0; t < T; ++t) {
    ep.timestamp_ns.push_back(1748237033333286632LL + static_cast<int64_t>(t) * 33333333LL);
    for (int j = 0; j < 14; ++j) {
      ep.state_joint(t, j) = 0.5 * std::sin(0.2 * t + j);
      if (with_action) ep.action_joint(t, j) = ep.state_joint(t, j) + 0.003;
    }
    ep.state_effector(t, 0) = 60.0 + 50.0 * std::sin(0.3 * t);
    ep.state_effector(t, 1) = (t % 2) * 120.0;
    if (with_action) {
      ep.action_effector(t, 0) = t < T / 2 ? 0.0 : 1.0;
      ep.action_effector(t, 1) = 0.5;
    }
    if (with_extras) {
      ep.occupancy.push_back(0.1f * static_cast<float>(t % 10));
      ep.mask_corrupted.push_back(t % 3 == 0);
    }
  }
  return ep;
}

Predictions MakePredictions(int episodes, int frames, int angles) {
  Predictions p;
  p.model = "stableidm";
  p.run = "runs/x";
  p.dataset = "data";
  p.split = "eval";
  for (int k = 0; k < angles; ++k)
    p.dfa_angles_deg.push_back(-30.0 + 60.0 * k / std::max(1, angles - 1));
  std::vector<float> gt(16, 0.1f), pred(16, 0.2f),
      w(static_cast<size_t>(angles), 1.0f / std::max(1, angles));
  for (int e = 0; e < episodes; ++e) {
    p.episode_task.push_back(std::to_string(327 + e));
    p.episode_id.push_back(std::to_string(648642 + e));
    for (int f = 0; f < frames; ++f) {
      p.AddRow(e, f, 0.05f * f, f == 1, f == frames - 1 ? nullptr : gt.data(), pred.data(),
               angles ? w.data() : nullptr);
    }
  }
  return p;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: fuzz_make_seeds OUT\n";
    return 2;
  }
  const fs::path out = argv[1];
  for (const char* d : {"fuzz_proprio_h5", "fuzz_masks", "fuzz_predictions", "fuzz_npy",
                        "fuzz_config", "fuzz_parquet"})
    fs::create_directories(out / d);
  WriteProprio(MakeEpisode(20, true, true), (out / "fuzz_proprio_h5/full.h5").string());
  WriteProprio(MakeEpisode(5, false, false), (out / "fuzz_proprio_h5/state_only.h5").string());
  WriteProprio(MakeEpisode(1, true, false), (out / "fuzz_proprio_h5/one_frame.h5").string());

  for (int t : {1, 3}) {
    std::vector<cv::Mat> masks;
    for (int i = 0; i < t; ++i) {
      cv::Mat m(6, 8, CV_8UC1, cv::Scalar(0));
      m(cv::Rect(i, 1, 3, 3)) = cv::Scalar(i % 2 ? 255 : 7);
      masks.push_back(m);
    }
    WriteMasksH5(masks, (out / ("fuzz_masks/masks_" + std::to_string(t) + ".h5")).string());
  }

  WritePredictions((out / "fuzz_predictions/dfa.h5").string(), MakePredictions(2, 3, 3));
  WritePredictions((out / "fuzz_predictions/no_dfa.h5").string(), MakePredictions(1, 2, 0));

  WriteNpy((out / "fuzz_npy/intrinsic.npy").string(), {3, 3}, {500, 0, 320, 0, 500, 240, 0, 0, 1});
  std::vector<double> ext(2 * 16, 0.0);
  for (int t = 0; t < 2; ++t)
    for (int i = 0; i < 4; ++i) ext[t * 16 + i * 5] = 1.0;
  WriteNpy((out / "fuzz_npy/extrinsic.npy").string(), {2, 4, 4}, ext);
  WriteNpy((out / "fuzz_npy/scalar.npy").string(), {}, {1.5});

  for (const std::string& model : ModelNames()) {
    for (const std::string& preset : PresetNames()) {
      WriteJsonFile((out / ("fuzz_config/" + model + "_" + preset + ".json")).string(),
                    ModelConfigToJson(MakePresetConfig(model, preset)));
    }
    WriteJsonFile((out / ("fuzz_config/" + model + "_short.json")).string(),
                  nlohmann::json{{"model", model}, {"preset", "tiny"}});
  }
  // Training options (idm train --options): the defaults, a short run, and one with every field.
  TrainOptions train;
  train.data = "data";
  WriteJsonFile((out / "fuzz_config/train_defaults.json").string(), TrainOptionsToJson(train));
  WriteJsonFile((out / "fuzz_config/train_short.json").string(),
                nlohmann::json{{"steps", 100}, {"batch_size", 4}, {"lr", 3e-4}});
  train.steps = 400, train.warmup_steps = 0, train.augment = false, train.seed = 7;
  train.device = "cpu", train.split = "", train.threads = 1;
  WriteJsonFile((out / "fuzz_config/train_full.json").string(), TrainOptionsToJson(train));
  // Parquet: a small LeRobot-like table (list<float> state, int64 and float columns, nulls) per
  // codec x encoding x page version, two row groups of several pages each.
  for (const auto codec : {parquet::Codec::kUncompressed, parquet::Codec::kSnappy,
                           parquet::Codec::kGzip, parquet::Codec::kZstd}) {
    for (const bool dictionary : {false, true}) {
      for (const int version : {1, 2}) {
        parquet::WriterOptions o;
        o.codec = codec;
        o.dictionary = dictionary;
        o.data_page_version = version;
        o.row_group_rows = 6;
        o.page_rows = 4;
        parquet::Writer w(o);
        std::vector<float> state;
        std::vector<int64_t> offsets{0}, frame;
        std::vector<float> t;
        std::vector<std::string> task;
        std::vector<uint8_t> valid;
        for (int i = 0; i < 10; ++i) {
          for (int j = 0; j < 3; ++j) state.push_back(0.5f * i - j);
          offsets.push_back(static_cast<int64_t>(state.size()));
          frame.push_back(i);
          t.push_back(static_cast<float>(i) / 30.0f);
          task.push_back(i % 2 ? "pick" : "place");
          valid.push_back(i % 4 != 3);
        }
        w.AddListColumn<float>("observation.state", state, offsets);
        w.AddColumn<int64_t>("frame_index", frame, {}, false);
        w.AddColumn<float>("timestamp", t, valid);
        w.AddColumn<std::string>("task", task);
        w.AddColumn<bool>("done", std::vector<bool>(10, false), valid);
        w.AddKeyValue("huggingface", "{}");
        w.Write((out /
                 ("fuzz_parquet/table_" + std::to_string(static_cast<int>(codec)) +
                  (dictionary ? "_dict" : "_plain") + "_v" + std::to_string(version) + ".parquet"))
                    .string());
      }
    }
  }
  std::cout << "seeds in " << out.string() << "\n";
  return 0;
}

// idm annotate --format lerobot (libidm/annotate/annotate.h, datasets/formats/lerobot_writer.h):
// a tiny dataset labelled by a tiny run and written as LeRobot v3.0, then (a) read back by our
// LeRobot reader (actions = the predictions file's rows, frames, masks, timestamps), (b) its
// data and episode parquet files read by hyparquet (an independent reader; skipped without node),
// (c) sharded 0/2 + 1/2 + finalize equal to unsharded byte for byte, with resume, (d) bad input,
// and a run trained on the written dataset (--format lerobot recorded in train.json) evaluated
// through what train.json records.
#include <cmath>
#include <cstdlib>
#include <filesystem>

#include <gtest/gtest.h>
#include <torch/torch.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "common/error.h"
#include "common/io.h"
#include "datasets/formats/agibot_layout.h"
#include "datasets/formats/episode.h"
#include "datasets/formats/episode_source.h"
#include "datasets/formats/lerobot.h"
#include "datasets/formats/lerobot_writer.h"
#include "datasets/formats/predictions.h"
#include "datasets/parquet/parquet.h"
#include "libidm/annotate/annotate.h"
#include "libidm/eval/evaluate.h"
#include "libidm/train/trainer.h"
#include "tests/libidm/test_models_util.h"
#include "tests/libidm/tiny_dataset.h"
#include "tests/support/temp_dir.h"

namespace idm {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

::testing::Environment* const kSingleThread =
    ::testing::AddGlobalTestEnvironment(new testing_util::SingleThreadEnvironment);

const char kKey[] = "observation.images.top_head";

// One tiny dataset (3 episodes, the last in split "eval") and one tiny run for every test.
class AnnotateLeRobot : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir("annotate_lerobot");
    const std::string data = Data();
    testing_util::WriteTinyDataset(data, 3);
    // Episode 101 goes to the eval split: the output groups by split (train 100, 102; eval 101).
    std::string csv = ReadTextFile(data + "/episodes.csv");
    const size_t at = csv.find("101,7,train");
    ASSERT_NE(at, std::string::npos) << csv;
    csv.replace(at, 11, "101,7,eval");
    WriteFileAtomic(data + "/episodes.csv", csv);
    TrainOptions o;
    o.data = data;
    o.steps = 2;
    o.batch_size = 4;
    o.workers = 1;
    o.device = "cpu";
    Train(testing_util::TinyConfig("stableidm"), o, Run(), false);
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static std::string Data() { return dir_->path() + "/data"; }
  static std::string Run() { return dir_->path() + "/run"; }
  static AnnotateOptions Options(const std::string& out) {
    AnnotateOptions a;
    a.run = Run();
    a.input = Data();
    a.out = dir_->path() + "/" + out;
    a.out_format = "lerobot";
    a.device = "cpu";
    return a;
  }
  static testing::TempDir* dir_;
};
testing::TempDir* AnnotateLeRobot::dir_ = nullptr;

// Every file of a folder (relative path -> bytes), the staging and lock files left out.
std::map<std::string, std::string> DatasetFiles(const std::string& root) {
  std::map<std::string, std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(root)) {
    if (!e.is_regular_file()) continue;
    const std::string rel = fs::relative(e.path(), root).string();
    if (rel.rfind("annotate/", 0) == 0 || rel.find(".idm.lock") != std::string::npos) continue;
    files[rel] = testing::FileBytes(e.path().string());
  }
  return files;
}

TEST_F(AnnotateLeRobot, TheReaderReadsThePredictionsBack) {
  const AnnotateOptions a = Options("out");
  const AnnotateResult r = Annotate(a);
  ASSERT_TRUE(r.failed.empty()) << r.failed[0].reason;
  EXPECT_EQ(r.written.size(), 3u);
  EXPECT_EQ(r.lerobot_episodes, 3);
  EXPECT_EQ(r.lerobot_dataset, a.out);

  const lerobot::Info info = lerobot::ReadInfo(a.out);
  EXPECT_EQ(info.codebase_version, "v3.0");
  EXPECT_EQ(info.fps, 30.0);
  ASSERT_NE(info.Find(kKey), nullptr);
  EXPECT_TRUE(info.Find(kKey)->IsVideo());
  EXPECT_EQ(info.Find("action")->names, ActionLayout::Labels());
  EXPECT_EQ(info.Find("observation.state")->dtype, "float32");
  const json raw_info = ReadJsonFile(a.out + "/meta/info.json");
  EXPECT_EQ(raw_info.at("total_frames"), 3 * testing::kT);
  EXPECT_EQ(raw_info.at("splits"), json({{"train", "0:2"}, {"eval", "2:3"}}));
  EXPECT_EQ(raw_info.at("features").at(kKey).at("shape"), json({testing::kH, testing::kW, 3}));

  // annotate/predictions.h5 holds every episode in output order: train 100, 102, then eval 101.
  const Predictions p = ReadPredictions(a.out + "/annotate/predictions.h5");
  EXPECT_EQ(p.episode_id, std::vector<std::string>({"100", "102", "101"}));
  const std::unique_ptr<EpisodeSource> in = OpenDataset(Data());
  const std::unique_ptr<EpisodeSource> out = OpenDataset(a.out);
  EXPECT_EQ(out->Format(), "lerobot");
  ASSERT_EQ(out->Episodes().size(), 3u);
  EXPECT_EQ(out->InSplit("eval").size(), 1u);
  int64_t row = 0;
  for (int i = 0; i < 3; ++i) {
    SCOPED_TRACE("output episode " + std::to_string(i));
    const EpisodeRef& ref = out->Episodes()[static_cast<size_t>(i)];
    EXPECT_EQ(ref.episode, std::to_string(i));
    EXPECT_TRUE(out->Check(ref).empty()) << out->Check(ref)[0].Message();
    const Episode e = out->ReadLabels(ref);
    ASSERT_EQ(e.NumFrames(), testing::kT);
    const Eigen::MatrixXf actions = e.Actions(out->Options().gripper);          // observation.state
    const Eigen::MatrixXf commanded = e.Actions(out->Options().gripper, true);  // action
    for (int t = 0; t < testing::kT; ++t, ++row) {
      EXPECT_EQ(p.episode[static_cast<size_t>(row)], i);
      EXPECT_EQ(p.frame[static_cast<size_t>(row)], t);
      EXPECT_NEAR(static_cast<double>(e.timestamp_ns[static_cast<size_t>(t)]), t * 1e9 / 30.0, 1e3);
      for (int d = 0; d < kActionDim; ++d) {
        const float want = p.pred[static_cast<size_t>(row * kActionDim + d)];
        EXPECT_EQ(commanded(t, d), want) << "frame " << t << " dim " << d;
        EXPECT_NEAR(actions(t, d), want, 1e-5) << "frame " << t << " dim " << d;
      }
    }
    // Frames: the input's video byte for byte (one file an episode), every frame; the masks.
    const std::string input_episode = p.episode_id[static_cast<size_t>(i)];
    EXPECT_EQ(testing::FileBytes(ref.video_path),
              testing::FileBytes(agibot::VideoPath(Data(), "7", input_episode, "head")));
    EXPECT_EQ(out->ReadFrames(ref).size(), static_cast<size_t>(testing::kT));
    const std::vector<cv::Mat> masks = out->ReadMasks(ref);
    const std::vector<cv::Mat> in_masks = in->ReadMasks(in->Find("7", input_episode));
    ASSERT_EQ(masks.size(), in_masks.size());
    EXPECT_EQ(cv::norm(masks[5], in_masks[5], cv::NORM_INF), 0.0);
  }
  // Tasks and stats.
  const parquet::File tasks = parquet::Open(a.out + "/meta/tasks.parquet");
  EXPECT_EQ(tasks.ReadValues<std::string>("task"), std::vector<std::string>({"7"}));
  ASSERT_NE(tasks.FindKeyValue("pandas"), nullptr);
  const json stats = ReadJsonFile(a.out + "/meta/stats.json");
  EXPECT_EQ(stats.at("action").at("count"), json({3 * testing::kT}));
  float lo = p.pred[0];
  for (int64_t k = 0; k < row; ++k) lo = std::min(lo, p.pred[static_cast<size_t>(k * kActionDim)]);
  EXPECT_EQ(stats.at("action").at("min")[0].get<double>(), static_cast<double>(lo));
  EXPECT_EQ(stats.at(kKey).at("mean").size(), 3u);

  // A rerun skips every episode and finalizes to the same bytes.
  const auto before = DatasetFiles(a.out);
  const AnnotateResult again = Annotate(a);
  EXPECT_TRUE(again.written.empty());
  EXPECT_EQ(again.skipped.size(), 3u);
  EXPECT_EQ(DatasetFiles(a.out), before);
}

bool HaveHyparquet() {
  const std::string modules = std::string(IDM_SOURCE_DIR) + "/tools/node/node_modules";
  return std::system("node --version > /dev/null 2>&1") == 0 &&
         fs::exists(modules + "/hyparquet/package.json") &&
         fs::exists(modules + "/hyparquet-compressors/package.json");
}

// hyparquet's reading of `file` (tests/parquet/hyparquet_check.mjs): columns by name.
json Hyparquet(const std::string& file, const std::string& dir) {
  const std::string modules = std::string(IDM_SOURCE_DIR) + "/tools/node/node_modules";
  const std::string script = std::string(IDM_SOURCE_DIR) + "/tests/parquet/hyparquet_check.mjs";
  const std::string out = dir + "/hyparquet.json", err = dir + "/hyparquet.err";
  const std::string cmd =
      "node '" + script + "' '" + modules + "' '" + file + "' > '" + out + "' 2> '" + err + "'";
  const int rc = std::system(cmd.c_str());
  EXPECT_EQ(rc, 0) << ReadTextFile(err);
  if (rc != 0) return json::object();
  return json::parse(ReadTextFile(out)).at(file);
}

TEST_F(AnnotateLeRobot, HyparquetReadsTheSameValues) {
  if (!HaveHyparquet()) GTEST_SKIP() << "node or hyparquet (tools/node, scripts/setup.sh) absent";
  const AnnotateOptions a = Options("out_hyparquet");
  ASSERT_EQ(Annotate(a).lerobot_episodes, 3);
  const std::string data_file = a.out + "/data/chunk-000/file-000.parquet";
  const parquet::File f = parquet::Open(data_file);
  const json got = Hyparquet(data_file, dir_->path());
  ASSERT_EQ(got.at("num_rows"), 3 * testing::kT);
  const json& c = got.at("columns");
  for (const char* name : {"index", "episode_index", "frame_index", "task_index"}) {
    SCOPED_TRACE(name);
    const std::vector<int64_t> ours = f.ReadValues<int64_t>(name);
    ASSERT_EQ(c.at(name).size(), ours.size());
    for (size_t r = 0; r < ours.size(); ++r) EXPECT_EQ(c.at(name)[r], std::to_string(ours[r]));
  }
  const std::vector<float> ts = f.ReadValues<float>("timestamp");
  for (size_t r = 0; r < ts.size(); ++r) {
    EXPECT_EQ(c.at("timestamp")[r].get<double>(), static_cast<double>(ts[r]));
  }
  for (const char* name : {"action", "observation.state"}) {
    SCOPED_TRACE(name);
    const parquet::FixedSizeListData<float> ours = f.ReadFixedSizeList<float>(name, kActionDim);
    ASSERT_EQ(c.at(name).size(), static_cast<size_t>(ours.rows));
    for (int64_t r = 0; r < ours.rows; ++r) {
      ASSERT_EQ(c.at(name)[r].size(), static_cast<size_t>(kActionDim));
      for (int d = 0; d < kActionDim; ++d) {
        EXPECT_EQ(c.at(name)[r][d].get<double>(),
                  static_cast<double>(ours.values[static_cast<size_t>(r * kActionDim + d)]));
      }
    }
  }

  const std::string episodes_file = a.out + "/meta/episodes/chunk-000/file-000.parquet";
  const parquet::File e = parquet::Open(episodes_file);
  const json eg = Hyparquet(episodes_file, dir_->path()).at("columns");
  const std::string v = std::string("videos/") + kKey + "/";
  for (const std::string& name :
       {std::string("episode_index"), std::string("length"), std::string("data/chunk_index"),
        std::string("data/file_index"), std::string("dataset_from_index"),
        std::string("dataset_to_index"), v + "chunk_index", v + "file_index"}) {
    SCOPED_TRACE(name);
    const std::vector<int64_t> ours = e.ReadValues<int64_t>(name);
    ASSERT_EQ(eg.at(name).size(), 3u);
    for (size_t r = 0; r < ours.size(); ++r) EXPECT_EQ(eg.at(name)[r], std::to_string(ours[r]));
  }
  // Input episode k's video is file k: output episodes 0, 1, 2 are inputs 0, 2, 1.
  EXPECT_EQ(e.ReadValues<int64_t>(v + "file_index"), std::vector<int64_t>({0, 2, 1}));
  EXPECT_EQ(e.ReadValues<int64_t>("dataset_to_index"),
            std::vector<int64_t>({testing::kT, 2 * testing::kT, 3 * testing::kT}));
  for (const std::string& name : {v + "from_timestamp", v + "to_timestamp"}) {
    const std::vector<double> ours = e.ReadValues<double>(name);
    for (size_t r = 0; r < ours.size(); ++r) EXPECT_EQ(eg.at(name)[r].get<double>(), ours[r]);
  }
  const parquet::ListColumnData<std::string> tasks = e.ReadListColumn<std::string>("tasks");
  for (int64_t r = 0; r < 3; ++r) {
    EXPECT_EQ(eg.at("tasks")[r], json::array({tasks.values[static_cast<size_t>(r)]}));
  }
}

TEST_F(AnnotateLeRobot, ShardsThenFinalizeEqualOneRunAndResume) {
  AnnotateOptions whole = Options("whole");
  ASSERT_EQ(Annotate(whole).lerobot_episodes, 3);

  AnnotateOptions a = Options("sharded");
  a.num_shards = 2;
  a.shard = 0;  // input episodes 0 (100) and 2 (102)
  const AnnotateResult r0 = Annotate(a);
  EXPECT_EQ(r0.written, std::vector<std::string>({"7/100", "7/102"}));
  EXPECT_TRUE(r0.lerobot_dataset.empty());  // sharded: not assembled by a shard
  EXPECT_FALSE(fs::exists(a.out + "/meta/info.json"));
  // Finalize before shard 1 ran: refused, naming the episode.
  AnnotateOptions fin = a;
  fin.finalize = true;
  fin.run.clear();  // finalize runs no model
  try {
    Annotate(fin);
    ADD_FAILURE() << "finalize with a shard missing";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("7/101"), std::string::npos) << e.what();
  }
  a.shard = 1;
  EXPECT_EQ(Annotate(a).written, std::vector<std::string>({"7/101"}));
  const AnnotateResult f = Annotate(fin);
  EXPECT_EQ(f.lerobot_episodes, 3);
  const auto files = DatasetFiles(a.out);
  EXPECT_EQ(files, DatasetFiles(whole.out));
  EXPECT_EQ(testing::FileBytes(a.out + "/annotate/predictions.h5"),
            testing::FileBytes(whole.out + "/annotate/predictions.h5"));

  // Resume: a killed episode (no episode.json) is labelled again, the rest skipped; the
  // finalized dataset is the same bytes.
  fs::remove(a.out + "/annotate/lerobot/episode-000002/episode.json");
  a.shard = 0;
  const AnnotateResult redo = Annotate(a);
  EXPECT_EQ(redo.written, std::vector<std::string>({"7/102"}));
  EXPECT_EQ(redo.skipped, std::vector<std::string>({"7/100"}));
  Annotate(fin);
  EXPECT_EQ(DatasetFiles(a.out), files);
}

TEST_F(AnnotateLeRobot, AFailedEpisodeIsLeftOutAndBadInputIsRefused) {
  // Episode 102 without its masks fails in its shard; finalize leaves it out.
  testing::TempDir dir("annotate_lerobot_bad");
  const std::string data = dir.path() + "/data";
  fs::copy(Data(), data, fs::copy_options::recursive);
  fs::remove_all(fs::path(agibot::ObservationDir(data, "7", "102")) / "masks");
  AnnotateOptions a = Options("unused");
  a.input = data;
  a.out = dir.path() + "/out";
  const AnnotateResult r = Annotate(a);
  ASSERT_EQ(r.failed.size(), 1u);
  EXPECT_EQ(r.failed[0].episode, "102");
  EXPECT_EQ(r.lerobot_episodes, 2);
  EXPECT_EQ(OpenDataset(a.out)->Episodes().size(), 2u);

  AnnotateOptions bad = a;
  bad.out_format = "parquet";
  EXPECT_THROW(Annotate(bad), InputError);
  bad = a;
  bad.out_format = "agibot";
  bad.finalize = true;
  EXPECT_THROW(Annotate(bad), InputError);  // nothing to finalize in the AgiBot layout
  bad = a;
  bad.finalize = true;
  bad.out = dir.path() + "/empty";
  try {
    Annotate(bad);
    ADD_FAILURE() << "finalize of an empty output";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("not annotated yet"), std::string::npos) << e.what();
  }

  // The writer's own checks.
  lerobot::DatasetSpec spec;
  spec.vectors = {{"action", ActionLayout::Labels()}};
  lerobot::EpisodeData e;
  e.task = "t";
  e.length = 2;
  e.vectors = {std::vector<float>(31, 0.f)};  // 2 x 16 expected
  const std::string root = dir.path() + "/writer";
  try {
    lerobot::WriteLeRobotV3(root, spec, {e});
    ADD_FAILURE() << "a vector of the wrong size";
  } catch (const InputError& ex) {
    EXPECT_NE(std::string(ex.what()).find("episode 0 feature 'action'"), std::string::npos)
        << ex.what();
    EXPECT_NE(std::string(ex.what()).find("32 values"), std::string::npos) << ex.what();
  }
  EXPECT_FALSE(fs::exists(root + "/meta/info.json"));
  EXPECT_THROW(lerobot::WriteLeRobotV3(root, spec, {}), InputError);
  e.vectors = {std::vector<float>(32, 0.f)};
  e.vectors[0][3] = std::nanf("");
  EXPECT_THROW(lerobot::WriteLeRobotV3(root, spec, {e}), InputError);
  e.vectors[0][3] = 0.f;
  lerobot::EpisodeData other = e;
  other.split = "eval";
  EXPECT_THROW(lerobot::WriteLeRobotV3(root, spec, {e, other, e}), InputError);  // split twice
  spec.fps = 0;
  EXPECT_THROW(lerobot::WriteLeRobotV3(root, spec, {e}), InputError);
}

TEST_F(AnnotateLeRobot, TrainOnTheWrittenDatasetAndEvalAsTrainJsonRecords) {
  const AnnotateOptions a = Options("for_training");
  ASSERT_EQ(Annotate(a).lerobot_episodes, 3);
  TrainOptions o;
  o.data = a.out;
  o.format = "lerobot";
  o.lerobot_camera = kKey;
  o.steps = 2;
  o.batch_size = 4;
  o.workers = 1;
  o.device = "cpu";
  o.val_fraction = 0;
  const std::string run = dir_->path() + "/run_on_lerobot";
  const TrainResult t = Train(testing_util::TinyConfig("stableidm"), o, run, false);
  EXPECT_EQ(t.steps_done, 2);
  const TrainOptions recorded = RecordedTrainOptions(run);
  EXPECT_EQ(recorded.format, "lerobot");
  EXPECT_EQ(recorded.lerobot_camera, kKey);

  EvalOptions e;
  e.run = run;
  e.data = a.out;
  e.split = "eval";
  e.out = dir_->path() + "/eval_on_lerobot";
  e.device = "cpu";
  e.workers = 1;
  const EvalResult r = Evaluate(e);
  EXPECT_EQ(r.episodes, 1);
  EXPECT_EQ(r.frames, testing::kT);
  // The recorded format is what eval opens with: the AgiBot input is no LeRobot dataset...
  e.data = Data();
  e.out = dir_->path() + "/eval_on_agibot";
  EXPECT_THROW(Evaluate(e), InputError);
  // ... unless the caller says how to open it.
  e.dataset_from_run = false;
  EXPECT_EQ(Evaluate(e).episodes, 1);
}

}  // namespace
}  // namespace idm

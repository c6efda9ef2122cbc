// docs/EXTENDING.md, recipe 5 "A diagnostic of your own": exactly what the recipe does. A driver
// in the shape of diagnostics/'s own (options in, result out, the output folder locked, files
// written atomically, episodes read through the dataset interface), here "gripper agreement":
// per episode, the share of frames whose predicted gripper state (closed when > 0.5) is the
// ground truth's, with the episode's fps and frame count from the dataset.
#include <cmath>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "common/error.h"
#include "common/io.h"
#include "common/output_lock.h"
#include "datasets/formats/episode_source.h"
#include "datasets/formats/predictions.h"
#include "tests/diagnostics/synth_eval_fixture.h"

namespace {

// ---- The recipe's diagnostic (in a real extension: diagnostics/gripper_agreement.{h,cpp}) ----
struct GripperAgreementOptions {
  std::string data;  ///< the dataset folder (any registered format)
  std::string pred;  ///< an eval's predictions.h5
  std::string out;   ///< output folder: gripper_agreement.csv
};
struct GripperAgreementRow {
  std::string task, episode;
  double fps = 0;
  int frames = 0;              ///< frames of the episode in the dataset
  double left = 0, right = 0;  ///< share of predicted frames with the GT's gripper state
};
struct GripperAgreementResult {
  std::vector<GripperAgreementRow> rows;
  std::string csv;  ///< the file written
};

GripperAgreementResult GripperAgreement(const GripperAgreementOptions& o) {
  const idm::Predictions p = idm::ReadPredictions(o.pred);
  const std::unique_ptr<idm::EpisodeSource> source = idm::OpenDataset(o.data);
  if (p.action_dim != 16) {
    idm::ThrowInputError(o.pred, "action_dim", "16 (grippers at 7 and 15)",
                         std::to_string(p.action_dim));
  }
  idm::OutputLock lock(o.out, "gripper agreement");
  GripperAgreementResult result;
  const int D = p.action_dim;
  for (size_t e = 0; e < p.episode_id.size(); ++e) {
    // Find: an episode of the predictions that the dataset lacks is an InputError naming it.
    const idm::EpisodeRef& ref = source->Find(p.episode_task[e], p.episode_id[e]);
    const idm::Episode labels = source->ReadLabels(ref);
    GripperAgreementRow row{ref.task, ref.episode, labels.fps, labels.NumFrames()};
    int n = 0, left = 0, right = 0;
    for (int64_t r = 0; r < p.NumFrames(); ++r) {
      if (p.episode[r] != static_cast<int>(e) || !p.has_gt[r]) continue;
      ++n;
      left += (p.pred[r * D + 7] > 0.5f) == (p.gt[r * D + 7] > 0.5f);
      right += (p.pred[r * D + 15] > 0.5f) == (p.gt[r * D + 15] > 0.5f);
    }
    row.left = n ? static_cast<double>(left) / n : std::nan("");
    row.right = n ? static_cast<double>(right) / n : std::nan("");
    result.rows.push_back(row);
  }
  std::ostringstream csv;
  csv << "task,episode,fps,frames,left_agreement,right_agreement\n";
  for (const GripperAgreementRow& r : result.rows) {
    csv << r.task << ',' << r.episode << ',' << r.fps << ',' << r.frames << ',' << r.left << ','
        << r.right << '\n';
  }
  result.csv = (std::filesystem::path(o.out) / "gripper_agreement.csv").string();
  idm::WriteFileAtomic(result.csv, csv.str());
  return result;
}
// ---- end of the recipe's diagnostic ----

TEST(OwnDiagnostic, GripperAgreementThroughTheDatasetInterface) {
  const idm::testing::SynthEval& data = idm::testing::SharedSynthEval();
  idm::testing::TempDir dir("own_diagnostic");
  // The fixture predicts the grippers exactly; flip episode 0's left gripper on 5 frames.
  idm::Predictions p = data.preds;
  int flipped = 0;
  for (int64_t r = 0; r < p.NumFrames() && flipped < 5; ++r) {
    if (p.episode[r] != 0) continue;
    p.pred[r * p.action_dim + 7] = p.gt[r * p.action_dim + 7] > 0.5f ? 0.0f : 1.0f;
    ++flipped;
  }
  const std::string eval = dir / "eval";
  idm::testing::WriteEvalFolder(p, eval);

  GripperAgreementOptions o;
  o.data = data.root;
  o.pred = (std::filesystem::path(eval) / "predictions.h5").string();
  o.out = dir / "out";
  const GripperAgreementResult r = GripperAgreement(o);
  ASSERT_EQ(r.rows.size(), 2u);
  const idm::Episode e0 = idm::ReadEpisode(data.refs[0]);
  EXPECT_EQ(r.rows[0].frames, e0.NumFrames());
  EXPECT_DOUBLE_EQ(r.rows[0].fps, e0.fps);
  int rows0 = 0;
  for (int64_t i = 0; i < p.NumFrames(); ++i) rows0 += p.episode[i] == 0;
  EXPECT_NEAR(r.rows[0].left, 1.0 - 5.0 / rows0, 1e-12);
  EXPECT_DOUBLE_EQ(r.rows[0].right, 1.0);
  EXPECT_DOUBLE_EQ(r.rows[1].left, 1.0);
  const std::string csv = idm::ReadTextFile(r.csv);
  EXPECT_EQ(csv.rfind("task,episode,fps,frames,left_agreement,right_agreement\n", 0), 0u);
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 3);

  // Predictions of an episode the dataset does not have: an InputError naming the dataset.
  idm::Predictions other = data.preds;
  other.episode_id[1] = "999999";
  const std::string eval2 = dir / "eval2";
  idm::testing::WriteEvalFolder(other, eval2);
  o.pred = (std::filesystem::path(eval2) / "predictions.h5").string();
  o.out = dir / "out2";
  try {
    GripperAgreement(o);
    FAIL() << "no error";
  } catch (const idm::InputError& err) {
    EXPECT_EQ(err.file(), data.root);
    EXPECT_NE(std::string(err.what()).find("999999"), std::string::npos) << err.what();
  }
  // A folder in no dataset format.
  o.data = dir / "out";
  try {
    GripperAgreement(o);
    FAIL() << "no error";
  } catch (const idm::InputError& err) {
    EXPECT_EQ(err.file(), o.data);
  }
}

}  // namespace

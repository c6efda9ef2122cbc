// `idm orient`: the image-plane orientation of the visible arm links against the DFA direction
// weights w_t of a predictions file (docs/DIAGNOSTICS.md, "orient").
//
// Per frame, two estimates of the links' orientation (angles as geometry/orientation_stats.h:
// axial, [0,180) deg, counter-clockwise from image +x as seen on screen, the DFA's convention):
//  (a) from the mask: one segment per arm link ID (link-ID masks; or per arm with
//      mask_segments = "arms") or per connected component (binary masks); its orientation is the
//      major axis of the second central moments of its pixels (cv::moments: theta = 0.5 atan2(2
//      mu11, mu20 - mu02), y flipped), its weight the major-axis length sqrt(12 lambda_max) times
//      the coherence 1 - lambda_min / lambda_max;
//  (b) from kinematics: each arm link's axis (origin of the link to the origin of its child) posed
//      by FK of the episode's joint state at that frame and projected with the episode camera;
//      weight = projected length inside the image (0 for a link absent from a link-ID mask).
// Each estimate gives a weighted histogram over the model's DFA angles (each segment to its
// nearest angle on the 180-degree circle), its dominant bin (the histogram's argmax) and the
// weighted axial mean angle.
#pragma once

#include <array>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "datasets/formats/episode.h"
#include "datasets/formats/mask_occupancy.h"
#include "datasets/formats/predictions.h"
#include "geometry/action_layout.h"
#include "geometry/orientation_stats.h"
#include "geometry/robot_model.h"
#include "geometry/truncation.h"

namespace idm {

/// One oriented blob of mask pixels.
struct MaskSegment {
  int label = 0;  ///< mask value (link ID) or component number (binary masks)
  int pixels = 0;
  double angle_deg = 0;  ///< axial [0,180)
  double major_px = 0;   ///< sqrt(12 lambda_max): length of a uniform bar with that variance
  double minor_px = 0;   ///< sqrt(12 lambda_min)
  double weight = 0;     ///< major_px * (1 - lambda_min / lambda_max)
};

/// Orientation of the nonzero pixels of a CV_8UC1 image (cv::moments, binary). pixels = 0 when
/// the image is empty.
MaskSegment SegmentOrientation(const cv::Mat& binary);

/// One segment per value of `labels` present in the CV_8UC1 link-ID mask with at least
/// `min_pixels` pixels (all nonzero values when `labels` is empty).
std::vector<MaskSegment> LinkIdSegments(const cv::Mat& mask, const std::vector<int>& labels,
                                        int min_pixels);
/// One segment per 8-connected component of the nonzero pixels with at least `min_pixels` pixels.
std::vector<MaskSegment> ComponentSegments(const cv::Mat& mask, int min_pixels);

// Borders touched by a mask: TouchedBorders / BorderSetName (datasets/formats/mask_occupancy.h).

/// An orientation estimate over the DFA bins.
struct BinnedOrientation {
  std::vector<double> bin_weight;  ///< A
  int dominant_bin = -1;           ///< argmax of bin_weight; -1 when no weight
  AxialMean mean;                  ///< weighted axial mean
  int segments = 0;                ///< segments with weight > 0
};
BinnedOrientation BinOrientations(const std::vector<double>& angles_deg,
                                  const std::vector<double>& weights,
                                  const std::vector<double>& bins_deg);

struct OrientOptions {
  DatasetOptions dataset;
  double heavy_threshold =
      kHeavyOccupancyThreshold;    ///< occupancy <= this: heavy (as diagnostics/metrics.h)
  int min_pixels = 10;             ///< smallest mask segment [px]
  std::string mask_kind = "auto";  ///< "auto", "ids" (link-ID) or "binary"
  /// Mask segments of link-ID masks: "links" (one per arm link) or "arms" (one per arm: the
  /// union of its links' pixels, the silhouette a binary mask's component would give).
  std::string mask_segments = "links";
  void Check() const;
};

/// One frame of the analysis.
struct OrientFrame {
  int episode = 0;  ///< index into the predictions' episode table
  int frame = 0;
  float occupancy = 0;
  bool heavy = false;
  int borders = 0;  ///< TouchedBorders of the mask (a set of BorderBit)
  BinnedOrientation mask, kinematics;
  std::vector<double> weights;  ///< w_t (A)
  int weight_argmax = -1;
  AxialMean weight_mean;  ///< axial mean of the DFA angles weighted by w_t
};

/// Per-frame analysis for one robot and one set of DFA angles (reusable across frames).
class LinkOrientationAnalyzer {
 public:
  LinkOrientationAnalyzer(const RobotModel& model, const ActionLayout& layout,
                          std::vector<double> angles_deg, const OrientOptions& options);
  /// `mask` CV_8UC1 (link ID = link index + 1, or binary), `camera` the frame's camera (world =
  /// robot base), `action` the 16-dim state shown by the frame, `weights` w_t (A entries).
  /// `link_ids` selects link-ID (true) or binary (false) handling of the mask.
  OrientFrame Analyze(const cv::Mat& mask, bool link_ids, const Camera& camera,
                      const Eigen::VectorXd& action, const float* weights);
  const std::vector<double>& angles() const { return angles_; }

 private:
  const RobotModel& model_;
  ActionLayout layout_;
  std::vector<double> angles_;
  OrientOptions options_;
  Eigen::VectorXd q_base_;
  std::vector<int> arm_links_;
  std::vector<int> arm_labels_;                  ///< link index + 1 of arm_links_
  std::array<std::vector<int>, 2> side_labels_;  ///< the same per arm
  KinematicsData data_;
};

/// Whether an episode's masks are link-ID masks for a --mask-kind choice ("auto", "ids",
/// "binary"): ResolveMaskKind (datasets/formats/mask_values.h, the one rule) == kLinkIds.
bool MasksAreLinkIds(const std::vector<cv::Mat>& masks, const std::string& mask_kind,
                     int num_links);

struct OrientReport {
  std::vector<OrientFrame> frames;
  std::vector<double> angles_deg;
  nlohmann::json summary;
};

/// The whole analysis: checks `predictions` against the dataset (CheckPredictionsAgainstDataset;
/// InputError for another dataset or a model without DFA angles), reads each episode's masks,
/// camera and joint state, analyses every predicted frame. `progress(done, total)` per episode.
OrientReport RunOrient(const Predictions& predictions, const std::string& pred_path,
                       const std::string& data_root, const RobotModel& model,
                       const OrientOptions& options,
                       const std::function<void(int64_t, int64_t)>& progress = {});

/// Agreement of two labellings of the same n frames with A labels (an estimate's dominant bin
/// and argmax w_t), against the agreement their marginals give by chance.
struct ChanceAgreement {
  double agreement = 0;    ///< agree / n
  double chance = 0;       ///< Σ_k p_a(k) p_b(k), p_a(k) = counts_a[k] / n (likewise b)
  double over_chance = 0;  ///< agreement - chance
  double kappa = 0;  ///< Cohen's κ = (agreement - chance) / (1 - chance); NaN when chance = 1
};
/// `agree`: frames whose two labels are equal; `counts_a`, `counts_b`: frames per label (the same
/// A entries, each summing to the same n, IDM_ASSERT). n = 0: every field NaN.
ChanceAgreement ChanceCorrected(int64_t agree, const std::vector<int64_t>& counts_a,
                                const std::vector<int64_t>& counts_b);

/// Summary over frames: agreement rates (mask / kinematics dominant bin vs argmax w_t, with their
/// chance agreement and Cohen's kappa (ChanceCorrected), and mask vs kinematics), axial circular
/// correlations, the A x A tables of mean w_t given the dominant bin, and the statistics of w_t
/// alone (diagnostics/dfa_weight_stats.h, "dfa_weights"); overall, light / heavy and per touched
/// border. `angles_deg`: A >= 1 entries; every frame's weights A entries (IDM_ASSERT).
nlohmann::json SummarizeOrient(const std::vector<OrientFrame>& frames,
                               const std::vector<double>& angles_deg, const OrientOptions& options);

/// orient.csv: one row per frame (header first).
std::string OrientFramesCsv(const OrientReport& report, const Predictions& predictions);

}  // namespace idm

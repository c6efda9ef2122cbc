// AnalyzeSensitivity: `idm sensitivity` (diagnostics/joint_sensitivity.h).
#include "diagnostics/joint_sensitivity.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <map>
#include <memory>
#include <random>
#include <set>
#include <sstream>

#include <spdlog/spdlog.h>

#include "common/error.h"
#include "common/io.h"
#include "common/output_lock.h"
#include "datasets/formats/body_joints.h"
#include "datasets/formats/episode_source.h"
#include "datasets/formats/mask_occupancy.h"
#include "datasets/formats/mask_values.h"
#include "geometry/action_layout.h"
#include "geometry/builtin_robot.h"
#include "geometry/kinematics.h"
#include "geometry/mesh_compare.h"

namespace idm::diagnostics {
namespace fs = std::filesystem;
namespace {

constexpr const char* kSrc = "sensitivity options";
constexpr int kMaxSide = 4096;

std::string Fixed(double v, int digits) {
  std::ostringstream os;
  os << std::fixed << std::setprecision(digits) << v;
  return os.str();
}
std::string Fixed(const std::optional<double>& v, int digits) { return v ? Fixed(*v, digits) : ""; }

// Linear interpolation between closest ranks (numpy's default); `v` sorted, non-empty.
double Quantile(const std::vector<double>& v, double p) {
  const double pos = p * static_cast<double>(v.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(pos));
  const size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

nlohmann::json Stats(std::vector<double> v) {
  if (v.empty()) return {{"n", 0}, {"median", nullptr}, {"p10", nullptr}, {"p90", nullptr}};
  std::sort(v.begin(), v.end());
  return {{"n", v.size()},
          {"median", Quantile(v, 0.5)},
          {"p10", Quantile(v, 0.1)},
          {"p90", Quantile(v, 0.9)}};
}

// A uniform index in [0, n) from the raw engine output (the same on every platform, unlike
// std::uniform_int_distribution).
size_t Pick(std::mt19937_64& rng, size_t n) { return static_cast<size_t>(rng() % n); }

// The episodes of the split: a dataset without splits serves every episode; a split the dataset
// lacks is an error naming the ones it has.
std::vector<EpisodeRef> SplitEpisodes(const EpisodeSource& source, const SensitivityOptions& o,
                                      std::string* split_used) {
  *split_used = o.split;
  if (o.split.empty()) return source.CompleteInSplit("");
  std::set<std::string> splits;
  for (const EpisodeRef& r : source.Episodes()) {
    if (!r.split.empty()) splits.insert(r.split);
  }
  if (splits.empty()) {
    spdlog::warn("{}: the dataset has no splits; every episode is sampled", o.data);
    *split_used = "";
    return source.CompleteInSplit("");
  }
  if (splits.count(o.split) == 0) {
    ThrowInputError(o.data, "split",
                    "one of the dataset's splits (" +
                        JoinList(std::vector<std::string>(splits.begin(), splits.end())) + ")",
                    "'" + o.split + "'");
  }
  return source.CompleteInSplit(o.split);
}

// max_episodes of `refs` chosen by the seed (partial Fisher-Yates), in the dataset's order.
std::vector<EpisodeRef> SampleEpisodes(std::vector<EpisodeRef> refs, int max_episodes,
                                       std::mt19937_64& rng) {
  if (max_episodes <= 0 || static_cast<size_t>(max_episodes) >= refs.size()) return refs;
  std::vector<size_t> idx(refs.size());
  for (size_t i = 0; i < idx.size(); ++i) idx[i] = i;
  for (size_t i = 0; i < static_cast<size_t>(max_episodes); ++i) {
    std::swap(idx[i], idx[i + Pick(rng, idx.size() - i)]);
  }
  idx.resize(static_cast<size_t>(max_episodes));
  std::sort(idx.begin(), idx.end());
  std::vector<EpisodeRef> out;
  for (size_t i : idx) out.push_back(refs[i]);
  return out;
}

// min(k, T) frames, one drawn from each of that many equal strata of [0, T).
std::vector<int> SampleFrames(int T, int k, std::mt19937_64& rng) {
  k = std::min(k, T);
  std::vector<int> frames;
  for (int i = 0; i < k; ++i) {
    const int64_t lo = static_cast<int64_t>(i) * T / k, hi = static_cast<int64_t>(i + 1) * T / k;
    frames.push_back(static_cast<int>(lo + static_cast<int64_t>(Pick(rng, hi - lo))));
  }
  return frames;
}

// Pixel of a world point seen from `camera` (attached to `fk` when mounted); with `in_view`,
// nullopt unless the point lies in the camera's frustum (inside the image, within near..far).
std::optional<Eigen::Vector2d> ProjectAt(Camera camera, const RobotModel& model,
                                         const KinematicsData& fk, const Eigen::Vector3d& p,
                                         bool in_view) {
  if (!camera.mount_link.empty()) camera.Attach(model, fk);
  if (in_view && !camera.InFrustum(p)) return std::nullopt;
  return camera.Project(p);
}

struct Perturbed {
  int dimension = 0;
  double delta = 0, joint_change = 0;
  Eigen::VectorXd q;
  std::unique_ptr<KinematicsData> fk;
};

}  // namespace

std::vector<ImageSize> ParseImageSizes(const std::string& text, const std::string& field) {
  const std::string expected =
      "WxH[,WxH...] with each side in [1, " + std::to_string(kMaxSide) + "] (e.g. 64x64,128x128)";
  std::vector<ImageSize> sizes;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    const size_t x = item.find('x');
    ImageSize s;
    bool ok = x != std::string::npos && x > 0 && x + 1 < item.size() &&
              item.find_first_not_of("0123456789x") == std::string::npos &&
              item.find('x', x + 1) == std::string::npos && x <= 5 && item.size() - x - 1 <= 5;
    if (ok) {
      s.width = std::stoi(item.substr(0, x));
      s.height = std::stoi(item.substr(x + 1));
      ok = s.width >= 1 && s.height >= 1 && s.width <= kMaxSide && s.height <= kMaxSide;
    }
    if (!ok) ThrowInputError(kSrc, field, expected, "'" + item + "' in '" + text + "'");
    sizes.push_back(s);
  }
  if (sizes.empty()) ThrowInputError(kSrc, field, expected, "'" + text + "'");
  return sizes;
}

void SensitivityOptions::Check() const {
  if (data.empty()) ThrowInputError(kSrc, "data", "a dataset folder", "none");
  if (out.empty()) ThrowInputError(kSrc, "out", "an output folder", "none");
  if (frames_per_episode < 1) {
    ThrowInputError(kSrc, "frames_per_episode", "at least 1", std::to_string(frames_per_episode));
  }
  if (max_episodes < 0) {
    ThrowInputError(kSrc, "max_episodes", "0 (all) or more", std::to_string(max_episodes));
  }
  if (!std::isfinite(delta) || delta < 0) {
    ThrowInputError(kSrc, "delta", "a finite step >= 0 [rad]", ToString(delta));
  }
  if (!std::isfinite(gripper_delta) || gripper_delta < 0 || gripper_delta > 1) {
    ThrowInputError(kSrc, "gripper_delta", "a step in [0, 1] (opening units)",
                    ToString(gripper_delta));
  }
  if (sizes.empty()) ThrowInputError(kSrc, "sizes", "at least one WxH", "none");
  for (const ImageSize& s : sizes) {
    if (s.width < 1 || s.height < 1 || s.width > kMaxSide || s.height > kMaxSide) {
      ThrowInputError(kSrc, "sizes", "each side in [1, " + std::to_string(kMaxSide) + "]",
                      s.Name());
    }
  }
  if (!camera.empty() && camera != "head") {
    ThrowInputError(kSrc, "camera", "'' (each episode's calibration) or 'head'", camera);
  }
  if (!(heavy_threshold >= 0 && heavy_threshold <= 1)) {
    ThrowInputError(kSrc, "heavy_threshold", "a value in [0,1]", ToString(heavy_threshold));
  }
}

SensitivityResult AnalyzeSensitivity(const SensitivityOptions& o) {
  o.Check();
  const auto start = std::chrono::steady_clock::now();
  const RobotModel model = o.load_robot ? o.load_robot() : LoadRobot("builtin");
  const ActionLayout layout = o.layout.empty()
                                  ? DetectActionLayout(model)
                                  : ActionLayoutFromJson(ReadJsonFile(o.layout), o.layout);
  const MaskPoser poser(model, layout, DetectBodyJointMapping(model));
  const OutputLock lock(o.out, o.job);
  RemoveTemporaries(o.out);
  const std::unique_ptr<EpisodeSource> source = OpenDataset(o.data, o.dataset, o.format);

  SensitivityResult result;
  result.dimensions = ActionLayout::Labels();
  const std::array<const ArmMapping*, 2> arms = {&layout.left, &layout.right};
  for (int d = 0; d < kActionDim; ++d) {
    const ArmMapping& arm = *arms[d < 8 ? 0 : 1];
    const bool present =
        ActionLayout::IsGripper(d) ? !arm.gripper.joint.empty() : !arm.joints.empty();
    if (present) result.used_dimensions.push_back(d);
  }
  const std::array<int, 2> ee_link = {ArmEndLink(model, layout, 0), ArmEndLink(model, layout, 1)};
  MaskOccupancyOptions occ_options;
  occ_options.kind = MaskKind::kLinkIds;
  occ_options.sides = MakeArmSideTable(model, layout);
  occ_options.heavy_threshold = o.heavy_threshold;

  std::string split_used;
  std::mt19937_64 rng(o.seed);
  const std::vector<EpisodeRef> refs =
      SampleEpisodes(SplitEpisodes(*source, o, &split_used), o.max_episodes, rng);
  if (refs.empty()) {
    ThrowInputError(o.data, "episodes of split '" + split_used + "'", "at least one complete",
                    "none");
  }

  // Pass 1: labels, calibration and frames of each episode (the progress total).
  struct EpisodeWork {
    EpisodeRef ref;
    Episode labels;
    std::optional<CameraCalibration> calibration;
    BodyJointStates states;
    std::vector<int> frames;
  };
  std::vector<EpisodeWork> work;
  int64_t total = 0;
  const int64_t renders_per_frame = static_cast<int64_t>(o.sizes.size()) *
                                    (1 + static_cast<int64_t>(result.used_dimensions.size()));
  for (const EpisodeRef& ref : refs) {
    EpisodeWork w{ref, source->ReadLabels(ref), std::nullopt, {}, {}};
    const int T = w.labels.NumFrames();
    const std::string labels_file = source->Where(ref, EpisodePart::kLabels);
    if (T < 1) ThrowInputError(labels_file, "frames", "at least one", "0");
    if (w.labels.state_joint.rows() != T || w.labels.state_joint.cols() != 14 ||
        w.labels.state_effector.rows() != T) {
      ThrowInputError(
          labels_file, "joint states (state/joint/position, state/effector)",
          std::to_string(T) + " x 14 joint and " + std::to_string(T) + " x 2 gripper states",
          std::to_string(w.labels.state_joint.rows()) + " x " +
              std::to_string(w.labels.state_joint.cols()));
    }
    if (o.camera.empty()) {
      w.calibration = source->ReadCamera(ref);
      if (!w.calibration) {
        ThrowInputError(source->Where(ref, EpisodePart::kCamera).empty()
                            ? labels_file
                            : source->Where(ref, EpisodePart::kCamera),
                        "camera calibration of episode " + ref.task + "/" + ref.episode,
                        "intrinsics and camera-to-base extrinsics (or --camera head)", "none");
      }
    }
    w.states = ReadBodyJointStates(*source, ref, T);
    w.frames = SampleFrames(T, o.frames_per_episode, rng);
    total += renders_per_frame * static_cast<int64_t>(w.frames.size());
    work.push_back(std::move(w));
  }

  std::vector<std::unique_ptr<KinematicMaskRenderer>> renderers;
  for (size_t s = 0; s < o.sizes.size(); ++s) {
    renderers.push_back(std::make_unique<KinematicMaskRenderer>(model));
  }
  int64_t done = 0;
  if (o.progress) o.progress(0, total);
  // mm per px per size and hand, one value per frame.
  std::vector<std::array<std::vector<double>, 2>> mm_per_px(o.sizes.size());
  std::map<std::string, int> occupancy_sources;

  for (EpisodeWork& w : work) {
    const int T = w.labels.NumFrames();
    // The dataset's occupancy: the labels' extra, else the episode's masks.
    std::vector<double> occupancy;
    std::string occupancy_source;
    if (static_cast<int>(w.labels.occupancy.size()) == T) {
      occupancy.assign(w.labels.occupancy.begin(), w.labels.occupancy.end());
      occupancy_source = "labels (idm/occupancy)";
    } else if (source->Has(w.ref, EpisodePart::kMasks)) {
      const std::vector<cv::Mat> masks = source->ReadMasks(w.ref);
      if (static_cast<int>(masks.size()) == T) {
        MaskOccupancyOptions mo = occ_options;
        mo.kind = DetectMaskKind(masks, static_cast<int>(model.links().size()));
        for (const cv::Mat& m : masks) occupancy.push_back(AnalyzeMask(m, mo).occupancy);
        occupancy_source = "dataset masks";
      }
    }
    if (occupancy.empty()) occupancy_source = "rendered mask at " + o.sizes.back().Name();
    const Eigen::MatrixXf actions = w.labels.Actions(o.dataset.gripper);
    for (int t : w.frames) {
      const Eigen::VectorXd a = actions.row(t).transpose().cast<double>();
      const Eigen::VectorXd q = poser.Q(a, w.states, t);
      KinematicsData fk(model);
      ForwardKinematics(model, q, &fk);
      // q' per dimension: the sign that moves the clamped joint further (+ on a tie).
      std::vector<Perturbed> moved;
      for (int d : result.used_dimensions) {
        const double step = ActionLayout::IsGripper(d) ? o.gripper_delta : o.delta;
        Perturbed best;
        best.dimension = d;
        best.joint_change = -1;
        for (double sign : {1.0, -1.0}) {
          Eigen::VectorXd ad = a;
          ad[d] += sign * step;
          Eigen::VectorXd qd = poser.Q(ad, w.states, t);
          const double change = (qd - q).norm();
          if (change > best.joint_change) {
            best.delta = sign * step;
            best.joint_change = change;
            best.q = std::move(qd);
          }
        }
        best.fk = std::make_unique<KinematicsData>(model);
        ForwardKinematics(model, best.q, best.fk.get());
        moved.push_back(std::move(best));
      }
      Camera base_camera;
      if (!o.camera.empty()) {
        base_camera = MaskHeadCamera(model, o.sizes[0].width, o.sizes[0].height);
      } else {
        base_camera = w.calibration->CameraAt(t);
      }
      std::vector<SensitivityRow> frame_rows;
      double frame_occupancy = occupancy.empty() ? 0.0 : occupancy[static_cast<size_t>(t)];
      for (size_t s = 0; s < o.sizes.size(); ++s) {
        Camera camera = base_camera;
        camera.intrinsics =
            SizedIntrinsics(base_camera.intrinsics, o.sizes[s].width, o.sizes[s].height);
        const cv::Mat mask0 = renderers[s]->Render(q, camera).clone();
        ++done;
        if (o.progress) o.progress(done, total);
        const int64_t robot_pixels = cv::countNonZero(mask0);
        if (occupancy.empty() && s + 1 == o.sizes.size()) {
          frame_occupancy = AnalyzeMask(mask0, occ_options).occupancy;
        }
        Camera at_q = camera;
        if (!at_q.mount_link.empty()) at_q.Attach(model, fk);
        std::array<std::optional<double>, 2> mm;
        for (int side = 0; side < 2; ++side) {
          if (ee_link[side] < 0) continue;
          const Eigen::Vector3d p =
              at_q.camera_from_world * fk.world_from_link[ee_link[side]].translation();
          if (p.z() > 0) {
            mm[side] = 1000.0 * p.z() / camera.intrinsics.fx;
            mm_per_px[s][side].push_back(*mm[side]);
          }
        }
        for (const Perturbed& m : moved) {
          const cv::Mat mask1 = renderers[s]->Render(m.q, camera);
          ++done;
          if (o.progress) o.progress(done, total);
          SensitivityRow row;
          row.task = w.ref.task;
          row.episode = w.ref.episode;
          row.frame = t;
          row.dimension = m.dimension;
          row.size = static_cast<int>(s);
          row.delta = m.delta;
          row.joint_change = m.joint_change;
          row.robot_pixels = robot_pixels;
          row.id_pixels = cv::countNonZero(mask0 != mask1);
          row.binary_pixels = cv::countNonZero((mask0 != 0) != (mask1 != 0));
          const int side = m.dimension < 8 ? 0 : 1;
          row.mm_per_px = mm[side];
          // in_view: only an origin inside the image (and the clip range) in both poses.
          auto displacement = [&](int link, bool in_view) -> std::optional<double> {
            const Eigen::Vector3d p0 = fk.world_from_link[link].translation();
            const Eigen::Vector3d p1 = m.fk->world_from_link[link].translation();
            const auto u0 = ProjectAt(camera, model, fk, p0, in_view);
            const auto u1 = ProjectAt(camera, model, *m.fk, p1, in_view);
            if (!u0 || !u1) return std::nullopt;
            return (*u1 - *u0).norm();
          };
          if (ee_link[side] >= 0) row.ee_px = displacement(ee_link[side], false);
          for (int l = 0; l < static_cast<int>(model.links().size()); ++l) {
            const std::optional<double> v = displacement(l, true);
            if (v && (!row.link_px || *v > *row.link_px)) {
              row.link_px = v;
              row.farthest_link = model.links()[l].name;
            }
          }
          frame_rows.push_back(std::move(row));
        }
      }
      const bool heavy = frame_occupancy <= o.heavy_threshold;
      for (SensitivityRow& row : frame_rows) {
        row.occupancy = frame_occupancy;
        row.heavy = heavy;
        result.rows.push_back(std::move(row));
      }
      ++result.frames;
      ++(heavy ? result.heavy_frames : result.light_frames);
    }
    ++occupancy_sources[occupancy_source];
  }
  result.renders = done;
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

  // sensitivity.csv
  std::ostringstream csv;
  csv << "task,episode,frame,occupancy,label,dimension,dimension_index,size,delta,joint_change,"
         "robot_pixels,id_pixels,binary_pixels,ee_px,link_px,farthest_link,mm_per_px\n";
  for (const SensitivityRow& r : result.rows) {
    csv << r.task << "," << r.episode << "," << r.frame << "," << Fixed(r.occupancy, 6) << ","
        << (r.heavy ? "heavy" : "light") << "," << result.dimensions[r.dimension] << ","
        << r.dimension << "," << o.sizes[r.size].Name() << "," << Fixed(r.delta, 6) << ","
        << Fixed(r.joint_change, 6) << "," << r.robot_pixels << "," << r.id_pixels << ","
        << r.binary_pixels << "," << Fixed(r.ee_px, 4) << "," << Fixed(r.link_px, 4) << ","
        << r.farthest_link << "," << Fixed(r.mm_per_px, 4) << "\n";
  }

  // summary.json
  nlohmann::json sizes_json = nlohmann::json::object();
  const std::array<const char*, 3> groups = {"all", "light", "heavy"};
  for (size_t s = 0; s < o.sizes.size(); ++s) {
    nlohmann::json dims = nlohmann::json::object();
    for (int d : result.used_dimensions) {
      nlohmann::json g = nlohmann::json::object();
      for (int gi = 0; gi < 3; ++gi) {
        std::vector<double> id, bin, ee, link;
        for (const SensitivityRow& r : result.rows) {
          if (r.size != static_cast<int>(s) || r.dimension != d) continue;
          if ((gi == 1 && r.heavy) || (gi == 2 && !r.heavy)) continue;
          id.push_back(static_cast<double>(r.id_pixels));
          bin.push_back(static_cast<double>(r.binary_pixels));
          if (r.ee_px) ee.push_back(*r.ee_px);
          if (r.link_px) link.push_back(*r.link_px);
        }
        g[groups[gi]] = {{"id_pixels", Stats(id)},
                         {"binary_pixels", Stats(bin)},
                         {"ee_px", Stats(ee)},
                         {"link_px", Stats(link)}};
      }
      dims[result.dimensions[d]] = g;
    }
    sizes_json[o.sizes[s].Name()] = {
        {"width", o.sizes[s].width},
        {"height", o.sizes[s].height},
        {"dimensions", dims},
        {"mm_per_px", {{"left", Stats(mm_per_px[s][0])}, {"right", Stats(mm_per_px[s][1])}}}};
  }
  std::vector<std::string> size_names;
  for (const ImageSize& s : o.sizes) size_names.push_back(s.Name());
  nlohmann::json& j = result.summary;
  j["format"] = "idm-sensitivity";
  j["version"] = 1;
  j["options"] = {{"data", o.data},
                  {"split", o.split},
                  {"split_used", split_used},
                  {"frames_per_episode", o.frames_per_episode},
                  {"max_episodes", o.max_episodes},
                  {"seed", o.seed},
                  {"delta", o.delta},
                  {"gripper_delta", o.gripper_delta},
                  {"sizes", size_names},
                  {"robot", o.robot},
                  {"layout", layout.name},
                  {"camera", o.camera.empty() ? "episode calibration" : o.camera},
                  {"heavy_threshold", o.heavy_threshold}};
  j["dataset_format"] = source->Format();
  j["episodes"] = work.size();
  j["frames"] = {
      {"all", result.frames}, {"light", result.light_frames}, {"heavy", result.heavy_frames}};
  j["occupancy_sources"] = occupancy_sources;
  j["end_links"] = {{"left", ee_link[0] >= 0 ? model.links()[ee_link[0]].name : ""},
                    {"right", ee_link[1] >= 0 ? model.links()[ee_link[1]].name : ""}};
  std::vector<std::string> used;
  for (int d : result.used_dimensions) used.push_back(result.dimensions[d]);
  j["dimensions"] = used;
  j["renders"] = result.renders;
  j["sizes"] = sizes_json;

  result.csv_path = (fs::path(o.out) / "sensitivity.csv").string();
  result.summary_path = (fs::path(o.out) / "summary.json").string();
  WriteFileAtomic(result.csv_path, csv.str());
  WriteJsonFile(result.summary_path, j);

  if (o.log != nullptr) {
    std::ostream& os = *o.log;
    auto med = [](const nlohmann::json& st, int digits = 1) -> std::string {
      return st["median"].is_number() ? Fixed(st["median"].get<double>(), digits) : "-";
    };
    os << "sensitivity: " << result.frames << " frames (" << result.light_frames << " light, "
       << result.heavy_frames << " heavy) of " << work.size() << " episodes, " << result.renders
       << " renders in " << Fixed(result.seconds, 1) << " s; delta " << o.delta << " rad, gripper "
       << o.gripper_delta << "\n";
    for (const char* group : {"all", "light"}) {
      if (std::string(group) == "light" &&
          (result.light_frames == 0 || result.light_frames == result.frames)) {
        continue;
      }
      os << "median over " << group << " frames: changed link-ID px / binary px / EE px\n";
      os << std::left << std::setw(15) << "dimension";
      for (const ImageSize& s : o.sizes) os << " | " << std::right << std::setw(22) << s.Name();
      os << "\n";
      for (int d : result.used_dimensions) {
        os << std::left << std::setw(15) << result.dimensions[d];
        for (const ImageSize& s : o.sizes) {
          const nlohmann::json& g = sizes_json[s.Name()]["dimensions"][result.dimensions[d]][group];
          os << " | " << std::right << std::setw(7) << med(g["id_pixels"]) << std::setw(7)
             << med(g["binary_pixels"]) << std::setw(8) << med(g["ee_px"]);
        }
        os << "\n";
      }
      os << std::left;
    }
    for (const ImageSize& s : o.sizes) {
      const nlohmann::json& m = sizes_json[s.Name()]["mm_per_px"];
      os << "mm per px at the hand, " << s.Name() << ": left " << med(m["left"], 2) << ", right "
         << med(m["right"], 2) << "\n";
    }
    os << "wrote " << result.csv_path << ", " << result.summary_path << "\n";
  }
  return result;
}

}  // namespace idm::diagnostics

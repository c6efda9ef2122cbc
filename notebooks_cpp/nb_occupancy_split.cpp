// Notebook 1: the occupancy split of a dataset.
//
// The paper splits every frame by how much of the robot's arms the head camera sees: the arm
// pixel occupancy (arm-mask pixels / image pixels). Frames at or below 15 % are "heavily
// truncated" (most of the arm is outside the image), the others "lightly truncated". Every result
// of the paper (Table 1's light/heavy columns, the figures) is reported on this split, so the
// first thing a researcher checks on a dataset is how its frames fall into the two groups.
//
// What this notebook does:
//   1. takes a dataset (--data) or generates the tiny synthetic one (--full: the default
//      100-episode benchmark);
//   2. recomputes the occupancy of every frame from its mask with the toolkit's mask analysis
//      (datasets/formats/mask_occupancy.h: link-ID masks count only arm links, binary masks every
//      robot pixel) and, where the dataset stores an occupancy (idm/occupancy, written by `idm
//      synth`), compares the two;
//   3. prints the histogram, the light/heavy counts, and a per-task table; writes them as
//      occupancy_split.json and per_task.csv under --out.
//
// Run: build/bin/nb_occupancy_split [--data DIR] [--full] [--out DIR]
#include <algorithm>
#include <map>
#include <memory>

#include <opencv2/core.hpp>

#include "datasets/formats/episode.h"
#include "datasets/formats/episode_source.h"
#include "datasets/formats/mask_occupancy.h"
#include "datasets/synth/synth.h"
#include "geometry/action_layout.h"
#include "geometry/builtin_robot.h"
#include "geometry/truncation.h"
#include "notebooks_cpp/notebook_util.h"

using namespace idm;
using namespace idm::notebook;

namespace {

struct TaskRow {
  int episodes = 0;
  int64_t frames = 0, light = 0, heavy = 0;
  double occupancy_sum = 0;
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("Notebook: the light / heavy occupancy split of a dataset", "nb_occupancy_split");
  Flags flags;
  AddFlags(app, &flags, "notebook_out/occupancy_split");
  std::string robot_spec = "builtin";
  double heavy_threshold = kHeavyOccupancyThreshold;
  app.add_option("--robot", robot_spec, "robot of link-ID masks: builtin or a URDF path")
      ->capture_default_str();
  app.add_option("--heavy-threshold", heavy_threshold,
                 "occupancy at or below which a frame is heavy")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  return RunNotebook(app, flags, argc, argv, [&] {
    Checks check;
    Section("1. The dataset");
    const std::string data = PrepareDataset(flags);

    // The side table maps a link-ID mask value (link index + 1) to left arm, right arm or "not
    // an arm" (torso, head): only arm pixels count towards the occupancy.
    const RobotModel robot = LoadRobot(robot_spec);
    const ActionLayout layout = DetectActionLayout(robot);
    MaskOccupancyOptions ids_options;
    ids_options.kind = MaskKind::kLinkIds;
    ids_options.sides = MakeArmSideTable(robot, layout);
    ids_options.heavy_threshold = heavy_threshold;
    MaskOccupancyOptions binary_options;
    binary_options.heavy_threshold = heavy_threshold;

    Section("2. Occupancy of every frame, from its mask");
    // Episodes are read through the dataset interface (datasets/formats/episode_source.h), so
    // any format OpenDataset knows works here.
    const std::unique_ptr<EpisodeSource> source = OpenDataset(data);
    const std::vector<EpisodeRef>& refs = source->Episodes();
    check.That(!refs.empty(), "the dataset lists episodes (" + std::to_string(refs.size()) + ")");
    std::vector<float> all;
    std::map<std::string, TaskRow> per_task;
    std::map<std::string, TaskRow> per_split;
    int64_t stored_frames = 0, kind_ids = 0, kind_binary = 0;
    double max_stored_diff = 0;
    for (const EpisodeRef& ref : refs) {
      const Episode episode = source->Read(ref);
      const std::vector<cv::Mat> masks = source->ReadMasks(ref);
      if (masks.empty()) {
        std::cout << "  " << ref.task << "/" << ref.episode << ": no masks, skipped\n";
        continue;
      }
      const MaskKind kind = DetectMaskKind(masks, static_cast<int>(robot.links().size()));
      (kind == MaskKind::kLinkIds ? kind_ids : kind_binary) += 1;
      const MaskOccupancyOptions& mo = kind == MaskKind::kLinkIds ? ids_options : binary_options;
      const bool has_stored = episode.occupancy.size() == masks.size();
      const std::string mask_dir = source->Where(ref, EpisodePart::kMasks);
      TaskRow& row = per_task[ref.task];
      TaskRow& split_row = per_split[ref.split.empty() ? "(none)" : ref.split];
      ++row.episodes;
      ++split_row.episodes;
      for (size_t t = 0; t < masks.size(); ++t) {
        const MaskOccupancy m = AnalyzeMask(masks[t], mo, mask_dir);
        all.push_back(static_cast<float>(m.occupancy));
        for (TaskRow* r : {&row, &split_row}) {
          ++r->frames;
          (m.heavy ? r->heavy : r->light) += 1;
          r->occupancy_sum += m.occupancy;
        }
        if (has_stored) {
          max_stored_diff = std::max(max_stored_diff, std::abs(m.occupancy - episode.occupancy[t]));
          ++stored_frames;
        }
      }
    }
    std::cout << "  " << all.size() << " frames of " << refs.size() << " episodes (" << kind_ids
              << " with link-ID masks, " << kind_binary << " with binary masks)\n";
    if (stored_frames > 0) {
      // The synthetic benchmark stores the occupancy it computed while rendering; the mask
      // analysis must reproduce it from the written masks (lossless HDF5, so exactly up to float
      // rounding).
      std::cout << "  stored occupancy (idm/occupancy) on " << stored_frames
                << " frames: largest difference to the recomputed one " << max_stored_diff << "\n";
      check.That(max_stored_diff < 1e-5, "recomputed occupancy equals the stored one (max diff " +
                                             std::to_string(max_stored_diff) + ")");
    } else {
      std::cout << "  the dataset stores no occupancy: only the recomputed one is used\n";
    }

    Section("3. Histogram (2 % bins; '#' bars)");
    // MakeOccupancyHistogram is the histogram `idm synth` writes (occupancy_histogram.json).
    const OccupancyHistogram h = MakeOccupancyHistogram(all, heavy_threshold);
    std::cout << h.ToText();
    int64_t bin_sum = 0;
    for (int64_t c : h.counts) bin_sum += c;
    check.That(bin_sum == static_cast<int64_t>(all.size()), "histogram bins hold every frame");

    Section("4. Light / heavy split");
    // Heavy is "occupancy <= threshold" (diagnostics/metrics.h, the definition every metric uses),
    // counted per frame from the mask analysis.
    int64_t heavy = 0;
    for (const auto& [task, r] : per_task) heavy += r.heavy;
    const int64_t light = static_cast<int64_t>(all.size()) - heavy;
    const double heavy_share = all.empty() ? 0.0 : static_cast<double>(heavy) / all.size();
    std::cout << "  heavy (occupancy <= " << Pct(heavy_threshold, 0) << " %): " << heavy
              << " frames (" << Pct(heavy_share) << " %)\n"
              << "  light (occupancy >  " << Pct(heavy_threshold, 0) << " %): " << light
              << " frames (" << Pct(1 - heavy_share) << " %)\n"
              << "  occupancy median " << Pct(h.p50) << " %, 5-95 % range " << Pct(h.p05) << "-"
              << Pct(h.p95) << " %\n";
    // The histogram's own heavy count can differ only on frames exactly at the threshold.
    check.That(h.heavy_frames == heavy, "the histogram's heavy count agrees (" +
                                            std::to_string(h.heavy_frames) + " vs " +
                                            std::to_string(heavy) + ")");
    check.That(!all.empty(), "frames were analysed");
    if (flags.data.empty()) {
      // The synthetic benchmark is built so that both groups are well populated (docs/SYNTH.md:
      // 30-50 % heavy on the default benchmark); a tiny 6-episode sample varies more.
      check.That(heavy > 0 && light > 0, "the synthetic benchmark has light and heavy frames");
    }

    Section("5. Per task and per split");
    std::ostringstream csv;
    csv << "group,name,episodes,frames,light,heavy,heavy_share,mean_occupancy\n";
    std::cout << "  | group | name | episodes | frames | light | heavy | heavy % | mean occ. % |\n"
              << "  |---|---|---:|---:|---:|---:|---:|---:|\n";
    nlohmann::json tasks_json = nlohmann::json::array();
    bool rows_add_up = true;
    auto emit = [&](const std::string& group, const std::map<std::string, TaskRow>& rows) {
      for (const auto& [name, r] : rows) {
        const double share = r.frames > 0 ? static_cast<double>(r.heavy) / r.frames : 0;
        const double mean = r.frames > 0 ? r.occupancy_sum / r.frames : 0;
        std::cout << "  | " << group << " | " << name << " | " << r.episodes << " | " << r.frames
                  << " | " << r.light << " | " << r.heavy << " | " << Pct(share) << " | "
                  << Pct(mean) << " |\n";
        csv << group << "," << name << "," << r.episodes << "," << r.frames << "," << r.light << ","
            << r.heavy << "," << share << "," << mean << "\n";
        tasks_json.push_back({{"group", group},
                              {"name", name},
                              {"episodes", r.episodes},
                              {"frames", r.frames},
                              {"light", r.light},
                              {"heavy", r.heavy},
                              {"heavy_share", share},
                              {"mean_occupancy", mean}});
        rows_add_up &= r.light + r.heavy == r.frames;
      }
    };
    emit("task", per_task);
    emit("split", per_split);
    check.That(rows_add_up, "light + heavy = frames in every row");

    const fs::path out(flags.out);
    WriteFileAtomic((out / "per_task.csv").string(), csv.str());
    WriteJsonFile((out / "occupancy_split.json").string(),
                  {{"dataset", data},
                   {"heavy_threshold", heavy_threshold},
                   {"frames", h.frames},
                   {"heavy_frames", heavy},
                   {"light_frames", light},
                   {"heavy_share", heavy_share},
                   {"histogram", h.ToJson()},
                   {"groups", tasks_json},
                   {"max_stored_difference", stored_frames > 0 ? nlohmann::json(max_stored_diff)
                                                               : nlohmann::json(nullptr)}});
    check.That(fs::exists(out / "occupancy_split.json") && fs::exists(out / "per_task.csv"),
               "wrote occupancy_split.json and per_task.csv");
    std::cout
        << "\nWhat this means: the heavy share is the fraction of frames on which an IDM must "
           "infer the arm's pose from a small visible part of it; Table 1 reports every "
           "method on the two groups separately.\n";
    return check.ExitCode();
  });
}

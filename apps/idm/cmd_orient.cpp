// idm orient: image-plane orientation of the visible arm links (from the masks and from
// kinematics) against the DFA direction weights w_t of a predictions file
// (docs/DIAGNOSTICS.md "orient"). Writes orient.csv (per frame) and summary.json.
#include <filesystem>
#include <iomanip>
#include <iostream>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "apps/idm/cli.h"
#include "apps/idm/progress.h"
#include "apps/idm/robot_flags.h"
#include "common/io.h"
#include "datasets/formats/predictions.h"
#include "diagnostics/link_orientation.h"

namespace idm::cli {
namespace {

void PrintRate(const char* label, const nlohmann::json& v) {
  std::cout << label;
  if (v.is_number()) {
    std::cout << std::fixed << std::setprecision(3) << v.get<double>();
  } else {
    std::cout << "n/a";
  }
}

}  // namespace

int RunOrient(int argc, char** argv) {
  CLI::App app(
      "Link orientation vs DFA direction weights: per frame, the orientation of the visible arm "
      "links from the mask (second moments per link segment) and from kinematics (projected link "
      "axes), binned to the model's DFA angles and compared with w_t (orient.csv, summary.json)",
      argv[0]);
  std::string data, pred, out;
  OrientOptions options;
  RobotFlags robot;
  robot.load_meshes = false;  // kinematics only
  app.add_option("--data", data, "dataset root (AgiBot World layout)")->required();
  app.add_option("--pred", pred, "predictions file (idm eval / annotate)")->required();
  app.add_option("--out", out, "output folder")->required();
  app.add_option("--masks", options.dataset.masks, "mask folder name under each episode")
      ->capture_default_str();
  app.add_option("--mask-kind", options.mask_kind,
                 "auto (per episode), ids (link index + 1) or binary (connected components)")
      ->check(CLI::IsMember({"auto", "ids", "binary"}))
      ->capture_default_str();
  app.add_option("--mask-segments", options.mask_segments,
                 "link-ID masks: one segment per arm link (links) or per arm (arms)")
      ->check(CLI::IsMember({"links", "arms"}))
      ->capture_default_str();
  app.add_option("--heavy-threshold", options.heavy_threshold,
                 "occupancy at or below which a frame is heavy")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("--min-pixels", options.min_pixels, "smallest mask segment that counts [px]")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--gripper-raw-open", options.dataset.gripper.raw_open,
                 "raw gripper value meaning open")
      ->capture_default_str();
  app.add_option("--gripper-raw-closed", options.dataset.gripper.raw_closed,
                 "raw gripper value meaning closed")
      ->capture_default_str();
  robot.Add(app);
  return RunApp(app, argc, argv, [&] {
    const RobotModel model = robot.Load();
    const Predictions predictions = ReadPredictions(pred);
    Progress bar("orient", predictions.NumEpisodes(), "episodes");
    int64_t shown = 0;
    const OrientReport report =
        RunOrient(predictions, pred, data, model, options, [&](int64_t done, int64_t) {
          bar.Advance(done - shown);
          shown = done;
        });
    bar.Finish();
    std::filesystem::create_directories(out);
    nlohmann::json summary = report.summary;
    summary["predictions"] = pred;
    summary["robot"] = robot.robot;
    WriteFileAtomic((std::filesystem::path(out) / "orient.csv").string(),
                    OrientFramesCsv(report, predictions));
    WriteJsonFile((std::filesystem::path(out) / "summary.json").string(), summary);
    const nlohmann::json& all = summary["all"];
    std::cout << "orient: " << report.frames.size() << " frames, DFA angles";
    for (double a : report.angles_deg) std::cout << " " << a;
    PrintRate("\n  argmax w_t agrees with the dominant mask orientation: ",
              all["mask"]["agreement"]);
    PrintRate(", with the kinematic one: ", all["kinematics"]["agreement"]);
    PrintRate("\n  circular correlation (mask): ", all["mask"]["circular_correlation"]);
    PrintRate(", (kinematics): ", all["kinematics"]["circular_correlation"]);
    PrintRate("\n  mask vs kinematics dominant bin: ", all["mask_vs_kinematics_agreement"]);
    std::cout << "\n  wrote " << out << "/orient.csv, " << out << "/summary.json\n";
    return kExitOk;
  });
}

}  // namespace idm::cli

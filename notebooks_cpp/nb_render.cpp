// Notebook 6: a prediction-vs-ground-truth render of one frame.
//
// Numbers say how far a prediction is off; a picture says where. This notebook poses the robot
// twice for one eval frame, once with the true joint state (green, translucent) and once with the
// model's prediction (red), renders both arms offscreen with the episode's camera and blends them
// over the video frame (viz/overlay.h ComposeOverlay), next to the frame's mask and a caption
// (ComposePanel), through the pipeline `idm render`, `idm report` and the gallery figures use
// (diagnostics/overlay_pipeline.h). The frame is the one with the largest L1 error among frames
// where the arm is at least 2 % of the image (so there is something to see), i.e. the worst
// visible case.
//
// Reading the picture: where green and red coincide the prediction is right; a red arm off the
// green one shows the joints that are wrong. Under heavy truncation most of the green arm is
// outside the image: the model had to infer it from the part that is visible.
//
// Run: build/bin/nb_render [--data DIR] [--full] [--scale 4] [--out DIR]
#include <opencv2/imgcodecs.hpp>

#include "datasets/formats/episode_source.h"
#include "datasets/formats/predictions.h"
#include "diagnostics/overlay_pipeline.h"
#include "geometry/builtin_robot.h"
#include "libidm/eval/evaluate.h"
#include "libidm/train/trainer.h"
#include "notebooks_cpp/notebook_util.h"
#include "viz/overlay.h"
#include "viz/renderer.h"

using namespace idm;
using namespace idm::notebook;

int main(int argc, char** argv) {
  CLI::App app("Notebook: render prediction vs ground truth over one frame", "nb_render");
  Flags flags;
  AddFlags(app, &flags, "notebook_out/render");
  std::string robot_spec = "builtin";
  int scale = 4;
  app.add_option("--robot", robot_spec, "robot of the dataset: builtin or a URDF path")
      ->capture_default_str();
  app.add_option("--scale", scale, "render at this multiple of the video size")
      ->check(CLI::Range(1, 8))
      ->capture_default_str();
  return RunNotebook(app, flags, argc, argv, [&] {
    Checks check;
    Section("1. Data, a trained StableIDM and its predictions");
    const std::string data = PrepareDataset(flags);
    TrainModel(flags, ConfigFor(flags, "stableidm"), TrainOptionsFor(flags, data), "stableidm");
    const EvalResult eval = EvaluateRun(flags, data, "stableidm");
    const Predictions p = ReadPredictions(eval.predictions_path);
    const int D = p.action_dim;

    Section("2. The frame to show: the worst visible one");
    int64_t row = -1;
    double worst = -1;
    for (int64_t r = 0; r < p.NumFrames(); ++r) {
      if (!p.has_gt[r] || p.occupancy[r] < 0.02f) continue;
      double l1 = 0;
      for (int d = 0; d < D; ++d) l1 += std::abs(p.pred[r * D + d] - p.gt[r * D + d]);
      if (l1 > worst) worst = l1, row = r;
    }
    check.That(row >= 0, "a predicted frame with the arm in view exists");
    if (row < 0) return check.ExitCode();
    const std::string task = p.episode_task[p.episode[row]], id = p.episode_id[p.episode[row]];
    const int frame = p.frame[row];
    std::cout << "  " << task << "/" << id << " frame " << frame << ": occupancy "
              << Pct(p.occupancy[row]) << " % ("
              << (p.occupancy[row] <= eval.metrics.options.heavy_threshold ? "heavy" : "light")
              << "), summed L1 " << Fixed(worst, 3) << "\n";

    Section("3. Pose both arms and render");
    const std::unique_ptr<EpisodeSource> source = OpenDataset(data);
    const EpisodeRef& ref = source->Find(task, id);
    const Episode episode = source->Read(ref);
    const std::vector<cv::Mat> video = source->ReadFrames(ref);
    const std::vector<cv::Mat> masks = source->ReadMasks(ref);
    check.That(episode.camera.has_value(), "the episode has a camera calibration");
    check.That(frame < static_cast<int>(video.size()), "the video holds the frame");
    if (!episode.camera || frame >= static_cast<int>(video.size())) return check.ExitCode();

    // The overlay pipeline (diagnostics/overlay_pipeline.h): both arms posed from the action rows
    // (layout + home pose, FK), rendered with the episode camera at `scale` x the video size.
    const RobotModel robot = LoadRobot(robot_spec);
    const diagnostics::OverlayRobot overlay_robot(robot);
    const std::vector<int>& arm_links = overlay_robot.arm_links();
    diagnostics::PosedArms arms(robot);
    diagnostics::OverlayFrameOptions frame_options;
    frame_options.scale = scale;
    const cv::Mat& image = video[static_cast<size_t>(frame)];
    viz::OffscreenRenderer renderer;
    std::cout << "  renderer: " << renderer.DeviceDescription() << "\n";
    const diagnostics::OverlayFrame drawn = diagnostics::RenderOverlayFrame(
        renderer, overlay_robot, episode.camera->CameraAt(frame), image, p.gt.data() + row * D,
        p.pred.data() + row * D, D, frame_options, &arms);
    const viz::OverlayResult& overlay = drawn.overlay;
    const int gt_px = cv::countNonZero(overlay.gt_id), pred_px = cv::countNonZero(overlay.pred_id);
    std::cout << "  ground-truth arm covers " << gt_px << " px, predicted arm " << pred_px
              << " px of the " << overlay.image.cols << "x" << overlay.image.rows << " render\n";
    check.That(gt_px > 0, "the ground-truth arm is visible in the render");
    check.That(overlay.image.cols == image.cols * scale && overlay.image.rows == image.rows * scale,
               "the overlay has the scaled video size");

    // Per-link origin error between the two poses, for the caption.
    double mean_mm = 0, max_mm = 0;
    for (int l : arm_links) {
      mean_mm += arms.link_error_mm[l] / arm_links.size();
      max_mm = std::max(max_mm, arms.link_error_mm[l]);
    }
    const std::vector<std::string> lines = {
        task + "/" + id + " frame " + std::to_string(frame) + ", model " + p.model,
        "arm link origin error: mean " + Fixed(mean_mm, 1) + " mm, max " + Fixed(max_mm, 1) + " mm",
        "occupancy " + Pct(p.occupancy[row]) + " %, summed L1 " + Fixed(worst, 3)};
    const cv::Mat mask = frame < static_cast<int>(masks.size()) ? masks[frame] : cv::Mat();
    const cv::Mat panel = viz::ComposePanel(overlay.image, mask, lines, nullptr, drawn.options);
    std::cout << "  arm link origin error: mean " << Fixed(mean_mm, 1) << " mm, max "
              << Fixed(max_mm, 1) << " mm\n";

    Section("4. The figure");
    const std::string png = (fs::path(flags.out) / "render.png").string();
    WriteAtomicWith(png, [&](const std::string& tmp) {
      if (!cv::imwrite(tmp, panel)) ThrowInputError(png, "", "a writable PNG", "imwrite failed");
    });
    const cv::Mat back = cv::imread(png, cv::IMREAD_COLOR);
    check.That(!back.empty() && back.cols == panel.cols && back.rows == panel.rows,
               "render.png reads back at " + std::to_string(panel.cols) + "x" +
                   std::to_string(panel.rows));
    WriteJsonFile((fs::path(flags.out) / "render.json").string(), {{"png", png},
                                                                   {"task", task},
                                                                   {"episode", id},
                                                                   {"frame", frame},
                                                                   {"occupancy", p.occupancy[row]},
                                                                   {"l1", worst},
                                                                   {"gt_pixels", gt_px},
                                                                   {"pred_pixels", pred_px},
                                                                   {"mean_link_error_mm", mean_mm},
                                                                   {"max_link_error_mm", max_mm}});
    std::cout << "  wrote " << png
              << " (green: ground truth, red: prediction; mask on the right)\n";
    return check.ExitCode();
  });
}

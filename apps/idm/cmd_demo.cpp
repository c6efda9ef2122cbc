// idm demo: the main job on the built-in default, end to end: renders the built-in robot from its
// head camera (arm pixel occupancy, the basis of the paper's light/heavy split), generates a small
// synthetic truncation benchmark, trains StableIDM briefly, evaluates it (light / heavy / severe
// mask failure), and writes the figures and the HTML failure-case report. Every stage resumes: a
// rerun after a kill continues where it stopped.
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <sstream>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "apps/idm/cli.h"
#include "apps/idm/progress.h"
#include "apps/idm/robot_flags.h"
#include "common/error.h"
#include "common/io.h"
#include "datasets/synth/synth.h"
#include "geometry/action_layout.h"
#include "geometry/builtin_robot.h"
#include "geometry/truncation.h"
#include "libidm/eval/evaluate.h"
#include "libidm/eval/reference.h"
#include "libidm/models/model_factory.h"
#include "libidm/pretrain/pretrain.h"
#include "libidm/train/feature_cache.h"
#include "libidm/train/trainer.h"
#include "viz/renderer.h"

namespace idm::cli {
namespace {

// Link indices of an arm: the subtree below the parent link of its first joint's child.
std::vector<char> ArmLinks(const RobotModel& model, const ArmMapping& arm) {
  std::vector<char> in_arm(model.links().size(), 0);
  if (arm.joints.empty()) return in_arm;
  const int first = model.JointIndex(arm.joints.front());
  for (int l : model.Subtree(model.joints()[first].child_link)) in_arm[l] = 1;
  return in_arm;
}

// Stage 0: the head-camera view of the built-in robot and its arm occupancy, into `out`.
void RenderRobotView(const std::string& out, const std::string& size, const std::string& pose,
                     double heavy_threshold) {
  {
    int width = 0, height = 0;
    ParseSize(size, "--size", &width, &height);
    const RobotModel model = LoadRobot("builtin");
    const ActionLayout layout = DetectActionLayout(model);
    KinematicsData data(model);
    ForwardKinematics(model, ParseConfiguration(model, pose), &data);
    const Camera camera = MakeCamera("head", model, data, width, height);

    viz::OffscreenRenderer renderer;
    viz::RenderScene scene;
    scene.background_rgb = Eigen::Vector3f(0.92f, 0.92f, 0.9f);
    viz::AddRobot(model, data, &scene);
    const viz::RenderResult r = renderer.Render(scene, camera);

    const std::vector<char> left = ArmLinks(model, layout.left),
                            right = ArmLinks(model, layout.right);
    int64_t n_left = 0, n_right = 0, n_robot = 0;
    for (int y = 0; y < r.id.rows; ++y) {
      for (int x = 0; x < r.id.cols; ++x) {
        const int id = r.id.at<uint16_t>(y, x);
        if (id == 0) continue;
        ++n_robot;
        n_left += left[id - 1];
        n_right += right[id - 1];
      }
    }
    const double pixels = static_cast<double>(r.id.rows) * r.id.cols;
    const double occupancy = (n_left + n_right) / pixels;

    std::filesystem::create_directories(out);
    auto write = [&](const std::string& name, const cv::Mat& m) {
      const std::string path = (std::filesystem::path(out) / name).string();
      WriteAtomicWith(path, [&](const std::string& tmp) { cv::imwrite(tmp, m); });
      return path;
    };
    write("rgb.png", r.rgb);
    write("mask.png", r.id);
    write("depth.tiff", r.depth);
    SaveCameraJson(camera, (std::filesystem::path(out) / "camera.json").string());
    nlohmann::json summary = {{"robot", model.source()},
                              {"pose", pose},
                              {"size", {width, height}},
                              {"renderer", renderer.DeviceDescription()},
                              {"occupancy", occupancy},
                              {"occupancy_left_arm", n_left / pixels},
                              {"occupancy_right_arm", n_right / pixels},
                              {"occupancy_all_robot", n_robot / pixels},
                              {"heavy_threshold", heavy_threshold},
                              {"truncation", occupancy > heavy_threshold ? "light" : "heavy"}};
    WriteJsonFile((std::filesystem::path(out) / "summary.json").string(), summary);

    std::cout << std::fixed << std::setprecision(2) << "built-in robot, pose '" << pose
              << "', head camera " << width << "x" << height << " (" << renderer.DeviceDescription()
              << ")\n"
              << "arm pixel occupancy " << 100 * occupancy << "% (left " << 100 * n_left / pixels
              << "%, right " << 100 * n_right / pixels << "%) -> "
              << summary["truncation"].get<std::string>() << " truncation (threshold "
              << 100 * heavy_threshold << "%)\n"
              << "wrote " << out << "/{rgb.png, mask.png, depth.tiff, camera.json, summary.json}\n";
  }
}

// Runs another command of the table (figures, report) with `args`.
int RunCommand(const std::string& name, std::vector<std::string> args) {
  for (const auto& c : Commands()) {
    if (c.name != name) continue;
    args.insert(args.begin(), "idm " + name);
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    return c.run(static_cast<int>(argv.size()), argv.data());
  }
  ThrowInputError("idm demo", name, "a command of this build", "missing");
}

void Stage(int i, int n, const std::string& what) {
  std::cout << "\n[" << i << "/" << n << "] " << what << std::endl;
}

}  // namespace

int RunDemo(int argc, char** argv) {
  CLI::App app(
      "The main job on the built-in default: render the robot, generate a synthetic truncation "
      "benchmark, pretrain the encoder on its masks, train StableIDM from the cached features, "
      "evaluate beside the constant predictor, write figures and the HTML report",
      argv[0]);
  std::string out = "demo_out", size = "640x480", pose = "home", data_size = "64x64";
  std::string model = "stableidm";
  double heavy_threshold = kHeavyOccupancyThreshold, epochs = 6;
  int episodes = 200, pretrain_epochs = 3, steps = 0, threads = 0;
  bool render_only = false, quick = false;
  app.add_option("--out", out, "output folder (a rerun resumes there)")->capture_default_str();
  app.add_option("--size", size, "robot view image size WxH")->capture_default_str();
  app.add_option("--q", pose, "robot view pose: named pose or values")->capture_default_str();
  app.add_option("--heavy-threshold", heavy_threshold,
                 "occupancy at or below which a frame counts as heavily truncated")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("--episodes", episodes, "synthetic episodes (80/20 train/eval)")
      ->capture_default_str();
  app.add_option("--data-size", data_size,
                 "synthetic image size WxH, also the encoder's and model's input (multiples of 8)")
      ->capture_default_str();
  app.add_option("--model", model, "model to train (a name of idm train --model)")
      ->capture_default_str();
  app.add_option("--pretrain-epochs", pretrain_epochs, "epochs of idm pretrain")
      ->capture_default_str();
  app.add_option("--epochs", epochs, "training budget in passes over the training windows")
      ->capture_default_str();
  app.add_option("--steps", steps, "training steps instead of --epochs (0 = use --epochs)")
      ->capture_default_str();
  app.add_option("--threads", threads, "torch threads (0 = default)")->capture_default_str();
  app.add_flag("--render-only", render_only, "only the robot view (stage 1)");
  app.add_flag("--quick", quick,
               "smoke run in seconds: 6 episodes at 32x32, a tiny model, a few steps (numbers "
               "mean nothing)");
  return RunApp(app, argc, argv, [&] {
    namespace fs = std::filesystem;
    const int n = render_only ? 1 : 7;
    Stage(1, n, "robot view: the built-in robot from its head camera");
    RenderRobotView((fs::path(out) / "robot").string(), size, pose, heavy_threshold);
    if (render_only) return kExitOk;

    if (quick) {
      episodes = 6;
      data_size = "32x32";
      pretrain_epochs = 1;
      steps = 6;
    }
    const std::string data = (fs::path(out) / "data").string();
    const std::string encoder = (fs::path(out) / "encoder" / "encoder.pt").string();
    const std::string run = (fs::path(out) / "run").string();
    const std::string eval = (fs::path(out) / "eval").string();
    const std::string constant = (fs::path(out) / "eval_constant").string();
    const std::string figures = (fs::path(out) / "figures").string();
    const std::string report = (fs::path(out) / "report").string();

    Stage(2, n,
          "synthetic truncation benchmark: " + std::to_string(episodes) + " episodes at " +
              data_size);
    SynthOptions so;
    so.out = data;
    so.episodes = episodes;
    so.tasks = std::min(episodes, 10);
    so.heavy_threshold = heavy_threshold;
    ParseSize(data_size, "--data-size", &so.width, &so.height);
    so.Check();
    {
      Progress bar("synth", so.episodes, "episodes");
      int64_t shown = 0;
      const SynthSummary s = ::idm::RunSynth(so, [&](int64_t done, int64_t) {
        bar.Advance(done - shown);
        shown = done;
      });
      bar.Finish();
      std::cout << s.frames << " frames, heavy truncation in " << std::fixed << std::setprecision(1)
                << 100 * s.heavy_fraction << "% of them\n";
    }

    Stage(3, n,
          "pretrain the encoder on arm-part segmentation of the train split (" +
              std::to_string(pretrain_epochs) + " epochs; no joint labels)");
    PretrainOptions po;
    po.data = data;
    po.out = encoder;
    po.width = so.width;
    po.height = so.height;
    po.epochs = pretrain_epochs;
    po.threads = threads;
    po.resume = fs::exists(encoder + ".work");
    if (quick) po.channels = 16;
    {
      fs::create_directories(fs::path(encoder).parent_path());
      LazyProgress bar("pretrain", "steps");
      PretrainCallbacks cb;
      cb.on_step = [&](int step, int total, double) { bar.Update(step, total); };
      const PretrainResult r = Pretrain(po, cb);
      bar.Finish();
      std::cout << "validation mean IoU " << std::setprecision(3) << r.mean_iou << " (raw), "
                << r.mean_iou_masked << " (masked); " << r.figure_path << "\n";
    }

    ModelConfig config = MakePresetConfig(model, quick ? "tiny" : "cpu");
    UseFrozenEncoder(&config, encoder);
    TrainOptions to;
    to.data = data;
    to.threads = threads;
    to.window_stride = 4;  // every frame is still supervised (K = 8 positions per window)
    if (steps > 0) {
      to.steps = steps;
    } else {
      to.epochs = epochs;
    }
    to.warmup_steps = quick ? 1 : 50;
    to.batch_size = quick ? 2 : 16;
    to.checkpoint_every = quick ? 3 : 200;
    Stage(4, n,
          "train " + model + " from the cached features of the frozen encoder (" +
              (steps > 0 ? std::to_string(steps) + " steps" : ToString(epochs) + " epochs") + ")");
    std::cout << MakeModel(config).Summary() << "\n";
    {
      LazyProgress bar("train", "steps");
      TrainCallbacks cb;
      cb.on_step = [&](int step, int total, double) { bar.Update(step, total); };
      const TrainResult r = Train(config, to, run, /*resume=*/true, cb);
      bar.Finish();
      std::cout << "final loss " << r.final_loss << " after " << r.steps_done << " steps\n";
    }

    Stage(5, n, "evaluate on the eval split, beside the constant predictor (mean training pose)");
    EvalOptions eo;
    eo.run = run;
    eo.data = data;
    eo.out = eval;
    eo.threads = threads;
    eo.metrics.heavy_threshold = heavy_threshold;
    LazyProgress eval_bar("eval", "episodes");
    const EvalResult er =
        Evaluate(eo, [&](int64_t done, int64_t total) { eval_bar.Update(done, total); });
    eval_bar.Finish();
    ReferenceOptions ro;
    ro.data = data;
    ro.out = constant;
    ro.metrics = eo.metrics;
    const EvalResult cr = EvaluateConstantReference(ro);

    Stage(6, n, "figures");
    if (RunCommand("figures", {"--eval", eval, constant, "--data", data, "--out", figures}) !=
        kExitOk) {
      ThrowInputError("idm demo", "figures", "idm figures to succeed", "a failure (see above)");
    }
    Stage(7, n, "HTML failure-case report");
    if (RunCommand("report", {"--eval", eval, "--eval", constant, "--data", data, "--figures",
                              figures, "--out", report}) != kExitOk) {
      ThrowInputError("idm demo", "report", "idm report to succeed", "a failure (see above)");
    }

    std::cout << "\n" << model << " (trained):\n" << MetricsTable(er.metrics);
    std::cout << "\nconstant predictor (the floor):\n" << MetricsTable(cr.metrics);
    const auto ratio = [](const SubsetMetrics& m, const SubsetMetrics& c) {
      if (m.frames == 0 || c.frames == 0 || !(c.l1 > 0)) return std::string("n/a");
      std::ostringstream r;
      r << std::fixed << std::setprecision(2) << m.l1 / c.l1 << "x";
      return r.str();
    };
    std::cout << "\ndistance of " << model << " / constant: light "
              << ratio(er.metrics.light, cr.metrics.light) << ", heavy "
              << ratio(er.metrics.heavy, cr.metrics.heavy) << ", heavy-visible "
              << ratio(er.metrics.heavy_visible, cr.metrics.heavy_visible) << ", absent "
              << ratio(er.metrics.absent, cr.metrics.absent) << "\n";
    if (quick) std::cout << "(--quick: a smoke run; these numbers mean nothing)\n";
    std::cout << "report: " << (fs::absolute(report) / "index.html").string() << "\n";
    return kExitOk;
  });
}

}  // namespace idm::cli

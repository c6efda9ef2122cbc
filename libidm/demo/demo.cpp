#include "libidm/demo/demo.h"

#include <filesystem>
#include <iomanip>
#include <ostream>
#include <sstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "common/error.h"
#include "common/io.h"
#include "datasets/synth/synth.h"
#include "geometry/action_layout.h"
#include "geometry/builtin_robot.h"
#include "libidm/eval/evaluate.h"
#include "libidm/eval/reference.h"
#include "libidm/models/model_factory.h"
#include "libidm/pretrain/pretrain.h"
#include "libidm/train/feature_cache.h"
#include "libidm/train/trainer.h"
#include "viz/renderer.h"

namespace idm {
namespace {

namespace fs = std::filesystem;

// Link indices of an arm: the subtree below the parent link of its first joint's child.
std::vector<char> ArmLinks(const RobotModel& model, const ArmMapping& arm) {
  std::vector<char> in_arm(model.links().size(), 0);
  if (arm.joints.empty()) return in_arm;
  const int first = model.JointIndex(arm.joints.front());
  for (int l : model.Subtree(model.joints()[first].child_link)) in_arm[l] = 1;
  return in_arm;
}

// Stage 1: the head-camera view of the built-in robot and its arm occupancy, into `out`.
void RenderRobotView(const std::string& out, const DemoOptions& o, std::ostream& log) {
  const int width = o.width, height = o.height;
  const std::string& pose = o.pose;
  const double heavy_threshold = o.heavy_threshold;
  const RobotModel model = LoadRobot("builtin");
  const ActionLayout layout = DetectActionLayout(model);
  KinematicsData data(model);
  ForwardKinematics(model, ParseConfiguration(model, pose), &data);
  Camera camera = BuiltinHeadCamera(width, height);
  camera.Attach(model, data);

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

  fs::create_directories(out);
  auto write = [&](const std::string& name, const cv::Mat& m) {
    const std::string path = (fs::path(out) / name).string();
    WriteAtomicWith(path, [&](const std::string& tmp) { cv::imwrite(tmp, m); });
    return path;
  };
  write("rgb.png", r.rgb);
  write("mask.png", r.id);
  write("depth.tiff", r.depth);
  SaveCameraJson(camera, (fs::path(out) / "camera.json").string());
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
  WriteJsonFile((fs::path(out) / "summary.json").string(), summary);

  log << std::fixed << std::setprecision(2) << "built-in robot, pose '" << pose << "', head camera "
      << width << "x" << height << " (" << renderer.DeviceDescription() << ")\n"
      << "arm pixel occupancy " << 100 * occupancy << "% (left " << 100 * n_left / pixels
      << "%, right " << 100 * n_right / pixels << "%) -> "
      << summary["truncation"].get<std::string>() << " truncation (threshold "
      << 100 * heavy_threshold << "%)\n"
      << "wrote " << out << "/{rgb.png, mask.png, depth.tiff, camera.json, summary.json}\n";
}

}  // namespace

void RunDemo(const DemoOptions& options, const DemoHooks& hooks, std::ostream& log) {
  DemoOptions o = options;
  const auto progress = [&](const std::string& label, const std::string& unit) {
    return [&hooks, label, unit](int64_t done, int64_t total) {
      if (hooks.progress) hooks.progress(label, unit, done, total);
    };
  };
  const int n = o.render_only ? 1 : 8;
  const auto stage = [&](int i, const std::string& what) {
    log << "\n[" << i << "/" << n << "] " << what << std::endl;
  };
  stage(1, "robot view: the built-in robot from its head camera");
  RenderRobotView((fs::path(o.out) / "robot").string(), o, log);
  if (o.render_only) return;

  if (o.quick) {
    o.episodes = 6;
    o.data_width = o.data_height = 32;
    o.pretrain_epochs = 1;
    o.steps = 6;
  }
  const std::string data = (fs::path(o.out) / "data").string();
  const std::string encoder = (fs::path(o.out) / "encoder" / "encoder.pt").string();
  const std::string run = (fs::path(o.out) / "run").string();
  const std::string eval = (fs::path(o.out) / "eval").string();
  const std::string constant = (fs::path(o.out) / "eval_constant").string();
  const std::string figures = (fs::path(o.out) / "figures").string();
  const std::string report = (fs::path(o.out) / "report").string();

  stage(2, "synthetic truncation benchmark: " + std::to_string(o.episodes) + " episodes at " +
               std::to_string(o.data_width) + "x" + std::to_string(o.data_height));
  SynthOptions so;
  so.out = data;
  so.episodes = o.episodes;
  so.tasks = std::min(o.episodes, 10);
  so.heavy_threshold = o.heavy_threshold;
  so.width = o.data_width;
  so.height = o.data_height;
  so.Check();
  {
    const SynthSummary s = ::idm::RunSynth(so, progress("synth", "episodes"));
    log << s.frames << " frames, heavy truncation in " << std::fixed << std::setprecision(1)
        << 100 * s.heavy_fraction << "% of them\n";
  }

  stage(3, "pretrain the encoder on arm-part segmentation of the train split (" +
               std::to_string(o.pretrain_epochs) + " epochs; no joint labels)");
  PretrainOptions po;
  po.data = data;
  po.out = encoder;
  po.width = so.width;
  po.height = so.height;
  po.epochs = o.pretrain_epochs;
  po.threads = o.threads;
  po.resume = fs::exists(encoder + ".work");
  if (o.quick) po.channels = 16;
  {
    fs::create_directories(fs::path(encoder).parent_path());
    PretrainCallbacks cb;
    const auto bar = progress("pretrain", "steps");
    cb.on_step = [&](int step, int total, double) { bar(step, total); };
    const PretrainResult r = Pretrain(po, cb);
    log << "validation mean IoU " << std::setprecision(3) << r.mean_iou << " (raw), "
        << r.mean_iou_masked << " (masked); " << r.figure_path << "\n";
  }

  ModelConfig config = MakePresetConfig(o.model, o.quick ? "tiny" : "cpu");
  UseFrozenEncoder(&config, encoder);
  TrainOptions to;
  to.data = data;
  to.threads = o.threads;
  to.window_stride = 4;  // every frame is still supervised (K = 8 positions per window)
  if (o.steps > 0) {
    to.steps = o.steps;
  } else {
    to.epochs = o.epochs;
  }
  to.warmup_steps = o.quick ? 1 : 50;
  to.batch_size = o.quick ? 2 : 16;
  to.checkpoint_every = o.quick ? 3 : 200;
  stage(4, "train " + o.model + " from the cached features of the frozen encoder (" +
               (o.steps > 0 ? std::to_string(o.steps) + " steps" : ToString(o.epochs) + " epochs") +
               ")");
  log << MakeModel(config).Summary() << "\n";
  {
    TrainCallbacks cb;
    const auto bar = progress("train", "steps");
    cb.on_step = [&](int step, int total, double) { bar(step, total); };
    const TrainResult r = Train(config, to, run, /*resume=*/true, cb);
    log << "final loss " << r.final_loss << " after " << r.steps_done << " steps\n";
  }

  stage(5, "evaluate on the eval split, beside the constant predictor (mean training pose)");
  EvalOptions eo;
  eo.run = run;
  eo.data = data;
  eo.out = eval;
  eo.threads = o.threads;
  eo.metrics.heavy_threshold = o.heavy_threshold;
  const EvalResult er = Evaluate(eo, progress("eval", "episodes"));
  ReferenceOptions ro;
  ro.data = data;
  ro.out = constant;
  ro.metrics = eo.metrics;
  const EvalResult cr = EvaluateConstantReference(ro);

  stage(6, "figures");
  if (hooks.figures && !hooks.figures(eval, constant, data, figures)) {
    ThrowInputError("idm demo", "figures", "idm figures to succeed", "a failure (see above)");
  }
  stage(7, "open-loop replay in MuJoCo: task success of the ground truth (the control), " +
               o.model + " and the constant predictor");
  std::vector<std::string> replays;
  if (hooks.replay) {
    const fs::path dir = fs::path(o.out) / "replay";
    for (const auto& [name, source] : std::vector<std::pair<std::string, std::string>>{
             {"ground_truth", ""}, {"model", eval}, {"constant", constant}}) {
      replays.push_back((dir / name).string());
      if (!hooks.replay(data, source, replays.back())) {
        ThrowInputError("idm demo", "replay", "idm replay to succeed", "a failure (see above)");
      }
    }
  } else {
    log << "skipped (no replay hook)\n";
  }
  stage(8, "HTML failure-case report");
  if (hooks.report && !hooks.report(eval, constant, data, figures, replays, report)) {
    ThrowInputError("idm demo", "report", "idm report to succeed", "a failure (see above)");
  }

  log << "\n" << o.model << " (trained):\n" << MetricsTable(er.metrics);
  log << "\nconstant predictor (the floor):\n" << MetricsTable(cr.metrics);
  const auto ratio = [](const SubsetMetrics& m, const SubsetMetrics& c) {
    if (m.frames == 0 || c.frames == 0 || !(c.l1 > 0)) return std::string("n/a");
    std::ostringstream r;
    r << std::fixed << std::setprecision(2) << m.l1 / c.l1 << "x";
    return r.str();
  };
  log << "\ndistance of " << o.model << " / constant: light "
      << ratio(er.metrics.light, cr.metrics.light) << ", heavy "
      << ratio(er.metrics.heavy, cr.metrics.heavy) << ", heavy-visible "
      << ratio(er.metrics.heavy_visible, cr.metrics.heavy_visible) << ", absent "
      << ratio(er.metrics.absent, cr.metrics.absent) << "\n";
  if (o.quick) log << "(--quick: a smoke run; these numbers mean nothing)\n";
  log << "report: " << (fs::absolute(report) / "index.html").string() << "\n";
}

}  // namespace idm

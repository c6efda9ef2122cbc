// Notebook 4: do the DFA direction weights follow the orientation of the visible links?
//
// StableIDM's Directional Feature Aggregation looks at the (masked) feature grid along A fixed
// image directions theta_k = k * 180 / A and mixes them with weights w_t = softmax(U g_t / tau)
// predicted from the frame. The paper's claim is that w_t points along the arm links that are
// visible: when a truncated arm enters the image as a diagonal stripe, the 45-degree direction
// should get the largest weight. This notebook measures that on an eval's predictions file, which
// stores w_t for every frame.
//
// Two reference orientations per frame (diagnostics/link_orientation.h):
//   * mask: the major axis of each link's pixels in the link-ID mask (second moments);
//   * kinematics: each arm link's axis, posed by forward kinematics of the true joint state and
//     projected through the episode camera (geometry/orientation_stats.h ProjectLinkAxes).
// Each is binned to the model's DFA angles (dominant bin, axial mean). We then ask how often the
// argmax of w_t is the dominant bin (chance: 1 / A), the axial circular correlation between the
// weighted mean angle of w_t and the reference angle, and the table of mean w_t given the
// dominant bin (a diagonal-heavy table = the weights follow the links).
//
// Run: build/bin/nb_dfa_orientation [--data DIR] [--full] [--out DIR]
#include <numeric>

#include "datasets/formats/predictions.h"
#include "diagnostics/link_orientation.h"
#include "geometry/builtin_robot.h"
#include "geometry/orientation_stats.h"
#include "libidm/eval/evaluate.h"
#include "libidm/train/trainer.h"
#include "notebooks_cpp/notebook_util.h"

using namespace idm;
using namespace idm::notebook;

namespace {

std::string Rate(const nlohmann::json& v) {
  return v.is_number() ? Fixed(v.get<double>(), 3) : std::string("n/a");
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("Notebook: DFA direction weights vs visible link orientation", "nb_dfa_orientation");
  Flags flags;
  AddFlags(app, &flags, "notebook_out/dfa_orientation");
  std::string robot_spec = "builtin";
  app.add_option("--robot", robot_spec, "robot of the dataset: builtin or a URDF path")
      ->capture_default_str();
  return RunNotebook(app, flags, argc, argv, [&] {
    Checks check;
    Section("1. Data, a trained StableIDM and its predictions");
    const std::string data = PrepareDataset(flags);
    TrainModel(flags, ConfigFor(flags, "stableidm"), TrainOptionsFor(flags, data), "stableidm");
    const EvalResult eval = EvaluateRun(flags, data, "stableidm");
    const Predictions pred = ReadPredictions(eval.predictions_path);
    std::cout << "  " << pred.NumFrames() << " predicted frames, DFA angles:";
    for (double a : pred.dfa_angles_deg) std::cout << " " << a;
    std::cout << " deg\n";
    const int A = pred.NumAngles();
    check.That(A > 0, "the predictions file stores DFA weights (A = " + std::to_string(A) + ")");
    if (A == 0) return check.ExitCode();

    Section("2. Link orientation per frame (mask and kinematics)");
    const RobotModel robot = LoadRobot(robot_spec);
    OrientOptions options;
    const OrientReport report = RunOrient(pred, eval.predictions_path, data, robot, options);
    check.That(static_cast<int64_t>(report.frames.size()) == pred.NumFrames(),
               "every predicted frame was analysed (" + std::to_string(report.frames.size()) + ")");
    check.That(report.angles_deg == pred.dfa_angles_deg, "the analysis uses the model's angles");

    // Recompute the headline numbers from the per-frame results with the axial statistics of
    // geometry/orientation_stats.h, as a researcher would from orient.csv.
    int64_t with_kin = 0, agree_kin = 0, bad_weights = 0;
    std::vector<double> kin_angle, weight_angle, diff;
    for (const OrientFrame& f : report.frames) {
      const double sum = std::accumulate(f.weights.begin(), f.weights.end(), 0.0);
      bad_weights += std::abs(sum - 1.0) > 1e-3;
      if (f.kinematics.dominant_bin < 0 || f.weight_argmax < 0) continue;
      ++with_kin;
      agree_kin += f.kinematics.dominant_bin == f.weight_argmax;
      kin_angle.push_back(f.kinematics.mean.angle_deg);
      weight_angle.push_back(f.weight_mean.angle_deg);
      diff.push_back(AxialDifferenceDeg(f.kinematics.mean.angle_deg, f.weight_mean.angle_deg));
    }
    check.That(bad_weights == 0, "every w_t sums to 1");
    check.That(with_kin > 0,
               "frames with a visible arm link (kinematics): " + std::to_string(with_kin));
    const nlohmann::json& all = report.summary["all"];
    const double my_agree = with_kin > 0 ? static_cast<double>(agree_kin) / with_kin : 0.0;
    check.That(all["kinematics"]["agreement"].is_number() &&
                   std::abs(all["kinematics"]["agreement"].get<double>() - my_agree) < 1e-12,
               "recomputed agreement equals the summary's (" + Fixed(my_agree, 3) + ")");
    const double corr = AxialCircularCorrelation(weight_angle, kin_angle);
    const double mean_diff =
        diff.empty() ? 0.0 : std::accumulate(diff.begin(), diff.end(), 0.0) / diff.size();

    Section("3. Agreement of argmax w_t with the link orientation");
    std::cout << "  chance level (uniform over A = " << A << " bins): " << Fixed(1.0 / A, 3)
              << "\n  | subset | frames | mask agreement | kinematic agreement | corr. (mask) | "
                 "corr. (kin.) | mask vs kin. |\n  |---|---:|---:|---:|---:|---:|---:|\n";
    for (const char* subset : {"all", "light", "heavy"}) {
      const nlohmann::json& s = report.summary[subset];
      std::cout << "  | " << subset << " | " << s["frames"].get<int64_t>() << " | "
                << Rate(s["mask"]["agreement"]) << " | " << Rate(s["kinematics"]["agreement"])
                << " | " << Rate(s["mask"]["circular_correlation"]) << " | "
                << Rate(s["kinematics"]["circular_correlation"]) << " | "
                << Rate(s["mask_vs_kinematics_agreement"]) << " |\n";
    }
    std::cout << "  mean axial difference between the w_t-weighted angle and the kinematic link "
                 "angle: "
              << Fixed(mean_diff, 1) << " deg (0 = aligned, 45 = unrelated on average, 90 max)\n"
              << "  axial circular correlation (recomputed): "
              << (std::isfinite(corr) ? Fixed(corr, 3) : std::string("n/a (constant sample)"))
              << "\n";
    check.That(mean_diff >= 0 && mean_diff <= 90, "axial differences lie in [0, 90] deg");

    Section("4. Mean w_t given the dominant kinematic bin (rows: link bin, columns: w_t bin)");
    const nlohmann::json& table = all["kinematics"]["mean_weight_given_dominant"];
    const nlohmann::json& counts = all["kinematics"]["dominant_counts"];
    std::cout << "  | link bin | frames |";
    for (double a : report.angles_deg) std::cout << " w(" << a << ") |";
    std::cout << "\n  |---|---:|" << std::string(static_cast<size_t>(A) * 5, '-') << "\n";
    bool rows_sum_to_one = true;
    for (int d = 0; d < A; ++d) {
      std::cout << "  | " << report.angles_deg[d] << " deg | " << counts[d].get<int64_t>() << " |";
      double sum = 0;
      for (int k = 0; k < A; ++k) {
        const nlohmann::json& v = table[d][k];
        std::cout << " " << (v.is_number() ? Fixed(v.get<double>(), 3) : std::string("-")) << " |";
        if (v.is_number()) sum += v.get<double>();
      }
      std::cout << "\n";
      if (counts[d].get<int64_t>() > 0) rows_sum_to_one &= std::abs(sum - 1.0) < 1e-3;
    }
    check.That(rows_sum_to_one, "each populated row of the table is a distribution (sums to 1)");

    const fs::path out(flags.out);
    nlohmann::json summary = report.summary;
    summary["predictions"] = eval.predictions_path;
    summary["recomputed"] = {
        {"kinematic_agreement", my_agree},
        {"mean_axial_difference_deg", mean_diff},
        {"circular_correlation",
         std::isfinite(corr) ? nlohmann::json(corr) : nlohmann::json(nullptr)}};
    WriteJsonFile((out / "orient_summary.json").string(), summary);
    WriteFileAtomic((out / "orient.csv").string(), OrientFramesCsv(report, pred));
    check.That(fs::exists(out / "orient.csv"), "wrote orient.csv and orient_summary.json");
    std::cout << "\nHow to read it: agreement well above " << Fixed(1.0 / A, 2)
              << " and a diagonal-heavy table mean the direction weights track the visible links."
              << (flags.Tiny() ? " In tiny mode the model has trained a few steps, so w_t is "
                                 "still close to uniform and agreement near chance is expected."
                               : "")
              << "\n";
    return check.ExitCode();
  });
}

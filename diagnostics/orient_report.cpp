// AnalyzeOrient: `idm orient` (diagnostics/orient_report.h).
#include "diagnostics/orient_report.h"

#include <filesystem>
#include <iomanip>

#include "common/error.h"
#include "common/io.h"
#include "common/output_lock.h"
#include "datasets/formats/predictions.h"
#include "geometry/builtin_robot.h"

namespace idm::diagnostics {
namespace {

void PrintRate(std::ostream& os, const char* label, const nlohmann::json& v) {
  os << label;
  if (v.is_number()) {
    os << std::fixed << std::setprecision(3) << v.get<double>();
  } else {
    os << "n/a";
  }
}

void PrintSummary(std::ostream& os, const std::string& out, const OrientReport& report) {
  const std::ios::fmtflags flags = os.flags();
  const std::streamsize precision = os.precision();
  const nlohmann::json& all = report.summary["all"];
  os << "orient: " << report.frames.size() << " frames, DFA angles";
  for (double a : report.angles_deg) os << " " << a;
  // Agreement of argmax w_t with each estimate's dominant bin, and what the marginals give.
  for (const char* estimate : {"mask", "kinematics"}) {
    const nlohmann::json& e = all[estimate];
    os << "\n  argmax w_t vs the dominant " << estimate << " bin:";
    PrintRate(os, " agreement ", e["agreement"]);
    PrintRate(os, " vs chance ", e["chance_agreement"]);
    PrintRate(os, ", kappa ", e["kappa"]);
  }
  const nlohmann::json& w = all["dfa_weights"];
  PrintRate(os, "\n  w_t normalised entropy: mean ", w["w_entropy_mean"]);
  PrintRate(os, ", median ", w["w_entropy_median"]);
  PrintRate(os, "; one-hot (max w > 0.99) share ", w["w_one_hot_share"]);
  os << std::defaultfloat << std::setprecision(6) << "\n  frames per argmax w_t:";
  const nlohmann::json& counts = w["w_dominant_counts"];
  for (size_t k = 0; k < counts.size() && k < report.angles_deg.size(); ++k)
    os << (k ? ", " : " ") << report.angles_deg[k] << " deg " << counts[k].get<int64_t>();
  PrintRate(os, "\n  circular correlation (mask): ", all["mask"]["circular_correlation"]);
  PrintRate(os, ", (kinematics): ", all["kinematics"]["circular_correlation"]);
  PrintRate(os, "\n  mask vs kinematics dominant bin: ", all["mask_vs_kinematics_agreement"]);
  os << "\n  wrote " << out << "/orient.csv, " << out << "/summary.json\n";
  os.flags(flags);
  os.precision(precision);
}

}  // namespace

OrientReport AnalyzeOrient(const OrientReportOptions& o) {
  if (o.out.empty()) ThrowInputError("orient options", "out", "an output folder", "none");
  const OutputLock lock(o.out, o.job);  // one job per output folder
  RemoveTemporaries(o.out);

  const RobotModel model = o.load_robot ? o.load_robot() : LoadRobot("builtin");
  const Predictions predictions = ReadPredictions(o.pred);
  if (o.progress) o.progress(0, predictions.NumEpisodes());
  OrientReport report = RunOrient(predictions, o.pred, o.data, model, o.orient, o.progress);
  report.summary["predictions"] = o.pred;
  report.summary["robot"] = o.robot;
  const std::filesystem::path dir(o.out);
  WriteFileAtomic((dir / "orient.csv").string(), OrientFramesCsv(report, predictions));
  WriteJsonFile((dir / "summary.json").string(), report.summary);
  if (o.log) PrintSummary(*o.log, o.out, report);
  return report;
}

}  // namespace idm::diagnostics

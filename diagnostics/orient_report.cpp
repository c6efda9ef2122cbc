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
  PrintRate(os,
            "\n  argmax w_t agrees with the dominant mask orientation: ", all["mask"]["agreement"]);
  PrintRate(os, ", with the kinematic one: ", all["kinematics"]["agreement"]);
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

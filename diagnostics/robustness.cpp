#include "diagnostics/robustness.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <set>
#include <sstream>

#include "common/error.h"
#include "common/io.h"
#include "diagnostics/figure_common.h"

namespace fs = std::filesystem;

namespace idm::diagnostics {

using namespace detail;
using viz::DataBlock;
using viz::GnuplotQuote;

namespace {

// "warp-s0.5" -> ("warp", 0.5); "s0" -> ("", 0). False for other names.
bool ParsePointDir(const std::string& name, std::string* kind, double* severity) {
  std::string sev;
  if (name.rfind("s", 0) == 0 && name.find('-') == std::string::npos) {
    *kind = "";
    sev = name.substr(1);
  } else {
    const size_t dash = name.rfind("-s");
    if (dash == std::string::npos || dash == 0) return false;
    *kind = name.substr(0, dash);
    sev = name.substr(dash + 2);
  }
  if (sev.empty()) return false;
  char* end = nullptr;
  *severity = std::strtod(sev.c_str(), &end);
  if (end == nullptr || *end != '\0' || !std::isfinite(*severity)) return false;
  return kind->empty() ? *severity == 0 : *severity > 0;
}

std::string LabelOf(const std::string& method,
                    const std::vector<std::pair<std::string, std::string>>& labels) {
  for (const auto& [m, l] : labels) {
    if (m == method) return l;
  }
  return method;
}

std::vector<std::string> Kinds(const std::vector<RobustnessPoint>& points) {
  std::set<std::string> k;
  for (const RobustnessPoint& p : points) {
    if (!p.kind.empty()) k.insert(p.kind);
  }
  return {k.begin(), k.end()};
}

std::vector<std::string> Methods(const std::vector<RobustnessPoint>& points,
                                 const std::vector<std::string>& order) {
  std::set<std::string> all;
  for (const RobustnessPoint& p : points) all.insert(p.method);
  std::vector<std::string> out;
  for (const std::string& m : order) {
    if (all.count(m) && std::find(out.begin(), out.end(), m) == out.end()) out.push_back(m);
  }
  for (const std::string& m : all) {
    if (std::find(out.begin(), out.end(), m) == out.end()) out.push_back(m);
  }
  return out;
}

// The points of (method, kind) by severity, the shared severity-0 point first when present.
std::vector<const RobustnessPoint*> Curve(const std::vector<RobustnessPoint>& points,
                                          const std::string& method, const std::string& kind) {
  std::vector<const RobustnessPoint*> c;
  for (const RobustnessPoint& p : points) {
    if (p.method == method && (p.kind == kind || p.kind.empty())) c.push_back(&p);
  }
  std::sort(c.begin(), c.end(), [](const RobustnessPoint* a, const RobustnessPoint* b) {
    return a->severity < b->severity;
  });
  return c;
}

std::string Num(double v, int precision) {
  if (!std::isfinite(v)) return "–";
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(precision);
  os << v;
  return os.str();
}

std::string CellOf(const MetricValues& m) {
  if (m.frames == 0) return "–";
  return Num(100 * m.acc, 1) + " / " + Num(m.l1, 3);
}

}  // namespace

std::vector<RobustnessPoint> LoadRobustness(const std::string& root) {
  std::vector<RobustnessPoint> points;
  std::error_code ec;
  if (!fs::is_directory(root, ec)) return points;
  for (const auto& d : fs::directory_iterator(root)) {
    std::string kind;
    double severity = 0;
    if (!d.is_directory() || !ParsePointDir(d.path().filename().string(), &kind, &severity)) {
      continue;
    }
    for (const auto& m : fs::directory_iterator(d.path())) {
      const fs::path metrics = m.path() / "metrics.json";
      if (!m.is_directory() || !fs::exists(metrics, ec)) continue;
      RobustnessPoint p;
      p.method = m.path().filename().string();
      p.kind = kind;
      p.severity = severity;
      p.metrics = MetricsFromJson(ReadJsonFile(metrics.string()), metrics.string());
      points.push_back(std::move(p));
    }
  }
  std::sort(points.begin(), points.end(), [](const RobustnessPoint& a, const RobustnessPoint& b) {
    if (a.kind != b.kind) return a.kind < b.kind;
    if (a.severity != b.severity) return a.severity < b.severity;
    return a.method < b.method;
  });
  return points;
}

Figure RobustnessFigure(const std::vector<RobustnessPoint>& points,
                        const std::optional<EvalMetrics>& constant,
                        const std::vector<std::pair<std::string, std::string>>& labels,
                        const std::vector<std::string>& order) {
  Figure fig;
  const std::vector<std::string> kinds = Kinds(points);
  const std::vector<std::string> methods = Methods(points, order);
  if (kinds.empty() || methods.empty()) {
    fig.notes.push_back("robustness: no perturbed evals");
    return fig;
  }
  viz::FigureSpec& f = fig.spec;
  f.name = "robustness";
  f.title = "acc and distance against the severity of each perturbation, per method";
  f.about = {"Columns: the idm perturb kinds. Top: acc [%] (every joint and gripper within the",
             "tolerance) over all eval frames; bottom: mean L1 per frame (sum over the 16",
             "action dimensions of |pred - GT|). Severity 0: the dataset decoded and re-encoded.",
             "Dashed: the constant reference (mean training pose), which ignores the frames."};
  // One block per (method, kind): index = method * kinds + kind.
  double max_l1 = constant ? constant->all.l1 : 0, max_acc = constant ? 100 * constant->all.acc : 0;
  for (size_t m = 0; m < methods.size(); ++m) {
    for (size_t k = 0; k < kinds.size(); ++k) {
      DataBlock b{methods[m] + " on " + kinds[k],
                  {"severity", "acc_pct", "acc_per_dim_pct", "l1", "frames"},
                  {},
                  {"method " + std::to_string(m) + " = " + LabelOf(methods[m], labels),
                   "kind " + std::to_string(k) + " = " + kinds[k]}};
      for (const RobustnessPoint* p : Curve(points, methods[m], kinds[k])) {
        const MetricValues& a = p->metrics.all;
        b.rows.push_back(
            {p->severity, 100 * a.acc, 100 * a.acc_per_dim, a.l1, static_cast<double>(a.frames)});
        max_l1 = std::max(max_l1, a.l1);
        max_acc = std::max(max_acc, 100 * a.acc);
      }
      if (b.rows.empty()) b.rows.push_back({Nan(), Nan(), Nan(), Nan(), 0});
      f.blocks.push_back(b);
    }
  }
  const size_t K = kinds.size();
  f.width_in = std::max(3.5, 1.55 * static_cast<double>(K));
  f.height_in = 3.8;
  std::ostringstream s;
  const bool two_lines = methods.size() + (constant ? 1 : 0) > 5;
  s << "set multiplot layout 2," << K << " margins 0.06,0.99,0.15," << (two_lines ? 0.8 : 0.82)
    << " spacing 0.012,0.08\n"
    << "set xrange [-0.05:1.05]\nset xtics 0.5\nset grid ytics lc rgb '#dddddd'\n"
    << "set key off\n";
  const double acc_top = std::max(5.0, std::ceil(max_acc * 1.15 / 5.0) * 5.0);
  const double l1_top = max_l1 > 0 ? max_l1 * 1.1 : 1.0;
  for (int row = 0; row < 2; ++row) {
    for (size_t k = 0; k < K; ++k) {
      s << "set title " << GnuplotQuote(row == 0 ? kinds[k] : "") << " offset 0,-0.6\n";
      s << "set yrange [0:" << (row == 0 ? acc_top : l1_top) << "]\n";
      if (k == 0) {
        s << "set ylabel " << GnuplotQuote(row == 0 ? "acc [%]" : "L1 [rad]")
          << "\nset format y '%g'\n";
      } else {
        s << "unset ylabel\nset format y ''\n";
      }
      s << "set xlabel " << GnuplotQuote(row == 1 ? "severity" : "") << "\n";
      s << (row == 0 ? "set format x ''\n" : "set format x '%g'\n");
      // The key: labels with line samples across the top (two lines beyond 5 entries), drawn
      // with the first panel (gnuplot sizes a key by its panel, which would stack the entries).
      if (row == 0 && k == 0) {
        const size_t n = methods.size() + (constant ? 1 : 0);
        const size_t per_line = n > 5 ? (n + 1) / 2 : n;
        for (size_t m = 0; m < n; ++m) {
          const double x =
              0.07 + 0.92 * static_cast<double>(m % per_line) / static_cast<double>(per_line);
          const double y = 0.975 - 0.05 * static_cast<double>(m / per_line);
          const bool is_constant = m == methods.size();
          s << "set arrow " << m + 1 << " from screen " << x << ", screen " << y << " to screen "
            << x + 0.02 << ", screen " << y << " nohead lw 1.5 "
            << (is_constant ? "dt 2 lc rgb '#777777'" : "lc rgb " + Colour(m)) << "\n"
            << "set label " << m + 1 << " "
            << GnuplotQuote(is_constant ? "constant (mean training pose)"
                                        : LabelOf(methods[m], labels))
            << " at screen " << x + 0.025 << ", screen " << y << " left font smallfont\n";
        }
      }
      s << "plot ";
      for (size_t m = 0; m < methods.size(); ++m) {
        s << (m ? ", " : "") << "datafile index " << m * K + k << " using 1:" << (row == 0 ? 2 : 4)
          << " with linespoints lw 1.5 pt 7 ps 0.4 lc rgb " << Colour(m) << " notitle";
      }
      if (constant) {
        s << ", " << (row == 0 ? 100 * constant->all.acc : constant->all.l1)
          << " with lines dt 2 lw 1 lc rgb '#777777' notitle";
      }
      s << "\n";
      if (row == 0 && k == 0) s << "unset arrow\nunset label\n";
    }
  }
  s << "unset multiplot\n";
  f.body = s.str();
  fig.caption =
      "acc (top, every joint within " + Fmt("%g", points[0].metrics.options.joint_tol_rad) +
      " rad and every gripper within " + Fmt("%g", points[0].metrics.options.gripper_tol) +
      ") and the mean L1 per frame (bottom) over all eval frames against the severity of each "
      "`idm perturb` kind (docs/PERTURB.md), one line per method; severity 0 is the eval "
      "split decoded and re-encoded without a perturbation. Dashed: the constant reference "
      "(the mean training pose), the floor, which does not look at the frames.";
  return fig;
}

std::string RobustnessTables(const std::vector<RobustnessPoint>& points,
                             const std::optional<EvalMetrics>& constant,
                             const std::vector<std::pair<std::string, std::string>>& labels,
                             const std::vector<std::string>& order) {
  std::ostringstream md;
  const std::vector<std::string> methods = Methods(points, order);
  for (const std::string& kind : Kinds(points)) {
    std::set<double> sev_set;
    for (const RobustnessPoint& p : points) {
      if (p.kind == kind || p.kind.empty()) sev_set.insert(p.severity);
    }
    const std::vector<double> sevs(sev_set.begin(), sev_set.end());
    md << "**" << kind << "** (acc % / distance, all eval frames)\n\n| Method |";
    for (double s : sevs) md << " s = " << Fmt("%g", s) << " |";
    md << "\n|---|";
    for (size_t i = 0; i < sevs.size(); ++i) md << "---:|";
    md << "\n";
    if (constant) {
      md << "| *Constant (mean training pose)* |";
      for (size_t i = 0; i < sevs.size(); ++i) md << " " << CellOf(constant->all) << " |";
      md << "\n";
    }
    std::vector<std::string> changes;
    for (const std::string& m : methods) {
      md << "| " << LabelOf(m, labels) << " |";
      const auto curve = Curve(points, m, kind);
      for (double s : sevs) {
        const RobustnessPoint* hit = nullptr;
        for (const RobustnessPoint* p : curve) {
          if (p->severity == s) hit = p;
        }
        md << " " << (hit ? CellOf(hit->metrics.all) : "–") << " |";
      }
      md << "\n";
      if (curve.size() >= 2 && curve.front()->severity == 0 && curve.front()->metrics.all.l1 > 0) {
        const double pct = 100 * (curve.back()->metrics.all.l1 / curve.front()->metrics.all.l1 - 1);
        changes.push_back(
            LabelOf(m, labels) + " " +
            (std::abs(pct) < 0.5 ? std::string("±0") : (pct > 0 ? "+" : "") + Num(pct, 0)) + " %");
      }
    }
    if (!changes.empty()) {
      md << "\nDistance at s = " << Fmt("%g", sevs.back())
         << " against s = 0: " << JoinList(changes) << ".\n";
    }
    md << "\n";
  }
  return md.str();
}

std::string KindHarm::point() const { return kind + "-s" + Fmt("%g", severity); }

std::vector<KindHarm> RankKindsByHarm(const std::vector<RobustnessPoint>& points) {
  std::vector<KindHarm> out;
  for (const std::string& kind : Kinds(points)) {
    double top = 0;
    for (const RobustnessPoint& p : points) {
      if (p.kind == kind) top = std::max(top, p.severity);
    }
    KindHarm h;
    h.kind = kind;
    h.severity = top;
    double sum = 0;
    for (const std::string& m : Methods(points, {})) {
      const RobustnessPoint *base = nullptr, *hit = nullptr;
      for (const RobustnessPoint* p : Curve(points, m, kind)) {
        if (p->kind.empty()) base = p;
        if (p->kind == kind && p->severity == top) hit = p;
      }
      if (base == nullptr || hit == nullptr || !(base->metrics.all.l1 > 0)) continue;
      sum += hit->metrics.all.l1 / base->metrics.all.l1;
      ++h.methods;
    }
    if (h.methods == 0) continue;
    h.l1_ratio = sum / h.methods;
    out.push_back(h);
  }
  std::stable_sort(out.begin(), out.end(),
                   [](const KindHarm& a, const KindHarm& b) { return a.l1_ratio > b.l1_ratio; });
  return out;
}

}  // namespace idm::diagnostics

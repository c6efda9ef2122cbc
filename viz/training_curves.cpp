#include "viz/training_curves.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include <nlohmann/json.hpp>

#include "common/error.h"

namespace idm::viz {
namespace {

namespace fs = std::filesystem;

double Nan() { return std::numeric_limits<double>::quiet_NaN(); }

double NumberField(const nlohmann::json& line, const char* field, const std::string& file,
                   int line_no) {
  const auto it = line.find(field);
  if (it == line.end() || !it->is_number() || !std::isfinite(it->get<double>())) {
    throw InputError(file, "line " + std::to_string(line_no) + " \"" + field + "\"",
                     "a finite number", it == line.end() ? "missing" : it->dump());
  }
  return it->get<double>();
}

}  // namespace

TrainingCurve ReadTrainingCurve(const std::string& run_or_log, const std::string& label) {
  fs::path path = run_or_log;
  if (fs::is_directory(path)) path /= "log.jsonl";
  TrainingCurve c;
  c.log = path.string();
  c.label = label;
  if (c.label.empty()) {
    const fs::path run = path.parent_path();
    c.label = run.filename().string();
    // A run folder named "train" (the reproduction's RUN/train) is labelled by its parent.
    if (c.label == "train" && run.has_parent_path())
      c.label = run.parent_path().filename().string();
  }
  std::ifstream in(path);
  if (!in) throw InputError(c.log, "", "a training log (idm train's log.jsonl)", "cannot open");
  std::string text;
  int line_no = 0;
  while (std::getline(in, text)) {
    ++line_no;
    if (text.find_first_not_of(" \t\r") == std::string::npos) continue;
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(text);
    } catch (const nlohmann::json::exception& e) {
      throw InputError(c.log, "line " + std::to_string(line_no), "a JSON object", e.what());
    }
    if (!j.is_object()) {
      throw InputError(c.log, "line " + std::to_string(line_no), "a JSON object", j.dump());
    }
    if (j.contains("val_loss")) {
      const double step = NumberField(j, "step", c.log, line_no);
      const double epoch = NumberField(j, "epoch", c.log, line_no);
      c.val.push_back({step, NumberField(j, "val_loss", c.log, line_no)});
      if (c.steps_per_epoch == 0 && epoch >= 1 && step > 0) c.steps_per_epoch = step / epoch;
    } else if (j.contains("loss")) {
      c.train.push_back(
          {NumberField(j, "step", c.log, line_no), NumberField(j, "loss", c.log, line_no)});
    }
  }
  if (c.train.empty()) {
    throw InputError(c.log, "", "step lines with \"step\" and \"loss\"", "none");
  }
  c.best_val = Nan();
  for (const CurvePoint& p : c.val) {
    if (!(c.best_val <= p.loss)) c.best_val = p.loss, c.best_val_step = p.step;
  }
  return c;
}

std::vector<CurvePoint> BinnedCurve(const std::vector<CurvePoint>& points, double bin) {
  IDM_ASSERT(bin > 0, "bin " << bin);
  std::vector<CurvePoint> out;
  double sum_step = 0, sum_loss = 0;
  int n = 0;
  long current = -1;
  auto flush = [&] {
    if (n > 0) out.push_back({sum_step / n, sum_loss / n});
    sum_step = sum_loss = 0;
    n = 0;
  };
  for (const CurvePoint& p : points) {
    const long b = static_cast<long>(std::floor(p.step / bin));
    if (b != current) flush(), current = b;
    sum_step += p.step, sum_loss += p.loss, ++n;
  }
  flush();
  return out;
}

FigureSpec TrainingCurvesFigure(const std::vector<TrainingCurve>& curves, const std::string& name,
                                double bin) {
  if (curves.empty()) throw InputError("training curves", "runs", "at least one run", "none");
  bool epochs = true;
  double longest = 0;
  for (const TrainingCurve& c : curves) {
    if (c.train.empty()) throw InputError(c.log, "", "step lines", "none");
    epochs = epochs && c.steps_per_epoch > 0;
    longest = std::max(longest, c.train.back().step);
  }
  FigureSpec f;
  f.name = name;
  f.title = "Train and validation loss per run";
  f.about = {"Top: train loss (Smooth-L1 on normalised actions) of each logged step, averaged",
             std::string("over bins of ") +
                 (epochs ? std::to_string(bin) + " epoch" : "1/20 of the longest run") +
                 ". Bottom: validation loss (episodes held out of the",
             "training split) after each epoch; the ring marks each run's lowest.",
             std::string("x: ") + (epochs ? "epochs (passes over the training windows)" : "steps")};
  std::ostringstream plot_train, plot_val;
  for (size_t i = 0; i < curves.size(); ++i) {
    const TrainingCurve& c = curves[i];
    const double scale = epochs ? 1.0 / c.steps_per_epoch : 1.0;
    const double bin_steps = epochs ? bin * c.steps_per_epoch : std::max(1.0, longest / 20);
    DataBlock train{"train loss of " + c.label + " (" + c.log + ")", {"x", "loss"}, {}, {}};
    for (const CurvePoint& p : BinnedCurve(c.train, bin_steps)) {
      train.rows.push_back({p.step * scale, p.loss});
    }
    DataBlock val{"validation loss of " + c.label, {"x", "val_loss", "best"}, {}, {}};
    for (const CurvePoint& p : c.val) {
      val.rows.push_back({p.step * scale, p.loss, p.step == c.best_val_step ? p.loss : Nan()});
    }
    if (val.rows.empty()) val.rows.push_back({Nan(), Nan(), Nan()});  // keeps the block indices
    f.blocks.push_back(train);
    f.blocks.push_back(val);
    // The palette has 7 colours: runs 8-14 repeat them dashed.
    const std::string colour = PaletteColour(i) + " dt " + std::to_string(1 + (i / 7) % 4),
                      title = GnuplotQuote(c.label);
    // gnuplot clips a key to its panel: the first half of the runs is keyed beside the top
    // panel, the second half beside the bottom one.
    const bool top_key = i < (curves.size() + 1) / 2;
    plot_train << (i ? ", \\\n     ''" : "datafile") << " index " << 2 * i
               << " using 1:2 with lines lw 1.2 lc rgb " << colour
               << (top_key ? " title " + title : std::string(" notitle"));
    plot_val << (i ? ", \\\n     ''" : "datafile") << " index " << 2 * i + 1
             << " using 1:2 with linespoints pt 7 ps 0.35 lw 1 lc rgb " << colour
             << (top_key ? std::string(" notitle") : " title " + title) << ", \\\n     '' index "
             << 2 * i + 1 << " using 1:3 with points pt 6 ps 0.9 lc rgb " << colour << " notitle";
  }
  // The key to the right of the panels, one run per line: labels such as
  // "stableidm-no-refinement" do not fit above a column-wide plot.
  size_t longest_label = 0;
  for (const TrainingCurve& c : curves) longest_label = std::max(longest_label, c.label.size());
  const double key_in = 0.45 + 0.07 * static_cast<double>(longest_label);
  f.width_in = 2.9 + key_in;
  f.height_in = 3.0;
  std::ostringstream s;
  double x_max = 0;
  for (const DataBlock& b : f.blocks)
    for (const auto& r : b.rows)
      if (std::isfinite(r[0])) x_max = std::max(x_max, r[0]);
  for (const TrainingCurve& c : curves) {
    x_max = std::max(x_max, c.train.back().step / (epochs ? c.steps_per_epoch : 1.0));
  }
  const double right = 1.0 - key_in / f.width_in;
  s << "set multiplot layout 2,1 margins " << 0.62 / f.width_in << ", " << right
    << ", 0.16, 0.97 spacing 0, 0.05\n"
    << "set grid lw 0.5 lc rgb '#dddddd'\n"
    << "set logscale y\n"
    << "set xrange [0:" << x_max << "]\n"
    << "set key at screen " << right + 0.02
    << ", screen 0.97 left top vertical Left reverse "
       "samplen 1.5 font smallfont\n"
    << "set format x ''\n"
    << "set ylabel 'train loss' offset 1.5,0\n"
    << "plot " << plot_train.str() << "\n"
    << "set key at screen " << right + 0.02
    << ", screen 0.555 left top vertical Left reverse "
       "samplen 1.5 font smallfont\n"
    << "set format x '%g'\n"
    << "set xlabel " << GnuplotQuote(epochs ? "epoch" : "step") << " offset 0,0.5\n"
    << "set ylabel 'validation loss' offset 1.5,0\n"
    << "plot " << plot_val.str() << "\n"
    << "unset multiplot\n";
  f.body = s.str();
  return f;
}

}  // namespace idm::viz

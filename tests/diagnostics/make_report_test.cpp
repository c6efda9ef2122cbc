// MakeReport (diagnostics/report.h, `idm report` in-process) on a generated dataset and an eval
// folder of it: the files it writes, the cases it picks, the overlay / outline choice, and bad
// input as InputError naming the file.
#include "diagnostics/report.h"

#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"
#include "geometry/truncation.h"
#include "tests/diagnostics/synth_eval_fixture.h"

namespace idm {
namespace {

namespace fs = std::filesystem;
using testing::FilesUnder;
using testing::SharedSynthEval;
using testing::TempDir;

diagnostics::ReportOptions Options(const std::string& out) {
  const testing::SynthEval& d = SharedSynthEval();
  diagnostics::ReportOptions o;
  o.evals = {d.eval_dir};
  o.data = d.root;
  o.out = out;
  o.worst = 3;
  o.worst_light = 2;
  o.min_gap = 0;
  return o;
}

/// The cases blob embedded in cases.html (<script type="application/json" id="report-data">).
nlohmann::json CasesBlob(const std::string& cases_html) {
  std::ifstream in(cases_html);
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string html = ss.str();
  const std::string open = "<script type=\"application/json\" id=\"report-data\">";
  const size_t a = html.find(open);
  if (a == std::string::npos) return nullptr;
  const size_t b = html.find("</script>", a);
  return nlohmann::json::parse(html.substr(a + open.size(), b - a - open.size()));
}

template <class F>
std::string InputErrorOf(F f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(MakeReport, WritesThePagesAndTheWorstCasesWithOverlays) {
  const testing::SynthEval& d = SharedSynthEval();
  // Expected case counts: the worst 3 heavy and 2 light frames (min_gap 0: any frames).
  int heavy = 0, light = 0;
  for (int64_t r = 0; r < d.preds.NumFrames(); ++r) {
    (d.preds.occupancy[r] <= kHeavyOccupancyThreshold ? heavy : light) += 1;
  }
  const int want = std::min(heavy, 3) + std::min(light, 2);
  ASSERT_GT(want, 0);

  TempDir out("make_report");
  diagnostics::ReportOptions o = Options(out.path());
  int64_t last_done = -1, last_total = -1;
  o.progress = [&](int64_t done, int64_t total) { last_done = done, last_total = total; };
  const diagnostics::ReportResult r = diagnostics::MakeReport(o);
  EXPECT_EQ(r.methods, 1);
  EXPECT_EQ(r.cases, want);
  EXPECT_EQ(r.rendered, want);  // a renderer and a camera for every episode
  EXPECT_EQ(r.outlined, 0);
  EXPECT_EQ(r.figures, 0);
  EXPECT_EQ(last_done, want);
  EXPECT_EQ(last_total, want);
  EXPECT_EQ(r.index_html, (fs::absolute(out.path()) / "index.html").string());

  const std::vector<std::string> files = FilesUnder(out.path());
  const std::set<std::string> have(files.begin(), files.end());
  for (const char* f : {"index.html", "cases.html", "report.css", "dom.js", "report.js"}) {
    EXPECT_TRUE(have.count(f)) << f;
  }
  int images = 0;
  for (const std::string& f : files) {
    EXPECT_NE(fs::path(f).filename().string()[0], '.') << f;  // no lock, no temporaries
    if (f.rfind("cases/", 0) == 0 && f.find("_image.png") != std::string::npos) ++images;
  }
  EXPECT_EQ(images, want);

  // The cases: heavy first, each by decreasing L1 within its kind, one method, the model's name.
  const nlohmann::json blob = CasesBlob(out / "cases.html");
  ASSERT_TRUE(blob.is_object());
  ASSERT_EQ(blob["cases"].size(), static_cast<size_t>(want));
  EXPECT_EQ(blob["methods"][0]["name"], "handmade");
  for (size_t i = 1; i < blob["cases"].size(); ++i) {
    const nlohmann::json &a = blob["cases"][i - 1], &b = blob["cases"][i];
    if (a["heavy"] == b["heavy"]) EXPECT_GE(a["l1"].get<double>(), b["l1"].get<double>());
    EXPECT_FALSE(!a["heavy"].get<bool>() && b["heavy"].get<bool>()) << "heavy cases first";
  }
  for (const nlohmann::json& c : blob["cases"]) {
    EXPECT_EQ(c["task"], d.preds.episode_task[0]);
    EXPECT_NEAR(c["l1"].get<double>(), testing::kJointOffset, 1e-5);  // one joint off
    EXPECT_TRUE(c["image"].is_string());
  }
}

TEST(MakeReport, WithoutOverlaysDrawsTheMaskOutline) {
  TempDir out("make_report_outline");
  diagnostics::ReportOptions o = Options(out.path());
  o.overlays = false;
  const diagnostics::ReportResult r = diagnostics::MakeReport(o);
  EXPECT_GT(r.cases, 0);
  EXPECT_EQ(r.rendered, 0);
  EXPECT_EQ(r.outlined, r.cases);
  std::ifstream in(out / "cases.html");
  std::stringstream ss;
  ss << in.rdbuf();
  EXPECT_NE(ss.str().find("no rendered overlay (--no-overlay)"), std::string::npos);
}

TEST(MakeReport, BadInputIsAnInputErrorNamingTheFile) {
  const testing::SynthEval& d = SharedSynthEval();
  TempDir tmp("make_report_bad");
  // An eval folder without predictions.h5.
  diagnostics::ReportOptions o = Options(tmp / "out");
  o.evals = {tmp / "empty_eval"};
  fs::create_directories(o.evals[0]);
  std::string msg = InputErrorOf([&] { diagnostics::MakeReport(o); });
  EXPECT_NE(msg.find(tmp / "empty_eval/predictions.h5"), std::string::npos) << msg;
  // Predictions of another dataset: an episode it lacks, named with the predictions file.
  Predictions other = d.preds;
  other.episode_id[0] = "999999";
  const std::string other_eval = tmp / "other_eval";
  testing::WriteEvalFolder(other, other_eval);
  o.evals = {other_eval};
  msg = InputErrorOf([&] { diagnostics::MakeReport(o); });
  EXPECT_NE(msg.find(other_eval + "/predictions.h5: episodes"), std::string::npos) << msg;
  EXPECT_FALSE(fs::exists(tmp / "out"));  // refused before anything is written
  // A figures index naming a missing PNG: named by the index, no pages written.
  const std::string figs = tmp / "figs";
  fs::create_directories(figs);
  WriteJsonFile(figs + "/index.json", {{"figures", {{{"title", "x"}, {"png", "missing.png"}}}}});
  o = Options(tmp / "out");
  o.figures = figs;
  msg = InputErrorOf([&] { diagnostics::MakeReport(o); });
  EXPECT_NE(msg.find(figs + "/index.json"), std::string::npos) << msg;
  EXPECT_FALSE(fs::exists(tmp / "out/index.html"));
  EXPECT_FALSE(fs::exists(tmp / "out/cases.html"));
}

/// A summary.json as idm replay writes it (sim/replay_driver.cpp), with the fields the report
/// reads.
nlohmann::json ReplaySummaryJson(bool control, const std::string& model, const std::string& pred,
                                 const std::string& data, int ok, int n, int push_ok) {
  nlohmann::json push = {{"episodes", 2}, {"successes", push_ok}};
  nlohmann::json reach = {{"episodes", n - 2}, {"successes", ok - push_ok}};
  return {
      {"trajectory", control ? "ground truth" : "predictions"},
      {"model", model},
      {"predictions", pred},
      {"data", data},
      {"all",
       {{"episodes", n},
        {"successes", ok},
        {"median_grasp_ee_error_mm_success", control ? nlohmann::json() : nlohmann::json(12.4)},
        {"median_grasp_ee_error_mm_failure", control ? nlohmann::json() : nlohmann::json(48.6)}}},
      {"heavy_truncation", {{"episodes", 1}, {"successes", 0}}},
      {"templates", {{"push", push}, {"reach_far", reach}}}};
}

TEST(MakeReport, ReplayTableHasTheControlFirstAndNamesTheEvalsMethod) {
  const testing::SynthEval& d = SharedSynthEval();
  TempDir tmp("make_report_replay");
  const std::string model_dir = tmp / "replay_model", gt_dir = tmp / "replay_gt",
                    other_dir = tmp / "replay_other";
  for (const std::string& dir : {model_dir, gt_dir, other_dir}) fs::create_directories(dir);
  WriteJsonFile(
      model_dir + "/summary.json",
      ReplaySummaryJson(false, "some_model", d.eval_dir + "/predictions.h5", d.root, 1, 5, 1));
  WriteJsonFile(gt_dir + "/summary.json",
                ReplaySummaryJson(true, "ground_truth", "", d.root, 4, 5, 1));  // push 1/2: dagger
  WriteJsonFile(other_dir + "/summary.json",
                ReplaySummaryJson(false, "constant", "/elsewhere/predictions.h5",
                                  "/another/dataset", 0, 5, 0));
  diagnostics::ReportOptions o = Options(tmp / "out");
  o.episodes = false;
  o.worst = 1;
  o.worst_light = 0;
  o.replays = {model_dir, gt_dir, other_dir};
  const diagnostics::ReportResult r = diagnostics::MakeReport(o);
  EXPECT_EQ(r.replays, 3);
  std::ifstream in(tmp / "out/index.html");
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string html = ss.str();
  const size_t table = html.find("<table class=\"sortable-table\" id=\"replay-table\">");
  ASSERT_NE(table, std::string::npos) << html;
  // Header: a column per template, push marked (control 1/2 < 90 %), reach_far not (3/3).
  EXPECT_NE(
      html.find("<th data-col=\"2\">push &dagger;</th><th data-col=\"3\">reach_far</th>", table),
      std::string::npos);
  // The control row first, then the others in the given order.
  const size_t gt_row = html.find("<tr class=\"replay-row control\"><td title=\"" + gt_dir +
                                  "\">ground truth (control)</td><td class=\"num\" "
                                  "data-v=\"0.800000\">0.80 <span class=\"note\">(4/5)</span>");
  ASSERT_NE(gt_row, std::string::npos) << html.substr(table, 3000);
  EXPECT_GT(gt_row, table);
  // The model's replay of the report's eval folder takes that method's name in the metrics table.
  const std::string method_cell = "<tr class=\"method-row\"><td title=\"" + d.eval_dir + "\">";
  const size_t mc = html.find(method_cell);
  ASSERT_NE(mc, std::string::npos);
  const std::string method_name =
      html.substr(mc + method_cell.size(), html.find("</td>", mc) - mc - method_cell.size());
  const size_t model_row = html.find("<tr class=\"replay-row\"><td title=\"" + model_dir + "\">" +
                                     method_name + "</td>");
  EXPECT_NE(model_row, std::string::npos) << method_name;
  EXPECT_GT(model_row, gt_row);
  EXPECT_NE(
      html.find("data-v=\"12.400\">12</td><td class=\"num\" data-v=\"48.600\">49</td>", model_row),
      std::string::npos);
  // The other dataset's replay keeps its model's name and gets a note.
  EXPECT_GT(html.find("<td title=\"" + other_dir + "\">constant</td>"), model_row);
  EXPECT_NE(html.find("replay " + other_dir + " was replayed on /another/dataset"),
            std::string::npos);
}

TEST(MakeReport, BadReplaySummaryIsAnInputErrorNamingTheField) {
  TempDir tmp("make_report_bad_replay");
  const std::string dir = tmp / "replay";
  fs::create_directories(dir);
  diagnostics::ReportOptions o = Options(tmp / "out");
  o.replays = {dir};
  std::string msg = InputErrorOf([&] { diagnostics::MakeReport(o); });
  EXPECT_NE(msg.find(dir + "/summary.json"), std::string::npos) << msg;
  nlohmann::json j = ReplaySummaryJson(false, "m", "", "", 1, 5, 1);
  j["all"]["successes"] = 9;  // more than the episodes
  WriteJsonFile(dir + "/summary.json", j);
  msg = InputErrorOf([&] { diagnostics::MakeReport(o); });
  EXPECT_NE(msg.find(dir + "/summary.json: all.successes"), std::string::npos) << msg;
  j = ReplaySummaryJson(false, "m", "", "", 1, 5, 1);
  j["templates"]["push"].erase("episodes");
  WriteJsonFile(dir + "/summary.json", j);
  msg = InputErrorOf([&] { diagnostics::MakeReport(o); });
  EXPECT_NE(msg.find("templates.push.episodes"), std::string::npos) << msg;
  EXPECT_FALSE(fs::exists(tmp / "out"));  // refused before anything is written
}

}  // namespace
}  // namespace idm

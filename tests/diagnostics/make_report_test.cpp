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
  for (const char* f : {"index.html", "cases.html", "report.css", "report.js"}) {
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

}  // namespace
}  // namespace idm

// Tests of the report's episode viewer (viz/report_viewer.h, diagnostics/report_episodes.h,
// `idm report`): the files it writes and their data, the flags file reader, and in headless
// Chromium (driven over the DevTools pipe, tests/support/chromium_cdp.h): the episode page loads
// without console errors, the WebM video plays and seeks, the plot cursor follows it, a click on
// a plot seeks, the three.js canvas draws, a flag set in the page is exported as a file that
// `idm report --flags` lists, the episode index filters, and no page is wider than a 1280 px
// window. The Chromium tests skip when chromium is not installed.
#include "viz/report_viewer.h"

#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <regex>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/videoio.hpp>

#include "common/error.h"
#include "datasets/formats/episode.h"
#include "datasets/formats/predictions.h"
#include "diagnostics/figures.h"
#include "diagnostics/metrics.h"
#include "tests/datasets/episode_test_util.h"
#include "tests/diagnostics/eval_fixture.h"
#include "tests/support/chromium_cdp.h"
#include "tests/support/temp_dir.h"

namespace {

namespace fs = std::filesystem;

const char kHostileTask[] = "<img src=x onerror=alert(1)>";
const char kHostileEpisode[] = "7<!--x";

struct Result {
  int code = -1;
  std::string out;
};

Result Shell(const std::string& cmd) {
  static int counter = 0;
  const fs::path log =
      fs::temp_directory_path() /
      ("idm_viewer_test_" + std::to_string(::getpid()) + "_" + std::to_string(counter++) + ".log");
  const int status = std::system((cmd + " > " + log.string() + " 2>&1").c_str());
  Result r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = idm::testing::FileBytes(log.string());
  fs::remove(log);
  return r;
}

Result Idm(const std::string& args) { return Shell(std::string(IDM_EXE) + " " + args); }

/// The JSON of <script type="application/json" id="ID"> in an HTML file.
nlohmann::json Blob(const std::string& html_path, const std::string& id) {
  const std::string html = idm::testing::FileBytes(html_path);
  const std::string open = "<script type=\"application/json\" id=\"" + id + "\">";
  const size_t a = html.find(open);
  if (a == std::string::npos) return nullptr;
  const size_t b = html.find("</script>", a);
  return nlohmann::json::parse(html.substr(a + open.size(), b - a - open.size()));
}

std::vector<float> Floats(const nlohmann::json& b64) {
  const std::string bytes = idm::testing::DecodeBase64(b64.get<std::string>());
  std::vector<float> v(bytes.size() / 4);
  std::memcpy(v.data(), bytes.data(), v.size() * 4);
  return v;
}

// Two episodes of 20 frames (one with hostile ids), two methods: "dfa-model" (4 DFA angles,
// per-arm occupancy, metrics.json) and "baseline". Frames 0-5 light, 6-13 heavy with both arms,
// 14-19 heavy with the left arm absent. Method m's error on frame t: 0.02 (m + 1) on dim t % 16.
class ReportViewer : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new idm::testing::TempDir("viewer");
    data_ = *dir_ / "data";
    idm::EpisodeWriter writer(data_);
    for (const auto& [task, id] : std::vector<std::pair<std::string, std::string>>{
             {"327", "648642"}, {kHostileTask, kHostileEpisode}}) {
      writer.Write(idm::testing::MakeEpisode(task, id), idm::testing::MakeFrames(),
                   idm::testing::MakeMasks());
    }
    for (int m = 0; m < 2; ++m) {
      idm::Predictions p;
      p.model = m == 0 ? "dfa-model" : "baseline";
      p.dataset = data_;
      if (m == 0) p.dfa_angles_deg = {0, 45, 90, 135};
      idm::DatasetOptions o;
      for (const idm::EpisodeRef& ref : idm::ListEpisodes(data_, o)) {
        const idm::Episode ep = idm::ReadEpisode(ref, o);
        const Eigen::MatrixXf a = ep.Actions(o.gripper);
        p.episode_task.push_back(ref.task);
        p.episode_id.push_back(ref.episode);
        const int e = p.NumEpisodes() - 1;
        for (int t = 0; t < ep.NumFrames(); ++t) {
          const Eigen::VectorXf gt = a.row(t).transpose();
          Eigen::VectorXf pred = gt;
          pred[t % 16] += 0.02f * (m + 1);
          const float occ = t < 6 ? 0.5f : 0.05f;
          const float arms[2] = {t < 6 ? 0.3f : (t < 14 ? 0.03f : 0.f), t < 6 ? 0.2f : 0.02f};
          const std::vector<float> w = {0.1f, 0.2f, 0.3f, 0.4f};
          p.AddRow(e, t, occ, false, gt.data(), pred.data(), m == 0 ? w.data() : nullptr,
                   m == 0 ? arms : nullptr);
        }
      }
      const std::string eval = *dir_ / (m == 0 ? "eval_a" : "eval_b");
      fs::create_directories(eval);
      idm::WritePredictions(eval + "/predictions.h5", p);
      if (m == 0) {
        std::ofstream(eval + "/metrics.json") << idm::MetricsToJson(idm::ComputeMetrics(p)).dump();
      }
      preds_[m] = p;
    }
    report_ = *dir_ / "report";
    run_ = Idm("report --eval " + *dir_ / "eval_a" + " --eval " + *dir_ / "eval_b" + " --data " +
               data_ + " --out " + report_ + " --worst 3 --worst-light 1");
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static std::string Page() { return report_ + "/episodes/327-648642.html"; }
  static std::string Url(const std::string& rel) {
    return "file://" + fs::absolute(report_ + "/" + rel).string();
  }

  static idm::testing::TempDir* dir_;
  static std::string data_, report_;
  static Result run_;
  static idm::Predictions preds_[2];
};
idm::testing::TempDir* ReportViewer::dir_ = nullptr;
std::string ReportViewer::data_, ReportViewer::report_;
Result ReportViewer::run_;
idm::Predictions ReportViewer::preds_[2];

// The trajectories figure's legend with eight methods of long names (the benchmark's): no two
// entries of one row overlap (the widest name fits its column at the figure's ~0.085 in per
// character), and every entry sits above the panels' top margin.
TEST(TrajectoryLegend, EightMethodsFitAboveThePanels) {
  std::vector<idm::diagnostics::EvalInput> evals;
  for (const char* name : {"resnet", "anypos", "vidar", "stableidm", "stableidm-no-refinement",
                           "stableidm-no-dfa", "stableidm-no-tdr", "stableidm-no-mask"}) {
    evals.push_back(idm::testing::MakeEval(idm::testing::MakePredictions(name, 0.1f),
                                           std::string("/evals/") + name));
  }
  idm::diagnostics::AssignLabels(&evals);
  const idm::diagnostics::Figure f =
      idm::diagnostics::TrajectoryFigure(evals, "", {}, "the default 30 fps");
  const std::regex label("set label [0-9]+ '([^']*)' at screen ([0-9.]+), screen ([0-9.]+) left");
  struct Entry {
    std::string text;
    double x, y;
  };
  std::vector<Entry> entries;
  const std::string& body = f.spec.body;
  for (auto it = std::sregex_iterator(body.begin(), body.end(), label);
       it != std::sregex_iterator(); ++it) {
    entries.push_back({(*it)[1], std::stod((*it)[2]), std::stod((*it)[3])});
  }
  ASSERT_EQ(entries.size(), 10u) << body.substr(0, 2000);    // ground truth, 8 methods, heavy
  EXPECT_EQ(entries[8].text, "stableidm-no-mask (dashed)");  // the 8th colour repeats the 1st
  const double char_w = 0.085 / f.spec.width_in;             // screen fraction per character
  for (size_t a = 0; a < entries.size(); ++a) {
    for (size_t b = 0; b < entries.size(); ++b) {
      if (a == b || std::abs(entries[a].y - entries[b].y) > 1e-9 || entries[b].x <= entries[a].x) {
        continue;
      }
      EXPECT_LT(entries[a].x + char_w * entries[a].text.size(), entries[b].x)
          << entries[a].text << " runs into " << entries[b].text;
    }
  }
  std::smatch m;
  ASSERT_TRUE(std::regex_search(body, m, std::regex("margins [0-9.]+,[0-9.]+,[0-9.]+,([0-9.]+)")));
  const double top = std::stod(m[1]);
  for (const Entry& e : entries) EXPECT_GT(e.y, top + 0.02) << e.text;
  EXPECT_NE(body.find("dt 2"), std::string::npos);  // the 8th method is dashed
}

TEST(ReportViewerUnit, PageNamesArePlainOrNumbered) {
  EXPECT_EQ(idm::viz::EpisodePageName("327", "648642", 0), "episodes/327-648642.html");
  EXPECT_EQ(idm::viz::EpisodePageName("synth_000", "100000", 4), "episodes/synth_000-100000.html");
  EXPECT_EQ(idm::viz::EpisodePageName(kHostileTask, "1", 1), "episodes/episode-00002.html");
  EXPECT_EQ(idm::viz::EpisodePageName("a", "../b", 11), "episodes/episode-00012.html");
  EXPECT_EQ(idm::viz::EpisodePageName("a", "b.c", 0), "episodes/episode-00001.html");
}

TEST(ReportViewerUnit, Float32Base64RoundTrips) {
  const std::vector<float> v = {0.f, 1.5f, -2.25f, std::nanf(""), 1e-7f};
  EXPECT_EQ(idm::viz::Float32Base64({1.0f}), "AACAPw==");  // 0x3f800000 little-endian
  const std::string bytes = idm::testing::DecodeBase64(idm::viz::Float32Base64(v));
  ASSERT_EQ(bytes.size(), v.size() * 4);
  std::vector<float> back(v.size());
  std::memcpy(back.data(), bytes.data(), bytes.size());
  for (size_t i = 0; i < v.size(); ++i) {
    if (std::isnan(v[i])) {
      EXPECT_TRUE(std::isnan(back[i]));
    } else {
      EXPECT_EQ(back[i], v[i]);
    }
  }
}

TEST(ReportViewerUnit, ReadsFlagsAndNamesTheBadField) {
  idm::testing::TempDir dir("flags");
  const std::string path = dir / "flags.json";
  std::ofstream(path) << R"({"format": "idm-report-flags", "version": 1, "report": "r",
    "flags": [{"task": "327", "episode": "648642", "frame": 7, "note": "drift", "created": "x"},
              {"task": "327", "episode": "648642", "frame": null, "note": ""}]})";
  const std::vector<idm::viz::ReportFlag> flags = idm::viz::ReadReportFlags(path);
  ASSERT_EQ(flags.size(), 2u);
  EXPECT_EQ(flags[0].frame, 7);
  EXPECT_EQ(flags[0].note, "drift");
  EXPECT_EQ(flags[1].frame, -1);
  auto error = [&](const std::string& text) {
    std::ofstream(path) << text;
    try {
      idm::viz::ReadReportFlags(path);
    } catch (const idm::InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  std::string e = error(R"({"format": "other", "version": 1, "flags": []})");
  EXPECT_NE(e.find("format"), std::string::npos) << e;
  EXPECT_NE(e.find(path), std::string::npos) << e;
  e = error(R"({"format": "idm-report-flags", "version": 1, "flags": [{"task": "a",
    "episode": "b", "frame": -3, "note": ""}]})");
  EXPECT_NE(e.find("flags[0].frame"), std::string::npos) << e;
  EXPECT_NE(e.find("-3"), std::string::npos) << e;
  e = error(
      R"({"format": "idm-report-flags", "version": 1, "flags": [{"task": 5, "episode": "b"}]})");
  EXPECT_NE(e.find("flags[0].task"), std::string::npos) << e;
  e = error(R"({"format": "idm-report-flags", "version": 1, "flags": [{"task": "a",
    "episode": "b", "colour": "red"}]})");
  EXPECT_NE(e.find("flags[0].colour"), std::string::npos) << e;
  e = error(R"({"format": "idm-report-flags", "version": 2, "flags": []})");
  EXPECT_NE(e.find("version"), std::string::npos) << e;
  e = error("[1, 2");
  EXPECT_NE(e.find(path), std::string::npos) << e;
}

TEST_F(ReportViewer, WritesPagesVideosAndData) {
  ASSERT_EQ(run_.code, 0) << run_.out;
  EXPECT_NE(run_.out.find("2 episode pages"), std::string::npos) << run_.out;
  for (const char* f : {"episodes.html", "episodes/327-648642.html", "episodes/episode-00002.html",
                        "viewer.js", "episodes.js", "flags.js", "dom.js", "videos/327-648642.webm",
                        "videos/episode-00002.webm"}) {
    EXPECT_TRUE(fs::is_regular_file(report_ + "/" + f)) << f;
  }
  // One video frame per dataset frame, at the overlay's size (2 x 64 x 48 -> >= 256 high: 6x).
  cv::VideoCapture cap(report_ + "/videos/327-648642.webm");
  ASSERT_TRUE(cap.isOpened());
  int frames = 0;
  cv::Mat f;
  while (cap.read(f)) ++frames;
  EXPECT_EQ(frames, idm::testing::kT);
  EXPECT_EQ(f.rows, 0);  // read past the end
  EXPECT_EQ(static_cast<int>(cap.get(cv::CAP_PROP_FRAME_HEIGHT)), 6 * idm::testing::kH);

  const nlohmann::json d = Blob(Page(), "episode-data");
  ASSERT_TRUE(d.is_object());
  EXPECT_EQ(d["task"], "327");
  EXPECT_EQ(d["frames"], idm::testing::kT);
  EXPECT_EQ(d["video"], "videos/327-648642.webm");
  ASSERT_EQ(d["series"].size(), 2u);
  // Ground truth and predictions round-trip; the buckets follow occupancy and the arms.
  const std::vector<float> gt = Floats(d["gt"]), pred = Floats(d["series"][1]["pred"]);
  ASSERT_EQ(gt.size(), 16u * idm::testing::kT);
  const int e = preds_[1].FindEpisode("327", "648642");
  const int64_t r0 = preds_[1].EpisodeRows(e).first;
  for (int t = 0; t < idm::testing::kT; ++t) {
    for (int k = 0; k < 16; ++k) {
      EXPECT_EQ(gt[t * 16 + k], preds_[1].gt[(r0 + t) * 16 + k]);
      EXPECT_EQ(pred[t * 16 + k], preds_[1].pred[(r0 + t) * 16 + k]);
    }
    EXPECT_EQ(d["bucket"][t], t < 6 ? 0 : (t < 14 ? 1 : 2)) << t;
  }
  EXPECT_TRUE(d["series"][1]["dfa"].is_null());
  EXPECT_EQ(Floats(d["series"][0]["dfa"]).size(), 4u * idm::testing::kT);
  // Per-episode metrics: the baseline's L1 is 0.04 on every frame.
  EXPECT_NEAR(d["series"][1]["metrics"]["all"]["l1"].get<double>(), 0.04, 1e-5);
  EXPECT_EQ(d["series"][0]["metrics"]["absent"]["frames"], 6);
  // The cases link to their episode's page.
  const nlohmann::json cases = Blob(report_ + "/cases.html", "report-data");
  int linked = 0;
  for (const auto& c : cases["cases"]) {
    if (c["task"] == "327") {
      EXPECT_EQ(c["episode_page"], "episodes/327-648642.html");
      ++linked;
    } else {
      EXPECT_EQ(c["episode_page"], "episodes/episode-00002.html");
    }
  }
  EXPECT_GT(linked, 0);
  // 3D view when three.js is installed: poses per frame for every moving part.
  if (!idm::viz::FindThreeJs().empty()) {
    EXPECT_TRUE(fs::is_regular_file(report_ + "/three.min.js"));
    EXPECT_TRUE(fs::is_regular_file(report_ + "/episodes/robot.js"));
    const size_t poses = Floats(d["gt_poses"]).size();
    EXPECT_GT(poses, 0u);
    EXPECT_EQ(poses % (7 * idm::testing::kT), 0u);
    EXPECT_EQ(Floats(d["series"][0]["poses"]).size(), poses);
  }
  // Hostile ids are only inside the JSON blob and escaped HTML, never in a file name.
  const std::string hostile = idm::testing::FileBytes(report_ + "/episodes/episode-00002.html");
  EXPECT_EQ(hostile.find("<img src=x"), std::string::npos);
  EXPECT_NE(hostile.find("&lt;img src=x onerror=alert(1)&gt;"), std::string::npos);
  EXPECT_EQ(Blob(report_ + "/episodes/episode-00002.html", "episode-data")["task"], kHostileTask);
}

TEST_F(ReportViewer, FlagsFileErrorsNameTheFileAndField) {
  ASSERT_EQ(run_.code, 0) << run_.out;
  const std::string bad = *dir_ / "bad_flags.json";
  std::ofstream(bad) << R"({"format": "idm-report-flags", "version": 1,
    "flags": [{"task": "327", "episode": "648642", "frame": "seven", "note": ""}]})";
  const Result r = Idm("report --eval " + *dir_ / "eval_a" + " --data " + data_ + " --out " +
                       *dir_ / "bad_report" + " --flags " + bad);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find(bad), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("flags[0].frame"), std::string::npos) << r.out;
  EXPECT_FALSE(fs::exists(*dir_ / "bad_report/index.html"));
  const Result missing = Idm("report --eval " + *dir_ / "eval_a" + " --data " + data_ + " --out " +
                             *dir_ / "bad_report" + " --flags " + *dir_ / "none.json");
  EXPECT_EQ(missing.code, 1) << missing.out;
  EXPECT_NE(missing.out.find("none.json"), std::string::npos) << missing.out;
}

class ReportViewerBrowser : public ReportViewer {
 protected:
  void SetUp() override {
    ASSERT_EQ(run_.code, 0) << run_.out;
    if (!idm::testing::HaveChromiumBinary()) {
      GTEST_SKIP() << "chromium is not installed (apt-get install chromium)";
    }
    profile_ = std::make_unique<idm::testing::TempDir>("profile");
    browser_ = std::make_unique<idm::testing::ChromiumCdp>(profile_->path());
  }
  std::unique_ptr<idm::testing::TempDir> profile_;
  std::unique_ptr<idm::testing::ChromiumCdp> browser_;
};

TEST_F(ReportViewerBrowser, EpisodePagePlaysSeeksFollowsAndDraws) {
  idm::testing::ChromiumCdp& b = *browser_;
  b.Open(Url("episodes/327-648642.html"));
  ASSERT_TRUE(b.WaitFor("window.idmViewer")) << "viewer.js did not run";
  // The video decodes (readyState >= 2: HAVE_CURRENT_DATA) and plays.
  ASSERT_TRUE(b.WaitFor("document.getElementById('video').readyState >= 2"))
      << b.Eval("document.getElementById('video').readyState").dump();
  const double fps = Blob(Page(), "episode-data")["fps"].get<double>();
  ASSERT_GT(fps, 0);
  EXPECT_NEAR(b.Eval("document.getElementById('video').duration").get<double>(),
              idm::testing::kT / fps, 0.5 / fps);
  const double x0 = b.Eval("idmViewer.cursorX()").get<double>();
  b.Eval("document.getElementById('video').play()");
  ASSERT_TRUE(b.WaitFor("document.getElementById('video').currentTime > 0.4"));
  EXPECT_TRUE(b.WaitFor("idmViewer.frame() > 3")) << b.Eval("idmViewer.frame()").dump();
  EXPECT_GT(b.Eval("idmViewer.cursorX()").get<double>(), x0);
  b.Eval("document.getElementById('video').pause()");
  // Seek to frame 12: the video lands in that frame and every cursor moves there.
  b.Eval("idmViewer.seek(12)");
  ASSERT_TRUE(b.WaitFor("!document.getElementById('video').seeking"));
  EXPECT_NEAR(b.Eval("document.getElementById('video').currentTime").get<double>(), 12.5 / fps,
              1e-3);
  EXPECT_EQ(b.Eval("idmViewer.frame()"), 12);
  const nlohmann::json xs = b.Eval(
      "Array.prototype.map.call(document.querySelectorAll('line.cursor'), "
      "function (l) { return parseFloat(l.getAttribute('x1')); })");
  ASSERT_GE(xs.size(), 17u);  // 16 trajectories + occupancy (+ 2 DFA heatmaps)
  // A click at 1/4 of a trajectory plot's width seeks there.
  b.Eval(
      "(function () { var s = document.querySelector('svg.traj'); var r = "
      "s.getBoundingClientRect(); var x = r.left + 36 + 0.25 * (r.width - 40); "
      "s.dispatchEvent(new MouseEvent('click', {clientX: x, clientY: r.top + 50, bubbles: "
      "true})); })()");
  EXPECT_EQ(b.Eval("idmViewer.frame()"), std::lround(0.25 * (idm::testing::kT - 1)));
  ASSERT_TRUE(b.WaitFor("!document.getElementById('video').seeking"));
  EXPECT_NEAR(b.Eval("document.getElementById('video').currentTime").get<double>(),
              (std::lround(0.25 * (idm::testing::kT - 1)) + 0.5) / fps, 1e-3);
  // Spans: heavy and absent frames are shaded.
  EXPECT_GT(b.Eval("document.querySelectorAll('svg.traj rect.span-1').length").get<int>(), 0);
  EXPECT_GT(b.Eval("document.querySelectorAll('svg.traj rect.span-2').length").get<int>(), 0);
  // The 3D canvas draws: pixels other than the white background.
  if (!idm::viz::FindThreeJs().empty()) {
    ASSERT_TRUE(b.WaitFor("idmViewer.done3d()"));
    ASSERT_EQ(b.Eval("idmViewer.has3d()"), true)
        << b.Eval("document.getElementById('three-note').textContent");
    b.Eval("idmViewer.draw3d()");
    const int drawn = b.Eval(
                           "(function () { var c = document.getElementById('three-view'); var t "
                           "= document.createElement('canvas'); t.width = c.width; t.height = "
                           "c.height; var g = t.getContext('2d'); g.drawImage(c, 0, 0); var d = "
                           "g.getImageData(0, 0, t.width, t.height).data, n = 0; for (var i = "
                           "0; i < d.length; i += 4) if (d[i] < 240 || d[i + 1] < 240 || d[i + "
                           "2] < 240) ++n; return n; })()")
                          .get<int>();
    EXPECT_GT(drawn, 500) << "the 3D view drew (almost) nothing";
    // Red (prediction) and green (ground truth): each alone through its checkbox.
    const std::string count_colours =
        "(function () { var c = document.getElementById('three-view'); var t = "
        "document.createElement('canvas'); t.width = c.width; t.height = c.height; var g = "
        "t.getContext('2d'); g.drawImage(c, 0, 0); var d = g.getImageData(0, 0, t.width, "
        "t.height).data, r = 0, gr = 0; for (var i = 0; i < d.length; i += 4) { if (d[i] > d[i + "
        "1] + 60 && d[i] > d[i + 2] + 60) ++r; if (d[i + 1] > d[i] + 30 && d[i + 1] > d[i + 2] + "
        "30) ++gr; } return [r, gr]; })()";
    auto toggle = [&](const char* id) {
      b.Eval(std::string("document.getElementById('") + id + "').click()");
    };
    toggle("show-pred");  // ground truth only
    nlohmann::json colours = b.Eval(count_colours);
    EXPECT_GT(colours[1].get<int>(), 500) << colours.dump();
    EXPECT_LT(colours[0].get<int>(), 20) << colours.dump();
    toggle("show-pred");
    toggle("show-gt");  // prediction only
    colours = b.Eval(count_colours);
    EXPECT_GT(colours[0].get<int>(), 500) << colours.dump();
    EXPECT_LT(colours[1].get<int>(), 20) << colours.dump();
    toggle("show-gt");
  }
  // Not wider than the window, and no console errors, exceptions or CSP violations.
  EXPECT_LE(b.Eval("document.documentElement.scrollWidth").get<int>(),
            b.Eval("window.innerWidth").get<int>());
  const std::string shots = std::getenv("IDM_REPORT_SHOTS") ? std::getenv("IDM_REPORT_SHOTS") : "";
  if (!shots.empty()) b.Screenshot(shots + "/viewer_test_episode.png");
  EXPECT_TRUE(b.Errors().empty()) << b.Errors().front();
}

TEST_F(ReportViewerBrowser, FlagRoundTripsThroughExportAndIdmReport) {
  idm::testing::ChromiumCdp& b = *browser_;
  b.Open(Url("episodes/327-648642.html#frame=7"));
  ASSERT_TRUE(b.WaitFor("window.idmViewer"));
  EXPECT_EQ(b.Eval("idmViewer.frame()"), 7);
  b.Eval("document.getElementById('flag-note').value = 'left arm drifts <b>here</b>'");
  b.Eval("document.getElementById('flag-frame').click()");
  b.Eval("document.getElementById('flag-note').value = 'whole episode'");
  b.Eval("document.getElementById('flag-episode').click()");
  EXPECT_EQ(b.Eval("document.querySelectorAll('#flags li').length"), 2);
  EXPECT_EQ(b.Eval("document.getElementById('flags-export').textContent"), "export flags (2)");
  // Persisted: a reload shows them again.
  b.Open(Url("episodes/327-648642.html"));
  ASSERT_TRUE(b.WaitFor("window.idmViewer"));
  EXPECT_EQ(b.Eval("document.querySelectorAll('#flags li').length"), 2);
  // Export through the download link.
  idm::testing::TempDir downloads("downloads");
  b.AllowDownloads(downloads.path());
  b.Eval("document.getElementById('flags-export').click()");
  const std::string file = downloads / "idm-report-flags.json";
  for (int i = 0; i < 100 && !fs::exists(file); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ASSERT_TRUE(fs::exists(file)) << "no download";
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const std::string again = *dir_ / "report_flags";
  const Result r = Idm("report --eval " + *dir_ / "eval_a" + " --data " + data_ + " --out " +
                       again + " --worst 1 --worst-light 0 --no-episode-videos --flags " + file);
  ASSERT_EQ(r.code, 0) << r.out << idm::testing::FileBytes(file);
  EXPECT_NE(r.out.find("2 flags"), std::string::npos) << r.out;
  const std::string index = idm::testing::FileBytes(again + "/index.html");
  EXPECT_NE(index.find("left arm drifts &lt;b&gt;here&lt;/b&gt;"), std::string::npos) << index;
  EXPECT_NE(index.find("href=\"episodes/327-648642.html#frame=7\""), std::string::npos);
  EXPECT_NE(index.find("whole episode"), std::string::npos);
  size_t rows = 0;
  for (size_t at = index.find("class=\"flag-row\""); at != std::string::npos;
       at = index.find("class=\"flag-row\"", at + 1)) {
    ++rows;
  }
  EXPECT_EQ(rows, 2u);
  EXPECT_TRUE(b.Errors().empty()) << b.Errors().front();
}

TEST_F(ReportViewerBrowser, EpisodeIndexFiltersSortsAndFitsTheWindow) {
  idm::testing::ChromiumCdp& b = *browser_;
  b.Open(Url("episodes.html"));
  const std::string rows = "document.querySelectorAll('#episodes-body tr').length";
  ASSERT_TRUE(b.WaitFor(rows + " > 0"));
  EXPECT_EQ(b.Eval(rows), 4);  // 2 episodes x 2 methods
  EXPECT_EQ(b.Eval("document.getElementById('e-status').textContent"), "showing 4 of 4 rows");
  b.Eval("location.hash = '#method=baseline&occ=absent'");
  ASSERT_TRUE(b.WaitFor(rows + " === 0"));  // the baseline has no per-arm occupancy
  b.Eval("location.hash = '#method=dfa-model&occ=absent'");
  ASSERT_TRUE(b.WaitFor(rows + " === 2"));
  b.Eval("location.hash = '#task=' + encodeURIComponent('" + std::string(kHostileTask) + "')");
  ASSERT_TRUE(b.WaitFor(rows + " === 2"));
  EXPECT_EQ(b.Eval("document.querySelector('#episodes-body tr td').textContent"), kHostileTask);
  EXPECT_EQ(b.Eval("document.querySelectorAll('#episodes-body img').length"), 0);
  b.Eval("location.hash = '#min=0.03&sort=l1&dir=desc'");  // baseline 0.04 > 0.03 > 0.02
  ASSERT_TRUE(b.WaitFor(rows + " === 2"));
  EXPECT_EQ(b.Eval("document.querySelector('#episodes-body tr').getAttribute('data-method')"), "1");
  EXPECT_LE(b.Eval("document.documentElement.scrollWidth").get<int>(),
            b.Eval("window.innerWidth").get<int>());
  EXPECT_TRUE(b.Errors().empty()) << b.Errors().front();
}

TEST_F(ReportViewerBrowser, CasesAndSummaryFitA1280Window) {
  idm::testing::ChromiumCdp& b = *browser_;
  for (const char* page : {"cases.html", "index.html"}) {
    b.Open(Url(page));
    ASSERT_TRUE(b.WaitFor("document.readyState === 'complete'"));
    EXPECT_EQ(b.Eval("window.innerWidth"), 1280);
    EXPECT_EQ(b.Eval("document.documentElement.scrollWidth"), 1280) << page;
  }
  EXPECT_GT(b.Eval("document.querySelectorAll('a[href=\"episodes.html\"]').length").get<int>(), 0);
  EXPECT_TRUE(b.Errors().empty()) << b.Errors().front();
}

}  // namespace

namespace {

// Screenshots and open times of an existing report (docs/REPORT.md makes its pictures with it):
//   IDM_REPORT_SCREENSHOT_OF=REPORT IDM_REPORT_SHOTS=docs/images/report \
//     build/tests/viz/test_report_viewer --gtest_filter='*ScreenshotsOfAReport*'
// Skipped without IDM_REPORT_SCREENSHOT_OF. Writes index.png, cases.png, episodes.png and
// episode.png (the first episode page at frame IDM_REPORT_FRAME, default 40) into IDM_REPORT_SHOTS
// and prints, per page, the time from navigation to the page being ready (load event; for the
// episode page: viewer.js ran, the video has its frame, the 3D view drew).
TEST(ReportViewerScreenshots, ScreenshotsOfAReport) {
  const char* report = std::getenv("IDM_REPORT_SCREENSHOT_OF");
  if (report == nullptr || !*report) GTEST_SKIP() << "set IDM_REPORT_SCREENSHOT_OF=REPORT";
  if (!idm::testing::HaveChromiumBinary()) GTEST_SKIP() << "chromium is not installed";
  const std::string shots = std::getenv("IDM_REPORT_SHOTS") ? std::getenv("IDM_REPORT_SHOTS") : ".";
  const int frame =
      std::getenv("IDM_REPORT_FRAME") ? std::atoi(std::getenv("IDM_REPORT_FRAME")) : 40;
  fs::create_directories(shots);
  const nlohmann::json index = Blob(std::string(report) + "/episodes.html", "episodes-data");
  ASSERT_TRUE(index.is_object() && !index["rows"].empty()) << "no episode index in " << report;
  idm::testing::TempDir profile("shots");
  idm::testing::ChromiumCdp b(profile.path(), 1280, 1000);
  auto url = [&](const std::string& rel) {
    return "file://" + fs::absolute(std::string(report) + "/" + rel).string();
  };
  for (const std::string page : {"index", "cases", "episodes"}) {
    const auto t0 = std::chrono::steady_clock::now();
    b.Open(url(page + ".html"));
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double load =
        b.Eval("performance.timing.loadEventEnd - performance.timing.navigationStart")
            .get<double>();
    std::printf("open %s.html: %.2f s (load event %.2f s after navigation start)\n", page.c_str(),
                s, load / 1000);
    b.Screenshot(shots + "/" + page + ".png");
  }
  const std::string episode = index["rows"][0]["page"].get<std::string>();
  const auto t0 = std::chrono::steady_clock::now();
  b.Open(url(episode + "#frame=" + std::to_string(frame)));
  ASSERT_TRUE(b.WaitFor(
      "window.idmViewer && idmViewer.done3d() && document.getElementById('video').readyState >= 2",
      60));
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf(
      "open %s (viewer ready, video frame decoded, 3D %s): %.2f s (%.2f s after navigation "
      "start; load event %.2f s)\n",
      episode.c_str(), b.Eval("idmViewer.has3d()") == true ? "drawn" : "absent", s,
      b.Eval("performance.now()").get<double>() / 1000,
      b.Eval("performance.timing.loadEventEnd - performance.timing.navigationStart").get<double>() /
          1000);
  b.Eval("idmViewer.seek(" + std::to_string(frame) + ")");
  b.WaitFor("!document.getElementById('video').seeking");
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  b.Screenshot(shots + "/episode.png");
  b.Eval("window.scrollTo(0, document.getElementById('trajectories').offsetTop - 10)");
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  b.Screenshot(shots + "/episode_trajectories.png");
  for (const std::string& e : b.Errors()) ADD_FAILURE() << e;
}

}  // namespace

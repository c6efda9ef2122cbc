// Tests of the HTML failure-case report (viz/html_report.h, `idm report`): escaping of the JSON
// blob and of server-written HTML, and an end-to-end run over a tiny hand-made dataset whose
// task and method names are hostile strings, opened in headless Chromium (Debian `chromium`):
// row count, selection of the worst heavy cases, escaped text without injected elements, URL
// hash filters, and a screenshot. The Chromium tests skip when chromium is not installed.
#include "viz/html_report.h"

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "datasets/formats/episode.h"
#include "datasets/formats/predictions.h"
#include "diagnostics/metrics.h"
#include "tests/datasets/episode_test_util.h"
#include "tests/support/temp_dir.h"

namespace {

namespace fs = std::filesystem;

const char kHostileTask[] = "<img src=x onerror=alert(1)>";
const char kHostileEpisode[] = "7<!--x";
// "</script>" closes a script element, U+2028 ends a JS line in old engines.
const std::string kHostileModel = "</script><script>alert(2)</script>\xE2\x80\xA8m";

struct Result {
  int code = -1;
  std::string out;
};

Result Shell(const std::string& cmd_without_redirect) {
  static int counter = 0;
  const fs::path log =
      fs::temp_directory_path() /
      ("idm_report_test_" + std::to_string(::getpid()) + "_" + std::to_string(counter++) + ".log");
  const std::string cmd = cmd_without_redirect + " > " + log.string() + " 2>&1";
  const int status = std::system(cmd.c_str());
  Result r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = idm::testing::FileBytes(log.string());
  fs::remove(log);
  return r;
}

Result Idm(const std::string& args) { return Shell(std::string(IDM_EXE) + " " + args); }

bool HaveChromium() { return std::system("command -v chromium > /dev/null 2>&1") == 0; }

/// Headless Chromium's DOM after the page's script ran (virtual time lets timers finish).
std::string DumpDom(const std::string& url, const std::string& profile) {
  const std::string cmd =
      "chromium --headless --no-sandbox --disable-gpu --user-data-dir=" + profile +
      " --virtual-time-budget=2000 --dump-dom '" + url + "' 2>/dev/null";
  std::string out;
  FILE* pipe = ::popen(cmd.c_str(), "r");
  if (pipe == nullptr) return out;
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof(buf), pipe)) > 0) out.append(buf, n);
  ::pclose(pipe);
  return out;
}

int Count(const std::string& s, const std::string& part) {
  int n = 0;
  for (size_t at = s.find(part); at != std::string::npos; at = s.find(part, at + 1)) ++n;
  return n;
}

struct Row {
  std::string id, occ;
  double l1 = 0;
  int method = -1;
};

/// The case rows of a dumped DOM, in document order (attributes as report.js sets them).
std::vector<Row> Rows(const std::string& dom) {
  std::vector<Row> rows;
  const std::regex re(
      "<tr class=\"case-row\" data-case=\"(c[0-9]+)\" data-l1=\"([0-9.]+)\" "
      "data-occ=\"(light|heavy)\" data-method=\"([0-9]+)\">");
  for (auto it = std::sregex_iterator(dom.begin(), dom.end(), re); it != std::sregex_iterator();
       ++it) {
    rows.push_back({(*it)[1], (*it)[3], std::stod((*it)[2]), std::stoi((*it)[4])});
  }
  return rows;
}

// ---------------------------------------------------------------------------------------------

TEST(HtmlReport, HtmlEscapeEscapesMarkupCharacters) {
  EXPECT_EQ(idm::viz::HtmlEscape("<a href=\"x\">'&'</a>"),
            "&lt;a href=&quot;x&quot;&gt;&#39;&amp;&#39;&lt;/a&gt;");
  EXPECT_EQ(idm::viz::HtmlEscape("plain 123"), "plain 123");
}

TEST(HtmlReport, ScriptSafeJsonCannotCloseTheScriptAndRoundTrips) {
  const std::string nasty = kHostileModel + " <!-- --> & \xE2\x80\xA9 end";
  const nlohmann::json j = {{"s", nasty}, {"list", {kHostileTask, "</SCRIPT>"}}};
  const std::string text = idm::viz::ScriptSafeJson(j);
  EXPECT_EQ(text.find('<'), std::string::npos) << text;
  EXPECT_EQ(text.find('>'), std::string::npos) << text;
  EXPECT_EQ(text.find('&'), std::string::npos) << text;
  EXPECT_EQ(text.find("\xE2\x80\xA8"), std::string::npos);
  EXPECT_EQ(text.find("\xE2\x80\xA9"), std::string::npos);
  EXPECT_NE(text.find("\\u2028"), std::string::npos);
  EXPECT_EQ(nlohmann::json::parse(text), j);
}

// ---------------------------------------------------------------------------------------------

// Two episodes (one with hostile task and episode ids), two methods: "hostile" (DFA, 4 angles,
// metrics.json) and "baseline" (no DFA, no metrics.json). Occupancy is set per row: even frames
// heavy (0.05), odd frames light (0.5); method m's error on frame t of episode e is
// 0.01 (t + 1)(m + 1) + 0.001 e on dimension t % 16, so the worst cases are known: per method,
// heavy frames 18 and 16 and light frame 19 of both episodes.
class ReportEndToEnd : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new idm::testing::TempDir("report");
    data_ = *dir_ / "data";
    idm::EpisodeWriter writer(data_);
    const std::vector<std::pair<std::string, std::string>> ids = {{"327", "648642"},
                                                                  {kHostileTask, kHostileEpisode}};
    for (const auto& [task, id] : ids) {
      writer.Write(idm::testing::MakeEpisode(task, id), idm::testing::MakeFrames(),
                   idm::testing::MakeMasks());
    }
    for (int m = 0; m < 2; ++m) {
      idm::Predictions p;
      p.model = m == 0 ? kHostileModel : "baseline";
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
          const double err = 0.01 * (t + 1) * (m + 1) + 0.001 * e;
          pred[t % 16] += static_cast<float>(err);
          const bool heavy = t % 2 == 0;
          const std::vector<float> w = {0.1f, 0.2f, 0.3f, 0.4f};
          // Per-arm occupancy for the first method only: heavy frames alternate between both
          // arms visible (t % 4 == 0) and the left arm absent.
          const float arms[2] = {heavy ? (t % 4 == 0 ? 0.03f : 0.f) : 0.3f, heavy ? 0.02f : 0.2f};
          p.AddRow(e, t, heavy ? 0.05f : 0.5f, t % 5 == 0, gt.data(), pred.data(),
                   m == 0 ? w.data() : nullptr, m == 0 ? arms : nullptr);
          const double l1 = std::abs(static_cast<double>(pred[t % 16]) - gt[t % 16]);
          (heavy ? heavy_l1_[m] : light_l1_[m]).push_back(l1);
        }
      }
      const std::string eval = *dir_ / (m == 0 ? "eval_a" : "eval_b");
      fs::create_directories(eval);
      idm::WritePredictions(eval + "/predictions.h5", p);
      if (m == 0) {
        std::ofstream(eval + "/metrics.json") << idm::MetricsToJson(idm::ComputeMetrics(p)).dump();
      }
    }
    // A figure folder as `idm figures` writes it.
    figs_ = *dir_ / "figs";
    fs::create_directories(figs_);
    cv::imwrite(figs_ + "/teaser.png", cv::Mat(40, 60, CV_8UC3, cv::Scalar(10, 200, 30)));
    std::ofstream(figs_ + "/teaser.gp") << "plot sin(x)\n";
    std::ofstream(figs_ + "/index.json") << nlohmann::json{
        {"figures",
         {{{"name", "teaser"},
           {"title", "L1 <light> vs heavy"},
           {"caption", "caption & more"},
           {"png", "teaser.png"},
           {"gp", "teaser.gp"}}}}}.dump();
    report_ = *dir_ / "report";
    run_ = Idm("report --eval " + *dir_ / "eval_a" + " --eval " + *dir_ / "eval_b" + " --data " +
               data_ + " --out " + report_ + " --worst 4 --worst-light 2 --min-gap 0 --figures " +
               figs_);
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }

  static idm::testing::TempDir* dir_;
  static std::string data_, figs_, report_;
  static Result run_;
  static std::vector<double> heavy_l1_[2], light_l1_[2];
};
idm::testing::TempDir* ReportEndToEnd::dir_ = nullptr;
std::string ReportEndToEnd::data_, ReportEndToEnd::figs_, ReportEndToEnd::report_;
Result ReportEndToEnd::run_;
std::vector<double> ReportEndToEnd::heavy_l1_[2], ReportEndToEnd::light_l1_[2];

TEST_F(ReportEndToEnd, WritesPagesImagesAndFigures) {
  ASSERT_EQ(run_.code, 0) << run_.out;
  for (const char* f : {"index.html", "cases.html", "report.css", "dom.js", "report.js",
                        "figures/teaser.png", "figures/teaser.gp"}) {
    EXPECT_TRUE(fs::is_regular_file(report_ + "/" + f)) << f;
  }
  // 2 methods x (4 heavy + 2 light) cases, each with an image and a mask.
  for (int i = 1; i <= 12; ++i) {
    char name[64];
    std::snprintf(name, sizeof(name), "/cases/c%05d_image.png", i);
    const cv::Mat img = cv::imread(report_ + name);
    ASSERT_FALSE(img.empty()) << name;
    EXPECT_GE(img.rows, 240) << name;
    std::snprintf(name, sizeof(name), "/cases/c%05d_mask.png", i);
    EXPECT_FALSE(cv::imread(report_ + name).empty()) << name;
  }
  EXPECT_FALSE(fs::exists(report_ + "/cases/c00013_image.png"));

  // Server-side HTML: escaped method names and figure captions, no raw hostile markup.
  const std::string index = idm::testing::FileBytes(report_ + "/index.html");
  EXPECT_NE(index.find("&lt;/script&gt;&lt;script&gt;alert(2)&lt;/script&gt;"), std::string::npos);
  EXPECT_EQ(index.find("<script>alert(2)"), std::string::npos);
  EXPECT_NE(index.find("L1 &lt;light&gt; vs heavy"), std::string::npos);
  EXPECT_NE(index.find("<img src=\"figures/teaser.png\""), std::string::npos);
  EXPECT_EQ(Count(index, "class=\"method-row\""), 2);
  // The metrics table has the heavy buckets: numbers for the method with per-arm occupancy, n/a
  // (all four cells of heavy visible and absent) for the one without.
  EXPECT_NE(index.find(">heavy visible</th>"), std::string::npos);
  EXPECT_NE(index.find(">absent (an arm outside)</th>"), std::string::npos);
  const size_t row0 = index.find("<tr class=\"method-row\">");
  const size_t row1 = index.find("<tr class=\"method-row\">", row0 + 1);
  ASSERT_NE(row1, std::string::npos);
  const std::string first = index.substr(row0, row1 - row0);
  const std::string second = index.substr(row1, index.find("</tr>", row1) - row1);
  EXPECT_EQ(Count(first, "n/a"), 0) << first;
  EXPECT_EQ(Count(second, "n/a"), 8) << second;
  // The blob round-trips the hostile strings exactly.
  const std::string cases = idm::testing::FileBytes(report_ + "/cases.html");
  const std::string open = "<script type=\"application/json\" id=\"report-data\">";
  const size_t a = cases.find(open);
  ASSERT_NE(a, std::string::npos);
  const size_t b = cases.find("</script>", a);
  const nlohmann::json blob =
      nlohmann::json::parse(cases.substr(a + open.size(), b - a - open.size()));
  EXPECT_EQ(blob["methods"][0]["name"], kHostileModel);
  std::set<std::string> tasks;
  for (const auto& c : blob["cases"]) tasks.insert(c["task"].get<std::string>());
  EXPECT_TRUE(tasks.count(kHostileTask));
  EXPECT_EQ(Count(cases, "<script"), 3);  // dom.js, the blob and report.js, nothing injected
  EXPECT_NE(cases.find("rendered with viz/overlay.h"), std::string::npos) << run_.out;
  // No network: nothing refers to another host.
  for (const std::string& page : {index, cases, idm::testing::FileBytes(report_ + "/report.js"),
                                  idm::testing::FileBytes(report_ + "/dom.js")}) {
    EXPECT_EQ(page.find("http://"), page.find("http://www.w3.org/2000/svg"));
    EXPECT_EQ(page.find("https://"), std::string::npos);
  }
}

TEST_F(ReportEndToEnd, RejectsAnotherDatasetAndEscapingFigurePaths) {
  ASSERT_EQ(run_.code, 0) << run_.out;
  // Another dataset: only the first episode.
  const std::string other = *dir_ / "other";
  idm::EpisodeWriter(other).Write(idm::testing::MakeEpisode("327", "648642"),
                                  idm::testing::MakeFrames(), idm::testing::MakeMasks());
  Result r =
      Idm("report --eval " + *dir_ / "eval_a" + " --data " + other + " --out " + *dir_ / "bad1");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("which the dataset does not have"), std::string::npos) << r.out;
  // A figure index naming a file outside its folder.
  const std::string figs = *dir_ / "evil_figs";
  fs::create_directories(figs);
  std::ofstream(figs + "/index.json")
      << R"({"figures": [{"name": "x", "title": "t", "caption": "c", "png": "../figs/teaser.png"}]})";
  r = Idm("report --eval " + *dir_ / "eval_a" + " --data " + data_ + " --out " + *dir_ / "bad2" +
          " --worst 1 --worst-light 0 --no-overlay --figures " + figs);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("a path that stays inside"), std::string::npos) << r.out;
}

TEST_F(ReportEndToEnd, ChromiumShowsEscapedRowsFiltersAndScreenshot) {
  ASSERT_EQ(run_.code, 0) << run_.out;
  if (!HaveChromium()) GTEST_SKIP() << "chromium is not installed (apt-get install chromium)";
  const std::string profile = *dir_ / "chromium_profile";
  const std::string url = "file://" + fs::absolute(report_ + "/cases.html").string();

  const std::string dom = DumpDom(url, profile);
  ASSERT_NE(dom.find("id=\"cases-body\""), std::string::npos) << dom.substr(0, 2000);
  const std::vector<Row> rows = Rows(dom);
  ASSERT_EQ(rows.size(), 12u) << dom.substr(0, 4000);
  EXPECT_NE(dom.find("showing 12 of 12 cases"), std::string::npos);
  // Default order (rank): the heavy cases first, each group by L1 descending.
  for (size_t i = 1; i < rows.size(); ++i) {
    EXPECT_FALSE(rows[i - 1].occ == "light" && rows[i].occ == "heavy") << i;
    if (rows[i - 1].occ == rows[i].occ) {
      EXPECT_GE(rows[i - 1].l1, rows[i].l1 - 1e-9) << i;
    }
  }
  // The selection: each method's 4 largest heavy errors and 2 largest light ones.
  for (int m = 0; m < 2; ++m) {
    std::vector<double> heavy = heavy_l1_[m], light = light_l1_[m];
    std::sort(heavy.rbegin(), heavy.rend());
    std::sort(light.rbegin(), light.rend());
    std::vector<double> got_heavy, got_light;
    for (const Row& r : rows) {
      if (r.method == m) (r.occ == "heavy" ? got_heavy : got_light).push_back(r.l1);
    }
    std::sort(got_heavy.rbegin(), got_heavy.rend());
    std::sort(got_light.rbegin(), got_light.rend());
    ASSERT_EQ(got_heavy.size(), 4u);
    ASSERT_EQ(got_light.size(), 2u);
    for (int k = 0; k < 4; ++k) EXPECT_NEAR(got_heavy[k], heavy[k], 1e-5) << m << " " << k;
    for (int k = 0; k < 2; ++k) EXPECT_NEAR(got_light[k], light[k], 1e-5) << m << " " << k;
  }
  // Hostile strings are text: escaped in the serialised DOM, no element made from them.
  EXPECT_NE(dom.find("&lt;img src=x onerror=alert(1)&gt;"), std::string::npos);
  EXPECT_EQ(dom.find("<img src=\"x\""), std::string::npos);
  EXPECT_EQ(dom.find("<img src=x"), std::string::npos);
  EXPECT_EQ(dom.find("onerror=\""), std::string::npos);
  EXPECT_NE(dom.find("&lt;/script&gt;&lt;script&gt;alert(2)&lt;/script&gt;"), std::string::npos);
  EXPECT_EQ(Count(dom, "<script"), 3);  // dom.js, the data blob, report.js
  EXPECT_NE(dom.find("7&lt;!--x"), std::string::npos);
  // DFA bars and trajectory snippets are there.
  EXPECT_GE(Count(dom, "<svg"), 12 * 2);
  EXPECT_GE(Count(dom, "<polyline"), 12 * 2);

  // The summary page runs report.js too: the metrics table's headers become sortable.
  const std::string index =
      DumpDom("file://" + fs::absolute(report_ + "/index.html").string(), profile);
  EXPECT_NE(index.find("id=\"metrics-table\""), std::string::npos);
  EXPECT_GE(Count(index, "class=\"sortable\""), 1) << index.substr(0, 3000);

  // Filters from the URL hash.
  std::vector<Row> light = Rows(DumpDom(url + "#occ=light", profile));
  ASSERT_EQ(light.size(), 4u);
  for (const Row& r : light) EXPECT_EQ(r.occ, "light");
  std::vector<Row> base = Rows(DumpDom(url + "#method=baseline&occ=heavy", profile));
  ASSERT_EQ(base.size(), 4u);
  for (const Row& r : base) {
    EXPECT_EQ(r.method, 1);
    EXPECT_EQ(r.occ, "heavy");
  }
  // The hostile task, percent-encoded in the hash.
  std::vector<Row> task = Rows(
      DumpDom(url + "#task=%3Cimg%20src%3Dx%20onerror%3Dalert(1)%3E&sort=l1&dir=asc", profile));
  ASSERT_EQ(task.size(), 6u);  // 2 heavy + 1 light per method
  for (size_t i = 1; i < task.size(); ++i) EXPECT_LE(task[i - 1].l1, task[i].l1 + 1e-9);

  // Screenshot of the default view: a non-empty PNG of the window size.
  const std::string shot = *dir_ / "cases.png";
  const Result s = Shell(
      "chromium --headless --no-sandbox --disable-gpu --user-data-dir=" + profile +
      " --virtual-time-budget=2000 --screenshot=" + shot + " --window-size=1280,900 '" + url + "'");
  ASSERT_TRUE(fs::is_regular_file(shot)) << s.out;
  const std::string bytes = idm::testing::FileBytes(shot);
  ASSERT_GT(bytes.size(), 1000u);
  EXPECT_EQ(bytes.substr(1, 3), "PNG");
  const cv::Mat img = cv::imread(shot);
  ASSERT_FALSE(img.empty());
  EXPECT_EQ(img.cols, 1280);
  EXPECT_EQ(img.rows, 900);
  cv::Scalar mean, stddev;
  cv::meanStdDev(img, mean, stddev);
  EXPECT_GT(stddev[0] + stddev[1] + stddev[2], 5.0);  // not a blank page
}

}  // namespace

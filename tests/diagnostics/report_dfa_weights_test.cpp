// MakeReport's "DFA weights" table on index.html (diagnostics/report.h, viz/html_report.h): a
// row for an eval folder whose predictions carry DFA weights, with the statistics of
// dfa_weight_stats.h, and no table for predictions without weights.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "diagnostics/report.h"
#include "tests/diagnostics/synth_eval_fixture.h"

namespace idm {
namespace {

using testing::SharedSynthEval;
using testing::TempDir;

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string Six(double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.6f", v);
  return buf;
}

/// The shared synth eval's predictions with DFA weights over 0, 45, 90, 135 degrees: every fourth
/// row uniform (entropy 1, its argmax the first angle), the others one-hot on 90 degrees.
Predictions WithWeights(Predictions p) {
  p.model = "dfa_model";
  p.dfa_angles_deg = {0, 45, 90, 135};
  p.dfa_weights.clear();
  for (int64_t r = 0; r < p.NumFrames(); ++r) {
    const std::vector<float> w =
        r % 4 == 0 ? std::vector<float>(4, 0.25f) : std::vector<float>{0, 0, 1, 0};
    p.dfa_weights.insert(p.dfa_weights.end(), w.begin(), w.end());
  }
  p.Check("WithWeights");
  return p;
}

diagnostics::ReportOptions Options(const std::vector<std::string>& evals, const std::string& out) {
  diagnostics::ReportOptions o;
  o.evals = evals;
  o.data = SharedSynthEval().root;
  o.out = out;
  o.worst = 1;
  o.worst_light = 0;
  o.min_gap = 0;
  o.overlays = false;
  o.episodes = false;
  return o;
}

TEST(ReportDfaWeights, IndexHasTheTableForTheMethodWithWeightsOnly) {
  const testing::SynthEval& d = SharedSynthEval();
  TempDir tmp("report_dfa_weights");
  const Predictions weighted = WithWeights(d.preds);
  const std::string dfa_eval = tmp / "eval_dfa";
  testing::WriteEvalFolder(weighted, dfa_eval);
  diagnostics::MakeReport(Options({d.eval_dir, dfa_eval}, tmp / "out"));
  const std::string html = ReadText(tmp / "out/index.html");

  const size_t table = html.find("<table class=\"sortable-table\" id=\"dfa-weights-table\">");
  ASSERT_NE(table, std::string::npos) << html;
  EXPECT_NE(html.find("<h2>DFA weights</h2>"), std::string::npos);
  // One column per angle.
  for (const char* deg : {"0&deg;", "45&deg;", "90&deg;", "135&deg;"})
    EXPECT_NE(html.find(deg, table), std::string::npos) << deg;
  // One row, the weighted method's; the method without weights has none.
  const std::string row_open = "<tr class=\"dfa-weights-row\">";
  const size_t row = html.find(row_open, table);
  ASSERT_NE(row, std::string::npos);
  EXPECT_EQ(html.find(row_open, row + 1), std::string::npos) << "a second row";
  const std::string row_html = html.substr(row, html.find("</tr>", row) - row);
  EXPECT_NE(row_html.find(">dfa_model</td>"), std::string::npos) << row_html;
  EXPECT_EQ(row_html.find("handmade"), std::string::npos) << row_html;

  // The numbers: u uniform rows of n; entropy mean u / n, one-hot share (n - u) / n, the dominant
  // shares u / n (0 deg), 0, (n - u) / n (90 deg), 0.
  const int64_t n = weighted.NumFrames();
  const int64_t u = (n + 3) / 4;
  ASSERT_GT(n - u, u);  // median 0: most rows one-hot
  const double mean = static_cast<double>(u) / n, one_hot = static_cast<double>(n - u) / n;
  const std::string want = "<td class=\"num\" data-v=\"" + std::to_string(n) + "\">" +
                           std::to_string(n) + "</td><td class=\"num\" data-v=\"" + Six(mean) +
                           "\">";
  EXPECT_NE(row_html.find(want), std::string::npos) << row_html;
  const std::string tail = "data-v=\"" + Six(0.0) + "\">0.000</td><td class=\"num\" data-v=\"" +
                           Six(one_hot) + "\">";  // entropy median 0, then the one-hot share
  EXPECT_NE(row_html.find(tail), std::string::npos) << row_html;
  const size_t share0 = row_html.rfind("data-v=\"" + Six(mean) + "\">");
  const size_t share90 = row_html.rfind("data-v=\"" + Six(one_hot) + "\">");
  ASSERT_NE(share0, std::string::npos);
  ASSERT_NE(share90, std::string::npos);
  EXPECT_GT(share90, share0);  // 0 deg's share before 90 deg's
}

TEST(ReportDfaWeights, NoTableWithoutWeights) {
  const testing::SynthEval& d = SharedSynthEval();
  ASSERT_EQ(d.preds.NumAngles(), 0);
  TempDir tmp("report_no_dfa_weights");
  diagnostics::MakeReport(Options({d.eval_dir}, tmp / "out"));
  const std::string html = ReadText(tmp / "out/index.html");
  ASSERT_NE(html.find("id=\"metrics-table\""), std::string::npos);  // the page was written
  EXPECT_EQ(html.find("dfa-weights-table"), std::string::npos);
  EXPECT_EQ(html.find("<h2>DFA weights</h2>"), std::string::npos);
}

}  // namespace
}  // namespace idm

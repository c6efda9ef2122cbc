// ReadReplaySummary (idm report --replay): every field of an idm replay summary.json typed, a
// value of another type an InputError naming the file and the field, not a bare nlohmann error.
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/error.h"
#include "diagnostics/report.h"
#include "tests/support/temp_dir.h"

namespace {

using nlohmann::json;

json GoodSummary() {
  const json count = {{"episodes", 4},
                      {"successes", 1},
                      {"success_rate", 0.25},
                      {"median_grasp_ee_error_mm_success", 12.5},
                      {"median_grasp_ee_error_mm_failure", nullptr}};
  return {{"trajectory", "predictions"},
          {"predictions", "/e/predictions.h5"},
          {"model", "stableidm"},
          {"data", "/d"},
          {"all", count},
          {"heavy_truncation", {{"episodes", 1}, {"successes", 0}}},
          {"templates", {{"push", count}}}};
}

std::string Write(const idm::testing::TempDir& dir, const json& j) {
  std::ofstream(dir / "summary.json") << j.dump();
  return dir.path();
}

TEST(ReadReplaySummary, ReadsAGoodSummary) {
  idm::testing::TempDir dir("replay_summary_good");
  const idm::viz::ReportReplay r = idm::diagnostics::ReadReplaySummary(Write(dir, GoodSummary()));
  EXPECT_EQ(r.name, "stableidm");
  EXPECT_FALSE(r.control);
  EXPECT_EQ(r.all.episodes, 4);
  EXPECT_EQ(r.all.successes, 1);
  EXPECT_DOUBLE_EQ(r.grasp_error_success_mm, 12.5);
  ASSERT_EQ(r.templates.size(), 1u);
}

TEST(ReadReplaySummary, FieldsOfAnotherTypeAreNamed) {
  struct Case {
    std::function<void(json&)> edit;
    std::string field, found;
  };
  const std::vector<Case> cases = {
      {[](json& j) { j["model"] = 5; }, "model: expected a string", "found 5"},
      {[](json& j) { j["data"] = json::array(); }, "data: expected a string", "found []"},
      {[](json& j) { j["predictions"] = true; }, "predictions: expected a string", "found true"},
      {[](json& j) { j["trajectory"] = "yes"; }, "trajectory: expected \"ground truth\"",
       "found \"yes\""},
      {[](json& j) { j["trajectory"] = 1; }, "trajectory: expected a string", "found 1"},
      {[](json& j) { j["all"]["successes"] = "yes"; }, "all.successes: expected a non-negative",
       "found \"yes\""},
      {[](json& j) { j["all"]["episodes"] = 1e12; }, "all.episodes: expected a non-negative",
       "found 1000000000000"},
      {[](json& j) { j["templates"]["push"] = 3; }, "templates.push.episodes: expected",
       "found missing"},
      {[](json& j) { j["all"]["median_grasp_ee_error_mm_success"] = "12"; },
       "all.median_grasp_ee_error_mm_success: expected a number or null", "found \"12\""},
      {[](json& j) {
         j = json::array({1, 2});
       },
       "expected an object", ""},
  };
  for (size_t i = 0; i < cases.size(); ++i) {
    idm::testing::TempDir dir("replay_summary_" + std::to_string(i));
    json j = GoodSummary();
    cases[i].edit(j);
    const std::string d = Write(dir, j);
    try {
      idm::diagnostics::ReadReplaySummary(d);
      ADD_FAILURE() << "accepted case " << i << ": " << j.dump();
    } catch (const idm::InputError& e) {
      const std::string what = e.what();
      EXPECT_EQ(e.file(), dir / "summary.json") << what;
      EXPECT_NE(what.find(cases[i].field), std::string::npos) << what;
      EXPECT_NE(what.find(cases[i].found), std::string::npos) << what;
    }
  }
}

}  // namespace

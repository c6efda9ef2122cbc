// The report's episode viewer (viz/report_viewer.h, docs/REPORT.md "Episode pages").
#include "viz/report_viewer.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <sstream>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/io.h"
#include "common/json_fields.h"
#include "viz/plots.h"
#include "viz/report_viewer_js.h"

namespace idm::viz {
namespace {

namespace fs = std::filesystem;

bool Plain(const std::string& s) {
  if (s.empty() || s.size() > 64) return false;
  for (char c : s) {
    const bool ok =
        (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_';
    if (!ok) return false;
  }
  return true;
}

std::string Base64(const unsigned char* bytes, size_t n) {
  static const char kTable[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((n + 2) / 3 * 4);
  for (size_t i = 0; i < n; i += 3) {
    const uint32_t a = bytes[i], b = i + 1 < n ? bytes[i + 1] : 0, c = i + 2 < n ? bytes[i + 2] : 0;
    const uint32_t v = (a << 16) | (b << 8) | c;
    out += kTable[(v >> 18) & 63];
    out += kTable[(v >> 12) & 63];
    out += i + 1 < n ? kTable[(v >> 6) & 63] : '=';
    out += i + 2 < n ? kTable[v & 63] : '=';
  }
  return out;
}

/// Little-endian bytes of 32-bit values (the toolkit runs on little-endian machines; checked).
template <typename T>
std::string Base64Of(const std::vector<T>& values) {
  static_assert(sizeof(T) == 4, "32-bit values");
  const uint32_t probe = 1;
  unsigned char first;
  std::memcpy(&first, &probe, 1);
  IDM_ASSERT(first == 1, "the report's base64 arrays assume a little-endian machine");
  return Base64(reinterpret_cast<const unsigned char*>(values.data()), values.size() * 4);
}

nlohmann::json OrNull(const std::vector<float>& v) {
  return v.empty() ? nlohmann::json(nullptr) : nlohmann::json(Float32Base64(v));
}

nlohmann::json SubsetJson(const ReportSubset& s) {
  auto num = [](double v) {
    return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
  };
  return {{"frames", s.frames},
          {"known", s.known},
          {"acc", num(s.acc)},
          {"acc_per_dim", num(s.acc_per_dim)},
          {"l1", num(s.l1)}};
}

nlohmann::json MetricsJson(const EpisodeMethodMetrics& m) {
  return {{"all", SubsetJson(m.all)},
          {"light", SubsetJson(m.light)},
          {"heavy", SubsetJson(m.heavy)},
          {"absent", SubsetJson(m.absent)},
          {"max_l1", std::isfinite(m.max_l1) ? nlohmann::json(m.max_l1) : nlohmann::json(nullptr)},
          {"max_l1_frame", m.max_l1_frame}};
}

/// Distinct colours for up to 10 methods (the figures' palette, then three more), "#rrggbb".
std::string MethodColour(size_t i) {
  static const char* const kExtra[] = {"#222288", "#ee7733", "#009988"};
  if (i < 7) {
    std::string c = PaletteColour(i);  // quoted for gnuplot
    return c.substr(1, c.size() - 2);
  }
  return kExtra[(i - 7) % 3];
}

nlohmann::json MethodsJson(const ReportInput& in) {
  nlohmann::json j = nlohmann::json::array();
  for (size_t i = 0; i < in.methods.size(); ++i) {
    j.push_back({{"name", in.methods[i].name}, {"color", MethodColour(i)}});
  }
  return j;
}

std::string Head(const std::string& title, const std::string& up, bool media) {
  return "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
         "<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; "
         "script-src 'self'; style-src 'self'; img-src 'self'" +
         std::string(media ? "; media-src 'self'" : "") + "\">\n<title>" + HtmlEscape(title) +
         "</title>\n<link rel=\"stylesheet\" href=\"" + up +
         "report.css\">\n</head>\n<body>\n<nav><a href=\"" + up +
         "index.html\">summary</a><a href=\"" + up + "cases.html\">failure cases</a><a href=\"" +
         up + "episodes.html\">episodes</a></nav>\n";
}

}  // namespace

int64_t RobotScene::Triangles() const {
  int64_t n = 0;
  for (const Mesh& m : meshes) n += static_cast<int64_t>(m.indices.size() / 3);
  return n;
}

std::string EpisodePageName(const std::string& task, const std::string& episode, size_t index) {
  if (Plain(task) && Plain(episode)) return "episodes/" + task + "-" + episode + ".html";
  char buf[48];
  std::snprintf(buf, sizeof(buf), "episodes/episode-%05zu.html", index + 1);
  return buf;
}

std::string Float32Base64(const std::vector<float>& values) { return Base64Of(values); }

std::string ReportFlagsKey(const ReportInput& input) { return input.title + "|" + input.dataset; }

nlohmann::json EpisodeJson(const ReportInput& in, const EpisodeView& v, const std::string& prev,
                           const std::string& next, bool three) {
  nlohmann::json j = {
      {"title", in.title},
      {"flags_key", ReportFlagsKey(in)},
      {"task", v.task},
      {"episode", v.episode},
      {"fps", v.fps},
      {"frames", v.frames},
      {"action_dim", v.action_dim},
      {"action_names", in.action_names},
      {"dfa_angles_deg", in.dfa_angles_deg},
      {"heavy_threshold", in.heavy_threshold},
      {"methods", MethodsJson(in)},
      {"video", v.video.empty() ? nlohmann::json(nullptr) : nlohmann::json(v.video)},
      {"video_method", v.video_method},
      {"gt", OrNull(v.gt)},
      {"occupancy", OrNull(v.occupancy)},
      {"arm_occupancy", OrNull(v.arm_occupancy)},
      {"bucket", v.bucket},
      {"corrupted", v.corrupted},
      {"orientation", OrNull(v.orientation)},
      {"gt_poses", three ? OrNull(v.gt_poses) : nlohmann::json(nullptr)},
      {"camera_poses", OrNull(v.camera_poses)},
      {"camera", nullptr},
      {"prev", prev},
      {"next", next},
      {"series", nlohmann::json::array()}};
  if (!v.camera_poses.empty()) {
    j["camera"] = {{"fx", v.fx}, {"fy", v.fy},       {"cx", v.cx},
                   {"cy", v.cy}, {"width", v.width}, {"height", v.height}};
  }
  for (const EpisodeSeries& s : v.series) {
    j["series"].push_back({{"method", s.method},
                           {"pred", OrNull(s.pred)},
                           {"dfa", OrNull(s.dfa)},
                           {"poses", three ? OrNull(s.poses) : nlohmann::json(nullptr)},
                           {"metrics", MetricsJson(s.metrics)}});
  }
  return j;
}

void WriteEpisodePage(const ReportInput& in, const EpisodeView& v, const std::string& prev,
                      const std::string& next, bool three, const std::string& out_dir) {
  IDM_ASSERT(v.page.rfind("episodes/", 0) == 0, "episode pages live under episodes/");
  for (const EpisodeSeries& s : v.series) {
    IDM_ASSERT(s.method >= 0 && s.method < static_cast<int>(in.methods.size()),
               "episode series names a method out of range");
  }
  std::ostringstream h;
  h << Head(in.title + " - " + v.task + " / " + v.episode, "../", true);
  h << "<h1>Episode " << HtmlEscape(v.task) << " / " << HtmlEscape(v.episode) << "</h1>\n";
  h << "<p class=\"note\">" << v.frames << " frames at " << v.fps
    << " fps. Ground truth green, prediction red (as in the overlays). Grey spans: heavy "
       "truncation (occupancy &le; "
    << in.heavy_threshold
    << "); pink: an arm entirely outside the image. Click a plot to seek the video.";
  if (!prev.empty()) h << " <a href=\"" << HtmlEscape(prev) << "\">previous episode</a>";
  if (!next.empty()) h << " <a href=\"" << HtmlEscape(next) << "\">next episode</a>";
  h << "</p>\n<noscript><p>The viewer is built by viewer.js; enable JavaScript.</p></noscript>\n";
  h << "<div class=\"viewer-top\">\n<div class=\"panel\">";
  if (!v.video.empty()) {
    h << "<video id=\"video\" src=\"../" << HtmlEscape(v.video)
      << "\" controls muted preload=\"auto\" playsinline></video>";
  } else {
    h << "<p class=\"note\" id=\"video\">no video</p>";
  }
  h << "<p class=\"note\">" << HtmlEscape(v.video_kind) << "</p></div>\n";
  h << "<div class=\"panel\"><canvas id=\"three-view\" width=\"360\" height=\"360\"></canvas>"
       "<div class=\"controls\"><label><input type=\"checkbox\" id=\"show-gt\" checked> ground "
       "truth</label> <label><input type=\"checkbox\" id=\"show-pred\" checked> prediction"
       "</label></div><p class=\"note\" id=\"three-note\">3D: ground truth (green, translucent) "
       "and the "
       "selected method (red) at the current frame, camera frustum in blue; drag to orbit, "
       "wheel to zoom.</p></div>\n";
  h << "<div class=\"panel controls\"><div><button id=\"prev\">&#9664; frame</button>"
       "<button id=\"next\">frame &#9654;</button> method <select id=\"method\"></select></div>"
       "<p id=\"readout\" class=\"note\"></p>"
       "<h2>Flags</h2><p class=\"note\">Kept in this browser (localStorage); export them and "
       "pass the file to <code>idm report --flags FILE</code>.</p>"
       "<input id=\"flag-note\" type=\"text\" placeholder=\"note\" size=\"28\">"
       "<button id=\"flag-frame\">flag this frame</button>"
       "<button id=\"flag-episode\">flag episode</button>"
       "<ul id=\"flags\"></ul><a id=\"flags-export\" href=\"#\">export flags</a></div>\n</div>\n";
  h << "<h2>Occupancy, DFA weights and link orientation</h2>\n<div id=\"signals\"></div>\n";
  h << "<h2>Trajectories per dimension</h2>\n<div id=\"trajectories\"></div>\n";
  h << "<script type=\"application/json\" id=\"episode-data\">"
    << ScriptSafeJson(EpisodeJson(in, v, prev, next, three)) << "</script>\n";
  h << "<script src=\"../dom.js\"></script>\n<script src=\"../flags.js\"></script>\n";
  if (three) {
    h << "<script src=\"../three.min.js\"></script>\n";
    if (fs::exists(fs::path(out_dir) / "OrbitControls.js")) {
      h << "<script src=\"../OrbitControls.js\"></script>\n";
    }
    h << "<script src=\"robot.js\"></script>\n";
  }
  h << "<script src=\"../viewer.js\"></script>\n</body>\n</html>\n";
  WriteFileAtomic(SafeJoin(out_dir, v.page, out_dir, "episode page"), h.str());
}

nlohmann::json EpisodeIndexJson(const ReportInput& in, const std::vector<EpisodeIndexRow>& rows) {
  nlohmann::json j = {{"title", in.title},
                      {"flags_key", ReportFlagsKey(in)},
                      {"methods", MethodsJson(in)},
                      {"rows", nlohmann::json::array()}};
  for (const EpisodeIndexRow& r : rows) {
    j["rows"].push_back({{"task", r.task},
                         {"episode", r.episode},
                         {"page", r.page},
                         {"frames", r.frames},
                         {"light_share", r.light_share},
                         {"heavy_share", r.heavy_share},
                         {"absent_share", r.absent_share},
                         {"absent_known", r.absent_known},
                         {"method", r.method},
                         {"metrics", MetricsJson(r.metrics)}});
  }
  return j;
}

void WriteEpisodeIndex(const ReportInput& in, const std::vector<EpisodeIndexRow>& rows,
                       const std::string& out_dir) {
  std::ostringstream h;
  h << Head(in.title + " - episodes", "", false);
  h << "<h1>Episodes</h1>\n<p class=\"note\">One row per evaluated episode and method: the share "
       "of its frames under light and heavy truncation and with an arm absent, and the method's "
       "frames, acc and L1 (mean summed |pred - gt|) over the frames of the bucket chosen below "
       "(all, light, heavy, absent); max L1: the worst frame (a link to it). Filters and sort "
       "order live in the URL hash (episodes.html#occ=heavy&amp;min=1&amp;sort=l1).</p>\n";
  h << "<noscript><p>The table is built by episodes.js; enable JavaScript.</p></noscript>\n";
  h << "<div class=\"filters\"><label>task <select id=\"e-task\" data-key=\"task\"></select>"
       "</label><label>method <select id=\"e-method\" data-key=\"method\"></select></label>"
       "<label>truncation <select id=\"e-occ\"><option value=\"all\">all frames</option>"
       "<option value=\"light\">light</option><option value=\"heavy\">heavy</option>"
       "<option value=\"absent\">absent (an arm outside)</option></select></label>"
       "<label>L1 &ge; <input id=\"e-min\" type=\"number\" step=\"0.1\" size=\"5\"></label>"
       "<span id=\"e-status\"></span></div>\n";
  h << "<div class=\"table-wrap\"><table id=\"episodes-table\"><thead><tr>"
       "<th data-sort=\"task\">task</th><th data-sort=\"episode\">episode</th>"
       "<th data-sort=\"method\">method</th><th data-sort=\"frames\">frames</th>"
       "<th data-sort=\"light\">light</th><th data-sort=\"heavy\">heavy</th>"
       "<th data-sort=\"absent\">absent</th><th>frames in bucket</th><th data-sort=\"acc\">acc</th>"
       "<th data-sort=\"l1\">L1</th><th data-sort=\"max\">max L1 @frame</th></tr></thead>\n"
       "<tbody id=\"episodes-body\"></tbody></table></div>\n";
  h << "<h2>Flags in this browser</h2><ul id=\"flags\"></ul>"
       "<a id=\"flags-export\" href=\"#\">export flags</a>\n";
  h << "<script type=\"application/json\" id=\"episodes-data\">"
    << ScriptSafeJson(EpisodeIndexJson(in, rows)) << "</script>\n";
  h << "<script src=\"dom.js\"></script>\n<script src=\"flags.js\"></script>\n<script "
       "src=\"episodes.js\"></script>\n</body>\n</html>\n";
  WriteFileAtomic(SafeJoin(out_dir, "episodes.html", out_dir, "episodes.html"), h.str());
}

void WriteRobotScene(const RobotScene& scene, const std::string& out_dir) {
  nlohmann::json j = {{"meshes", nlohmann::json::array()},
                      {"moving", nlohmann::json::array()},
                      {"fixed", nlohmann::json::array()}};
  for (const RobotScene::Mesh& m : scene.meshes) {
    j["meshes"].push_back({{"v", Base64Of(m.vertices)}, {"i", Base64Of(m.indices)}});
  }
  for (const RobotScene::Part& p : scene.moving) {
    j["moving"].push_back({{"link", p.link}, {"mesh", p.mesh}});
  }
  for (const RobotScene::Part& p : scene.fixed) {
    j["fixed"].push_back({{"link", p.link}, {"mesh", p.mesh}, {"pose", p.pose}});
  }
  WriteFileAtomic(SafeJoin(out_dir, "episodes/robot.js", out_dir, "robot.js"),
                  "// idm report: the robot's meshes for the 3D view (data, written by idm "
                  "report)\nwindow.IDM_ROBOT = " +
                      ScriptSafeJson(j) + ";\n");
}

std::string FindThreeJs() {
  const char* env = std::getenv("IDM_THREE_DIR");
  const std::string dir = env != nullptr && *env ? env : "/usr/share/javascript/three";
  std::error_code ec;
  return fs::is_regular_file(fs::path(dir) / "three.min.js", ec) ? dir : "";
}

bool CopyThreeJs(const std::string& three_dir, const std::string& out_dir) {
  if (three_dir.empty()) return false;
  const fs::path min = fs::path(three_dir) / "three.min.js";
  std::error_code ec;
  if (!fs::is_regular_file(min, ec)) return false;
  auto copy = [&](const fs::path& src, const std::string& name) {
    WriteAtomicWith(SafeJoin(out_dir, name, out_dir, name), [&](const std::string& tmp) {
      fs::copy_file(src, tmp, fs::copy_options::overwrite_existing);
    });
  };
  copy(min, "three.min.js");
  const fs::path orbit = fs::path(three_dir) / "examples/js/controls/OrbitControls.js";
  if (fs::is_regular_file(orbit, ec)) copy(orbit, "OrbitControls.js");
  return true;
}

void WriteViewerScripts(const std::string& out_dir) {
  WriteFileAtomic(SafeJoin(out_dir, "dom.js", out_dir, "dom.js"), report_js::kDomJs);
  WriteFileAtomic(SafeJoin(out_dir, "flags.js", out_dir, "flags.js"), report_js::kFlagsJs);
  WriteFileAtomic(SafeJoin(out_dir, "viewer.js", out_dir, "viewer.js"), report_js::kViewerJs);
  WriteFileAtomic(SafeJoin(out_dir, "episodes.js", out_dir, "episodes.js"), report_js::kEpisodesJs);
}

std::vector<ReportFlag> ReadReportFlags(const std::string& path) {
  const nlohmann::json j = ReadJsonFile(path);
  json_fields::StrictObject top(j, path, "");
  std::string format, report;
  int version = 0;
  top.Get("format", &format);
  if (format != "idm-report-flags") {
    ThrowInputError(path, "format", "\"idm-report-flags\" (a file exported by the report)",
                    format.empty() ? "none" : "\"" + format + "\"");
  }
  top.Get("version", &version);
  if (version != 1) ThrowInputError(path, "version", "1", std::to_string(version));
  top.Get("report", &report);
  const nlohmann::json* flags = top.Find("flags");
  if (flags == nullptr || !flags->is_array()) {
    ThrowInputError(path, "flags", "an array of flags",
                    flags == nullptr ? "none" : json_fields::TypeName(*flags));
  }
  top.Finish();
  std::vector<ReportFlag> out;
  for (size_t i = 0; i < flags->size(); ++i) {
    const std::string at = "flags[" + std::to_string(i) + "]";
    json_fields::StrictObject f((*flags)[i], path, at);
    ReportFlag flag;
    for (const char* key : {"task", "episode"}) {
      const nlohmann::json* v = f.Find(key);
      if (v == nullptr || !v->is_string()) {
        ThrowInputError(path, at + "." + key, "a string",
                        v == nullptr ? "none" : json_fields::TypeName(*v));
      }
      (std::strcmp(key, "task") == 0 ? flag.task : flag.episode) = v->get<std::string>();
    }
    const nlohmann::json* frame = f.Find("frame");
    if (frame != nullptr && !frame->is_null()) {
      if (!(frame->is_number_integer() || frame->is_number_unsigned()) ||
          frame->get<int64_t>() < 0 || frame->get<int64_t>() > 100000000) {
        ThrowInputError(path, at + ".frame", "an integer >= 0 or null (the whole episode)",
                        frame->dump());
      }
      flag.frame = frame->get<int>();
    }
    f.Get("note", &flag.note);
    f.Get("created", &flag.created);
    f.Finish();
    out.push_back(flag);
  }
  return out;
}

}  // namespace idm::viz

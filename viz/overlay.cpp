#include "viz/overlay.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "common/error.h"

namespace idm::viz {
namespace {

void CheckUnit(float v, const std::string& source, const std::string& field) {
  if (!(v >= 0.0f && v <= 1.0f)) ThrowInputError(source, field, "a value in [0, 1]", ToString(v));
}

void CheckRgb(const Eigen::Vector3f& rgb, const std::string& source, const std::string& field) {
  for (int c = 0; c < 3; ++c) CheckUnit(rgb[c], source, field + "[" + std::to_string(c) + "]");
}

cv::Scalar Bgr(const Eigen::Vector3f& rgb) {
  return cv::Scalar(255.0 * rgb[2], 255.0 * rgb[1], 255.0 * rgb[0]);
}

/// 256 BGR entries of an OpenCV colormap.
cv::Mat ColormapLut(int colormap) {
  cv::Mat ramp(1, 256, CV_8UC1);
  for (int i = 0; i < 256; ++i) ramp.at<uint8_t>(0, i) = static_cast<uint8_t>(i);
  cv::Mat lut;
  cv::applyColorMap(ramp, lut, colormap);
  return lut;
}

/// A layer rendered alone: ids, shaded colour and depth of its instances.
RenderResult RenderLayer(OffscreenRenderer& renderer, const Camera& camera,
                         const std::vector<MeshInstance>& instances, float ambient) {
  RenderScene scene;
  scene.ambient = ambient;
  scene.instances = instances;
  for (MeshInstance& inst : scene.instances) inst.rgba[3] = 1.0f;
  return renderer.Render(scene, camera);
}

const std::map<std::string, int>& ColormapNames() {
  static const std::map<std::string, int> names = {
      {"jet", cv::COLORMAP_JET},         {"turbo", cv::COLORMAP_TURBO},
      {"viridis", cv::COLORMAP_VIRIDIS}, {"inferno", cv::COLORMAP_INFERNO},
      {"magma", cv::COLORMAP_MAGMA},     {"plasma", cv::COLORMAP_PLASMA},
      {"hot", cv::COLORMAP_HOT},         {"parula", cv::COLORMAP_PARULA},
  };
  return names;
}

void PutText(cv::Mat* image, const std::string& text, cv::Point origin, double scale,
             const cv::Scalar& color = cv::Scalar(235, 235, 235)) {
  cv::putText(*image, text, origin, cv::FONT_HERSHEY_SIMPLEX, scale, color, scale >= 0.6 ? 2 : 1,
              cv::LINE_AA);
}

std::string FormatMm(double mm) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), mm >= 100 ? "%.0f" : "%.1f", mm);
  return buf;
}

}  // namespace

void OverlayOptions::Check(const std::string& source) const {
  CheckRgb(gt_rgb, source, "gt_rgb");
  CheckRgb(pred_rgb, source, "pred_rgb");
  CheckUnit(gt_alpha, source, "gt_alpha");
  CheckUnit(pred_alpha, source, "pred_alpha");
  CheckUnit(ambient, source, "ambient");
  if (outline_px < 0 || outline_px > 64) {
    ThrowInputError(source, "outline_px", "0..64 pixels", ToString(outline_px));
  }
}

OverlayResult ComposeOverlay(OffscreenRenderer& renderer, const cv::Mat& frame,
                             const Camera& camera, const std::vector<MeshInstance>& gt,
                             const std::vector<MeshInstance>& pred, const OverlayOptions& options) {
  options.Check("ComposeOverlay");
  if (frame.empty()) ThrowInputError("ComposeOverlay", "frame", "a non-empty image", "empty");
  if (frame.depth() != CV_8U || (frame.channels() != 3 && frame.channels() != 1)) {
    ThrowInputError("ComposeOverlay", "frame", "an 8-bit BGR or gray image",
                    ToString(frame.channels()) + " channels of depth " + ToString(frame.depth()));
  }
  const int width = camera.intrinsics.width, height = camera.intrinsics.height;
  OverlayResult out;
  if (frame.channels() == 1) {
    cv::cvtColor(frame, out.image, cv::COLOR_GRAY2BGR);
  } else {
    out.image = frame.clone();
  }
  if (out.image.cols != width || out.image.rows != height) {
    if (width <= 0 || height <= 0) {
      ThrowInputError("ComposeOverlay", "camera.intrinsics", "a positive image size",
                      ToString(width) + "x" + ToString(height));
    }
    cv::Mat resized;
    cv::resize(out.image, resized, cv::Size(width, height), 0, 0, cv::INTER_LINEAR);
    out.image = resized;
  }
  const RenderResult g = RenderLayer(renderer, camera, gt, options.ambient);
  const RenderResult p = RenderLayer(renderer, camera, pred, options.ambient);
  out.gt_id = g.id;
  out.pred_id = p.id;

  const float ga = options.gt_alpha, pa = options.pred_alpha;
  for (int y = 0; y < height; ++y) {
    cv::Vec3b* row = out.image.ptr<cv::Vec3b>(y);
    const uint16_t* gid = g.id.ptr<uint16_t>(y);
    const uint16_t* pid = p.id.ptr<uint16_t>(y);
    const cv::Vec3b* grgb = g.rgb.ptr<cv::Vec3b>(y);
    const cv::Vec3b* prgb = p.rgb.ptr<cv::Vec3b>(y);
    const float* gz = g.depth.ptr<float>(y);
    const float* pz = p.depth.ptr<float>(y);
    for (int x = 0; x < width; ++x) {
      const bool has_g = gid[x] != 0, has_p = pid[x] != 0;
      if (!has_g && !has_p) continue;
      float c[3] = {static_cast<float>(row[x][0]), static_cast<float>(row[x][1]),
                    static_cast<float>(row[x][2])};
      auto blend = [&c](const cv::Vec3b& layer, float a) {
        for (int k = 0; k < 3; ++k) c[k] = (1.0f - a) * c[k] + a * static_cast<float>(layer[k]);
      };
      if (has_g && has_p) {
        // Farther layer first, the nearer one on top.
        if (gz[x] > pz[x]) {
          blend(grgb[x], ga);
          blend(prgb[x], pa);
        } else {
          blend(prgb[x], pa);
          blend(grgb[x], ga);
        }
      } else if (has_g) {
        blend(grgb[x], ga);
      } else {
        blend(prgb[x], pa);
      }
      for (int k = 0; k < 3; ++k) row[x][k] = cv::saturate_cast<uint8_t>(c[k]);
    }
  }
  if (options.outline_px > 0) {
    // Boundary = present pixels whose (2w+1)^2 neighbourhood holds an absent one; erode's default
    // border value counts the outside as present, so image borders are not outlined.
    const int w = options.outline_px;
    const cv::Mat kernel =
        cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * w + 1, 2 * w + 1));
    for (const RenderResult* layer : {&p, &g}) {
      const cv::Mat present = layer->id != 0;
      cv::Mat inner;
      cv::erode(present, inner, kernel);
      const cv::Mat boundary = present & ~inner;
      layer->rgb.copyTo(out.image, boundary);
    }
  }
  return out;
}

std::vector<int> ArmLinks(const RobotModel& model, const ActionLayout& layout) {
  std::vector<int> links;
  for (const ArmMapping* arm : {&layout.left, &layout.right}) {
    if (arm->joints.empty()) continue;
    const Joint& first = model.joints()[model.JointIndex(arm->joints.front())];
    for (int l : model.Subtree(first.child_link)) links.push_back(l);
  }
  std::sort(links.begin(), links.end());
  links.erase(std::unique(links.begin(), links.end()), links.end());
  return links;
}

std::vector<MeshInstance> ArmInstances(const RobotModel& model, const KinematicsData& data,
                                       const std::vector<int>& links, const Eigen::Vector3f& rgb,
                                       const std::vector<Eigen::Vector3f>& per_link_rgb) {
  const size_t num_links = model.links().size();
  if (!per_link_rgb.empty() && per_link_rgb.size() != num_links) {
    ThrowInputError("ArmInstances", "per_link_rgb",
                    ToString(num_links) + " colours (one per link) or none",
                    ToString(per_link_rgb.size()));
  }
  std::vector<char> keep(num_links, links.empty() ? 1 : 0);
  for (int l : links) {
    if (l < 0 || static_cast<size_t>(l) >= num_links) {
      ThrowInputError("ArmInstances", "links", "link indices < " + ToString(num_links),
                      ToString(l));
    }
    keep[l] = 1;
  }
  RenderScene scene;
  AddRobot(model, data, &scene, RobotColoring::kMaterial, true, 1.0f);
  std::vector<MeshInstance> out;
  for (MeshInstance& inst : scene.instances) {
    const int link = inst.id - 1;
    if (!keep[link]) continue;
    const Eigen::Vector3f& c = per_link_rgb.empty() ? rgb : per_link_rgb[link];
    inst.rgba = Eigen::Vector4f(c.x(), c.y(), c.z(), 1.0f);
    out.push_back(std::move(inst));
  }
  return out;
}

std::vector<double> LinkOriginErrors(const KinematicsData& a, const KinematicsData& b) {
  if (a.world_from_link.size() != b.world_from_link.size()) {
    ThrowInputError(
        "LinkOriginErrors", "world_from_link",
        "two FK results of one model (" + ToString(a.world_from_link.size()) + " link poses)",
        ToString(b.world_from_link.size()));
  }
  std::vector<double> errors(a.world_from_link.size());
  for (size_t l = 0; l < errors.size(); ++l) {
    errors[l] = (a.world_from_link[l].translation() - b.world_from_link[l].translation()).norm();
  }
  return errors;
}

void ErrorColormap::Check(const std::string& source) const {
  if (!std::isfinite(min_mm) || !std::isfinite(max_mm) || !(max_mm > min_mm)) {
    ThrowInputError(source, "error range", "finite min < max [mm]",
                    ToString(min_mm) + " .. " + ToString(max_mm));
  }
  if (colormap < cv::COLORMAP_AUTUMN || colormap > cv::COLORMAP_DEEPGREEN) {
    ThrowInputError(source, "colormap", "a cv::ColormapTypes value", ToString(colormap));
  }
}

Eigen::Vector3f ErrorColormap::ColorOf(double error_mm) const {
  Check();
  double v = (error_mm - min_mm) / (max_mm - min_mm);
  v = std::isfinite(v) ? std::clamp(v, 0.0, 1.0) : 1.0;
  const cv::Mat lut = ColormapLut(colormap);
  const cv::Vec3b bgr = lut.at<cv::Vec3b>(0, static_cast<int>(std::lround(255.0 * v)));
  return Eigen::Vector3f(bgr[2], bgr[1], bgr[0]) / 255.0f;
}

cv::Mat ErrorColormap::ColorBar(int width, int height) const {
  Check();
  if (width <= 0 || height <= 0) {
    ThrowInputError("ErrorColormap::ColorBar", "size", "a positive size",
                    ToString(width) + "x" + ToString(height));
  }
  cv::Mat ramp(1, width, CV_8UC1);
  for (int x = 0; x < width; ++x) {
    ramp.at<uint8_t>(0, x) =
        static_cast<uint8_t>(width > 1 ? std::lround(255.0 * x / (width - 1)) : 255);
  }
  cv::Mat bar;
  cv::applyColorMap(ramp, bar, colormap);
  cv::Mat tall;
  cv::repeat(bar, height, 1, tall);
  return tall;
}

int ColormapFromName(const std::string& name, const std::string& source) {
  const auto& names = ColormapNames();
  const auto it = names.find(name);
  if (it != names.end()) return it->second;
  std::vector<std::string> known;
  for (const auto& [n, v] : names) known.push_back(n);
  ThrowInputError(source, "colormap", "one of " + JoinList(known), "'" + name + "'");
}

cv::Mat MaskToColor(const cv::Mat& mask) {
  if (mask.empty() || mask.type() != CV_8UC1) {
    ThrowInputError("MaskToColor", "mask", "a non-empty CV_8UC1 mask",
                    mask.empty() ? "empty" : "type " + ToString(mask.type()));
  }
  // Hue steps as AddRobot's kPerLink colours, so id k reads like link k - 1 there.
  cv::Mat lut_hsv(1, 256, CV_8UC3);
  for (int i = 0; i < 256; ++i) {
    const double hue = std::fmod(0.08 + 0.618033988749895 * (i - 1), 1.0);
    lut_hsv.at<cv::Vec3b>(0, i) = cv::Vec3b(static_cast<uint8_t>(std::lround(179.0 * hue)),
                                            static_cast<uint8_t>(0.65 * 255), 242);
  }
  cv::Mat lut;
  cv::cvtColor(lut_hsv, lut, cv::COLOR_HSV2BGR);
  lut.at<cv::Vec3b>(0, 0) = cv::Vec3b(0, 0, 0);
  lut.at<cv::Vec3b>(0, 255) = cv::Vec3b(255, 255, 255);
  cv::Mat mask3, out;
  cv::cvtColor(mask, mask3, cv::COLOR_GRAY2BGR);
  cv::LUT(mask3, lut, out);
  return out;
}

cv::Mat ComposePanel(const cv::Mat& overlay, const cv::Mat& mask,
                     const std::vector<std::string>& lines, const ErrorColormap* colormap,
                     const OverlayOptions& options) {
  if (overlay.empty() || overlay.type() != CV_8UC3) {
    ThrowInputError("ComposePanel", "overlay", "a non-empty BGR image",
                    overlay.empty() ? "empty" : "type " + ToString(overlay.type()));
  }
  const int w = overlay.cols, h = overlay.rows;
  cv::Mat mask_panel;
  if (mask.empty()) {
    mask_panel = cv::Mat(h, w, CV_8UC3, cv::Scalar(40, 40, 40));
    PutText(&mask_panel, "no mask", cv::Point(w / 10, h / 2), std::max(0.35, w / 400.0));
  } else {
    cv::resize(MaskToColor(mask), mask_panel, cv::Size(w, h), 0, 0, cv::INTER_NEAREST);
  }
  cv::Mat top;
  cv::hconcat(overlay, mask_panel, top);

  const int total_w = top.cols;
  const double scale = std::clamp(total_w / 1100.0, 0.35, 0.6);
  const int line_h = static_cast<int>(std::lround(30 * scale / 0.6));
  const int legend_h = line_h + 2 * static_cast<int>(std::lround(line_h * 0.6));
  const int footer_h = static_cast<int>(lines.size()) * line_h + legend_h + line_h / 2;
  cv::Mat footer(footer_h, total_w, CV_8UC3, cv::Scalar(25, 25, 25));
  int y = line_h;
  const int margin = std::max(4, line_h / 3);
  for (const std::string& line : lines) {
    PutText(&footer, line, cv::Point(margin, y - line_h / 4), scale);
    y += line_h;
  }
  const int box = std::max(6, line_h * 2 / 3);
  if (colormap != nullptr) {
    const std::string lo = FormatMm(colormap->min_mm) + " mm";
    const std::string hi = FormatMm(colormap->max_mm) + " mm";
    const std::string title = "link error:";
    int base = 0;
    const int title_w =
        cv::getTextSize(title, cv::FONT_HERSHEY_SIMPLEX, scale, 1, &base).width + margin;
    const int lo_w = cv::getTextSize(lo, cv::FONT_HERSHEY_SIMPLEX, scale, 1, &base).width + margin;
    const int hi_w = cv::getTextSize(hi, cv::FONT_HERSHEY_SIMPLEX, scale, 1, &base).width + margin;
    PutText(&footer, title, cv::Point(margin, y + box - box / 4), scale);
    PutText(&footer, lo, cv::Point(margin + title_w, y + box - box / 4), scale);
    const int bar_x = margin + title_w + lo_w;
    const int bar_w = std::max(16, total_w - bar_x - hi_w - 2 * margin);
    if (bar_x + bar_w <= total_w) {
      colormap->ColorBar(bar_w, box).copyTo(footer(cv::Rect(bar_x, y, bar_w, box)));
    }
    PutText(&footer, hi, cv::Point(bar_x + bar_w + margin, y + box - box / 4), scale);
  } else {
    int x = margin;
    for (int k = 0; k < 2; ++k) {
      const Eigen::Vector3f& rgb = k == 0 ? options.gt_rgb : options.pred_rgb;
      cv::rectangle(footer, cv::Rect(x, y, box, box), Bgr(rgb), cv::FILLED);
      const std::string label = k == 0 ? "ground truth" : "prediction";
      PutText(&footer, label, cv::Point(x + box + margin, y + box - box / 4), scale);
      int base = 0;
      x += box + 3 * margin +
           cv::getTextSize(label, cv::FONT_HERSHEY_SIMPLEX, scale, 1, &base).width;
    }
  }
  cv::Mat panel;
  cv::vconcat(top, footer, panel);
  return panel;
}

}  // namespace idm::viz

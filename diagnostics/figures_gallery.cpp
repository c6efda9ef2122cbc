// The galleries of the worst heavy cases: prediction-vs-ground-truth overlays (viz/overlay.h)
// over the video frames, tiled into one PNG per method, with a .dat of the frames shown.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/error.h"
#include "common/io.h"
#include "datasets/formats/episode_source.h"
#include "diagnostics/figure_common.h"
#include "diagnostics/figures.h"
#include "diagnostics/overlay_pipeline.h"
#include "viz/overlay.h"

namespace idm::diagnostics {
namespace {

namespace fs = std::filesystem;
using namespace detail;

void PutLines(cv::Mat& image, const std::vector<std::string>& lines, int y0, double scale) {
  int y = y0;
  for (const std::string& line : lines) {
    cv::putText(image, line, cv::Point(6, y), cv::FONT_HERSHEY_SIMPLEX, scale,
                cv::Scalar(235, 235, 235), 1, cv::LINE_AA);
    y += static_cast<int>(22 * scale / 0.5);
  }
}

/// [frame | mask] with text lines below (the gallery without overlays).
cv::Mat FrameMaskTile(const cv::Mat& frame, const cv::Mat& mask,
                      const std::vector<std::string>& lines) {
  const int h = std::max(240, frame.rows);
  const int w = static_cast<int>(std::lround(static_cast<double>(frame.cols) * h / frame.rows));
  cv::Mat left, right;
  cv::resize(frame, left, cv::Size(w, h), 0, 0, cv::INTER_LINEAR);
  if (mask.empty()) {
    right = cv::Mat(h, w, CV_8UC3, cv::Scalar(40, 40, 40));
    cv::putText(right, "no mask", cv::Point(10, h / 2), cv::FONT_HERSHEY_SIMPLEX, 0.6,
                cv::Scalar(200, 200, 200), 1, cv::LINE_AA);
  } else {
    cv::resize(viz::MaskToColor(mask), right, cv::Size(w, h), 0, 0, cv::INTER_NEAREST);
  }
  const int footer = 12 + 22 * static_cast<int>(lines.size());
  cv::Mat tile(h + footer, 2 * w, CV_8UC3, cv::Scalar(25, 25, 25));
  left.copyTo(tile(cv::Rect(0, 0, w, h)));
  right.copyTo(tile(cv::Rect(w, 0, w, h)));
  PutLines(tile, lines, h + 20, 0.5);
  return tile;
}

/// Tiles images into a grid of `cols` columns, each scaled to the first one's width, with a
/// caption line on top.
cv::Mat TileGallery(const std::vector<cv::Mat>& tiles, int cols, const std::string& header) {
  const int w = tiles[0].cols;
  std::vector<cv::Mat> scaled;
  int cell_h = 0;
  for (const cv::Mat& t : tiles) {
    cv::Mat s;
    const int h = static_cast<int>(std::lround(static_cast<double>(t.rows) * w / t.cols));
    cv::resize(t, s, cv::Size(w, h), 0, 0, cv::INTER_AREA);
    cell_h = std::max(cell_h, h);
    scaled.push_back(s);
  }
  const int gap = 6, head = 34;
  const int n = static_cast<int>(tiles.size());
  cols = std::min(cols, n);
  const int rows = (n + cols - 1) / cols;
  cv::Mat out(head + rows * (cell_h + gap), cols * (w + gap) - gap, CV_8UC3,
              cv::Scalar(255, 255, 255));
  cv::putText(out, header, cv::Point(8, 24), cv::FONT_HERSHEY_SIMPLEX, 0.6, cv::Scalar(0, 0, 0), 1,
              cv::LINE_AA);
  for (int k = 0; k < n; ++k) {
    const int x = (k % cols) * (w + gap), y = head + (k / cols) * (cell_h + gap);
    scaled[k].copyTo(out(cv::Rect(x, y, scaled[k].cols, scaled[k].rows)));
  }
  return out;
}

}  // namespace

Gallery GalleryFigure(const EvalInput& ev, const std::string& data, const RobotModel& model,
                      const GalleryOptions& go, GalleryRenderer* rs,
                      const FiguresProgress& progress) {
  Gallery g;
  const std::string name = "gallery_heavy_" + ev.slug;
  const Predictions& p = ev.preds;
  const double thr = ev.metrics.options.heavy_threshold;
  std::vector<int64_t> heavy;
  for (int64_t r = 0; r < p.NumFrames(); ++r) {
    if (p.has_gt[r] && p.occupancy[r] <= thr) heavy.push_back(r);
  }
  if (heavy.empty()) {
    g.notes.push_back(name + " skipped: " + ev.label + " has no heavy frames with ground truth");
    return g;
  }
  std::vector<double> l1(static_cast<size_t>(p.NumFrames()), 0.0);
  for (int64_t r : heavy) l1[r] = p.RowL1(r);
  std::stable_sort(heavy.begin(), heavy.end(), [&](int64_t a, int64_t b) { return l1[a] > l1[b]; });
  if (static_cast<int>(heavy.size()) > go.count) heavy.resize(go.count);
  CheckPredictionsAgainstDataset(p, ev.pred_path, data);

  // Rank of each chosen row; decode per episode in frame order.
  std::map<int, std::vector<int64_t>> by_episode;
  for (int64_t r : heavy) by_episode[p.episode[r]].push_back(r);
  std::map<int64_t, cv::Mat> tile_of;
  int overlays = 0, plain = 0;
  const OverlayRobot robot(model);
  PosedArms arms(model);
  ProgressReporter bar(progress, "gallery " + ev.label, "frames",
                       static_cast<int64_t>(heavy.size()));
  const std::unique_ptr<EpisodeSource> source = OpenDataset(data, go.dataset);
  for (auto& [e, rows] : by_episode) {
    std::sort(rows.begin(), rows.end(),
              [&](int64_t a, int64_t b) { return p.frame[a] < p.frame[b]; });
    const EpisodeRef& ref = source->Find(p.episode_task[e], p.episode_id[e]);
    const Episode episode = source->Read(ref);
    const std::vector<cv::Mat> masks = source->ReadMasks(ref);
    const std::unique_ptr<FrameStream> video = source->OpenFrames(ref);
    for (int64_t r : rows) {
      const int frame = p.frame[r];
      const cv::Mat& image = video->Frame(frame);
      const int rank = static_cast<int>(std::find(heavy.begin(), heavy.end(), r) - heavy.begin());
      cv::Mat mask;
      if (frame < static_cast<int>(masks.size())) mask = masks[frame];
      std::vector<std::string> lines = {
          "#" + std::to_string(rank + 1) + "  " + p.episode_task[e] + "/" + p.episode_id[e] +
              "  frame " + std::to_string(frame),
          "L1 " + Fmt("%.3f", l1[r]) + "  occupancy " + Fmt("%.1f", 100 * p.occupancy[r]) + " %" +
              (p.mask_corrupted[r] ? "  mask corrupted" : "")};
      if (!rs->tried && episode.camera) {
        rs->tried = true;
        try {
          rs->renderer.emplace();
        } catch (const std::exception& ex) {
          rs->problem = ex.what();
          g.notes.push_back("no offscreen renderer (" + rs->problem +
                            "): the gallery shows frames and masks");
        }
      }
      if (rs->renderer && episode.camera) {
        const int D = p.action_dim;
        const OverlayFrame drawn =
            RenderOverlayFrame(*rs->renderer, robot, episode.camera->CameraAt(frame), image,
                               p.gt.data() + r * D, p.pred.data() + r * D, D, {}, &arms);
        tile_of[r] = viz::ComposePanel(drawn.overlay.image, mask, lines, nullptr, drawn.options);
        ++overlays;
      } else {
        tile_of[r] = FrameMaskTile(image, mask, lines);
        ++plain;
      }
      bar.Advance();
    }
  }
  bar.Finish();
  std::vector<cv::Mat> tiles;
  for (int64_t r : heavy) tiles.push_back(tile_of[r]);
  g.image = TileGallery(tiles, go.columns,
                        "Worst heavy frames of " + ev.label +
                            " (occupancy <= " + Fmt("%g", 100 * thr) + " %), by L1");
  g.frames = viz::DataBlock{"the frames shown, rank order",
                            {"rank", "episode", "frame", "occupancy_pct", "l1", "mask_corrupted"},
                            {},
                            {}};
  std::set<int> eps;
  for (size_t k = 0; k < heavy.size(); ++k) {
    const int64_t r = heavy[k];
    g.frames.rows.push_back({static_cast<double>(k + 1), static_cast<double>(p.episode[r]),
                             static_cast<double>(p.frame[r]), 100.0 * p.occupancy[r], l1[r],
                             static_cast<double>(p.mask_corrupted[r])});
    eps.insert(p.episode[r]);
  }
  for (int e : eps) {
    g.frames.notes.push_back("episode " + std::to_string(e) + " = " + p.episode_task[e] + "/" +
                             p.episode_id[e]);
  }
  g.data_title = "gallery of the worst heavy frames of " + ev.label;
  std::string shown;
  if (overlays > 0) {
    shown =
        "each tile: the video frame with the ground-truth arm (translucent green) and the "
        "predicted arm (red) rendered with the episode camera (viz/overlay.h), beside the "
        "mask";
  }
  if (plain > 0) {
    shown += std::string(shown.empty() ? "each tile" : "; " + std::to_string(plain) + " tiles") +
             ": the video frame beside its mask (no overlay: " +
             (rs->problem.empty() ? std::string("no camera calibration") : rs->problem) + ")";
  }
  g.name = name;
  g.title = "Worst heavy cases: " + ev.label;
  g.caption = "The " + std::to_string(heavy.size()) + " heavy-truncation frames (occupancy ≤ " +
              Pct(thr) + ") with the largest L1 for " + ev.label + ", worst first; " + shown +
              ". Labels: rank, episode, frame, L1, occupancy.";
  return g;
}

viz::FigureFiles WriteGallery(const Gallery& g, const std::string& dir) {
  viz::FigureFiles files;
  files.png = g.name + ".png";
  files.dat = g.name + ".dat";
  WriteAtomicWith((fs::path(dir) / files.png).string(), [&](const std::string& tmp) {
    if (!cv::imwrite(tmp, g.image)) {
      ThrowInputError(files.png, "", "a writable PNG", "imwrite failed");
    }
  });
  WriteFileAtomic((fs::path(dir) / files.dat).string(), viz::FormatData(g.data_title, {g.frames}));
  return files;
}

}  // namespace idm::diagnostics

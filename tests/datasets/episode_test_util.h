// Small generated episodes for the dataset tests: a 20-frame 64x48 episode with smooth images,
// moving masks and a per-frame camera, plus a temporary folder that removes itself.
#pragma once

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "datasets/formats/episode.h"
#include "tests/support/temp_dir.h"

namespace idm::testing {

inline constexpr int kW = 64, kH = 48, kT = 20;

inline Episode MakeEpisode(const std::string& task = "327", const std::string& id = "648642",
                           int T = kT) {
  Episode ep;
  ep.task = task;
  ep.episode = id;
  ep.fps = 30.0;
  ep.state_joint.resize(T, 14);
  ep.state_effector.resize(T, 2);
  ep.action_joint.resize(T, 14);
  ep.action_effector.resize(T, 2);
  for (int t = 0; t < T; ++t) {
    ep.timestamp_ns.push_back(1748237033333286632LL + static_cast<int64_t>(t) * 33333333LL);
    for (int j = 0; j < 14; ++j) {
      ep.state_joint(t, j) = 0.5 * std::sin(0.2 * t + j) + 0.01 * j;
      ep.action_joint(t, j) = ep.state_joint(t, j) + 0.003;
    }
    ep.state_effector(t, 0) = 60.0 + 50.0 * std::sin(0.3 * t);
    ep.state_effector(t, 1) = (t % 2) * 120.0;
    ep.action_effector(t, 0) = t < T / 2 ? 0.0 : 1.0;
    ep.action_effector(t, 1) = (t % 2);
    ep.occupancy.push_back(static_cast<float>(t) / T);
    ep.mask_corrupted.push_back(t % 3 == 0);
  }
  CameraCalibration cam;
  cam.intrinsics = {50.0, 55.0, 31.5, 23.5, kW, kH};
  for (int t = 0; t < T; ++t) {
    Eigen::Isometry3d x = Eigen::Isometry3d::Identity();
    x.linear() = Eigen::AngleAxisd(0.01 * t, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
                 Eigen::AngleAxisd(-2.2, Eigen::Vector3d::UnitX()).toRotationMatrix();
    x.translation() = Eigen::Vector3d(0.52, -0.01, 1.0 + 0.001 * t);
    cam.base_from_camera.push_back(x);
  }
  ep.camera = cam;
  return ep;
}

/// Smooth BGR frames (gradients that drift with t): easy for a lossy codec.
inline std::vector<cv::Mat> MakeFrames(int T = kT, int w = kW, int h = kH) {
  std::vector<cv::Mat> frames;
  for (int t = 0; t < T; ++t) {
    cv::Mat f(h, w, CV_8UC3);
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        f.at<cv::Vec3b>(y, x) =
            cv::Vec3b(static_cast<uint8_t>(40 + 2 * x + t), static_cast<uint8_t>(60 + 3 * y),
                      static_cast<uint8_t>(100 + x + y - t));
      }
    }
    frames.push_back(f);
  }
  return frames;
}

/// Masks with a moving disc (link 2) and a bar (link 5).
inline std::vector<cv::Mat> MakeMasks(int T = kT, int w = kW, int h = kH) {
  std::vector<cv::Mat> masks;
  for (int t = 0; t < T; ++t) {
    cv::Mat m = cv::Mat::zeros(h, w, CV_8UC1);
    cv::circle(m, cv::Point(10 + 2 * t, h / 2), 6, cv::Scalar(2), cv::FILLED);
    cv::rectangle(m, cv::Rect(0, h - 6, w / 2 + t, 4), cv::Scalar(5), cv::FILLED);
    masks.push_back(m);
  }
  return masks;
}

inline std::string FileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

inline double MaxAbsDiff(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  if (a.rows() != b.rows() || a.cols() != b.cols()) return INFINITY;
  return a.size() == 0 ? 0.0 : (a - b).cwiseAbs().maxCoeff();
}

}  // namespace idm::testing

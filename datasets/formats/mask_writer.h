// Writing an episode's masks one frame at a time: the same file as WriteMasksH5 (episode.h:
// robot_mask.h5, dataset "mask" [T,H,W] uint8, gzip, one chunk a frame, what ReadMasks reads)
// without holding T masks in memory (a 2000-frame 640x480 episode is 600 MB of masks).
#pragma once

#include <functional>
#include <string>

namespace cv {
class Mat;
}

namespace idm {

/// The file name the AgiBot layout's readers look for in a mask folder ("robot_mask.h5").
std::string MaskFileName();

/// Writes `h5_path` atomically (a temporary file in the same folder, renamed when every frame is
/// written; the folder is created): frame t is `mask_of(t)` for t = 0..frames-1, each a CV_8UC1
/// mask of width x height. Throws InputError(h5_path, "mask frame t", ...) for a mask of another
/// size or type, and for frames < 1 or a non-positive size; an exception from `mask_of` removes
/// the temporary file and propagates.
void WriteMasksH5Streaming(const std::string& h5_path, int frames, int width, int height,
                           const std::function<cv::Mat(int t)>& mask_of);

}  // namespace idm

// ReadBodyJointStates (body_joints.h): head and waist states of AgiBot and LeRobot episodes.
#include "datasets/formats/body_joints.h"

#include <cmath>
#include <cstdint>
#include <map>
#include <vector>

#include "common/error.h"
#include "datasets/formats/hdf5_util.h"
#include "datasets/formats/lerobot.h"
#include "datasets/parquet/parquet.h"

namespace idm {
namespace {

constexpr const char* kHead = "state/head/position";
constexpr const char* kWaist = "state/waist/position";

// Checks T x 2 finite values; `where` names the file and key.
void CheckGroup(const Eigen::MatrixXd& m, int frames, const std::string& file,
                const std::string& key) {
  if (m.rows() != frames || m.cols() != 2) {
    ThrowInputError(file, key, "[" + std::to_string(frames) + ", 2] (one row a frame)",
                    "[" + std::to_string(m.rows()) + ", " + std::to_string(m.cols()) + "]");
  }
  for (int t = 0; t < frames; ++t) {
    for (int k = 0; k < 2; ++k) {
      if (!std::isfinite(m(t, k))) {
        ThrowInputError(file, key + " frame " + std::to_string(t), "finite values",
                        ToString(m(t, k)) + " at column " + std::to_string(k));
      }
    }
  }
}

void ReadAgibot(const EpisodeRef& ref, int frames, BodyJointStates* out) {
  const h5::File f = h5::File::Open(ref.proprio_path);
  auto read = [&](const char* key, Eigen::MatrixXd* m, std::string* source) {
    if (!f.HasDataset(key)) return;
    const h5::DatasetInfo info = f.Info(key);
    if (info.shape.size() != 2 || info.shape[1] != 2) {
      ThrowInputError(ref.proprio_path, key, "[T, 2]", h5::ShapeString(info.shape));
    }
    const std::vector<double> v = f.ReadDouble(key);
    m->resize(info.shape[0], 2);
    for (int64_t t = 0; t < info.shape[0]; ++t) {
      (*m)(t, 0) = v[static_cast<size_t>(2 * t)];
      (*m)(t, 1) = v[static_cast<size_t>(2 * t + 1)];
    }
    CheckGroup(*m, frames, ref.proprio_path, key);
    *source = ref.proprio_path + ": " + key;
  };
  read(kHead, &out->head, &out->head_source);
  read(kWaist, &out->waist, &out->waist_source);
}

void ReadLeRobot(const EpisodeSource& source, const EpisodeRef& ref, int frames,
                 BodyJointStates* out) {
  const lerobot::Info info = lerobot::ReadInfo(source.Root());
  // The feature and element indices of each group (the state feature first when several name it).
  std::map<std::string, std::pair<std::string, std::vector<int>>> found;
  for (const lerobot::Feature& feature : info.features) {
    for (const char* key : {kHead, kWaist}) {
      auto it = feature.groups.find(key);
      if (it == feature.groups.end()) continue;
      if (found.count(key) != 0 && feature.key.rfind("observation.", 0) != 0) continue;
      found[key] = {feature.key, it->second};
    }
  }
  if (found.empty()) return;
  const parquet::File f = parquet::Open(ref.proprio_path);
  std::vector<int64_t> rows;
  if (f.FindColumn("episode_index") != nullptr) {
    const std::vector<int64_t> ep = f.ReadValues<int64_t>("episode_index");
    const int64_t index = std::stoll(ref.episode);
    for (size_t r = 0; r < ep.size(); ++r) {
      if (ep[r] == index) rows.push_back(static_cast<int64_t>(r));
    }
  } else {
    for (int64_t r = 0; r < f.num_rows(); ++r) rows.push_back(r);
  }
  std::map<std::string, parquet::FixedSizeListData<float>> columns;
  for (const auto& [key, where] : found) {
    const auto& [feature, indices] = where;
    const std::string field = feature + " (" + key + ")";
    if (indices.size() != 2) {
      ThrowInputError(info.path, field, "2 element indices", std::to_string(indices.size()));
    }
    auto it = columns.find(feature);
    if (it == columns.end())
      it = columns.emplace(feature, f.ReadFixedSizeList<float>(feature)).first;
    const parquet::FixedSizeListData<float>& data = it->second;
    Eigen::MatrixXd m(static_cast<Eigen::Index>(rows.size()), 2);
    for (size_t t = 0; t < rows.size(); ++t) {
      for (int k = 0; k < 2; ++k) {
        const int i = indices[static_cast<size_t>(k)];
        if (i < 0 || i >= data.width) {
          ThrowInputError(ref.proprio_path, field,
                          "element " + std::to_string(i) + " inside the row's " +
                              std::to_string(data.width) + " values",
                          "outside");
        }
        m(static_cast<Eigen::Index>(t), k) =
            data.values[static_cast<size_t>(rows[t] * data.width + i)];
      }
    }
    CheckGroup(m, frames, ref.proprio_path, field);
    if (std::string(key) == kHead) {
      out->head = m;
      out->head_source = ref.proprio_path + ": " + field;
    } else {
      out->waist = m;
      out->waist_source = ref.proprio_path + ": " + field;
    }
  }
}

}  // namespace

BodyJointStates ReadBodyJointStates(const EpisodeSource& source, const EpisodeRef& ref,
                                    int frames) {
  BodyJointStates out;
  if (source.Format() == "agibot") {
    ReadAgibot(ref, frames, &out);
  } else if (source.Format() == "lerobot") {
    ReadLeRobot(source, ref, frames, &out);
  }
  return out;
}

}  // namespace idm

// Mesh properties shared by the geometry tests.
#pragma once

#include <array>
#include <map>
#include <utility>
#include <vector>

#include "geometry/mesh.h"

namespace idm::testing {

// Closed and consistently oriented, with vertices merged by position: every directed edge occurs
// exactly once and its reverse occurs too.
inline bool IsClosedOriented(const TriangleMesh& mesh) {
  std::map<std::array<float, 3>, uint32_t> ids;
  std::vector<uint32_t> remap(mesh.vertices.size());
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    const auto& v = mesh.vertices[i];
    remap[i] = ids.emplace(std::array<float, 3>{v.x(), v.y(), v.z()}, ids.size()).first->second;
  }
  std::map<std::pair<uint32_t, uint32_t>, int> edges;
  for (const auto& t : mesh.triangles) {
    for (int k = 0; k < 3; ++k) ++edges[{remap[t[k]], remap[t[(k + 1) % 3]]}];
  }
  for (const auto& [e, count] : edges) {
    if (count != 1) return false;
    const auto rev = edges.find({e.second, e.first});
    if (rev == edges.end() || rev->second != 1) return false;
  }
  return !edges.empty();
}

}  // namespace idm::testing

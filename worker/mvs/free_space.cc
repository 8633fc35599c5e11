#include "worker/mvs/free_space.h"

#include <tbb/parallel_for.h>

#include <Eigen/Geometry>
#include <cmath>

namespace svbrdf::worker {
namespace {

constexpr double kMinCos = 0.2;  // views closer to the face's plane (or behind it) do not vote

}  // namespace

std::vector<uint8_t> FacesSeenThrough(const std::vector<DepthView>& views,
                                      const FreeSpaceOptions& options, const common::Mesh& mesh) {
  std::vector<uint8_t> through(mesh.triangles.size(), 0);
  if (options.min_views <= 0 || views.empty()) return through;
  std::vector<Eigen::Vector3d> eyes;
  for (const DepthView& view : views) eyes.push_back(-view.R.transpose() * view.t);
  tbb::parallel_for(size_t{0}, mesh.triangles.size(), [&](size_t f) {
    const Eigen::Vector3i& t = mesh.triangles[f];
    const Eigen::Vector3d c =
        (mesh.positions[t[0]] + mesh.positions[t[1]] + mesh.positions[t[2]]) / 3.0;
    const Eigen::Vector3d normal = (mesh.positions[t[1]] - mesh.positions[t[0]])
                                       .cross(mesh.positions[t[2]] - mesh.positions[t[0]])
                                       .normalized();
    int past = 0, on = 0, hidden = 0, faced = 0;
    for (size_t k = 0; k < views.size(); ++k) {
      const DepthView& view = views[k];
      const Eigen::Vector3d in_cam = view.R * c + view.t;
      if (!(in_cam.z() > 0)) continue;
      // Facing the view, and not grazing: a face seen edge-on sits on a silhouette, where a
      // pixel's depth may be the background's.
      if (normal.dot((eyes[k] - c).normalized()) < kMinCos) continue;
      const Eigen::Vector3d pixel = view.K * (in_cam / in_cam.z());
      const int x = static_cast<int>(std::floor(pixel.x())),
                y = static_cast<int>(std::floor(pixel.y()));
      if (!(x >= 1 && y >= 1 && x + 1 < view.width && y + 1 < view.height)) continue;
      ++faced;
      // Past (or in front) only when the whole 3x3 neighbourhood is: a depth edge next to the
      // face is no evidence. On when any pixel of it is.
      float nearest = 0, farthest = 0;
      bool any_on = false;
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          const float depth = view.depth[static_cast<size_t>(y + dy) * view.width + (x + dx)];
          if (!(depth > 0)) continue;
          if (nearest == 0 || depth < nearest) nearest = depth;
          farthest = std::max(farthest, depth);
          any_on = any_on || std::abs(depth / in_cam.z() - 1) <= options.margin;
        }
      }
      if (nearest == 0) continue;
      if (any_on) {
        ++on;
      } else if (nearest / in_cam.z() - 1 > options.margin) {
        ++past;
      } else if (1 - farthest / in_cam.z() > options.margin) {
        ++hidden;
      }
    }
    through[f] = (past >= options.min_views && past > on) ||
                 (hidden >= options.min_views && on == 0 && past == 0) ||
                 (faced == 0 && options.support_up && normal.dot(*options.support_up) < -0.5);
  });
  return through;
}

common::Mesh RemoveFacesSeenThrough(const std::vector<DepthView>& views,
                                    const FreeSpaceOptions& options, const common::Mesh& mesh,
                                    int* removed) {
  const std::vector<uint8_t> through = FacesSeenThrough(views, options, mesh);
  std::vector<bool> keep(through.size());
  int count = 0;
  for (size_t f = 0; f < through.size(); ++f) {
    keep[f] = !through[f];
    count += through[f];
  }
  if (removed != nullptr) *removed = count;
  return count == 0 ? mesh : common::KeepTriangles(mesh, keep);
}

}  // namespace svbrdf::worker

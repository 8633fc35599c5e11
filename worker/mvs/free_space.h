// What the depth maps say of a mesh's faces. Screened Poisson fills what no point holds with
// smooth membranes; where an object stands on a floor, the membrane from the object's widest
// point down to the floor (a tent over the gap under it) survives the cut at the floor, and the
// geometry rounds widen it. Where the photos looked through it at the floor, the depth maps saw
// past it; where it hangs in the gap under the bulge, every view that faces it sees the bulge in
// front of it: no photo shows it, and it is a guess (on `room`, most of the mesh that is more
// than 1% of the object's size off the truth).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <vector>

#include "common/mesh/mesh.h"

namespace svbrdf::worker {

// One view's z-depths (0 = none) on a pinhole camera with COLMAP's pixel convention (pixel
// (x, y) covers [x, x + 1) x [y, y + 1)).
struct DepthView {
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // cam_from_world
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  int width = 0, height = 0;
  std::vector<float> depth;  // width * height, row-major
};

struct FreeSpaceOptions {
  // A view that faces a face's centroid saw past it when its depth there is more than
  // (1 + margin) times the centroid's, on it within that margin, and something in front of it
  // below (1 - margin) times. Default 0.03 (fusion agrees within 0.01).
  double margin = 0.03;
  // A face goes when at least this many views saw past its centroid and more of them did than
  // saw on it, or when at least this many saw something in front of it and none saw it or past
  // it. 0 = off. Default 3: a single depth map's outlier does not carve. The mesh must be
  // oriented (outward normals).
  int min_views = 3;
  // Given the support's up (unit; the object stands on it), also faces that point more than 30
  // degrees below the horizon and that no view faces (the centroid in its frame, in front, the
  // face turned toward it): Poisson's cap over the underside no photo shows. None for a lone
  // object, whose unseen underside is part of it; a side no photo saw (a capture over half a
  // circle) stays either way.
  std::optional<Eigen::Vector3d> support_up;
};

// Per face of `mesh`: 1 where the views saw past its centroid or none saw it, or (given
// `support_up`) it faces down and none faced it (FreeSpaceOptions).
std::vector<uint8_t> FacesSeenThrough(const std::vector<DepthView>& views,
                                      const FreeSpaceOptions& options, const common::Mesh& mesh);

// `mesh` without those faces (and the vertices no face uses any more); `removed` gets their
// number when given.
common::Mesh RemoveFacesSeenThrough(const std::vector<DepthView>& views,
                                    const FreeSpaceOptions& options, const common::Mesh& mesh,
                                    int* removed = nullptr);

}  // namespace svbrdf::worker

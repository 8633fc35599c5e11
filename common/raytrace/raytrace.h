// Ray casting against static triangle meshes (closest hit and occlusion), backed by Embree 3.
//
// Everything is in the world frame and in metres, in single precision: Mesh positions (double)
// are rounded to float when the scene is built. Embree is an implementation detail; its headers
// are not part of this interface.
//
// Typical use:
//   SVBRDF_ASSIGN_OR_RETURN(std::unique_ptr<RayScene> scene, RayScene::Create({&mesh}));
//   Hit hit = scene->Intersect(camera_ray);
//   if (hit.hit) {
//     Ray shadow = SegmentRay(point, hit.geometric_normal, light_position,
//                             scene->OffsetEpsilon());
//     bool lit = !scene->Occluded(shadow);
//   }
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <memory>
#include <span>
#include <vector>

#include "absl/status/statusor.h"
#include "common/mesh/mesh.h"

namespace svbrdf::common {

// A ray segment {origin + t * direction : t_near < t <= t_far}, world frame, metres.
// `direction` need not be unit length; t is measured in units of |direction| (so with
// direction = b - a, t = 1 is the point b).
// A ray is valid when origin and direction are finite, direction is non-zero and
// 0 <= t_near <= t_far (t_far may be +infinity). Invalid rays never hit and are never occluded;
// they are filtered out before they reach Embree.
struct Ray {
  Eigen::Vector3f origin = Eigen::Vector3f::Zero();      // metres
  Eigen::Vector3f direction = Eigen::Vector3f::UnitZ();  // any non-zero length
  float t_near = 0.f;
  float t_far = std::numeric_limits<float>::infinity();
};

// Result of a closest-hit query. When hit == false the other fields keep their defaults.
struct Hit {
  bool hit = false;
  float t = 0;        // ray parameter of the hit, in units of |ray.direction|
  int mesh_id = -1;   // index of the mesh in the vector given to RayScene::Create
  int triangle = -1;  // index into that mesh's `triangles`
  // Barycentrics (Embree's convention): point = (1-u-v) p0 + u p1 + v p2, where p0, p1, p2 are
  // the triangle's vertices in the order of Mesh::triangles.
  float u = 0, v = 0;
  // Unit face normal from the winding (right-hand rule over p0 -> p1 -> p2), i.e. the outward
  // normal for a mesh wound counter-clockwise seen from outside. It is NOT flipped towards the
  // ray: dot(geometric_normal, direction) > 0 means the ray hit the back side.
  Eigen::Vector3f geometric_normal = Eigen::Vector3f::Zero();
};

// Axis-aligned bounds of a scene (world frame, metres), single precision.
struct RayBounds {
  Eigen::Vector3f min = Eigen::Vector3f::Zero();
  Eigen::Vector3f max = Eigen::Vector3f::Zero();
  Eigen::Vector3f Diagonal() const { return max - min; }
};

// Build settings for RayScene::Create. All fields have usable defaults.
struct SceneOptions {
  // BVH build quality, a trade of build time against trace speed (Embree's
  // RTC_BUILD_QUALITY_*). kHigh adds spatial splits: builds ~2-4x slower and traces ~5-20%
  // faster; worth it when a scene is traced with many millions of rays.
  enum class BuildQuality { kLow, kMedium, kHigh };
  BuildQuality build_quality = BuildQuality::kMedium;
  // Embree's RTC_SCENE_FLAG_ROBUST: avoids optimisations that can miss hits on edges and
  // vertices shared by triangles (no "cracks"), at some cost in speed. Use it when a missed ray
  // is worse than a slower one (e.g. visibility used as ground truth).
  bool robust = false;
};

// How the rays of one batch relate to each other; a hint only, results do not depend on it, but
// speed does: on the 200k-triangle benchmark scene, kCoherent makes camera rays in 4x4-tile order
// ~2.5x faster, and makes random occlusion rays ~2.5x slower (raytrace_benchmark).
enum class RayCoherence {
  kIncoherent,  // random directions/origins, e.g. occlusion or bounce rays
  kCoherent,    // neighbouring rays are similar, e.g. primary rays of a camera in pixel order
};

// A static bounding volume hierarchy over one or more triangle meshes.
// Immutable after Create; all query methods are const and safe to call from many threads.
class RayScene {
 public:
  // Builds the BVH over `meshes`; the mesh_id of a hit is the index into `meshes`. The scene
  // copies the positions (rounded to float) and triangles, so the meshes may be destroyed
  // afterwards. Meshes without triangles are allowed (they are never hit).
  // Errors (InvalidArgument, naming the mesh and element): no mesh or no triangle at all, a null
  // mesh pointer, a vertex index out of range, a position that is NaN/inf or beyond float range.
  // Internal/ResourceExhausted when Embree fails (its message is included and also logged to
  // the "raytrace" logger).
  static absl::StatusOr<std::unique_ptr<RayScene>> Create(const std::vector<const Mesh*>& meshes,
                                                          const SceneOptions& options = {});

  ~RayScene();
  RayScene(const RayScene&) = delete;
  RayScene& operator=(const RayScene&) = delete;

  // Closest hit with t in (t_near, t_far]; hit == false when there is none.
  Hit Intersect(const Ray& ray) const;
  // True when any triangle is hit with t in (t_near, t_far]. Cheaper than Intersect.
  bool Occluded(const Ray& ray) const;

  // Batched versions: hits[i] / occluded[i] is the result for rays[i] (occluded: 1 or 0).
  // The rays are split into chunks that are traced in parallel on the TBB thread pool with
  // Embree's stream API. Requires hits.size() == rays.size() (resp. occluded.size()); in release
  // builds only the common prefix is processed. Results equal the single-ray calls, up to
  // float rounding in t, u and v (~1e-6 relative) and, for rays through a shared edge, which of
  // the two triangles is reported.
  void IntersectBatch(std::span<const Ray> rays, std::span<Hit> hits,
                      RayCoherence coherence = RayCoherence::kIncoherent) const;
  void OccludedBatch(std::span<const Ray> rays, std::span<uint8_t> occluded,
                     RayCoherence coherence = RayCoherence::kIncoherent) const;

  // Bounds of all triangles (metres, world frame).
  const RayBounds& bounds() const { return bounds_; }
  // Number of triangles in the scene (over all meshes).
  int64_t NumTriangles() const { return num_triangles_; }
  // The distance (metres) by which OffsetRay/SegmentRay should move ray ends off a surface of
  // this scene: kRayOffsetRelativeEpsilon times the scene's scale, where the scale is the
  // largest of the bounds' diagonal and the largest absolute coordinate (float rounding of a hit
  // point grows with its coordinates, not just with the object's size).
  float OffsetEpsilon() const;

 private:
  struct Impl;
  RayScene(std::unique_ptr<Impl> impl, const RayBounds& bounds, int64_t num_triangles);

  std::unique_ptr<Impl> impl_;
  RayBounds bounds_;
  int64_t num_triangles_ = 0;
};

// Relative size of the self-intersection offset (see RayScene::OffsetEpsilon). 1e-5 is about
// 80 float ulps of the scene scale: well above the error of a float ray/triangle hit point
// (a few ulps) and of rounding double positions to float, and still far below any surface
// detail we reconstruct (a 1 m object gets 10 um).
inline constexpr float kRayOffsetRelativeEpsilon = 1e-5f;

// A ray leaving the surface point `origin` (metres) along `direction`, with the origin pushed by
// `epsilon` metres along the surface normal `normal` (any length > 0), to whichever side
// `direction` points to, so that the ray does not re-hit the surface it starts on (the offset is
// along the normal, not the direction, so it also works at grazing angles). t_near = 0; t_far is
// passed through (units of |direction|). Use epsilon = RayScene::OffsetEpsilon().
Ray OffsetRay(const Eigen::Vector3f& origin, const Eigen::Vector3f& normal,
              const Eigen::Vector3f& direction, float t_far, float epsilon);

// A shadow/visibility ray from the surface point `from` (with surface normal `from_normal`) to
// the point `to`: the start is offset as in OffsetRay, direction = to - start, and the segment
// stops `epsilon` metres before `to` (so a surface at `to` does not occlude it). Occluded() on it
// answers "is anything between the two points". When the points are closer than 2 * epsilon
// the returned ray has t_far < t_near and is never occluded. The far end is shortened along the
// segment, not along a normal: if `to` lies on a surface seen at a grazing angle, offset `to`
// yourself (e.g. with its own normal) or pass a larger epsilon.
Ray SegmentRay(const Eigen::Vector3f& from, const Eigen::Vector3f& from_normal,
               const Eigen::Vector3f& to, float epsilon);

// As above for two surface points: both ends are offset by `epsilon` along their own normal,
// each to the side that faces the other point (for points in a common plane, both to the same
// side), and t_far = 1. Use it for visibility between
// surface samples (works at grazing angles at both ends).
Ray SegmentRay(const Eigen::Vector3f& from, const Eigen::Vector3f& from_normal,
               const Eigen::Vector3f& to, const Eigen::Vector3f& to_normal, float epsilon);

}  // namespace svbrdf::common

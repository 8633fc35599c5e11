// The room around the simulated object (RoomSpec in scene.h): an axis-aligned box in the truth
// frame whose floor is the support plane the object rests on, with procedural albedo textures
// (parquet floor, plaster walls with a panelled dado and framed paintings, a plain ceiling) and
// the shading of its surfaces. Rendering a photo of object + room: RenderWithRoom.
//
// Radiometry (tests/synth/README.md, "Room"): a room point x with albedo rho(x) seen from the
// camera has radiance
//   L(x) = [rho(x)/pi + f_s(i, o)] (n.i) kappa falloff / r^2 * V(x) + rho(x) L_a,
// the flash term as for the object (V = 0 when the object shadows x) plus the room light, a
// uniform ambient radiance L_a (no occlusion, no interreflection). The object gets
// L_object + rho_d(x) L_a, rho_d its blended diffuse albedo. Exposure is applied by the caller.
#pragma once

#include <Eigen/Core>
#include <limits>
#include <vector>

#include "common/brdf/brdf.h"
#include "common/camera/camera.h"
#include "common/mesh/mesh.h"
#include "common/render/render.h"
#include "tests/synth/scene.h"

namespace svbrdf::synth {

enum class RoomSurface { kNone, kFloor, kWall, kCeiling };

// Where a ray from inside the room leaves it.
struct RoomHit {
  RoomSurface surface = RoomSurface::kNone;
  double t = std::numeric_limits<double>::infinity();  // metres along the unit ray
  Eigen::Vector3d position_in_world = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  // unit, pointing into the room
  int wall = -1;                                      // kWall: 0..3 for the walls at +x, -x, +y, -y
};

// A framed picture on a wall, in the wall's (s, t) coordinates (metres; s along the wall, t
// above the floor), with a three-colour palette.
struct Painting {
  int wall = 0;
  double s_min = 0, s_max = 0, t_min = 0, t_max = 0;
  Rgb palette[3];
  uint64_t salt = 0;
};

class Room {
 public:
  // The room of `spec` (enabled or not) around an object centred near the origin whose lowest
  // point is at z = `object_min_z` (metres) and whose bounding radius about the origin is
  // `radius_m`; `seed` places the paintings and draws the plank tones; `model` tabulates the
  // floor's specular lobe.
  Room(const RoomSpec& spec, double object_min_z, double radius_m, unsigned seed,
       const common::LobeModel& model);

  // The exit point of the ray from `origin` (inside the box) along the unit `direction`; kNone
  // only for a ray through the open top of a room without ceiling.
  RoomHit Intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction) const;
  // Diffuse albedo rho(x) at a hit, linear RGB in [0, 1].
  Rgb Albedo(const RoomHit& hit) const;
  // The flash term of L(x) without V(x), for rho(x) = `albedo` (from Albedo(hit)): radiance
  // toward `eye_in_world` in the units of the light's intensity.
  Rgb FlashRadiance(const RoomHit& hit, const Rgb& albedo, const Eigen::Vector3d& eye_in_world,
                    const common::PointLight& light) const;
  // Distance (metres) from `point` to the nearest room surface (negative outside the box), and
  // which surface that is.
  double Clearance(const Eigen::Vector3d& point, RoomSurface* nearest) const;

  // Floor, walls and (if any) ceiling as a triangle mesh with inward normals (two triangles per
  // face; the walls reach the ceiling height).
  common::Mesh ToMesh() const;
  // The support plane is z = floor_z(): normal (0, 0, 1), n.x - floor_z() = 0.
  double floor_z() const { return box_min_.z(); }
  const Eigen::Vector3d& box_min() const { return box_min_; }
  const Eigen::Vector3d& box_max() const { return box_max_; }
  const RoomSpec& spec() const { return spec_; }

 private:
  Rgb FloorAlbedo(const Eigen::Vector3d& p) const;
  Rgb WallAlbedo(int wall, double s, double t) const;
  Rgb PaintingAlbedo(const Painting& painting, double s, double t) const;

  RoomSpec spec_;
  Eigen::Vector3d box_min_, box_max_;  // metres, truth frame
  uint64_t salt_ = 0;
  std::vector<Painting> paintings_;
  common::BasisBrdf floor_lobe_;  // the floor's specular part (diffuse 0)
  common::LobeModel model_;
};

// One photo of object + room: the inputs of RenderWithRoom.
struct RoomShot {
  const common::Renderer* object = nullptr;  // the object (its own shadows, its BRDF)
  const Room* room = nullptr;
  const common::Camera* camera = nullptr;
  common::Rigid3d cam_from_world;
  common::PointLight flash;
  Rgb ambient_radiance = Rgb::Zero();  // L_a, in the units of the flash's intensity
};

// Renders `shot` as Renderer::RenderPointLight does (S x S stratified jittered samples per pixel,
// seeded per pixel, with shadows): radiance of object and room, coverage = the object's share.
common::RenderOutput RenderWithRoom(const RoomShot& shot, const common::RenderOptions& options);

}  // namespace svbrdf::synth

#include "tests/synth/room.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "common/render/sample_stream.h"
#include "tests/synth/noise.h"

namespace svbrdf::synth {
namespace {

using common::RenderOutput;

double Unit(double v) { return std::clamp(v, 0.0, 1.0); }
Rgb ClampAlbedo(const Rgb& a) { return a.max(0.0).min(1.0); }
// A lattice hash in [0, 1] (LatticeValue is in [-1, 1]).
double Hash01(int64_t x, int64_t y, int64_t z, uint64_t salt) {
  return 0.5 + 0.5 * LatticeValue(x, y, z, salt);
}

using common::PixelSeed;
using common::Uniform;

common::FloatImage MakeImage(int width, int height, int channels) {
  common::FloatImage image;
  image.width = width;
  image.height = height;
  image.channels = channels;
  image.pixels.assign(static_cast<size_t>(width) * height * channels, 0.f);
  return image;
}

// Appends the quad a-b-c-d (a polygon in that order) as two triangles wound so that their
// right-hand normal is `normal`.
void AddQuad(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
             const Eigen::Vector3d& d, const Eigen::Vector3d& normal, common::Mesh* mesh) {
  const int base = static_cast<int>(mesh->positions.size());
  for (const Eigen::Vector3d* p : {&a, &b, &c, &d}) {
    mesh->positions.push_back(*p);
    mesh->normals.push_back(normal);
  }
  if ((b - a).cross(c - a).dot(normal) >= 0) {
    mesh->triangles.emplace_back(base, base + 1, base + 2);
    mesh->triangles.emplace_back(base, base + 2, base + 3);
  } else {
    mesh->triangles.emplace_back(base, base + 2, base + 1);
    mesh->triangles.emplace_back(base, base + 3, base + 2);
  }
}

// The room radiance of one primary sample along the unit `direction` from the eye; `covered`
// counts the samples that end on the object.
Rgb ShadeSample(const RoomShot& shot, const Eigen::Vector3d& eye, const Eigen::Vector3d& direction,
                bool shadows, int* covered) {
  const RoomHit room_hit = shot.room->Intersect(eye, direction);
  const std::optional<common::SurfacePoint> point = shot.object->Trace(eye, direction);
  // The object wins unless a room surface is nearer (the part of a sunk object below the floor).
  if (point && (point->position_in_world - eye).norm() <= room_hit.t) {
    ++*covered;
    return shot.object->ShadePointLight(*point, eye, shot.flash, shadows) +
           shot.object->BlendedDiffuse(*point) * shot.ambient_radiance;
  }
  if (room_hit.surface == RoomSurface::kNone) return Rgb::Zero();
  const Rgb albedo = shot.room->Albedo(room_hit);
  Rgb radiance = shot.room->FlashRadiance(room_hit, albedo, eye, shot.flash);
  if (shadows && (radiance > 0).any()) {
    // Only the object can shadow the room: the flash is inside the convex box.
    const double offset = 1e-5 * (shot.room->box_max() - shot.room->box_min()).norm();
    const Eigen::Vector3d from = room_hit.position_in_world + offset * room_hit.normal;
    if (shot.object->Blocked(from, shot.flash.position_in_world)) radiance = Rgb::Zero();
  }
  return radiance + albedo * shot.ambient_radiance;
}

}  // namespace

Room::Room(const RoomSpec& spec, double object_min_z, double radius_m, unsigned seed,
           const common::LobeModel& model)
    : spec_(spec), model_(model) {
  const double half = spec.wall_distance * radius_m;
  const double floor_z = object_min_z + spec.sink * radius_m;
  box_min_ = Eigen::Vector3d(-half, -half, floor_z);
  box_max_ = Eigen::Vector3d(half, half, floor_z + spec.height * radius_m);
  salt_ = seed * 2654435761ULL + 0x5eed;
  if (spec.floor.specular_scale > 0) {
    floor_lobe_.specular = common::TabulateLobe(common::AnalyticLobe::kGgx, spec.floor.roughness,
                                                Rgb::Constant(spec.floor.specular_scale), model);
  }
  // Paintings: one per equal slot along each wall, jittered in place and size, hung above the
  // dado rail.
  const WallSpec& w = spec.walls;
  const double wall_h = box_max_.z() - box_min_.z(), dado_top = w.dado_height * wall_h;
  const double slot = 2 * half / std::max(1, w.paintings);
  for (int wall = 0; wall < 4; ++wall) {
    for (int j = 0; j < w.paintings; ++j) {
      const auto h = [&](int k) { return Hash01(wall, j, k, salt_ + 101); };
      Painting p;
      p.wall = wall;
      p.salt = salt_ + 1009 * (4 * j + wall + 1);
      const double width = std::min(slot * (0.35 + 0.3 * h(0)), 0.8 * (wall_h - dado_top));
      const double height = std::min(width * (0.6 + 0.7 * h(1)), 0.6 * (wall_h - dado_top));
      const double s_mid = -half + (j + 0.5) * slot + 0.15 * slot * (2 * h(2) - 1);
      // Low on the wall, where cameras at the object's height see them.
      const double t_mid = dado_top + (wall_h - dado_top) * (0.25 + 0.1 * h(3));
      p.s_min = s_mid - width / 2;
      p.s_max = s_mid + width / 2;
      p.t_min = std::max(dado_top, t_mid - height / 2);
      p.t_max = std::min(wall_h, t_mid + height / 2);
      for (int c = 0; c < 3; ++c) {
        p.palette[c] =
            Rgb(0.08 + 0.72 * h(4 + 3 * c), 0.08 + 0.72 * h(5 + 3 * c), 0.08 + 0.72 * h(6 + 3 * c));
      }
      paintings_.push_back(p);
    }
  }
}

RoomHit Room::Intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction) const {
  RoomHit hit;
  int axis = -1;
  for (int a = 0; a < 3; ++a) {
    if (direction[a] == 0) continue;
    const double bound = direction[a] > 0 ? box_max_[a] : box_min_[a];
    const double t = (bound - origin[a]) / direction[a];
    if (t >= 0 && t < hit.t) {
      hit.t = t;
      axis = a;
    }
  }
  if (axis < 0) return RoomHit();
  const bool up = direction[axis] > 0;
  if (axis == 2 && up && !spec_.ceiling) return RoomHit();  // through the open top
  hit.position_in_world = origin + hit.t * direction;
  hit.normal = Eigen::Vector3d::Zero();
  hit.normal[axis] = up ? -1 : 1;
  if (axis == 2) {
    hit.surface = up ? RoomSurface::kCeiling : RoomSurface::kFloor;
  } else {
    hit.surface = RoomSurface::kWall;
    hit.wall = 2 * axis + (up ? 0 : 1);
  }
  return hit;
}

Rgb Room::Albedo(const RoomHit& hit) const {
  const Eigen::Vector3d& p = hit.position_in_world;
  switch (hit.surface) {
    case RoomSurface::kFloor:
      return FloorAlbedo(p);
    case RoomSurface::kCeiling: {
      const WallSpec& w = spec_.walls;
      const double mottle =
          Fbm(Eigen::Vector3d(p.x(), p.y(), 0.5) / w.mottling_size_m, salt_ + 29, 3);
      return ClampAlbedo(w.ceiling_albedo * (1 + 0.5 * w.mottling_strength * mottle));
    }
    case RoomSurface::kWall: {
      // (s, t): along the wall (seen from inside, any consistent direction) and above the floor.
      static constexpr double kSign[4] = {1, -1, -1, 1};
      const double s = hit.wall < 2 ? kSign[hit.wall] * p.y() : kSign[hit.wall] * p.x();
      return WallAlbedo(hit.wall, s, p.z() - box_min_.z());
    }
    case RoomSurface::kNone:
      break;
  }
  return Rgb::Zero();
}

Rgb Room::FloorAlbedo(const Eigen::Vector3d& p) const {
  const FloorSpec& f = spec_.floor;
  // Rows of planks across y; each row shifted along x by its own amount (staggered joints).
  const double row_f = p.y() / f.plank_width_m, row = std::floor(row_f);
  const int64_t r = static_cast<int64_t>(row);
  const double shift = Hash01(r, 0, 1, salt_) * f.plank_length_m;
  const double col_f = (p.x() + shift) / f.plank_length_m, col = std::floor(col_f);
  const int64_t c = static_cast<int64_t>(col);
  const double across = (row_f - row) * f.plank_width_m, along = (col_f - col) * f.plank_length_m;
  const double tone = 1 + f.albedo_variation * LatticeValue(r, c, 2, salt_);
  const double hue = 0.15 * f.albedo_variation * LatticeValue(r, c, 3, salt_);
  Rgb albedo = f.albedo * tone;
  albedo[0] *= 1 + hue;
  albedo[2] *= 1 - hue;
  // Grain, independent per plank: fBm stretched 8x along the plank, plus dark pores (blobs of
  // about 3 x 1 grain cells where a second field peaks), which give SIFT corners to find.
  const Eigen::Vector3d q((p.x() + shift) / (8 * f.grain_size_m), p.y() / f.grain_size_m, 0.5);
  const uint64_t plank_salt = salt_ + 7919ULL * static_cast<uint64_t>(r * 1000003 + c);
  albedo *= 1 + f.grain_strength * Fbm(q, plank_salt, 3);
  const Eigen::Vector3d pore_q((p.x() + shift) / (3 * f.grain_size_m), p.y() / f.grain_size_m, 1.5);
  const double pore = Fbm(pore_q, plank_salt + 3, 2);
  const double ramp = std::clamp((pore - 0.25) / 0.2, 0.0, 1.0);  // smooth edge: no aliasing
  albedo *= 1 - f.grain_strength * 0.6 * ramp * ramp * (3 - 2 * ramp);
  const double half_gap = 0.5 * f.gap_m;
  if (std::min(across, f.plank_width_m - across) < half_gap ||
      std::min(along, f.plank_length_m - along) < half_gap) {
    albedo *= 0.3;
  }
  return ClampAlbedo(albedo);
}

Rgb Room::WallAlbedo(int wall, double s, double t) const {
  for (const Painting& painting : paintings_) {
    if (painting.wall == wall && s >= painting.s_min && s <= painting.s_max &&
        t >= painting.t_min && t <= painting.t_max) {
      return PaintingAlbedo(painting, s, t);
    }
  }
  const WallSpec& w = spec_.walls;
  const double wall_h = box_max_.z() - box_min_.z(), dado_top = w.dado_height * wall_h;
  const double mottle =
      1 + w.mottling_strength *
              Fbm(Eigen::Vector3d(s, t, 3.7 * wall) / w.mottling_size_m, salt_ + 11, 3);
  const double rail = 0.012 * wall_h;  // half-width of the dado rail
  if (std::abs(t - dado_top) < rail) return ClampAlbedo(1.15 * w.albedo * mottle);
  if (t > dado_top) return ClampAlbedo(w.albedo * mottle);
  // Below the rail: a dark skirting board and raised panels outlined by a darker moulding.
  if (t < 0.12 * dado_top) return ClampAlbedo(0.5 * w.dado_albedo * mottle);
  const double panel_w = 1.2 * dado_top;
  const double u = s / panel_w - std::floor(s / panel_w);  // across the panel, [0, 1)
  const double v = (t - 0.12 * dado_top) / (0.88 * dado_top - rail);
  const double inset = 0.12, line = 0.035;
  const double du = std::min(std::abs(u - inset), std::abs(u - (1 - inset)));
  const double dv = std::min(std::abs(v - inset), std::abs(v - (1 - inset)));
  const bool inside_u = u > inset - line && u < 1 - inset + line;
  const bool inside_v = v > inset - line && v < 1 - inset + line;
  const bool moulding = (du < line && inside_v) || (dv < line && inside_u);
  return ClampAlbedo((moulding ? 0.6 : 1.0) * w.dado_albedo * mottle);
}

Rgb Room::PaintingAlbedo(const Painting& painting, double s, double t) const {
  const double width = painting.s_max - painting.s_min, height = painting.t_max - painting.t_min;
  const double size = std::min(width, height);
  const double edge = std::min(std::min(s - painting.s_min, painting.s_max - s),
                               std::min(t - painting.t_min, painting.t_max - t));
  const Eigen::Vector3d q(s, t, 0.5 + painting.wall);
  if (edge < 0.07 * size) {  // a gilt frame
    return ClampAlbedo(Rgb(0.45, 0.33, 0.12) *
                       (1 + 0.3 * Fbm(q / (0.01 * size), painting.salt + 3, 2)));
  }
  // Canvas: the palette blended by a broad and a fine noise field.
  const double a = Unit(0.5 + 1.5 * Fbm(q / (0.25 * size), painting.salt, 3));
  const double b = Unit(0.5 + 1.5 * Fbm(q / (0.05 * size), painting.salt + 5, 2));
  const Rgb base = (1 - a) * painting.palette[0] + a * painting.palette[1];
  return ClampAlbedo((1 - 0.5 * b) * base + 0.5 * b * painting.palette[2]);
}

Rgb Room::FlashRadiance(const RoomHit& hit, const Rgb& albedo, const Eigen::Vector3d& eye_in_world,
                        const common::PointLight& light) const {
  const Eigen::Vector3d to_light_vec = light.position_in_world - hit.position_in_world;
  const double r2 = to_light_vec.squaredNorm();
  if (r2 <= 0) return Rgb::Zero();
  const Eigen::Vector3d to_light = to_light_vec / std::sqrt(r2);
  const Eigen::Vector3d to_viewer = (eye_in_world - hit.position_in_world).normalized();
  const double cos_i = hit.normal.dot(to_light);
  if (cos_i <= 0 || hit.normal.dot(to_viewer) <= 0) return Rgb::Zero();
  double falloff = 1.0;
  if (light.axis_in_world && light.falloff_exponent > 0) {
    falloff = std::pow(std::max(0.0, light.axis_in_world->dot(-to_light)), light.falloff_exponent);
  }
  Rgb f = albedo / std::numbers::pi;
  if (hit.surface == RoomSurface::kFloor && !floor_lobe_.specular.empty()) {
    if (const auto angles = common::MakeBrdfAngles(hit.normal, to_light, to_viewer)) {
      f += common::EvalBasis(floor_lobe_, model_, *angles);
    }
  }
  return f * light.intensity * (cos_i * falloff / r2);
}

double Room::Clearance(const Eigen::Vector3d& point, RoomSurface* nearest) const {
  double best = point.z() - box_min_.z();
  *nearest = RoomSurface::kFloor;
  const double to_top = box_max_.z() - point.z();
  if (to_top < best) {
    best = to_top;
    *nearest = RoomSurface::kCeiling;
  }
  for (int a = 0; a < 2; ++a) {
    const double d = std::min(point[a] - box_min_[a], box_max_[a] - point[a]);
    if (d < best) {
      best = d;
      *nearest = RoomSurface::kWall;
    }
  }
  return best;
}

common::Mesh Room::ToMesh() const {
  common::Mesh mesh;
  const Eigen::Vector3d& lo = box_min_;
  const Eigen::Vector3d& hi = box_max_;
  const auto corner = [&](int ix, int iy, int iz) {
    return Eigen::Vector3d(ix ? hi.x() : lo.x(), iy ? hi.y() : lo.y(), iz ? hi.z() : lo.z());
  };
  AddQuad(corner(0, 0, 0), corner(1, 0, 0), corner(1, 1, 0), corner(0, 1, 0),
          Eigen::Vector3d::UnitZ(), &mesh);  // floor
  AddQuad(corner(1, 0, 0), corner(1, 1, 0), corner(1, 1, 1), corner(1, 0, 1),
          -Eigen::Vector3d::UnitX(), &mesh);  // wall at +x
  AddQuad(corner(0, 0, 0), corner(0, 1, 0), corner(0, 1, 1), corner(0, 0, 1),
          Eigen::Vector3d::UnitX(), &mesh);  // wall at -x
  AddQuad(corner(0, 1, 0), corner(1, 1, 0), corner(1, 1, 1), corner(0, 1, 1),
          -Eigen::Vector3d::UnitY(), &mesh);  // wall at +y
  AddQuad(corner(0, 0, 0), corner(1, 0, 0), corner(1, 0, 1), corner(0, 0, 1),
          Eigen::Vector3d::UnitY(), &mesh);  // wall at -y
  if (spec_.ceiling) {
    AddQuad(corner(0, 0, 1), corner(1, 0, 1), corner(1, 1, 1), corner(0, 1, 1),
            -Eigen::Vector3d::UnitZ(), &mesh);
  }
  return mesh;
}

RenderOutput RenderWithRoom(const RoomShot& shot, const common::RenderOptions& options) {
  const common::Camera& camera = *shot.camera;
  const int w = camera.width, h = camera.height, s = std::max(1, options.supersampling);
  const int spp = s * s;
  RenderOutput out{MakeImage(w, h, 3), MakeImage(w, h, 1)};
  const common::Rigid3d world_from_cam = shot.cam_from_world.Inverse();
  const Eigen::Vector3d eye = world_from_cam.translation;
  tbb::parallel_for(0, h, [&](int y) {
    for (int x = 0; x < w; ++x) {
      uint64_t rng = PixelSeed(options.seed, x, y);
      Rgb sum = Rgb::Zero();
      int covered = 0;
      for (int k = 0; k < spp; ++k) {
        const double jx = options.jitter ? Uniform(&rng) : 0.5;
        const double jy = options.jitter ? Uniform(&rng) : 0.5;
        const Eigen::Vector2d pixel(x + (k % s + jx) / s, y + (k / s + jy) / s);
        const Eigen::Vector3d dir =
            (world_from_cam.rotation * camera.CamRayFromImage(pixel)).normalized();
        sum += ShadeSample(shot, eye, dir, options.shadows, &covered);
      }
      const size_t i = static_cast<size_t>(y) * w + x;
      for (int c = 0; c < 3; ++c) out.radiance.pixels[i * 3 + c] = static_cast<float>(sum[c] / spp);
      out.coverage.pixels[i] = static_cast<float>(covered) / spp;
    }
  });
  return out;
}

}  // namespace svbrdf::synth

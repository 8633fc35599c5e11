// Physically based images of a native model (mesh + per-vertex weights and shading normals +
// basis materials) under (a) a point light with shadows, e.g. the camera's flash, and (b) an
// equirectangular environment map with importance sampling and shadows. Values are linear
// radiance in the units of the light's intensity: a point light of intensity I at distance r
// gives L = f (n.i) I / r^2 (docs/FORMATS.md, "Radiometry"); exposure is applied by the caller.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "absl/status/statusor.h"
#include "common/brdf/brdf.h"
#include "common/camera/camera.h"
#include "common/image/float_image.h"
#include "common/mesh/mesh.h"

namespace svbrdf::common {

class RayScene;
struct Hit;
struct Ray;

struct PointLight {
  Eigen::Vector3d position_in_world = Eigen::Vector3d::Zero();  // metres
  Rgb intensity = Rgb::Ones();  // radiant intensity along the axis, linear RGB (W/sr-like)
  // Optional angular falloff cos(angle to axis)^exponent, e.g. a flash's beam. Unit vector.
  std::optional<Eigen::Vector3d> axis_in_world;
  double falloff_exponent = 0;
};

// The flash of flash.json: a point light rigidly attached to the camera.
struct Flash {
  Eigen::Vector3d position_in_cam = Eigen::Vector3d::Zero();  // metres, camera frame (+z forward)
  Rgb intensity = Rgb::Ones();  // kappa: RGB intensity along the optical axis
  double falloff_exponent = 0;  // cos^p beam falloff about the camera's +z axis; 0 = none
  // The room light the photos had besides the flash: the radiance a white Lambertian shows
  // under it (RenderOptions::ambient). Renders of the photos add it; relighting does not.
  Rgb ambient = Rgb::Zero();
  // The lens's vignetting in the photos (VignetteFactor, common/image/float_image.h), kept here
  // as part of the rig's photometric calibration; renders leave it out, the fit divides it out.
  double vignetting = 0;
};
// The flash as a world-space point light for a camera pose.
PointLight FlashLight(const Flash& flash, const Rigid3d& cam_from_world);

// An equirectangular HDR map in the world frame with +z up: row 0 is theta = 0 (+z), columns
// run over phi = atan2(y, x) from -pi to pi. Radiance is piecewise constant per texel, and
// Sample() draws directions proportionally to luminance times texel solid angle: Pdf() is exact.
class EnvironmentMap {
 public:
  // `radiance` is linear RGB, at least 2x1 texels.
  static absl::StatusOr<EnvironmentMap> Create(FloatImage radiance);
  static EnvironmentMap Constant(const Rgb& radiance);

  Rgb Lookup(const Eigen::Vector3d& direction_in_world) const;
  // Maps (u1, u2) in [0,1)^2 to a unit direction; `pdf` gets its solid-angle density (1/sr).
  Eigen::Vector3d Sample(double u1, double u2, double* pdf) const;
  double Pdf(const Eigen::Vector3d& direction_in_world) const;
  const FloatImage& Image() const { return radiance_; }

 private:
  FloatImage radiance_;
  std::vector<double> marginal_cdf_;     // over rows, size H+1
  std::vector<double> conditional_cdf_;  // per row, W+1 entries each
  std::vector<double> row_weight_;       // unnormalised mass of each row
  double total_ = 0;
  int TexelIndex(const Eigen::Vector3d& d, int* row, int* col) const;
};

struct RenderOptions {
  // S: each pixel averages S x S stratified, jittered samples (anti-aliasing).
  int supersampling = 2;
  // Jitter each sample inside its sub-pixel cell (anti-aliasing); off puts it at the cell centre,
  // so that an S = 1 image samples exactly the pixel centres (for closed-form comparisons).
  bool jitter = true;
  bool shadows = true;
  // Environment lighting: samples per pixel in total (spread over the S x S sub-pixels), each
  // one light sample and one BRDF sample combined by multiple importance sampling.
  int env_samples = 64;
  // Seed of the per-pixel random streams; the same seed gives the same image.
  uint64_t seed = 1;
  // RenderPointLight: a uniform room light besides the point light, reflected by the blended
  // diffuse albedo (rho_d * ambient, with no occlusion and no interreflection), the model the
  // svbrdf fit's room light has.
  Rgb ambient = Rgb::Zero();
};

// A rendered image plus, per pixel, the fraction of its samples that hit the object (1 channel).
struct RenderOutput {
  FloatImage radiance;
  FloatImage coverage;
};

// Shading attributes interpolated at a surface point.
struct SurfacePoint {
  Eigen::Vector3d position_in_world;
  Eigen::Vector3d geometric_normal;  // unit, outward by the triangle winding
  Eigen::Vector3d shading_normal;    // unit, interpolated per-vertex normal
  std::vector<float> weights;        // one per basis, >= 0, summing to 1
};

class Renderer {
 public:
  // `mesh` must carry per-vertex normals (or they are computed from the faces) and properties
  // w0..w{B-1} for B = materials.bases.size() (a single basis may omit w0). Fails naming the
  // missing property or the invalid material field. The renderer keeps its own copy.
  static absl::StatusOr<std::unique_ptr<Renderer>> Create(const Mesh& mesh,
                                                          const Materials& materials);
  ~Renderer();

  RenderOutput RenderPointLight(const Camera& camera, const Rigid3d& cam_from_world,
                                const PointLight& light, const RenderOptions& options) const;
  RenderOutput RenderEnvironment(const Camera& camera, const Rigid3d& cam_from_world,
                                 const EnvironmentMap& env, const RenderOptions& options) const;

  // Radiance leaving `point` toward `eye_in_world` under `light` (with its shadow test).
  Rgb ShadePointLight(const SurfacePoint& point, const Eigen::Vector3d& eye_in_world,
                      const PointLight& light, bool shadows) const;
  // First surface point along a ray, or nullopt.
  std::optional<SurfacePoint> Trace(const Eigen::Vector3d& origin_in_world,
                                    const Eigen::Vector3d& direction_in_world) const;
  // Whether the segment between two points is blocked (ends excluded by a scene-scaled epsilon).
  bool Blocked(const Eigen::Vector3d& from_in_world, const Eigen::Vector3d& to_in_world) const;

  // The diffuse albedo at a point: its bases' diffuse albedos blended by its weights.
  Rgb BlendedDiffuse(const SurfacePoint& point) const;

  const Mesh& GetMesh() const { return mesh_; }
  const Materials& GetMaterials() const { return materials_; }
  double SceneScale() const { return scene_scale_; }

 private:
  Renderer() = default;
  Rgb ShadeEnvironment(const SurfacePoint& point, const Eigen::Vector3d& to_viewer,
                       const EnvironmentMap& env, int samples, uint64_t* rng_state,
                       bool shadows) const;
  SurfacePoint PointFromHit(const Hit& hit) const;
  // Point-light radiance without the shadow test.
  Rgb UnshadowedPointLight(const SurfacePoint& point, const Eigen::Vector3d& eye_in_world,
                           const PointLight& light) const;
  // RenderOptions::ambient reflected toward the eye (zero when the point faces away from it).
  Rgb RoomLight(const SurfacePoint& point, const Eigen::Vector3d& eye_in_world,
                const Rgb& ambient) const;
  // Segment from just off `point` to the light, stopping short of it.
  Ray ShadowRay(const SurfacePoint& point, const Eigen::Vector3d& light_in_world) const;
  Eigen::Vector3d OffsetOrigin(const SurfacePoint& point, const Eigen::Vector3d& direction) const;

  Mesh mesh_;
  Materials materials_;
  std::vector<float> weights_;  // V x B, row-major
  std::vector<LobeSampler> samplers_;
  std::unique_ptr<RayScene> scene_;
  double scene_scale_ = 1;
};

}  // namespace svbrdf::common

#include "common/render/render.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "absl/strings/str_cat.h"
#include "common/image/float_image.h"
#include "common/raytrace/raytrace.h"
#include "common/render/sample_stream.h"
#include "common/status/status_macros.h"

namespace svbrdf::common {
namespace {

// Orthonormal frame around a unit normal (Duff et al. 2017).
void MakeFrame(const Eigen::Vector3d& n, Eigen::Vector3d* t, Eigen::Vector3d* b) {
  const double sign = std::copysign(1.0, n.z());
  const double a = -1.0 / (sign + n.z());
  const double c = n.x() * n.y() * a;
  *t = Eigen::Vector3d(1 + sign * n.x() * n.x() * a, sign * c, -sign * n.x());
  *b = Eigen::Vector3d(c, sign + n.y() * n.y() * a, -n.y());
}

// cos(theta_top) - cos(theta_bottom) of row r of h: the row's solid angle is 2 pi times this.
double RowBand(int r, int h) {
  return std::cos(std::numbers::pi * r / h) - std::cos(std::numbers::pi * (r + 1) / h);
}

FloatImage MakeImage(int width, int height, int channels) {
  FloatImage image;
  image.width = width;
  image.height = height;
  image.channels = channels;
  image.pixels.assign(static_cast<size_t>(width) * height * channels, 0.f);
  return image;
}

}  // namespace

PointLight FlashLight(const Flash& flash, const Rigid3d& cam_from_world) {
  const Rigid3d world_from_cam = cam_from_world.Inverse();
  PointLight light;
  light.position_in_world = world_from_cam * flash.position_in_cam;
  light.intensity = flash.intensity;
  if (flash.falloff_exponent > 0) {
    light.axis_in_world = world_from_cam.rotation * Eigen::Vector3d::UnitZ();
    light.falloff_exponent = flash.falloff_exponent;
  }
  return light;
}

// ----------------------------------------------------------------------------------------------
// EnvironmentMap

absl::StatusOr<EnvironmentMap> EnvironmentMap::Create(FloatImage radiance) {
  if (radiance.width < 2 || radiance.height < 1 || radiance.channels < 3 ||
      radiance.pixels.size() !=
          static_cast<size_t>(radiance.width) * radiance.height * radiance.channels) {
    return absl::InvalidArgumentError(
        absl::StrCat("environment map must be an RGB image of at least 2x1 texels, got ",
                     radiance.width, "x", radiance.height, "x", radiance.channels));
  }
  EnvironmentMap env;
  const int w = radiance.width, h = radiance.height;
  env.row_weight_.assign(h, 0.0);
  env.conditional_cdf_.assign(static_cast<size_t>(h) * (w + 1), 0.0);
  env.marginal_cdf_.assign(h + 1, 0.0);
  for (int r = 0; r < h; ++r) {
    const double band = RowBand(r, h);  // solid angle of the row / (2 pi)
    double* cdf = &env.conditional_cdf_[static_cast<size_t>(r) * (w + 1)];
    for (int c = 0; c < w; ++c) {
      const float* p = &radiance.pixels[(static_cast<size_t>(r) * w + c) * radiance.channels];
      const double lum = std::max(0.0, Luminance(Rgb(p[0], p[1], p[2])));
      if (!std::isfinite(lum)) {
        return absl::InvalidArgumentError(
            absl::StrCat("environment map texel (", c, ", ", r, ") is not finite"));
      }
      cdf[c + 1] = cdf[c] + lum * band;
    }
    env.row_weight_[r] = cdf[w];
    env.marginal_cdf_[r + 1] = env.marginal_cdf_[r] + cdf[w];
  }
  env.total_ = env.marginal_cdf_[h];
  if (env.total_ <= 0) return absl::InvalidArgumentError("environment map is black everywhere");
  if (radiance.channels != 3) {  // keep RGB only
    FloatImage rgb = MakeImage(w, h, 3);
    for (size_t i = 0; i < static_cast<size_t>(w) * h; ++i) {
      for (int c = 0; c < 3; ++c)
        rgb.pixels[i * 3 + c] = radiance.pixels[i * radiance.channels + c];
    }
    radiance = std::move(rgb);
  }
  env.radiance_ = std::move(radiance);
  return env;
}

EnvironmentMap EnvironmentMap::Constant(const Rgb& radiance) {
  FloatImage image = MakeImage(8, 4, 3);
  for (size_t i = 0; i < 32; ++i) {
    for (int c = 0; c < 3; ++c) image.pixels[i * 3 + c] = static_cast<float>(radiance[c]);
  }
  return *Create(std::move(image));
}

int EnvironmentMap::TexelIndex(const Eigen::Vector3d& d, int* row, int* col) const {
  const Eigen::Vector3d u = d.normalized();
  const double theta = std::acos(std::clamp(u.z(), -1.0, 1.0));
  const double phi = std::atan2(u.y(), u.x());
  *row = std::clamp(static_cast<int>(theta / std::numbers::pi * radiance_.height), 0,
                    radiance_.height - 1);
  *col = std::clamp(
      static_cast<int>((phi + std::numbers::pi) / (2 * std::numbers::pi) * radiance_.width), 0,
      radiance_.width - 1);
  return *row * radiance_.width + *col;
}

Rgb EnvironmentMap::Lookup(const Eigen::Vector3d& direction_in_world) const {
  int r, c;
  const float* p =
      &radiance_.pixels[static_cast<size_t>(TexelIndex(direction_in_world, &r, &c)) * 3];
  return Rgb(p[0], p[1], p[2]);
}

Eigen::Vector3d EnvironmentMap::Sample(double u1, double u2, double* pdf) const {
  const int w = radiance_.width, h = radiance_.height;
  const double target_row = u1 * total_;
  int r =
      static_cast<int>(std::upper_bound(marginal_cdf_.begin(), marginal_cdf_.end(), target_row) -
                       marginal_cdf_.begin()) -
      1;
  r = std::clamp(r, 0, h - 1);
  while (row_weight_[r] <= 0 && r + 1 < h) ++r;
  const double v = std::clamp((target_row - marginal_cdf_[r]) / row_weight_[r], 0.0, 1.0 - 1e-12);
  const double* cdf = &conditional_cdf_[static_cast<size_t>(r) * (w + 1)];
  const double target_col = u2 * cdf[w];
  int c = static_cast<int>(std::upper_bound(cdf, cdf + w + 1, target_col) - cdf) - 1;
  c = std::clamp(c, 0, w - 1);
  while (cdf[c + 1] - cdf[c] <= 0 && c + 1 < w) ++c;
  const double uc =
      std::clamp((target_col - cdf[c]) / std::max(cdf[c + 1] - cdf[c], 1e-300), 0.0, 1.0 - 1e-12);
  // Uniform in solid angle within the texel (uniform in cos(theta) and phi), so Pdf() is exact.
  const double cos0 = std::cos(std::numbers::pi * r / h),
               cos1 = std::cos(std::numbers::pi * (r + 1) / h);
  const double theta = std::acos(std::clamp(cos0 + v * (cos1 - cos0), -1.0, 1.0));
  const double phi = 2 * std::numbers::pi * (c + uc) / w - std::numbers::pi;
  const Eigen::Vector3d d(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi),
                          std::cos(theta));
  *pdf = Pdf(d);
  return d;
}

double EnvironmentMap::Pdf(const Eigen::Vector3d& direction_in_world) const {
  int r, c;
  TexelIndex(direction_in_world, &r, &c);
  const int w = radiance_.width, h = radiance_.height;
  const double* cdf = &conditional_cdf_[static_cast<size_t>(r) * (w + 1)];
  const double texel_mass = (cdf[c + 1] - cdf[c]) / total_;
  const double texel_solid_angle = (2 * std::numbers::pi / w) * RowBand(r, h);
  return texel_solid_angle > 0 ? texel_mass / texel_solid_angle : 0.0;
}

// ----------------------------------------------------------------------------------------------
// Renderer

Renderer::~Renderer() = default;

absl::StatusOr<std::unique_ptr<Renderer>> Renderer::Create(const Mesh& mesh,
                                                           const Materials& materials) {
  SVBRDF_RETURN_IF_ERROR(Annotate(mesh.Validate(), "mesh"));
  SVBRDF_RETURN_IF_ERROR(Annotate(materials.Validate(), "materials"));
  if (mesh.NumTriangles() == 0) return absl::InvalidArgumentError("mesh has no triangles");
  std::unique_ptr<Renderer> r(new Renderer());
  r->mesh_ = mesh;
  r->materials_ = materials;
  if (r->mesh_.normals.empty()) r->mesh_.normals = ComputeVertexNormals(r->mesh_);
  const size_t nv = mesh.NumVertices(), nb = materials.bases.size();
  r->weights_.assign(nv * nb, 0.f);
  for (size_t b = 0; b < nb; ++b) {
    const VertexProperty* w = mesh.FindProperty(absl::StrCat("w", b));
    if (w == nullptr) {
      if (nb == 1) {
        for (size_t v = 0; v < nv; ++v) r->weights_[v] = 1.f;
        continue;
      }
      return absl::InvalidArgumentError(
          absl::StrCat("mesh has no vertex property w", b, " but materials list ", nb,
                       " bases; write one weight per basis per vertex"));
    }
    for (size_t v = 0; v < nv; ++v) r->weights_[v * nb + b] = w->values[v];
  }
  for (const BasisBrdf& basis : materials.bases) r->samplers_.emplace_back(basis, materials.model);
  SVBRDF_ASSIGN_OR_RETURN(r->scene_, RayScene::Create({&r->mesh_}));
  const Aabb box = BoundingBox(r->mesh_);
  r->scene_scale_ = std::max(box.Diagonal().norm(), 1e-6);
  return r;
}

std::optional<SurfacePoint> Renderer::Trace(const Eigen::Vector3d& origin_in_world,
                                            const Eigen::Vector3d& direction_in_world) const {
  Ray ray;
  ray.origin = origin_in_world.cast<float>();
  ray.direction = direction_in_world.cast<float>();
  const Hit hit = scene_->Intersect(ray);
  if (!hit.hit) return std::nullopt;
  return PointFromHit(hit);
}

SurfacePoint Renderer::PointFromHit(const Hit& hit) const {
  const Eigen::Vector3i& tri = mesh_.triangles[hit.triangle];
  const double u = hit.u, v = hit.v, w0 = 1 - u - v;
  SurfacePoint p;
  const Eigen::Vector3d &a = mesh_.positions[tri[0]], &b = mesh_.positions[tri[1]],
                        &c = mesh_.positions[tri[2]];
  p.position_in_world = w0 * a + u * b + v * c;
  p.geometric_normal = (b - a).cross(c - a).normalized();
  p.shading_normal =
      (w0 * mesh_.normals[tri[0]] + u * mesh_.normals[tri[1]] + v * mesh_.normals[tri[2]]);
  const double len = p.shading_normal.norm();
  p.shading_normal = len > 1e-12 ? Eigen::Vector3d(p.shading_normal / len) : p.geometric_normal;
  const size_t nb = materials_.bases.size();
  p.weights.assign(nb, 0.f);
  for (size_t k = 0; k < nb; ++k) {
    p.weights[k] =
        static_cast<float>(w0 * weights_[tri[0] * nb + k] + u * weights_[tri[1] * nb + k] +
                           v * weights_[tri[2] * nb + k]);
  }
  return p;
}

Eigen::Vector3d Renderer::OffsetOrigin(const SurfacePoint& point,
                                       const Eigen::Vector3d& direction) const {
  // Float BVH: move off the surface by a scene-relative epsilon toward the side we leave on.
  const double eps = 1e-5 * scene_scale_;
  const double side = point.geometric_normal.dot(direction) >= 0 ? 1.0 : -1.0;
  return point.position_in_world + side * eps * point.geometric_normal;
}

bool Renderer::Blocked(const Eigen::Vector3d& from_in_world,
                       const Eigen::Vector3d& to_in_world) const {
  Ray ray;
  ray.origin = from_in_world.cast<float>();
  ray.direction = (to_in_world - from_in_world).cast<float>();
  ray.t_near = 0.f;
  ray.t_far = 1.f - 1e-4f;
  return scene_->Occluded(ray);
}

Rgb Renderer::UnshadowedPointLight(const SurfacePoint& point, const Eigen::Vector3d& eye_in_world,
                                   const PointLight& light) const {
  const Eigen::Vector3d to_light_vec = light.position_in_world - point.position_in_world;
  const double r2 = to_light_vec.squaredNorm();
  if (r2 <= 0) return Rgb::Zero();
  const Eigen::Vector3d to_light = to_light_vec / std::sqrt(r2);
  const Eigen::Vector3d to_viewer = (eye_in_world - point.position_in_world).normalized();
  // Both directions must leave the geometric surface too (no light through the back).
  if (point.geometric_normal.dot(to_light) <= 0 || point.geometric_normal.dot(to_viewer) <= 0) {
    return Rgb::Zero();
  }
  const auto angles = MakeBrdfAngles(point.shading_normal, to_light, to_viewer);
  if (!angles) return Rgb::Zero();
  double falloff = 1.0;
  if (light.axis_in_world && light.falloff_exponent > 0) {
    const double c = std::max(0.0, light.axis_in_world->dot(-to_light));
    falloff = std::pow(c, light.falloff_exponent);
  }
  if (falloff <= 0) return Rgb::Zero();
  const Rgb f = EvalMixture(materials_.bases, materials_.model, point.weights, *angles);
  return f * light.intensity * (angles->cos_i * falloff / r2);
}

Ray Renderer::ShadowRay(const SurfacePoint& point, const Eigen::Vector3d& light_in_world) const {
  const Eigen::Vector3d from = OffsetOrigin(point, light_in_world - point.position_in_world);
  Ray ray;
  ray.origin = from.cast<float>();
  ray.direction = (light_in_world - from).cast<float>();
  ray.t_near = 0.f;
  ray.t_far = 1.f - 1e-4f;
  return ray;
}

Rgb Renderer::RoomLight(const SurfacePoint& point, const Eigen::Vector3d& eye_in_world,
                        const Rgb& ambient) const {
  if (point.geometric_normal.dot(eye_in_world - point.position_in_world) <= 0) return Rgb::Zero();
  return BlendedDiffuse(point) * ambient;
}

Rgb Renderer::BlendedDiffuse(const SurfacePoint& point) const {
  Rgb diffuse = Rgb::Zero();
  for (size_t b = 0; b < materials_.bases.size(); ++b) {
    diffuse += point.weights[b] * materials_.bases[b].diffuse;
  }
  return diffuse;
}

Rgb Renderer::ShadePointLight(const SurfacePoint& point, const Eigen::Vector3d& eye_in_world,
                              const PointLight& light, bool shadows) const {
  const Rgb radiance = UnshadowedPointLight(point, eye_in_world, light);
  if (shadows && (radiance > 0).any() &&
      scene_->Occluded(ShadowRay(point, light.position_in_world))) {
    return Rgb::Zero();
  }
  return radiance;
}

Rgb Renderer::ShadeEnvironment(const SurfacePoint& point, const Eigen::Vector3d& to_viewer,
                               const EnvironmentMap& env, int samples, uint64_t* rng,
                               bool shadows) const {
  const Eigen::Vector3d& n = point.shading_normal;
  if (n.dot(to_viewer) <= 0 || point.geometric_normal.dot(to_viewer) <= 0) return Rgb::Zero();
  Eigen::Vector3d tangent, bitangent;
  MakeFrame(n, &tangent, &bitangent);

  // BRDF sampling is a mixture: cosine-weighted for the diffuse part, each basis lobe by its
  // table, chosen in proportion to their (luminance) albedos at this point.
  const size_t nb = materials_.bases.size();
  std::vector<double> choice(nb + 1, 0.0);
  choice[0] = std::max(Luminance(BlendedDiffuse(point)), 0.0);
  for (size_t b = 0; b < nb; ++b) {
    choice[b + 1] = samplers_[b].Empty() ? 0.0 : point.weights[b] * samplers_[b].Albedo();
  }
  double choice_total = 0;
  for (double c : choice) choice_total += c;
  if (choice_total <= 0) {
    choice[0] = 1;
    choice_total = 1;
  }
  const auto brdf_pdf = [&](const Eigen::Vector3d& wi) {
    const double cos_i = n.dot(wi);
    if (cos_i <= 0) return 0.0;
    double pdf = choice[0] / choice_total * cos_i / std::numbers::pi;
    const Eigen::Vector3d h = (wi + to_viewer).normalized();
    const double cos_h = std::clamp(n.dot(h), -1.0, 1.0), o_h = to_viewer.dot(h);
    if (o_h > 0) {
      const double theta_h = std::acos(cos_h);
      for (size_t b = 0; b < nb; ++b) {
        if (choice[b + 1] > 0) {
          pdf += choice[b + 1] / choice_total * samplers_[b].PdfHalfVector(theta_h) / (4 * o_h);
        }
      }
    }
    return pdf;
  };
  const auto radiance_along = [&](const Eigen::Vector3d& wi) -> Rgb {
    if (point.geometric_normal.dot(wi) <= 0) return Rgb::Zero();
    const auto angles = MakeBrdfAngles(n, wi, to_viewer);
    if (!angles) return Rgb::Zero();
    if (shadows) {
      Ray ray;
      ray.origin = OffsetOrigin(point, wi).cast<float>();
      ray.direction = wi.cast<float>();
      if (scene_->Occluded(ray)) return Rgb::Zero();
    }
    return EvalMixture(materials_.bases, materials_.model, point.weights, *angles) *
           env.Lookup(wi) * angles->cos_i;
  };

  Rgb sum = Rgb::Zero();
  for (int s = 0; s < samples; ++s) {
    // Light sample.
    {
      double pdf_light = 0;
      const Eigen::Vector3d wi = env.Sample(Uniform(rng), Uniform(rng), &pdf_light);
      if (pdf_light > 0) {
        const Rgb l = radiance_along(wi);
        if ((l > 0).any()) sum += l / (pdf_light + brdf_pdf(wi));
      }
    }
    // BRDF sample.
    {
      const double u_choice = Uniform(rng) * choice_total;
      const double u1 = Uniform(rng), u2 = Uniform(rng);
      Eigen::Vector3d wi;
      double acc = choice[0];
      if (u_choice < acc || nb == 0) {
        const double r = std::sqrt(u1), phi = 2 * std::numbers::pi * u2;
        wi = r * std::cos(phi) * tangent + r * std::sin(phi) * bitangent +
             std::sqrt(std::max(0.0, 1 - u1)) * n;
      } else {
        size_t b = 0;
        for (; b + 1 < nb; ++b) {
          acc += choice[b + 1];
          if (u_choice < acc) break;
        }
        double pdf_theta = 0;
        const double theta = samplers_[b].SampleTheta(u1, &pdf_theta);
        const double phi = 2 * std::numbers::pi * u2;
        const Eigen::Vector3d h = std::sin(theta) * std::cos(phi) * tangent +
                                  std::sin(theta) * std::sin(phi) * bitangent + std::cos(theta) * n;
        wi = 2 * to_viewer.dot(h) * h - to_viewer;
      }
      const double pdf_brdf = brdf_pdf(wi);
      if (pdf_brdf > 0) {
        const Rgb l = radiance_along(wi);
        if ((l > 0).any()) sum += l / (pdf_brdf + env.Pdf(wi));
      }
    }
  }
  // Balance heuristic with one sample of each technique: w_t f L cos / p_t = f L cos / (p_l + p_b).
  return sum / samples;
}

namespace {

// Shared pixel loop: S x S jittered primary rays per pixel, `shade` gives each hit's radiance.
template <typename ShadeFn>
RenderOutput RenderImage(const Renderer& renderer, const Camera& camera,
                         const Rigid3d& cam_from_world, const RenderOptions& options,
                         ShadeFn&& shade) {
  const int w = camera.width, h = camera.height, s = std::max(1, options.supersampling);
  RenderOutput out{MakeImage(w, h, 3), MakeImage(w, h, 1)};
  const Rigid3d world_from_cam = cam_from_world.Inverse();
  const Eigen::Vector3d eye = world_from_cam.translation;
  tbb::parallel_for(0, h, [&](int y) {
    for (int x = 0; x < w; ++x) {
      uint64_t rng = PixelSeed(options.seed, x, y);
      Rgb sum = Rgb::Zero();
      int hits = 0;
      for (int sy = 0; sy < s; ++sy) {
        for (int sx = 0; sx < s; ++sx) {
          const double jx = options.jitter ? Uniform(&rng) : 0.5;
          const double jy = options.jitter ? Uniform(&rng) : 0.5;
          const Eigen::Vector2d pixel(x + (sx + jx) / s, y + (sy + jy) / s);
          const Eigen::Vector3d dir = world_from_cam.rotation * camera.CamRayFromImage(pixel);
          const auto point = renderer.Trace(eye, dir);
          if (!point) continue;
          ++hits;
          sum += shade(*point, eye, &rng);
        }
      }
      const size_t i = static_cast<size_t>(y) * w + x;
      for (int c = 0; c < 3; ++c)
        out.radiance.pixels[i * 3 + c] = static_cast<float>(sum[c] / (s * s));
      out.coverage.pixels[i] = static_cast<float>(hits) / (s * s);
    }
  });
  return out;
}

}  // namespace

RenderOutput Renderer::RenderPointLight(const Camera& camera, const Rigid3d& cam_from_world,
                                        const PointLight& light,
                                        const RenderOptions& options) const {
  // Batched: primary rays of a band of rows through Embree's coherent stream path, then the
  // shadow rays of their hits in one incoherent batch (2-3x faster than ray-by-ray).
  const int w = camera.width, h = camera.height, s = std::max(1, options.supersampling);
  const int spp = s * s;
  RenderOutput out{MakeImage(w, h, 3), MakeImage(w, h, 1)};
  const Rigid3d world_from_cam = cam_from_world.Inverse();
  const Eigen::Vector3d eye = world_from_cam.translation;
  const int band_rows = std::max(1, (1 << 16) / std::max(1, w * spp));
  std::vector<Ray> rays, shadow_rays;
  std::vector<Hit> hits;
  std::vector<Rgb> radiance, room;
  std::vector<uint8_t> occluded;
  const bool room_light = (options.ambient != 0).any();
  for (int y0 = 0; y0 < h; y0 += band_rows) {
    const int y1 = std::min(h, y0 + band_rows);
    const size_t n = static_cast<size_t>(y1 - y0) * w * spp;
    rays.resize(n);
    hits.resize(n);
    shadow_rays.resize(n);
    radiance.resize(n);
    if (room_light) room.assign(n, Rgb::Zero());
    occluded.assign(n, 0);
    tbb::parallel_for(y0, y1, [&](int y) {
      for (int x = 0; x < w; ++x) {
        uint64_t rng = PixelSeed(options.seed, x, y);
        const size_t base = (static_cast<size_t>(y - y0) * w + x) * spp;
        for (int k = 0; k < spp; ++k) {
          const double jx = options.jitter ? Uniform(&rng) : 0.5;
          const double jy = options.jitter ? Uniform(&rng) : 0.5;
          const Eigen::Vector2d pixel(x + (k % s + jx) / s, y + (k / s + jy) / s);
          Ray& ray = rays[base + k];
          ray.origin = eye.cast<float>();
          ray.direction = (world_from_cam.rotation * camera.CamRayFromImage(pixel)).cast<float>();
        }
      }
    });
    scene_->IntersectBatch(rays, hits, RayCoherence::kCoherent);
    tbb::parallel_for(size_t{0}, n, [&](size_t i) {
      radiance[i] = Rgb::Zero();
      shadow_rays[i] = Ray();
      shadow_rays[i].t_far = -1.f;  // invalid: never traced
      if (!hits[i].hit) return;
      const SurfacePoint p = PointFromHit(hits[i]);
      radiance[i] = UnshadowedPointLight(p, eye, light);
      if (options.shadows && (radiance[i] > 0).any()) {
        shadow_rays[i] = ShadowRay(p, light.position_in_world);
      }
      if (room_light) room[i] = RoomLight(p, eye, options.ambient);
    });
    if (options.shadows) scene_->OccludedBatch(shadow_rays, occluded);
    tbb::parallel_for(y0, y1, [&](int y) {
      for (int x = 0; x < w; ++x) {
        const size_t base = (static_cast<size_t>(y - y0) * w + x) * spp;
        Rgb sum = Rgb::Zero();
        int covered = 0;
        for (int k = 0; k < spp; ++k) {
          covered += hits[base + k].hit;
          if (!occluded[base + k]) sum += radiance[base + k];
          if (room_light) sum += room[base + k];
        }
        const size_t i = static_cast<size_t>(y) * w + x;
        for (int c = 0; c < 3; ++c)
          out.radiance.pixels[i * 3 + c] = static_cast<float>(sum[c] / spp);
        out.coverage.pixels[i] = static_cast<float>(covered) / spp;
      }
    });
  }
  return out;
}

RenderOutput Renderer::RenderEnvironment(const Camera& camera, const Rigid3d& cam_from_world,
                                         const EnvironmentMap& env,
                                         const RenderOptions& options) const {
  const int s = std::max(1, options.supersampling);
  const int per_subpixel = std::max(1, options.env_samples / (s * s));
  return RenderImage(*this, camera, cam_from_world, options,
                     [&](const SurfacePoint& p, const Eigen::Vector3d& eye, uint64_t* rng) {
                       return ShadeEnvironment(p, (eye - p.position_in_world).normalized(), env,
                                               per_subpixel, rng, options.shadows);
                     });
}

}  // namespace svbrdf::common

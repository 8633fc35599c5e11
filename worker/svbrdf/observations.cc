#include "worker/svbrdf/observations.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>

#include "absl/strings/str_cat.h"
#include "common/raytrace/raytrace.h"
#include "common/status/status_macros.h"
#include "worker/svbrdf/normals.h"

namespace svbrdf::worker {

using common::Rgb;

void Observations::Index(size_t num_vertices) {
  offsets.assign(num_vertices + 1, 0);
  for (const Observation& s : samples) ++offsets[s.vertex + 1];
  for (size_t v = 0; v < num_vertices; ++v) offsets[v + 1] += offsets[v];
}

namespace {

// The flash's beam falloff at p (1 without an axis); 0 behind it.
double Falloff(const common::PointLight& light, const Eigen::Vector3d& p) {
  if (!light.axis_in_world || !(light.falloff_exponent > 0)) return 1;
  const Eigen::Vector3d from_light = (p - light.position_in_world).normalized();
  return std::pow(std::max(0.0, light.axis_in_world->dot(from_light)), light.falloff_exponent);
}

// r^2 / (intensity * falloff) per channel, of L' = I * r^2 / (s_k * intensity * falloff); nullopt
// outside the beam.
std::optional<Eigen::Array3d> RadianceFactor(const common::PointLight& light,
                                             const Eigen::Vector3d& p) {
  const double falloff = Falloff(light, p);
  if (falloff <= 1e-6) return std::nullopt;
  return (light.position_in_world - p).squaredNorm() / (light.intensity * falloff);
}

// Bits of the channels in which one of the bilinear taps at `px` (those SampleBilinear blends)
// is at or above `saturation`: the blend is then a lower bound of the unclipped value.
uint8_t ClippedChannels(const common::FloatImage& image, const Eigen::Vector2d& px,
                        float saturation) {
  const int x0 = static_cast<int>(std::floor(px.x() - 0.5));
  const int y0 = static_cast<int>(std::floor(px.y() - 0.5));
  uint8_t bits = 0;
  for (int dy = 0; dy < 2; ++dy) {
    for (int dx = 0; dx < 2; ++dx) {
      const int x = std::clamp(x0 + dx, 0, image.width - 1);
      const int y = std::clamp(y0 + dy, 0, image.height - 1);
      for (int c = 0; c < 3; ++c) bits |= (image.at(x, y, c) >= saturation) << c;
    }
  }
  return bits;
}

// Observation::ambient_gain: r^2 / falloff (0 outside the beam, where no sample is kept).
float AmbientGain(const common::PointLight& light, const Eigen::Vector3d& p) {
  const double falloff = Falloff(light, p);
  if (falloff <= 1e-6) return 0;
  return static_cast<float>((light.position_in_world - p).squaredNorm() / falloff);
}

// Below a twentieth of a degree the footprint changes no lobe a table holds by more than a
// fraction of a percent, and a point sample costs a fifth of the five sigma points.
constexpr double kMinSpreadRad = 1e-3;

// The mesh as the footprint needs it: positions, vertex normals and 1-ring neighbours.
struct SurfaceAround {
  const common::Mesh& mesh;
  const std::vector<Eigen::Vector3d>& normals;
  const std::vector<std::vector<int>>& neighbours;
};

// The normal's change across `sigma_px` pixels along the image's x and y at vertex v
// (Observation::normal_spread_x): least squares of the neighbours' normal differences on their
// projected offsets, dn = G dpx. False (no spread) where the neighbours do not span the image.
bool NormalSpread(const SurfaceAround& surface, size_t v, const PhotoView& view,
                  const common::PointLight& light, double sigma_px, Observation* s) {
  const common::Mesh& mesh = surface.mesh;
  const std::vector<Eigen::Vector3d>& normals = surface.normals;
  const Eigen::Vector3d eye = view.cam_from_world.Inverse().translation;
  const auto half = [&](const Eigen::Vector3d& p) {
    return ((light.position_in_world - p).normalized() + (eye - p).normalized()).normalized();
  };
  const Eigen::Vector2d px = view.camera.ImageFromCam(view.cam_from_world * mesh.positions[v]);
  const Eigen::Vector3d h = half(mesh.positions[v]);
  Eigen::Matrix2d pp = Eigen::Matrix2d::Zero();
  Eigen::Matrix<double, 3, 2> np = Eigen::Matrix<double, 3, 2>::Zero();
  for (int j : surface.neighbours[v]) {
    const Eigen::Vector3d in_cam = view.cam_from_world * mesh.positions[j];
    if (in_cam.z() <= 0) continue;
    const Eigen::Vector2d dp = view.camera.ImageFromCam(in_cam) - px;
    pp += dp * dp.transpose();
    // What moves theta_h is the normal relative to the half vector, which turns the other way
    // on a convex surface (by a quarter as much again at a distance of four radii).
    np += ((normals[j] - normals[v]) - (half(mesh.positions[j]) - h)) * dp.transpose();
  }
  if (!(pp.determinant() > 1e-6 * pp.trace() * pp.trace())) return false;
  const Eigen::Matrix<double, 3, 2> g = sigma_px * np * pp.inverse();
  if (g.colwise().norm().maxCoeff() < kMinSpreadRad) return false;
  s->normal_spread_x = g.col(0).cast<float>();
  s->normal_spread_y = g.col(1).cast<float>();
  return true;
}

}  // namespace

absl::Status ObservationOptions::Check() const {
  if (!(min_cos >= 0 && min_cos < 1)) {
    return absl::InvalidArgumentError(absl::StrCat("min_cos must be in [0, 1), got ", min_cos));
  }
  if (!(saturation > 0 && saturation <= 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("saturation must be in (0, 1], got ", saturation));
  }
  if (!(footprint_sigma_px >= 0 && footprint_sigma_px <= 3)) {
    return absl::InvalidArgumentError(
        absl::StrCat("footprint_sigma_px must be in [0, 3], got ", footprint_sigma_px));
  }
  if (border_px < 1) {
    return absl::InvalidArgumentError(absl::StrCat("border_px must be >= 1, got ", border_px));
  }
  return absl::OkStatus();
}

absl::StatusOr<Observations> CollectObservations(const ObservationOptions& options,
                                                 const common::Mesh& mesh, const PhotoSet& photos,
                                                 const common::Flash& flash,
                                                 const common::Progress& progress,
                                                 const common::CancelToken& cancel) {
  const std::span<const PhotoView> views = photos.views;
  const PhotoLoader& load = photos.load;
  SVBRDF_RETURN_IF_ERROR(options.Check());
  SVBRDF_RETURN_IF_ERROR(common::Annotate(mesh.Validate(), "mesh"));
  SVBRDF_ASSIGN_OR_RETURN(auto scene, common::RayScene::Create({&mesh}));
  const std::vector<Eigen::Vector3d> normals = common::ComputeVertexNormals(mesh);
  const std::vector<std::vector<int>> neighbours =
      options.footprint_sigma_px > 0 ? VertexNeighbours(mesh) : std::vector<std::vector<int>>();
  const size_t nv = mesh.NumVertices();
  const double eps = 1e-5 * std::max(1e-9, static_cast<double>(scene->bounds().Diagonal().norm()));

  Observations out;
  std::vector<common::Ray> rays(2 * nv);
  std::vector<uint8_t> occluded(2 * nv);
  std::vector<uint8_t> candidate(nv), in_frame(nv);
  for (size_t k = 0; k < views.size(); ++k) {
    SVBRDF_RETURN_IF_ERROR(cancel.Check("observations"));
    const PhotoView& view = views[k];
    SVBRDF_ASSIGN_OR_RETURN(const common::FloatImage image, load(k));
    if (image.width != view.camera.width || image.height != view.camera.height) {
      return absl::InvalidArgumentError(absl::StrCat("photo ", view.name, " is ", image.width, "x",
                                                     image.height, " but its camera says ",
                                                     view.camera.width, "x", view.camera.height));
    }
    const common::Rigid3d world_from_cam = view.cam_from_world.Inverse();
    const Eigen::Vector3d eye = world_from_cam.translation;
    const common::PointLight light = common::FlashLight(flash, view.cam_from_world);
    // Pass 1: geometry tests, and the two occlusion rays of each candidate.
    tbb::parallel_for(size_t{0}, nv, [&](size_t v) {
      candidate[v] = in_frame[v] = 0;
      rays[2 * v].t_far = rays[2 * v + 1].t_far = -1.f;  // invalid unless set below
      const Eigen::Vector3d& p = mesh.positions[v];
      const Eigen::Vector3d in_cam = view.cam_from_world * p;
      if (in_cam.z() <= 0) return;
      const Eigen::Vector2d px = view.camera.ImageFromCam(in_cam);
      const int b = options.border_px;
      if (!(px.x() >= b && px.y() >= b && px.x() <= image.width - b &&
            px.y() <= image.height - b)) {
        return;
      }
      in_frame[v] = 1;
      const Eigen::Vector3d to_viewer = (eye - p).normalized();
      const Eigen::Vector3d to_light = (light.position_in_world - p).normalized();
      if (normals[v].dot(to_viewer) < options.min_cos ||
          normals[v].dot(to_light) < options.min_cos) {
        return;
      }
      candidate[v] = 1;
      const Eigen::Vector3d origin = p + eps * normals[v];
      for (int t = 0; t < 2; ++t) {
        const Eigen::Vector3d target = t == 0 ? eye : light.position_in_world;
        common::Ray& ray = rays[2 * v + t];
        ray.origin = origin.cast<float>();
        ray.direction = (target - origin).cast<float>();
        ray.t_near = 0.f;
        ray.t_far = 1.f - 1e-4f;
      }
    });
    const auto traced = std::chrono::steady_clock::now();
    scene->OccludedBatch(rays, occluded);
    out.occlusion_seconds +=
        std::chrono::duration<double>(std::chrono::steady_clock::now() - traced).count();
    const size_t candidates = std::count(candidate.begin(), candidate.end(), 1);
    const size_t framed = std::count(in_frame.begin(), in_frame.end(), 1);
    out.occlusion_rays += 2 * candidates;
    out.counts.in_frame += framed;
    out.counts.facing_away += framed - candidates;
    for (size_t v = 0; v < nv; ++v) {
      out.counts.occluded += candidate[v] && (occluded[2 * v] || occluded[2 * v + 1]);
    }
    const size_t samples_before = out.samples.size();
    // Pass 2: sample the photo where the vertex is seen and lit.
    std::mutex mutex;
    tbb::parallel_for(tbb::blocked_range<size_t>(0, nv, 4096), [&](const auto& range) {
      std::vector<Observation> local;
      for (size_t v = range.begin(); v < range.end(); ++v) {
        if (!candidate[v] || occluded[2 * v] || occluded[2 * v + 1]) continue;
        const Eigen::Vector3d& p = mesh.positions[v];
        Observation s;
        const std::optional<Eigen::Vector3f> radiance = NormalisedRadiance(
            options, image, view, light, p, options.censor_saturated ? &s.censored : nullptr);
        if (!radiance) continue;
        s.vertex = static_cast<uint32_t>(v);
        s.photo = static_cast<uint32_t>(k);
        s.radiance = *radiance;
        const Eigen::Vector3d to_light_vec = light.position_in_world - p;
        s.to_light = to_light_vec.normalized().cast<float>();
        s.to_viewer = (eye - p).normalized().cast<float>();
        s.ambient_gain = AmbientGain(light, p);
        if (!neighbours.empty()) {
          NormalSpread({mesh, normals, neighbours}, v, view, light, options.footprint_sigma_px, &s);
        }
        local.push_back(s);
      }
      std::lock_guard<std::mutex> lock(mutex);
      out.samples.insert(out.samples.end(), local.begin(), local.end());
    });
    out.counts.kept += out.samples.size() - samples_before;
    for (size_t i = samples_before; i < out.samples.size(); ++i) {
      out.counts.censored += out.samples[i].censored != 0;
    }
    progress.Report(common::Stage::kSvbrdf, static_cast<double>(k + 1) / views.size(),
                    absl::StrCat("[", k + 1, "/", views.size(), "] ", view.name));
  }
  out.counts.bad_pixel =
      out.counts.in_frame - out.counts.facing_away - out.counts.occluded - out.counts.kept;
  std::stable_sort(out.samples.begin(), out.samples.end(),
                   [](const Observation& a, const Observation& b) {
                     return a.vertex != b.vertex ? a.vertex < b.vertex : a.photo < b.photo;
                   });
  out.Index(nv);
  return out;
}

std::optional<Eigen::Vector3f> NormalisedRadiance(const ObservationOptions& options,
                                                  const common::FloatImage& image,
                                                  const PhotoView& view,
                                                  const common::PointLight& light,
                                                  const Eigen::Vector3d& p, uint8_t* censored) {
  const Eigen::Vector3d in_cam = view.cam_from_world * p;
  if (in_cam.z() <= 0) return std::nullopt;
  const Eigen::Vector2d px = view.camera.ImageFromCam(in_cam);
  const int b = options.border_px;
  if (!(px.x() >= b && px.y() >= b && px.x() <= image.width - b && px.y() <= image.height - b)) {
    return std::nullopt;
  }
  float rgb[3];
  if (!common::SampleBilinear(image, px.x(), px.y(), rgb)) return std::nullopt;
  const uint8_t clipped =
      view.clips ? ClippedChannels(image, px, static_cast<float>(options.saturation)) : 0;
  if (clipped != 0 && censored == nullptr) return std::nullopt;
  if (censored != nullptr) *censored = clipped;
  const std::optional<Eigen::Array3d> factor = RadianceFactor(light, p);
  if (!factor) return std::nullopt;
  Eigen::Vector3f radiance;
  for (int c = 0; c < 3; ++c) {
    radiance[c] = static_cast<float>(rgb[c] * (*factor)[c] / view.exposure_scale);
  }
  return radiance;
}

Observations WithFlash(const Observations& observations, const common::Mesh& mesh,
                       std::span<const PhotoView> views, const common::Flash& from,
                       const common::Flash& to) {
  std::vector<common::PointLight> old_lights, new_lights;
  for (const PhotoView& view : views) {
    old_lights.push_back(common::FlashLight(from, view.cam_from_world));
    new_lights.push_back(common::FlashLight(to, view.cam_from_world));
  }
  Observations out = observations;
  tbb::parallel_for(size_t{0}, out.samples.size(), [&](size_t i) {
    Observation& s = out.samples[i];
    const Eigen::Vector3d& p = mesh.positions[s.vertex];
    const common::PointLight& light = new_lights[s.photo];
    const auto new_factor = RadianceFactor(light, p);
    const auto old_factor = RadianceFactor(old_lights[s.photo], p);
    if (new_factor && old_factor) {
      s.radiance = (s.radiance.cast<double>().array() * (*new_factor / *old_factor)).cast<float>();
    }
    s.to_light = (light.position_in_world - p).normalized().cast<float>();
    s.ambient_gain = AmbientGain(light, p);
  });
  return out;
}

FootprintAngles AnglesOver(const Eigen::Vector3d& normal, const Observation& s) {
  FootprintAngles out;
  const Eigen::Vector3d to_light = s.to_light.cast<double>(),
                        to_viewer = s.to_viewer.cast<double>();
  const auto centre = common::MakeBrdfAngles(normal, to_light, to_viewer);
  if (!centre) return out;
  if (s.normal_spread_x.isZero() && s.normal_spread_y.isZero()) {
    out.count = 1;
    out.angles[0] = *centre;
    out.share[0] = 1;
    return out;
  }
  // The centre a third, +- sqrt(3) sigma along each axis a sixth each: a Gaussian's second and
  // fourth moments along both axes (Gauss-Hermite of degree 3).
  out.angles[0] = *centre;
  out.share[0] = 1.0 / 3;
  out.count = 1;
  const double reach = std::sqrt(3.0);
  const Eigen::Vector3d dx = reach * s.normal_spread_x.cast<double>();
  const Eigen::Vector3d dy = reach * s.normal_spread_y.cast<double>();
  for (const Eigen::Vector3d& d : {dx, Eigen::Vector3d(-dx), dy, Eigen::Vector3d(-dy)}) {
    const auto a = common::MakeBrdfAngles((normal + d).normalized(), to_light, to_viewer);
    if (!a) continue;
    out.angles[out.count] = *a;
    out.share[out.count++] = 1.0 / 6;
  }
  double total = 0;  // sigma points below the surface leave their share to the others
  for (int i = 0; i < out.count; ++i) total += out.share[i];
  for (int i = 0; i < out.count; ++i) out.share[i] /= total;
  return out;
}

Rgb AmbientTerm(const common::BasisBrdf& basis, const Eigen::Vector3f& ambient,
                const Observation& sample) {
  return basis.diffuse * ambient.cast<double>().array() * sample.ambient_gain;
}

bool BasisRows(const common::Materials& materials, const Eigen::Vector3d& normal,
               const Observation& sample, const Eigen::Vector3f& ambient, Eigen::MatrixXd* rows) {
  const FootprintAngles over = AnglesOver(normal, sample);
  if (over.count == 0) return false;
  for (size_t b = 0; b < materials.bases.size(); ++b) {
    Rgb value = AmbientTerm(materials.bases[b], ambient, sample);
    for (int i = 0; i < over.count; ++i) {
      const common::BrdfAngles& a = over.angles[i];
      value += over.share[i] * common::EvalBasis(materials.bases[b], materials.model, a) * a.cos_i;
    }
    rows->col(b) = value.matrix();
  }
  return true;
}

Rgb PredictSample(const common::Materials& materials, std::span<const float> weights,
                  const Eigen::Vector3d& normal, const Observation& sample,
                  const Eigen::Vector3f& ambient) {
  Rgb predicted = Rgb::Zero();
  if (!ambient.isZero()) {
    for (size_t b = 0; b < materials.bases.size(); ++b) {
      predicted += weights[b] * AmbientTerm(materials.bases[b], ambient, sample);
    }
  }
  const FootprintAngles over = AnglesOver(normal, sample);
  for (int i = 0; i < over.count; ++i) {
    const common::BrdfAngles& a = over.angles[i];
    predicted +=
        over.share[i] * common::EvalMixture(materials.bases, materials.model, weights, a) * a.cos_i;
  }
  return predicted;
}

}  // namespace svbrdf::worker

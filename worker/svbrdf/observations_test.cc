#include "worker/svbrdf/observations.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "common/shapes/shapes.h"

namespace svbrdf::worker {
namespace {

using common::Rgb;

// Does the segment a-b pass through the sphere (centre, radius)?
bool SegmentHitsSphere(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                       const Eigen::Vector3d& centre, double radius) {
  const Eigen::Vector3d d = b - a;
  const double t = std::clamp((centre - a).dot(d) / d.squaredNorm(), 0.0, 1.0);
  return (a + t * d - centre).norm() < radius;
}

TEST(CollectObservationsTest, SamplesMatchTheModelAndRespectOcclusion) {
  // Object: a sphere of radius 0.1 with two bases split at z = 0, plus a small occluder sphere
  // between it and camera 0; a room light (L_a per unit of the flash's intensity) as bright as
  // a third of the flash's light on it.
  common::Mesh mesh = common::MakeIcosphere(0.1, 4);
  const size_t object_vertices = mesh.NumVertices();
  common::Mesh blocker = common::MakeIcosphere(0.02, 2);
  const Eigen::Vector3d blocker_centre(0.2, 0.0, 0.0);
  const int offset = static_cast<int>(mesh.positions.size());
  for (size_t i = 0; i < blocker.NumVertices(); ++i) {
    mesh.positions.push_back(blocker.positions[i] + blocker_centre);
    mesh.normals.push_back(blocker.normals[i]);
  }
  for (auto t : blocker.triangles) mesh.triangles.push_back(t + Eigen::Vector3i::Constant(offset));
  common::VertexProperty w0{"w0", {}}, w1{"w1", {}};
  for (const auto& p : mesh.positions) {
    w0.values.push_back(p.z() > 0 ? 1.f : 0.f);
    w1.values.push_back(p.z() > 0 ? 0.f : 1.f);
  }
  mesh.vertex_properties = {w0, w1};
  common::Materials truth;
  truth.model.num_bins = 32;
  for (double rho : {0.6, 0.3}) {
    common::BasisBrdf b;
    b.diffuse = Rgb::Constant(rho);
    b.specular =
        common::TabulateLobe(common::AnalyticLobe::kGgx, 0.3, Rgb::Constant(0.03), truth.model);
    truth.bases.push_back(b);
  }
  auto renderer = common::Renderer::Create(mesh, truth);
  ASSERT_TRUE(renderer.ok()) << renderer.status();

  common::Flash flash;
  flash.position_in_cam = {0.01, 0.0, 0.0};
  flash.intensity = Rgb(0.05, 0.06, 0.07);
  std::vector<PhotoView> views;
  const std::vector<Eigen::Vector3d> eyes = {{0.45, 0, 0}, {0, 0.45, 0.1}, {-0.3, -0.3, 0.2}};
  for (size_t k = 0; k < eyes.size(); ++k) {
    PhotoView v;
    v.name = "view" + std::to_string(k);
    v.camera = common::Camera::Pinhole(1, 200, 200, 300);
    v.cam_from_world = common::LookAt(eyes[k], {0, 0, 0}, {0, 0, 1});
    v.exposure_scale = 0.5 + 0.25 * k;
    views.push_back(v);
  }
  const Eigen::Vector3f room_light(1.0f, 0.8f, 0.6f);
  common::RenderOptions options;
  options.supersampling = 1;
  options.jitter = false;
  options.ambient = room_light.cast<double>().array() * flash.intensity;
  const PhotoLoader load = [&](size_t k) -> absl::StatusOr<common::FloatImage> {
    common::FloatImage image =
        (*renderer)
            ->RenderPointLight(views[k].camera, views[k].cam_from_world,
                               common::FlashLight(flash, views[k].cam_from_world), options)
            .radiance;
    for (float& p : image.pixels) p *= static_cast<float>(views[k].exposure_scale);
    return image;
  };
  auto obs = CollectObservations({}, mesh, {views, load}, flash, {}, {});
  ASSERT_TRUE(obs.ok()) << obs.status();
  ASSERT_EQ(obs->NumVertices(), mesh.NumVertices());

  std::vector<double> errors;
  int behind_blocker = 0;
  for (size_t v = 0; v < object_vertices; ++v) {
    const std::vector<float> w = {w0.values[v], w1.values[v]};
    for (const Observation& s : obs->OfVertex(v)) {
      ASSERT_EQ(s.vertex, v);
      const Eigen::Vector3d eye = views[s.photo].cam_from_world.Inverse().translation;
      behind_blocker += SegmentHitsSphere(mesh.positions[v], eye, blocker_centre, 0.02 * 0.95);
      // Away from the material border, where bilinear lookups mix the two albedos.
      if (std::abs(mesh.positions[v].z()) < 0.01) continue;
      const Rgb predicted = PredictSample(truth, w, mesh.normals[v], s, room_light);
      for (int c = 0; c < 3; ++c) {
        errors.push_back(std::abs(s.radiance[c] - predicted[c]) / predicted[c]);
      }
    }
  }
  EXPECT_EQ(behind_blocker, 0);
  // ...and the blocker does hide front-facing vertices from camera 0, so the check above bites.
  int hidden = 0;
  for (size_t v = 0; v < object_vertices; ++v) {
    const Eigen::Vector3d to_eye = eyes[0] - mesh.positions[v];
    hidden += mesh.normals[v].dot(to_eye.normalized()) > 0.3 &&
              SegmentHitsSphere(mesh.positions[v], eyes[0], blocker_centre, 0.02);
  }
  EXPECT_GT(hidden, 20);
  // The counts add up: a sphere seen from outside faces away from each camera on its far half,
  // and the blocker hides some of the near half.
  const SampleCounts& counts = obs->counts;
  EXPECT_EQ(counts.kept, obs->samples.size());
  EXPECT_EQ(counts.in_frame, counts.facing_away + counts.occluded + counts.bad_pixel + counts.kept);
  EXPECT_GT(counts.facing_away, counts.in_frame / 3);
  EXPECT_GE(counts.occluded, static_cast<size_t>(hidden));
  ASSERT_GT(errors.size(), 3000u);
  std::sort(errors.begin(), errors.end());
  const double median = errors[errors.size() / 2], p95 = errors[errors.size() * 95 / 100];
  std::printf("%zu samples: median relative error %.4f, 95th percentile %.4f\n", errors.size(),
              median, p95);
  // Bilinear lookups of a faceted render at vertex positions: small but not zero.
  EXPECT_LT(median, 0.01);
  EXPECT_LT(p95, 0.05);
}

// A point whose pixel neighbourhood clips in red only: without `censored` it is dropped, with it
// kept, red's bit set and the blend of its taps (a lower bound) as red's value; a point next to
// the clipped pixel, whose bilinear taps include it, is censored too.
TEST(NormalisedRadianceTest, ClippedChannelsAreCensoredBounds) {
  PhotoView view;
  view.camera = common::Camera::Pinhole(1, 20, 20, 20);
  view.cam_from_world = common::LookAt({0, 0, 1}, {0, 0, 0}, {0, 1, 0});
  common::FloatImage image = common::FloatImage::Filled(20, 20, 3, 0.2f);
  image.at(10, 10, 0) = 1.0f;  // pixel (10, 10) clips in red
  const common::PointLight light{{0, 0, 1}, Rgb::Ones()};
  const ObservationOptions options;
  // The world point that projects to pixel centre (10.5, 10.5), and one half a pixel away.
  const auto at = [&](double x, double y) {
    return view.cam_from_world.Inverse() * Eigen::Vector3d((x - 10) / 20, (y - 10) / 20, 1);
  };
  EXPECT_FALSE(NormalisedRadiance(options, image, view, light, at(10.5, 10.5)).has_value());
  uint8_t censored = 0;
  const auto bound = NormalisedRadiance(options, image, view, light, at(10.5, 10.5), &censored);
  ASSERT_TRUE(bound.has_value());
  EXPECT_EQ(censored, 1);
  const auto beside = NormalisedRadiance(options, image, view, light, at(11.0, 10.5), &censored);
  ASSERT_TRUE(beside.has_value());
  EXPECT_EQ(censored, 1);
  EXPECT_LT((*beside)[0], (*bound)[0]);  // half the clipped tap: a weaker bound
  const auto clear = NormalisedRadiance(options, image, view, light, at(14.5, 14.5), &censored);
  ASSERT_TRUE(clear.has_value());
  EXPECT_EQ(censored, 0);
  // The censored residual: nothing above the bound, the shortfall below it.
  Observation s;
  s.radiance = Eigen::Vector3f(1.0f, 0.2f, 0.2f);
  s.censored = 1;
  EXPECT_EQ(CensoredResidual(s, 0, 1.5), 0.0);
  EXPECT_NEAR(CensoredResidual(s, 0, 0.75), -0.25, 1e-6);
  EXPECT_NEAR(CensoredResidual(s, 1, 0.5), 0.3, 1e-6);
}

// A sphere with a sharp lobe (GGX alpha 0.02, peak ~800) rendered with the pixel's area (4 x 4
// samples a pixel): point samples of the true model miss the highlights by the pixel's blur,
// sigma-point samples over the normals each pixel spans (footprint_sigma_px 0.5) come closer.
// And the spread itself is the sphere's: sigma x a pixel's size / radius at the disc's centre.
TEST(CollectObservationsTest, TheFootprintExplainsSharpHighlights) {
  common::Mesh mesh = common::MakeIcosphere(0.1, 6);
  common::Materials truth;
  common::BasisBrdf b;
  b.diffuse = Rgb::Constant(0.2);
  b.specular =
      common::TabulateLobe(common::AnalyticLobe::kGgx, 0.02, Rgb::Constant(1.0), truth.model);
  truth.bases = {b};
  common::VertexProperty w0{"w0", std::vector<float>(mesh.NumVertices(), 1.f)};
  mesh.vertex_properties = {w0};
  auto renderer = common::Renderer::Create(mesh, truth);
  ASSERT_TRUE(renderer.ok()) << renderer.status();
  common::Flash flash;
  flash.intensity = Rgb::Constant(0.02);
  std::vector<PhotoView> views;
  for (const Eigen::Vector3d& eye : {Eigen::Vector3d(0.5, 0, 0), Eigen::Vector3d(0, 0.4, 0.3)}) {
    PhotoView v;
    v.name = "view";
    v.camera = common::Camera::Pinhole(1, 160, 160, 400);
    v.cam_from_world = common::LookAt(eye, {0, 0, 0}, {0, 0, 1});
    v.clips = false;
    views.push_back(v);
  }
  common::RenderOptions render;
  render.supersampling = 4;
  render.jitter = false;
  const PhotoLoader load = [&](size_t k) -> absl::StatusOr<common::FloatImage> {
    return (*renderer)
        ->RenderPointLight(views[k].camera, views[k].cam_from_world,
                           common::FlashLight(flash, views[k].cam_from_world), render)
        .radiance;
  };
  const std::vector<float> w = {1.f};
  // RMS error of the true model over the samples the lobe lights (predicted L' above 1).
  const auto highlight_rmse = [&](double sigma_px, double* spread_at_centre) {
    ObservationOptions options;
    options.footprint_sigma_px = sigma_px;
    auto obs = CollectObservations(options, mesh, {views, load}, flash, {}, {});
    EXPECT_TRUE(obs.ok()) << obs.status();
    double sum = 0;
    size_t count = 0;
    for (const Observation& s : obs->samples) {
      const Rgb p = PredictSample(truth, w, mesh.normals[s.vertex], s);
      if (p[1] < 1) continue;
      sum += std::pow(p[1] - s.radiance[1], 2);
      ++count;
      const Eigen::Vector3d to_eye = views[s.photo].cam_from_world.Inverse().translation;
      if (spread_at_centre && s.photo == 0 &&
          mesh.normals[s.vertex].dot(to_eye.normalized()) > 0.9999) {
        *spread_at_centre = s.normal_spread_x.norm();
      }
    }
    EXPECT_GT(count, 20u);
    return std::sqrt(sum / std::max<size_t>(count, 1));
  };
  double spread = 0;
  const double point = highlight_rmse(0, nullptr);
  const double footprint = highlight_rmse(0.5, &spread);
  std::printf("highlight RMSE: point samples %.3f, footprint %.3f; spread at the centre %.5f\n",
              point, footprint, spread);
  EXPECT_LT(footprint, 0.3 * point);
  // A pixel at the disc's centre is 0.4 / 400 = 0.001 wide there: 0.01 rad of the sphere's normal,
  // and the half vector turns 0.0025 rad the other way.
  EXPECT_NEAR(spread, 0.5 * 0.0125, 0.001);
}

TEST(CollectObservationsTest, RejectsAPhotoOfTheWrongSize) {
  const common::Mesh mesh = common::MakeIcosphere(0.1, 1);
  PhotoView v;
  v.name = "IMG_1.jpg";
  v.camera = common::Camera::Pinhole(1, 64, 48, 50);
  v.cam_from_world = common::LookAt({0.5, 0, 0}, {0, 0, 0}, {0, 0, 1});
  const std::vector<PhotoView> views = {v};
  auto obs = CollectObservations({}, mesh,
                                 {views,
                                  [](size_t) -> absl::StatusOr<common::FloatImage> {
                                    return common::FloatImage::Filled(10, 10, 3);
                                  }},
                                 {}, {}, {});
  ASSERT_FALSE(obs.ok());
  EXPECT_NE(obs.status().message().find("IMG_1.jpg"), std::string::npos);
}

}  // namespace
}  // namespace svbrdf::worker

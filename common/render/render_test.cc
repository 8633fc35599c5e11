#include "common/render/render.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <string>

#include "common/render/sky.h"
#include "common/shapes/shapes.h"

namespace svbrdf::common {
namespace {

Materials Lambertian(double albedo) {
  Materials m;
  BasisBrdf b;
  b.diffuse = Rgb::Constant(albedo);
  b.specular.assign(m.model.num_bins, Rgb::Zero());
  m.bases.push_back(b);
  return m;
}

// Camera at distance `d` on +x looking at the origin.
Rigid3d PoseOnAxis(double d) { return LookAt({d, 0, 0}, {0, 0, 0}, {0, 0, 1}); }

// Analytic ray/sphere (centre origin) intersection; t < 0 for a miss.
double RaySphere(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double radius) {
  const double b = o.dot(d), c = o.squaredNorm() - radius * radius, disc = b * b - c;
  return disc < 0 ? -1 : -b - std::sqrt(disc);
}

TEST(RenderTest, LambertianSphereUnderCoLocatedFlashMatchesClosedForm) {
  const double radius = 0.2, distance = 0.8, albedo = 0.6;
  auto renderer = Renderer::Create(MakeIcosphere(radius, 6), Lambertian(albedo));
  ASSERT_TRUE(renderer.ok()) << renderer.status();
  const Camera camera = Camera::Pinhole(1, 96, 96, 150);
  const Rigid3d pose = PoseOnAxis(distance);
  Flash flash;  // at the lens
  flash.intensity = Rgb(1.0, 0.5, 0.25);
  RenderOptions options;
  options.supersampling = 1;
  options.jitter = false;
  const RenderOutput out =
      (*renderer)->RenderPointLight(camera, pose, FlashLight(flash, pose), options);
  const Eigen::Vector3d eye(distance, 0, 0);
  const Rigid3d world_from_cam = pose.Inverse();
  int compared = 0;
  double worst = 0;
  for (int y = 0; y < camera.height; ++y) {
    for (int x = 0; x < camera.width; ++x) {
      // Pixel centres (no jitter); away from the silhouette, where the facets' sag matters.
      const Eigen::Vector3d dir =
          world_from_cam.rotation * camera.CamRayFromImage(Eigen::Vector2d(x + 0.5, y + 0.5));
      const double t = RaySphere(eye, dir, radius);
      if (t < 0) continue;
      const Eigen::Vector3d p = eye + t * dir, n = p.normalized();
      const double r = (eye - p).norm(), cos_i = n.dot((eye - p) / r);
      if (cos_i < 0.3) continue;
      for (int c = 0; c < 3; ++c) {
        const double expected = albedo / std::numbers::pi * cos_i * flash.intensity[c] / (r * r);
        const double got = out.radiance.pixels[(y * camera.width + x) * 3 + c];
        worst = std::max(worst, std::abs(got - expected) / expected);
      }
      ++compared;
    }
  }
  std::printf("lambertian sphere: %d pixels, worst relative error %.5f\n", compared, worst);
  EXPECT_GT(compared, 1500);
  EXPECT_LT(worst, 0.005);
}

// The room light adds albedo x ambient wherever the object is seen, shadowed from the flash or
// not, and nothing on the background.
TEST(RenderTest, RoomLightAddsTheDiffuseAlbedoTimesTheAmbient) {
  const double albedo = 0.6;
  auto renderer = Renderer::Create(MakeIcosphere(0.2, 4), Lambertian(albedo));
  ASSERT_TRUE(renderer.ok()) << renderer.status();
  const Camera camera = Camera::Pinhole(1, 48, 48, 75);
  const Rigid3d pose = PoseOnAxis(0.8);
  PointLight behind;  // lights only the far side: the seen side is in the flash's shadow
  behind.position_in_world = {-2, 0, 0};
  RenderOptions options;
  options.supersampling = 1;
  options.jitter = false;
  const RenderOutput dark = (*renderer)->RenderPointLight(camera, pose, behind, options);
  options.ambient = Rgb(0.5, 0.25, 0.1);
  const RenderOutput lit = (*renderer)->RenderPointLight(camera, pose, behind, options);
  int covered = 0;
  for (size_t i = 0; i < lit.coverage.pixels.size(); ++i) {
    const bool on_object = lit.coverage.pixels[i] == 1.f;
    covered += on_object;
    for (int c = 0; c < 3; ++c) {
      const double added = lit.radiance.pixels[3 * i + c] - dark.radiance.pixels[3 * i + c];
      EXPECT_NEAR(added, on_object ? albedo * options.ambient[c] : 0.0, 1e-6) << i;
    }
  }
  EXPECT_GT(covered, 300);
}

TEST(RenderTest, WhiteFurnaceRendersTheAlbedo) {
  const double albedo = 0.8;
  auto renderer = Renderer::Create(MakeIcosphere(0.2, 4), Lambertian(albedo));
  ASSERT_TRUE(renderer.ok()) << renderer.status();
  const Camera camera = Camera::Pinhole(1, 48, 48, 70);
  RenderOptions options;
  options.supersampling = 1;
  options.env_samples = 256;
  const RenderOutput out = (*renderer)->RenderEnvironment(
      camera, PoseOnAxis(0.8), EnvironmentMap::Constant(Rgb::Ones()), options);
  double sum = 0, worst = 0;
  int n = 0;
  for (int i = 0; i < camera.width * camera.height; ++i) {
    if (out.coverage.pixels[i] < 1) continue;
    const double v = out.radiance.pixels[i * 3 + 1];
    sum += v;
    worst = std::max(worst, std::abs(v - albedo) / albedo);
    ++n;
  }
  ASSERT_GT(n, 500);
  std::printf("white furnace: %d pixels, mean %.5f (albedo %.2f), worst pixel %.4f\n", n, sum / n,
              albedo, worst);
  EXPECT_NEAR(sum / n, albedo, 0.01 * albedo);
  // Per pixel, 256 MIS samples keep the noise to a few percent (10% is ~4 sigma).
  EXPECT_LT(worst, 0.10);
}

TEST(RenderTest, GlossyFurnaceNeverGainsEnergy) {
  Materials m = Lambertian(0.5);
  m.bases[0].specular =
      TabulateLobe(AnalyticLobe::kGgx, 0.3, Rgb::Constant(0.5 * m.model.f0), m.model);
  auto renderer = Renderer::Create(MakeIcosphere(0.2, 4), m);
  ASSERT_TRUE(renderer.ok());
  const Camera camera = Camera::Pinhole(1, 32, 32, 50);
  RenderOptions options;
  options.env_samples = 128;
  const RenderOutput out = (*renderer)->RenderEnvironment(
      camera, PoseOnAxis(0.8), EnvironmentMap::Constant(Rgb::Ones()), options);
  double sum = 0;
  int n = 0;
  for (int i = 0; i < camera.width * camera.height; ++i) {
    if (out.coverage.pixels[i] < 1) continue;
    sum += out.radiance.pixels[i * 3];
    ++n;
  }
  ASSERT_GT(n, 100);
  EXPECT_LE(sum / n, 1.0);
  EXPECT_GT(sum / n, 0.5);  // more than the diffuse part alone
}

TEST(RenderTest, ShadowRaysSeeOccluders) {
  // A large sphere (the "ground" seen from near its surface) and a small one floating between it
  // and the light.
  Mesh ground = MakeIcosphere(1.0, 4);
  Mesh blocker = MakeIcosphere(0.05, 2);
  for (auto& p : blocker.positions) p += Eigen::Vector3d(1.3, 0, 0);
  Mesh scene = ground;
  const int offset = static_cast<int>(scene.positions.size());
  scene.positions.insert(scene.positions.end(), blocker.positions.begin(), blocker.positions.end());
  scene.normals.insert(scene.normals.end(), blocker.normals.begin(), blocker.normals.end());
  for (auto t : blocker.triangles) scene.triangles.push_back(t + Eigen::Vector3i::Constant(offset));
  auto renderer = Renderer::Create(scene, Lambertian(0.5));
  ASSERT_TRUE(renderer.ok()) << renderer.status();
  PointLight light;
  light.position_in_world = {2.0, 0, 0};
  // The point of the big sphere right under the blocker, seen from (1.9, 0.3, 0.3).
  const auto under = (*renderer)->Trace({1.2, 0.0, 0.0}, Eigen::Vector3d(-1, 0, 0));
  ASSERT_TRUE(under.has_value());
  EXPECT_NEAR(under->position_in_world.x(), 1.0, 0.01);
  const Eigen::Vector3d eye(1.9, 0.3, 0.3);
  EXPECT_TRUE((*renderer)->Blocked(under->position_in_world + 1e-4 * under->geometric_normal,
                                   light.position_in_world));
  EXPECT_EQ((*renderer)->ShadePointLight(*under, eye, light, /*shadows=*/true)[0], 0.0);
  EXPECT_GT((*renderer)->ShadePointLight(*under, eye, light, /*shadows=*/false)[0], 0.0);
  // A point higher up, whose path to the light passes above the blocker, stays lit.
  const auto side = (*renderer)->Trace({1.2, 0.0, 0.5}, Eigen::Vector3d(-1, 0, 0));
  ASSERT_TRUE(side.has_value());
  EXPECT_GT((*renderer)->ShadePointLight(*side, eye, light, /*shadows=*/true)[0], 0.0);
}

TEST(EnvironmentMapTest, SamplingDensityMatchesPdf) {
  FloatImage image;
  image.width = 16;
  image.height = 8;
  image.channels = 3;
  image.pixels.assign(16 * 8 * 3, 0.1f);
  for (int c = 0; c < 3; ++c) image.pixels[(2 * 16 + 5) * 3 + c] = 50.f;  // a sun
  auto env = EnvironmentMap::Create(image);
  ASSERT_TRUE(env.ok());
  // Pdf integrates to one over the sphere.
  double total = 0;
  const int nt = 400, np = 800;
  for (int a = 0; a < nt; ++a) {
    const double th = std::numbers::pi * (a + 0.5) / nt;
    for (int b = 0; b < np; ++b) {
      const double ph = 2 * std::numbers::pi * (b + 0.5) / np - std::numbers::pi;
      const Eigen::Vector3d d(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph),
                              std::cos(th));
      total += env->Pdf(d) * std::sin(th) * (std::numbers::pi / nt) * (2 * std::numbers::pi / np);
    }
  }
  EXPECT_NEAR(total, 1.0, 2e-3);
  // Sample() reports the same density as Pdf(), and lands in the sun's texel about as often as
  // its probability mass says.
  uint64_t hits = 0;
  const int n = 100000;
  double sun_pdf = 0;
  for (int i = 0; i < n; ++i) {
    double pdf = 0;
    const Eigen::Vector3d d = env->Sample((i + 0.5) / n, std::fmod(i * 0.618034, 1.0), &pdf);
    ASSERT_NEAR(pdf, env->Pdf(d), 1e-9 * pdf);
    if (env->Lookup(d)[0] > 10) {
      ++hits;
      sun_pdf = pdf;
    }
  }
  ASSERT_GT(hits, 0u);
  const double theta0 = std::numbers::pi * 2 / 8, theta1 = std::numbers::pi * 3 / 8;
  const double sun_mass =
      sun_pdf * (2 * std::numbers::pi / 16) * (std::cos(theta0) - std::cos(theta1));
  EXPECT_NEAR(static_cast<double>(hits) / n, sun_mass, 0.01);
}

// The sky the description promises, read back through EnvironmentMap (so the two agree on the
// +z-up equirectangular convention): the sun's radiance toward elevation 40, azimuth 30 degrees,
// the ground below the horizon, a near-zenith texel within 1% of the zenith colour (its centre is
// 1.4 degrees off +z at 128 x 64, where the gradient in sqrt(cos theta) has moved < 0.1%).
TEST(ProceduralSkyTest, SunGradientAndGroundWhereTheDescriptionSays) {
  auto env = EnvironmentMap::Create(MakeProceduralSky(128, 64));
  ASSERT_TRUE(env.ok()) << env.status();
  const double elev = 40 * std::numbers::pi / 180, az = 30 * std::numbers::pi / 180;
  const Eigen::Vector3d sun(std::cos(elev) * std::cos(az), std::cos(elev) * std::sin(az),
                            std::sin(elev));
  EXPECT_TRUE(env->Lookup(sun).isApprox(Rgb(40, 38, 34), 0));
  EXPECT_TRUE(env->Lookup(Eigen::Vector3d(-1, 0, -0.3).normalized())
                  .isApprox(Rgb(0.2f, 0.18f, 0.16f), 0));  // float texels
  EXPECT_LT((env->Lookup(Eigen::Vector3d::UnitZ()) - Rgb(0.25, 0.45, 0.9)).abs().maxCoeff(), 0.01);
  EXPECT_NE(std::string(kProceduralSkyDescription).find("(40, 38, 34)"), std::string::npos);
}

// Even a map too coarse for any texel centre to fall inside the 6-degree disc has a sun texel.
TEST(ProceduralSkyTest, CoarseMapStillHasASun) {
  const FloatImage sky = MakeProceduralSky(2, 1);
  int sun_texels = 0;
  for (int x = 0; x < 2; ++x) sun_texels += sky.at(x, 0, 0) == 40.f;
  EXPECT_EQ(sun_texels, 1);
}

TEST(RenderTest, SameSeedSameImage) {
  auto renderer = Renderer::Create(MakeIcosphere(0.2, 3), Lambertian(0.5));
  ASSERT_TRUE(renderer.ok());
  const Camera camera = Camera::Pinhole(1, 24, 24, 40);
  RenderOptions options;
  options.env_samples = 8;
  const auto env = EnvironmentMap::Constant(Rgb::Ones());
  const auto a = (*renderer)->RenderEnvironment(camera, PoseOnAxis(0.8), env, options);
  const auto b = (*renderer)->RenderEnvironment(camera, PoseOnAxis(0.8), env, options);
  EXPECT_EQ(a.radiance.pixels, b.radiance.pixels);
}

TEST(RenderTest, CreateNamesAMissingWeightProperty) {
  Materials m = Lambertian(0.5);
  m.bases.push_back(m.bases[0]);
  const auto renderer = Renderer::Create(MakeIcosphere(0.2, 1), m);
  ASSERT_FALSE(renderer.ok());
  EXPECT_NE(renderer.status().message().find("w0"), std::string::npos) << renderer.status();
}

}  // namespace
}  // namespace svbrdf::common

#include "worker/svbrdf/normals.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "common/shapes/shapes.h"

namespace svbrdf::worker {
namespace {

using common::Rgb;

TEST(FitNormalsTest, RecoversTiltedShadingNormals) {
  // Sphere whose true shading normals are tilted 12 degrees from the geometric ones about a
  // fixed axis; samples are rendered with the true normals, the fit starts from the geometric.
  common::Materials m;
  m.model.num_bins = 32;
  common::BasisBrdf b;
  b.diffuse = Rgb(0.5, 0.4, 0.3);
  b.specular = common::TabulateLobe(common::AnalyticLobe::kGgx, 0.25, Rgb::Constant(0.05), m.model);
  m.bases = {b};
  common::Mesh mesh = common::MakeIcosphere(0.1, 3);
  const size_t nv = mesh.NumVertices();
  const std::vector<Eigen::Vector3d> geometric = mesh.normals;
  std::vector<Eigen::Vector3d> truth(nv);
  const Eigen::Vector3d axis = Eigen::Vector3d(1, 2, 0.5).normalized();
  for (size_t v = 0; v < nv; ++v) {
    const Eigen::Vector3d tilt_axis = geometric[v].cross(axis);
    truth[v] =
        tilt_axis.norm() < 1e-6
            ? geometric[v]
            : Eigen::AngleAxisd(12 * std::numbers::pi / 180, tilt_axis.normalized()) * geometric[v];
  }
  const Weights weights(nv, std::vector<float>{1.f});
  Observations obs;
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> u(0, 1);
  for (size_t v = 0; v < nv; ++v) {
    const Eigen::Vector3d n = geometric[v], t = n.unitOrthogonal(), s = n.cross(t);
    for (int k = 0; k < 16; ++k) {
      const double cos_o = 0.3 + 0.7 * u(rng), phi = 2 * std::numbers::pi * u(rng);
      const Eigen::Vector3d to_viewer =
          cos_o * n + std::sqrt(1 - cos_o * cos_o) * (std::cos(phi) * t + std::sin(phi) * s);
      Observation o;
      o.vertex = static_cast<uint32_t>(v);
      o.to_viewer = to_viewer.cast<float>();
      o.to_light = (0.4 * to_viewer + 0.01 * t).normalized().cast<float>();
      o.radiance = PredictSample(m, weights[v], truth[v], o).cast<float>().matrix();
      obs.samples.push_back(o);
    }
  }
  obs.Index(nv);
  NormalFitOptions options;
  options.geometric_weight = 1e-4;  // exact data: regularise lightly
  options.smoothness_weight = 1e-4;
  auto fit = FitNormals(options, m, {obs, geometric, weights}, mesh, geometric);
  ASSERT_TRUE(fit.ok()) << fit.status();
  double sum = 0, worst = 0;
  for (size_t v = 0; v < nv; ++v) {
    const double err =
        std::acos(std::clamp(fit->normals[v].dot(truth[v]), -1.0, 1.0)) * 180 / std::numbers::pi;
    sum += err;
    worst = std::max(worst, err);
  }
  std::printf("normal fit: mean error %.3f deg, worst %.3f deg (start: 12 deg)\n", sum / nv, worst);
  EXPECT_LT(sum / nv, 0.3);
  EXPECT_LT(worst, 1.5);
  EXPECT_EQ(fit->holes, 0);
  EXPECT_NEAR(fit->mean_change_deg, 12, 0.5);
}

TEST(FitNormalsTest, VerticesWithoutSamplesKeepTheirNormal) {
  common::Materials m;
  common::BasisBrdf b;
  b.diffuse = Rgb::Constant(0.5);
  b.specular.assign(m.model.num_bins, Rgb::Zero());
  m.bases = {b};
  const common::Mesh mesh = common::MakeIcosphere(0.1, 1);
  Observations empty;
  empty.Index(mesh.NumVertices());
  const Weights w(mesh.NumVertices(), std::vector<float>{1.f});
  auto fit = FitNormals({}, m, {empty, mesh.normals, w}, mesh, mesh.normals);
  ASSERT_TRUE(fit.ok());
  EXPECT_EQ(fit->holes, static_cast<int>(mesh.NumVertices()));
  EXPECT_EQ(fit->normals, mesh.normals);
}

}  // namespace
}  // namespace svbrdf::worker

#include "worker/svbrdf/svbrdf_stage.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "common/shapes/shapes.h"
#include "tests/synth/synth.h"

namespace svbrdf::worker {
namespace {

TEST(SplitPhotosTest, DeterministicAndSpread) {
  std::vector<std::string> names;
  for (int i = 40; i >= 1; --i) names.push_back("IMG_" + std::to_string(1000 + i) + ".jpg");
  std::vector<std::string> train, test;
  SplitPhotos(names, 0.1, &train, &test);
  ASSERT_EQ(test.size(), 4u);
  EXPECT_EQ(train.size(), 36u);
  EXPECT_EQ(test[0], "IMG_1006.jpg");
  EXPECT_EQ(test[3], "IMG_1036.jpg");  // every 10th: spread over the capture
  std::vector<std::string> train2, test2;
  SplitPhotos(names, 0.1, &train2, &test2);
  EXPECT_EQ(test, test2);
}

// End to end on the simulator's tiny truth, with exact (noise-free) renders as photos and the
// true cameras, mesh and flash: the stage must find B = 2 and the bases' albedos. Tolerance:
// 0.1 in albedo for now (measured: within 0.08), because at this resolution a pixel covers about
// one vertex spacing and the speckle of the weights blurs between neighbours; the issue-4
// accuracy targets are measured on `demo` by the integration test, not here.
TEST(RunSvbrdfTest, RecoversTheTinyScene) {
  auto scene = synth::PresetScene("tiny");
  ASSERT_TRUE(scene.ok());
  auto truth = synth::BuildTruth(*scene);
  ASSERT_TRUE(truth.ok()) << truth.status();
  auto renderer = common::Renderer::Create(*truth->mesh, *truth->materials);
  ASSERT_TRUE(renderer.ok());
  std::vector<PhotoView> views;
  for (const auto& [id, image] : truth->cameras->images) {
    PhotoView v;
    v.name = image.name;
    v.camera = truth->cameras->cameras.at(image.camera_id);
    v.cam_from_world = image.cam_from_world;
    v.exposure_scale = 1.0 / 60 / 4;  // base exposure of the preset: 1/60 s, f/2, ISO 100
    views.push_back(v);
  }
  common::RenderOptions render;
  render.supersampling = 2;
  const PhotoLoader load = [&](size_t k) -> absl::StatusOr<common::FloatImage> {
    common::FloatImage image =
        (*renderer)
            ->RenderPointLight(views[k].camera, views[k].cam_from_world,
                               common::FlashLight(*truth->flash, views[k].cam_from_world), render)
            .radiance;
    for (float& p : image.pixels)
      p = std::min(1.0f, p * static_cast<float>(views[k].exposure_scale));
    return image;
  };
  common::Mesh mesh = *truth->mesh;
  mesh.vertex_properties.clear();
  mesh.normals.clear();  // start from the geometric normals
  SvbrdfOptions options;
  options.max_bases = 3;
  options.max_iterations = 6;
  auto result = RunSvbrdf(options, mesh, views, *truth->flash, load, {}, {});
  ASSERT_TRUE(result.ok()) << result.status();
  for (const auto& [b, rmse] : result->bases_trials)
    std::printf("B=%d held-out RMSE %.5f\n", b, rmse);
  for (const auto& h : result->history) {
    std::printf("iteration %d: train %.5f test %.5f\n", h.iteration, h.train_rmse, h.test_rmse);
  }
  EXPECT_EQ(result->test.size(), 1u);
  ASSERT_EQ(result->materials.bases.size(), 2u);
  // Match the two bases by albedo and compare.
  const auto& t = truth->materials->bases;
  const auto& r = result->materials.bases;
  const bool swap =
      (r[0].diffuse - t[0].diffuse).abs().sum() > (r[0].diffuse - t[1].diffuse).abs().sum();
  for (int b = 0; b < 2; ++b) {
    const auto& fitted = r[swap ? 1 - b : b];
    for (int c = 0; c < 3; ++c) {
      std::printf("basis %d channel %d: albedo %.3f, truth %.3f\n", b, c, fitted.diffuse[c],
                  t[b].diffuse[c]);
      EXPECT_NEAR(fitted.diffuse[c], t[b].diffuse[c], 0.1) << "basis " << b << " channel " << c;
    }
  }
  ASSERT_GE(result->history.size(), 2u);
  EXPECT_LT(result->history[1].train_rmse, result->history[0].train_rmse);
  EXPECT_LE(result->history[result->best_iteration - 1].test_rmse, result->history[0].test_rmse);
  // B = 1 cannot explain two materials: its held-out error is clearly worse.
  ASSERT_EQ(result->bases_trials.size(), 3u);
  EXPECT_GT(result->bases_trials[0].second, 1.5 * result->bases_trials[1].second);
}

// CarryOver between two meshes of one sphere (the second turned, so that its vertices fall
// inside the first's triangles): weights that vary linearly with height and radial
// normals come across within the interpolation error of the coarse mesh, on the simplex.
TEST(CarryOverTest, InterpolatesWeightsAndNormalsAtTheClosestPoint) {
  const common::Mesh from = common::MakeIcosphere(0.1, 4);
  common::Mesh to = common::MakeIcosphere(0.1, 3);  // rotated: no vertex coincides with one of from
  const Eigen::Matrix3d turn =
      Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  for (Eigen::Vector3d& p : to.positions) p = turn * p;
  Weights weights(from.NumVertices());
  std::vector<Eigen::Vector3d> normals(from.NumVertices());
  for (size_t v = 0; v < from.NumVertices(); ++v) {
    const float up = static_cast<float>(0.5 + 5 * from.positions[v].z());  // 0 .. 1
    weights[v] = {up, 1.f - up};
    normals[v] = from.positions[v].normalized();
  }
  Weights carried;
  std::vector<Eigen::Vector3d> carried_normals;
  ASSERT_TRUE(CarryOver(from, weights, normals, to, &carried, &carried_normals).ok());
  ASSERT_EQ(carried.size(), to.NumVertices());
  double worst_weight = 0, worst_angle = 0;
  for (size_t v = 0; v < to.NumVertices(); ++v) {
    const double expected = 0.5 + 5 * to.positions[v].z();
    worst_weight = std::max(worst_weight, std::abs(carried[v][0] - expected));
    EXPECT_NEAR(carried[v][0] + carried[v][1], 1.f, 1e-5);
    worst_angle =
        std::max(worst_angle,
                 std::acos(std::min(1.0, carried_normals[v].dot(to.positions[v].normalized()))));
  }
  std::printf("worst weight error %.4f, worst normal angle %.3f deg\n", worst_weight,
              worst_angle * 180 / std::numbers::pi);
  EXPECT_LT(worst_weight, 0.01);
  EXPECT_LT(worst_angle * 180 / std::numbers::pi, 1.0);
}

}  // namespace
}  // namespace svbrdf::worker

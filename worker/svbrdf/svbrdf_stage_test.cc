#include "worker/svbrdf/svbrdf_stage.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <numbers>
#include <random>

#include "common/shapes/shapes.h"
#include "common/stats/stats.h"
#include "tests/synth/synth.h"
#include "worker/svbrdf/heldout.h"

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

TEST(SvbrdfOptionsTest, CheckNamesTheRoundsPointWeight) {
  SvbrdfOptions options;
  EXPECT_TRUE(options.Check().ok());
  options.refine_point_weight = -0.5;
  EXPECT_NE(options.Check().message().find("refine_point_weight"), std::string::npos);
}

// Three materials' diffuse estimates (blurred by noise) and nine bright outliers, as a highlight
// leaves on a few vertices: the centres are the three materials, none is spent on the outliers.
TEST(ClusterCentresTest, SeparatesTheMaterialsDespiteOutliers) {
  const std::vector<Eigen::Vector3d> truth = {
      {0.78, 0.72, 0.60}, {0.10, 0.20, 0.55}, {0.60, 0.12, 0.08}};
  const std::vector<int> counts = {6000, 5000, 4000};
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0, 0.03);
  std::vector<Eigen::Vector3d> points;
  for (int m = 0; m < 3; ++m) {
    for (int i = 0; i < counts[m]; ++i) {
      points.push_back(truth[m] + Eigen::Vector3d(noise(rng), noise(rng), noise(rng)));
    }
  }
  for (int i = 0; i < 9; ++i) {
    points.push_back(Eigen::Vector3d(1.7, 1.4, 1.7) + Eigen::Vector3d::Constant(0.01 * i));
  }
  const std::vector<Eigen::Vector3d> centres = ClusterCentres(points, 3);
  ASSERT_EQ(centres.size(), 3u);
  std::vector<int> matched(3, 0);
  for (const Eigen::Vector3d& t : truth) {
    int nearest = 0;
    for (int k = 1; k < 3; ++k) {
      if ((centres[k] - t).norm() < (centres[nearest] - t).norm()) nearest = k;
    }
    EXPECT_LT((centres[nearest] - t).norm(), 0.02) << "no centre near " << t.transpose();
    ++matched[nearest];
  }
  EXPECT_EQ(matched, std::vector<int>({1, 1, 1}));
  EXPECT_EQ(ClusterCentres(points, 3), centres);  // deterministic
}

// The simulator's tiny truth with exact (noise-free) renders as photos and the true cameras,
// under the flash and a uniform room light `ambient` (per unit of the flash's intensity).
struct TinyCapture {
  std::shared_ptr<const common::NativeModel> truth;  // shared: the renderer refers to its mesh
  std::vector<PhotoView> views;
  std::shared_ptr<common::Renderer> renderer;
  PhotoLoader load;
  // The true mesh without its weights and normals: what a fit starts from (geometric normals).
  common::Mesh BareMesh() const {
    common::Mesh mesh = *truth->mesh;
    mesh.vertex_properties.clear();
    mesh.normals.clear();
    return mesh;
  }
};

TinyCapture MakeTinyCapture(const Eigen::Vector3f& ambient = Eigen::Vector3f::Zero()) {
  TinyCapture capture;
  auto scene = synth::PresetScene("tiny");
  EXPECT_TRUE(scene.ok());
  auto truth = synth::BuildTruth(*scene);
  EXPECT_TRUE(truth.ok()) << truth.status();
  capture.truth = std::make_shared<const common::NativeModel>(std::move(*truth));
  auto renderer = common::Renderer::Create(*capture.truth->mesh, *capture.truth->materials);
  EXPECT_TRUE(renderer.ok());
  capture.renderer = std::move(*renderer);
  for (const auto& [id, image] : capture.truth->cameras->images) {
    PhotoView v;
    v.name = image.name;
    v.camera = capture.truth->cameras->cameras.at(image.camera_id);
    v.cam_from_world = image.cam_from_world;
    v.exposure_scale = 1.0 / 60 / 4;  // base exposure of the preset: 1/60 s, f/2, ISO 100
    capture.views.push_back(v);
  }
  capture.load = [views = capture.views, renderer = capture.renderer, flash = *capture.truth->flash,
                  ambient](size_t k) -> absl::StatusOr<common::FloatImage> {
    common::RenderOptions render;
    render.supersampling = 2;
    render.ambient = ambient.cast<double>().array() * flash.intensity;
    common::FloatImage image =
        renderer
            ->RenderPointLight(views[k].camera, views[k].cam_from_world,
                               common::FlashLight(flash, views[k].cam_from_world), render)
            .radiance;
    for (float& p : image.pixels)
      p = std::min(1.0f, p * static_cast<float>(views[k].exposure_scale));
    return image;
  };
  return capture;
}

// End to end on the tiny capture with the true mesh and flash: the stage must find B = 2 and the
// bases' albedos. Tolerance: 0.1 in albedo for now (measured: within 0.08), because at this
// resolution a pixel covers about one vertex spacing and the speckle of the weights blurs
// between neighbours; the issue-4 accuracy targets are measured on `demo` by the integration
// test, not here.
TEST(RunSvbrdfTest, RecoversTheTinyScene) {
  TinyCapture capture = MakeTinyCapture();
  const common::NativeModel& truth = *capture.truth;
  const auto& views = capture.views;
  const PhotoLoader& load = capture.load;
  const common::Mesh mesh = capture.BareMesh();
  SvbrdfOptions options;
  options.max_bases = 3;
  options.max_iterations = 6;
  auto result = RunSvbrdf(options, {mesh, views, load, *truth.flash}, {}, {});
  ASSERT_TRUE(result.ok()) << result.status();
  for (const auto& [b, rmse] : result->bases_trials)
    std::printf("B=%d held-out RMSE %.5f\n", b, rmse);
  for (const auto& h : result->history) {
    std::printf("iteration %d: train %.5f test %.5f\n", h.iteration, h.train_rmse, h.test_rmse);
  }
  EXPECT_EQ(result->test.size(), 1u);
  ASSERT_EQ(result->materials.bases.size(), 2u);
  // Match the two bases by albedo and compare.
  const auto& t = truth.materials->bases;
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
  // No room light in these photos: the fit finds next to none.
  std::printf("room light share %.4f\n", result->ambient_share);
  EXPECT_LT(result->ambient_share, 0.01);
}

// The same photos with a room light that gives about a third of the light: the fit finds it
// (within 15%; measured 12%) and the albedos come within 0.12 (measured 0.11; 0.08 without the
// room light); held at zero, the albedos take it up (measured 0.27 off).
TEST(RunSvbrdfTest, FitsTheRoomLight) {
  const Eigen::Vector3f room_light(1.5f, 1.25f, 1.0f);  // x g = r^2 ~ 0.06-0.12
  TinyCapture capture = MakeTinyCapture(room_light);
  const common::NativeModel& truth = *capture.truth;
  const common::Mesh mesh = capture.BareMesh();
  SvbrdfOptions options;
  options.num_bases = 2;
  options.max_iterations = 6;
  options.calibrate_flash = false;
  const auto albedo_error = [&](const common::Materials& fitted) {
    const auto& t = truth.materials->bases;
    const auto& r = fitted.bases;
    const bool swap =
        (r[0].diffuse - t[0].diffuse).abs().sum() > (r[0].diffuse - t[1].diffuse).abs().sum();
    double worst = 0;
    for (int b = 0; b < 2; ++b) {
      worst = std::max(worst, (r[swap ? 1 - b : b].diffuse - t[b].diffuse).abs().maxCoeff());
    }
    return worst;
  };
  auto result = RunSvbrdf(options, {mesh, capture.views, capture.load, *truth.flash}, {}, {});
  ASSERT_TRUE(result.ok()) << result.status();
  options.fit_ambient = false;
  auto without = RunSvbrdf(options, {mesh, capture.views, capture.load, *truth.flash}, {}, {});
  ASSERT_TRUE(without.ok()) << without.status();
  std::printf(
      "room light (%.3f, %.3f, %.3f), truth (%.1f, %.1f, %.1f), share %.3f; worst albedo "
      "error %.3f, %.3f without the term\n",
      result->ambient[0], result->ambient[1], result->ambient[2], room_light[0], room_light[1],
      room_light[2], result->ambient_share, albedo_error(result->materials),
      albedo_error(without->materials));
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(result->ambient[c], room_light[c], 0.15 * room_light[c]);
  EXPECT_GT(result->ambient_share, 0.15);
  EXPECT_LT(albedo_error(result->materials), 0.12);
  EXPECT_GT(albedo_error(without->materials), albedo_error(result->materials) + 0.05);
}

// The flash given at the lens, 13 mm from where it is (1.8 deg at this distance): the
// calibration finds the offset. Tolerance: 35% of the offset (measured: 18%); the fit's
// one-alternation search is biased toward where it starts, which the geometry rounds' passes
// shrink further on real captures.
TEST(RunSvbrdfTest, CalibratesTheFlashOffset) {
  TinyCapture capture = MakeTinyCapture();
  common::Mesh mesh = capture.BareMesh();
  common::Flash at_lens = *capture.truth->flash;
  at_lens.position_in_cam.setZero();
  SvbrdfOptions options;
  options.num_bases = 2;
  options.max_iterations = 8;
  auto result = RunSvbrdf(options, {mesh, capture.views, capture.load, at_lens}, {}, {});
  ASSERT_TRUE(result.ok()) << result.status();
  const Eigen::Vector2d truth = capture.truth->flash->position_in_cam.head<2>();
  const Eigen::Vector2d found = result->flash.position_in_cam.head<2>();
  std::printf("flash offset found (%.4f, %.4f), truth (%.4f, %.4f); train RMSE %.6f -> %.6f\n",
              found.x(), found.y(), truth.x(), truth.y(), result->flash_rmse_before,
              result->flash_rmse_after);
  EXPECT_TRUE(result->flash_calibrated);
  EXPECT_LT((found - truth).norm(), 0.35 * truth.norm());
  EXPECT_LT(result->flash_rmse_after, result->flash_rmse_before);
  EXPECT_EQ(result->flash.position_in_cam.z(), 0.0);  // z is kept as given
}

// A mesh turned inside out (every triangle reversed) faces away from every camera: no vertex
// gets samples, and the fit fails saying so instead of succeeding with a black model.
TEST(RunSvbrdfTest, AMeshFacingAwayFromTheCamerasFailsNamingIt) {
  TinyCapture capture = MakeTinyCapture();
  common::Mesh mesh = capture.BareMesh();
  for (Eigen::Vector3i& t : mesh.triangles) std::swap(t[1], t[2]);
  SvbrdfOptions options;
  options.num_bases = 2;
  options.max_iterations = 2;
  auto result =
      RunSvbrdf(options, {mesh, capture.views, capture.load, *capture.truth->flash}, {}, {});
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(result.status().message().find("faces away from the cameras"), std::string::npos)
      << result.status();
}

// The polish of a geometry's fit (SvbrdfStart::same_mesh): the fit goes on on its own
// mesh, vertex for vertex, and a firm pull brings the shading normals to the geometric ones,
// which on the true surface are the truth. Measured: mean angle to them 0.74 -> 0.05 deg at
// weight 10 after a fit at 0.02.
TEST(RunSvbrdfTest, PolishStaysOnItsMeshAndFirmsTheNormals) {
  TinyCapture capture = MakeTinyCapture();
  common::Mesh mesh = capture.BareMesh();
  SvbrdfOptions options;
  options.num_bases = 2;
  options.max_iterations = 4;
  options.calibrate_flash = false;
  options.normal_fit.geometric_weight = 0.02;
  auto fit = RunSvbrdf(options, {mesh, capture.views, capture.load, *capture.truth->flash}, {}, {});
  ASSERT_TRUE(fit.ok()) << fit.status();
  const SvbrdfStart start = StartFrom(*fit, /*same_mesh=*/true);
  options.normal_fit.geometric_weight = 10;
  auto polished = RunSvbrdf(
      options, {fit->mesh, capture.views, capture.load, *capture.truth->flash, &start}, {}, {});
  ASSERT_TRUE(polished.ok()) << polished.status();
  ASSERT_EQ(polished->mesh.positions, fit->mesh.positions);  // not remeshed
  const std::vector<Eigen::Vector3d> geometric = common::ComputeVertexNormals(fit->mesh);
  const auto mean_angle_deg = [&](const std::vector<Eigen::Vector3d>& normals) {
    double sum = 0;
    for (size_t v = 0; v < normals.size(); ++v) {
      sum += std::acos(std::clamp(normals[v].dot(geometric[v]), -1.0, 1.0));
    }
    return sum / normals.size() * 180 / std::numbers::pi;
  };
  const double before = mean_angle_deg(fit->normals), after = mean_angle_deg(polished->normals);
  std::printf("shading normals against the true surface's: %.2f deg, polished %.2f deg\n", before,
              after);
  EXPECT_LT(after, 0.5 * before);
  EXPECT_EQ(polished->materials.bases.size(), 2u);
}

// WithFlash moves the samples of one flash to another: they match the samples collected under
// the other flash (same photos) to float precision.
TEST(WithFlashTest, MatchesSamplesCollectedUnderThatFlash) {
  TinyCapture capture = MakeTinyCapture();
  const common::Mesh& mesh = *capture.truth->mesh;
  common::Flash at_lens = *capture.truth->flash;
  at_lens.position_in_cam.setZero();
  auto under_truth =
      CollectObservations({}, mesh, {capture.views, capture.load}, *capture.truth->flash, {}, {});
  auto under_lens = CollectObservations({}, mesh, {capture.views, capture.load}, at_lens, {}, {});
  ASSERT_TRUE(under_truth.ok() && under_lens.ok());
  const Observations moved =
      WithFlash(*under_lens, mesh, capture.views, at_lens, *capture.truth->flash);
  std::map<std::pair<uint32_t, uint32_t>, const Observation*> expected;
  for (const Observation& s : under_truth->samples) expected[{s.vertex, s.photo}] = &s;
  size_t compared = 0;
  for (const Observation& s : moved.samples) {
    const auto it = expected.find({s.vertex, s.photo});
    if (it == expected.end()) continue;  // a shadow edge: visible under one flash only
    ++compared;
    EXPECT_LT((s.radiance - it->second->radiance).norm(), 1e-5 * (1 + s.radiance.norm()));
    EXPECT_LT((s.to_light - it->second->to_light).norm(), 1e-5);
  }
  EXPECT_GT(compared, moved.samples.size() * 9 / 10);
}

// The tiny truth's mesh scaled by `scale` about its vertex centroid, and the photometric offsets
// (default options, range 2 px) its vertices measure in the tiny capture's exact photos.
struct MeasuredOffsets {
  common::Mesh mesh;
  Eigen::Vector3d centre;
  std::vector<Eigen::Vector3d> normals;
  double metres_per_px = 0;
  OffsetResult result;
};

MeasuredOffsets MeasureOffsets(double scale) {
  TinyCapture capture = MakeTinyCapture();
  MeasuredOffsets m;
  m.mesh = capture.BareMesh();
  m.centre = Eigen::Vector3d::Zero();
  for (const auto& p : m.mesh.positions) m.centre += p;
  m.centre /= m.mesh.NumVertices();
  for (auto& p : m.mesh.positions) p = m.centre + scale * (p - m.centre);
  m.normals = common::ComputeVertexNormals(m.mesh);
  auto observations =
      CollectObservations({}, m.mesh, {capture.views, capture.load}, *capture.truth->flash, {}, {});
  EXPECT_TRUE(observations.ok()) << observations.status();
  if (!observations.ok()) return m;
  m.metres_per_px = TypicalEdgeLength(m.mesh, capture.views, 1.0);
  OffsetOptions options;
  options.range_px = 2;
  const auto neighbours = VertexNeighbours(m.mesh);
  auto result = PhotometricOffsets(
      options, {},
      {m.mesh, m.normals, neighbours, m.metres_per_px, *capture.truth->materials, *observations,
       m.normals, capture.views, *capture.truth->flash, 1.0, capture.load},
      {}, {});
  EXPECT_TRUE(result.ok()) << result.status();
  if (result.ok()) m.result = std::move(*result);
  return m;
}

// The tiny shape given 2% too large (about 2 mm, 0.6 px): the photometric offsets of the
// vertices point back to the true surface. Tolerance: the median offset within 30% of the median
// true displacement along the normal (measured: 1.99 mm for 2.11), and 40% of the vertices
// measured (57%; 12 photos see a vertex 4-6 times, the rest have fewer than min_samples).
TEST(PhotometricOffsetsTest, PointBackToTheTrueSurface) {
  const MeasuredOffsets m = MeasureOffsets(1.02);
  ASSERT_EQ(m.result.offsets.size(), m.mesh.NumVertices());
  std::vector<double> truth;
  for (size_t v = 0; v < m.mesh.NumVertices(); ++v) {
    // The true surface point is 1/1.02 of the way from the centre: that displacement on the normal.
    truth.push_back(((m.centre + (m.mesh.positions[v] - m.centre) / 1.02) - m.mesh.positions[v])
                        .dot(m.normals[v]));
  }
  const double found = common::Median(m.result.offsets), expected = common::Median(truth);
  std::printf("measured %d of %zu vertices; median offset %.5f m, truth %.5f m (%.2f px)\n",
              m.result.measured, m.mesh.NumVertices(), found, expected, expected / m.metres_per_px);
  EXPECT_GT(m.result.measured, static_cast<int>(m.mesh.NumVertices() * 4 / 10));
  EXPECT_NEAR(found, expected, 0.3 * std::abs(expected));
}

// The tiny shape where it is: the photos agree best there, so no patch is significantly off and
// the vertices stay. Tolerance: under 5% of the measured vertices significant and the median
// |offset| under 0.05 px (measured: 3 of 5977 and 0.000 px; each vertex alone, without the
// significance test, 861 are moved).
TEST(PhotometricOffsetsTest, LeaveTheTrueSurfaceWhereItIs) {
  const MeasuredOffsets m = MeasureOffsets(1.0);
  const OffsetResult& result = m.result;
  std::printf("measured %d of %zu vertices, %d significant; median |offset| %.3f px\n",
              result.measured, m.mesh.NumVertices(), result.significant, result.median_abs_px);
  EXPECT_GT(result.measured, static_cast<int>(m.mesh.NumVertices() * 4 / 10));
  EXPECT_LT(result.significant, result.measured / 20);
  EXPECT_LT(result.median_abs_px, 0.05);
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

// The tiny truth as a fit: its own mesh, weights, normals, bases and flash.
SvbrdfResult TruthAsFit(const TinyCapture& capture) {
  SvbrdfResult fit;
  fit.mesh = *capture.truth->mesh;
  fit.materials = *capture.truth->materials;
  fit.flash = *capture.truth->flash;
  fit.normals = fit.mesh.normals;
  const size_t num_bases = fit.materials.bases.size();
  fit.weights.assign(fit.mesh.NumVertices(), std::vector<float>(num_bases, 0.f));
  for (size_t b = 0; b < num_bases; ++b) {
    const common::VertexProperty* w = fit.mesh.FindProperty("w" + std::to_string(b));
    for (size_t v = 0; v < fit.mesh.NumVertices(); ++v) fit.weights[v][b] = w ? w->values[v] : 1.f;
  }
  return fit;
}

// The held-out renders: the truth scores its own (exact) photos to float precision; a mesh
// shrunk by 2% and one rendered twice as bright score far worse, over the same pixels as the first
// model.
TEST(HeldOutScorerTest, ScoresModelsOnTheFirstModelsPixels) {
  TinyCapture capture = MakeTinyCapture();
  const std::vector<std::string> test = {capture.views[1].name, capture.views[4].name};
  auto scorer = HeldOutScorer::Create(capture.views, test, capture.load, 0.98);
  ASSERT_TRUE(scorer.ok()) << scorer.status();
  ASSERT_FALSE(scorer->Empty());
  const common::CancelToken cancel;
  const SvbrdfResult truth = TruthAsFit(capture);
  auto exact = scorer->Score(truth, cancel);
  ASSERT_TRUE(exact.ok()) << exact.status();
  // Most of a 160x120 view is the object; the silhouette's ring and saturated pixels are not.
  EXPECT_GT(exact->pixels, 2000u);
  EXPECT_LT(exact->rmse, 1e-6);

  SvbrdfResult shrunk = truth;
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : shrunk.mesh.positions) centre += p;
  centre /= static_cast<double>(shrunk.mesh.NumVertices());
  for (Eigen::Vector3d& p : shrunk.mesh.positions) p = centre + 0.98 * (p - centre);
  auto smaller = scorer->Score(shrunk, cancel);
  ASSERT_TRUE(smaller.ok()) << smaller.status();
  EXPECT_EQ(smaller->pixels, exact->pixels);

  SvbrdfResult brighter = truth;
  brighter.radiance_scale = 2;  // renders twice as bright
  auto doubled = scorer->Score(brighter, cancel);
  ASSERT_TRUE(doubled.ok()) << doubled.status();
  EXPECT_EQ(doubled->pixels, exact->pixels);
  std::printf(
      "rendered held-out RMSE: truth %.2e, shrunk 2%% %.4f, twice as bright %.4f over %zu px\n",
      exact->rmse, smaller->rmse, doubled->rmse, exact->pixels);
  EXPECT_GT(smaller->rmse, 0.01);
  EXPECT_GT(doubled->rmse, 0.01);
  // Twice the photo is as far from it as black is: the blank floor is the photos' own RMS.
  EXPECT_GT(exact->blank_rmse, 0.01);
  EXPECT_EQ(doubled->blank_rmse, exact->blank_rmse);
  EXPECT_NEAR(doubled->rmse, exact->blank_rmse, 1e-4 * exact->blank_rmse);
}

TEST(HeldOutScorerTest, NamesAMissingTestPhoto) {
  TinyCapture capture = MakeTinyCapture();
  auto scorer = HeldOutScorer::Create(capture.views, {"nope.jpg"}, capture.load, 0.98);
  ASSERT_FALSE(scorer.ok());
  EXPECT_NE(scorer.status().message().find("nope.jpg"), std::string::npos);
  auto none = HeldOutScorer::Create(capture.views, {}, capture.load, 0.98);
  ASSERT_TRUE(none.ok());
  EXPECT_TRUE(none->Empty());
}

// DeblurStrengths against its closed form on one vertex of a sphere 1 m in front of a camera
// (identity pose, focal 500 px): a frontal sample gives 2 sigma^2 (depth / f)^2 / d^2; one at
// cos 0.5 is stretched by (1 + 1/0.25) / 2 = 2.5 and weighs 0.25 as much; a vertex without
// samples gets 0, and the strength is capped at 1.
TEST(DeblurStrengthsTest, FollowDepthObliquityAndSpacing) {
  common::Mesh mesh = common::MakeIcosphere(0.1, 3);
  for (Eigen::Vector3d& p : mesh.positions) p.z() += 1.0;
  const std::vector<Eigen::Vector3d> geometric = common::ComputeVertexNormals(mesh);
  const auto neighbours = VertexNeighbours(mesh);
  size_t front = 0;  // the vertex nearest the camera, facing it
  for (size_t v = 0; v < mesh.NumVertices(); ++v) {
    if (mesh.positions[v].z() < mesh.positions[front].z()) front = v;
  }
  PhotoView view;
  view.camera = common::Camera::Pinhole(1, 640, 480, 500);
  const std::vector<PhotoView> views = {view};
  double spacing = 0;
  for (int j : neighbours[front]) spacing += (mesh.positions[j] - mesh.positions[front]).norm();
  spacing /= static_cast<double>(neighbours[front].size());
  const double depth = mesh.positions[front].z();
  const double frontal = 2 * std::pow(0.8 * depth / 500, 2) / (spacing * spacing);

  const Eigen::Vector3d n = geometric[front];
  const Eigen::Vector3d tangent = n.unitOrthogonal();
  const auto sample = [&](double c) {
    Observation s;
    s.vertex = static_cast<uint32_t>(front);
    s.to_viewer = (c * n + std::sqrt(1 - c * c) * tangent).cast<float>();
    return s;
  };
  const auto strengths = [&](std::vector<Observation> samples, double blur_px) {
    Observations train;
    train.samples = std::move(samples);
    train.Index(mesh.NumVertices());
    return DeblurStrengths(train, mesh, geometric, views, neighbours, blur_px);
  };
  const std::vector<double> one = strengths({sample(1.0)}, 0.8);
  EXPECT_NEAR(one[front], frontal, 1e-6 * frontal);
  EXPECT_EQ(one[(front + 1) % mesh.NumVertices()], 0.0);  // no samples
  const std::vector<double> oblique = strengths({sample(0.5)}, 0.8);
  EXPECT_NEAR(oblique[front], 2.5 * frontal, 1e-6 * frontal);
  // Weighted by cos^2: (1 * 1 + 0.25 * 2.5) / (1 + 0.25) = 1.3 times the frontal strength.
  const std::vector<double> both = strengths({sample(1.0), sample(0.5)}, 0.8);
  EXPECT_NEAR(both[front], 1.3 * frontal, 1e-6 * frontal);
  EXPECT_EQ(strengths({sample(1.0)}, 100.0)[front], 1.0);  // capped
}

}  // namespace
}  // namespace svbrdf::worker

#include "common/eval/eval.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/eval/geometry.h"
#include "common/shapes/shapes.h"

namespace svbrdf::common {
namespace {

namespace fs = std::filesystem;

constexpr double kRadius = 0.5;  // metres
constexpr int kNumCameras = 6;

// Per-vertex weights w0 = (1 + z/R) / 2, w1 = 1 - w0: the material varies from pole to pole.
void SetWeights(Mesh* mesh) {
  VertexProperty w0{"w0", {}}, w1{"w1", {}};
  for (const Eigen::Vector3d& p : mesh->positions) {
    const float w = static_cast<float>(0.5 * (1.0 + p.z() / p.norm()));
    w0.values.push_back(w);
    w1.values.push_back(1.0f - w);
  }
  mesh->vertex_properties = {w0, w1};
}

Mesh MakeTruthMesh(double radius) {
  Mesh mesh = MakeIcosphere(radius, 3);
  SetWeights(&mesh);
  return mesh;
}

// The small truth scene: a 0.5 m icosphere with two bases blended pole to pole, six 64x48
// cameras on a ring 2 m away (alternating elevation so the centres are not coplanar-degenerate),
// and a flash 1 cm right of the lens.
NativeModel MakeTruth() {
  NativeModel model;
  model.mesh = MakeTruthMesh(kRadius);
  Materials materials;
  BasisBrdf red, blue;
  red.diffuse = Rgb(0.6, 0.3, 0.2);
  red.specular = TabulateLobe(AnalyticLobe::kGgx, 0.2, Rgb::Constant(0.04), materials.model);
  blue.diffuse = Rgb(0.2, 0.4, 0.7);
  blue.specular = TabulateLobe(AnalyticLobe::kBeckmann, 0.4, Rgb::Constant(0.02), materials.model);
  materials.bases = {red, blue};
  model.materials = materials;
  model.basis_names = {"red", "blue"};
  SparseModel sparse;
  sparse.cameras[1] = Camera::Pinhole(1, 64, 48, 60.0);
  for (int k = 0; k < kNumCameras; ++k) {
    const double phi = 2 * std::numbers::pi * k / kNumCameras;
    const double z = (k % 2 == 0) ? 0.6 : -0.3;
    Image image;
    image.image_id = k + 1;
    image.camera_id = 1;
    image.name = absl::StrFormat("IMG_%04d.png", k);
    image.cam_from_world = LookAt(Eigen::Vector3d(2 * std::cos(phi), 2 * std::sin(phi), z),
                                  Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ());
    sparse.images[image.image_id] = image;
  }
  model.cameras = sparse;
  Flash flash;
  flash.position_in_cam = Eigen::Vector3d(0.01, 0, 0);
  flash.intensity = Rgb(4.0, 3.6, 3.2);
  model.flash = flash;
  return model;
}

// Small, fast settings: 2000 samples per mesh, 3 point-light views, 1 environment view.
EvalOptions FastOptions() {
  EvalOptions options;
  options.samples = 2000;
  options.max_views = 3;
  options.env_views = 1;
  options.env_samples = 8;
  return options;
}

std::string NewDir(const std::string& name) {
  const fs::path dir = fs::path(testing::TempDir()) / "eval_test" / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir.string();
}

std::string Write(const std::string& name, const NativeModel& model) {
  const std::string dir = NewDir(name);
  const absl::Status s = WriteNativeModel(dir, model);
  EXPECT_TRUE(s.ok()) << s;
  return dir;
}

double BoxDiagonal(const Mesh& mesh) { return BoundingBox(mesh).Diagonal().norm(); }

// RMS of the truth albedo over the surface, approximated over the icosphere's vertices (nearly
// uniform in area: subdivision-3 Voronoi areas vary by < 20%, and the albedo is smooth).
double TruthAlbedoRms(const NativeModel& t) {
  double sum = 0;
  const Mesh& mesh = *t.mesh;
  for (size_t v = 0; v < mesh.NumVertices(); ++v) {
    const Rgb a = mesh.vertex_properties[0].values[v] * t.materials->bases[0].diffuse +
                  mesh.vertex_properties[1].values[v] * t.materials->bases[1].diffuse;
    sum += a.square().sum();
  }
  return std::sqrt(sum / (3.0 * mesh.NumVertices()));
}

TEST(EvalTest, TruthAgainstItselfIsPerfect) {
  const NativeModel t = MakeTruth();
  const std::string truth_dir = Write("self_truth", t);
  const std::string result_dir = Write("self_result", t);
  {
    std::ofstream split(fs::path(result_dir) / "split.json");
    split
        << R"({"train": ["IMG_0000.png", "IMG_0002.png"], "test": ["IMG_0004.png", "IMG_0001.png"]})";
  }
  const auto r = EvaluateDirectories(truth_dir, result_dir, FastOptions());
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->matched_images, kNumCameras);
  EXPECT_NEAR(r->aligned_scale, 1.0, 1e-12);
  EXPECT_LT(r->camera_center_err_rel, 1e-9);
  ASSERT_TRUE(r->geo_mean_dist_rel && r->geo_p95_dist_rel);
  // Same float positions on both sides: distances are round-off (~1e-16 m).
  EXPECT_LT(*r->geo_mean_dist_rel, 1e-6);
  EXPECT_LT(*r->geo_p95_dist_rel, 1e-6);
  ASSERT_TRUE(r->normal_err_deg_mean && r->normal_err_deg_median);
  EXPECT_LT(*r->normal_err_deg_mean, 1e-4);
  EXPECT_LT(*r->normal_err_deg_median, 1e-4);
  EXPECT_EQ(r->closest_point_uncertified, 0);
  ASSERT_TRUE(r->albedo_rmse && r->albedo_rmse_scaled && r->lobe_err_rel);
  EXPECT_LT(*r->albedo_rmse, 1e-7);  // weights are floats in the PLY: identical on both sides
  EXPECT_LT(*r->albedo_rmse_scaled, 1e-7);
  EXPECT_EQ(r->bases_truth, 2);
  EXPECT_EQ(r->bases_result, 2);
  EXPECT_EQ(r->basis_match, (std::vector<int>{0, 1}));
  EXPECT_LT(*r->lobe_err_rel, 1e-9);
  // Held-out views come from split.json, in name order.
  EXPECT_EQ(r->heldout_source, "split.json test");
  EXPECT_EQ(r->heldout_views, (std::vector<std::string>{"IMG_0001.png", "IMG_0004.png"}));
  ASSERT_TRUE(r->heldout_psnr_db && r->novel_light_psnr_db && r->env_psnr_db);
  EXPECT_GE(*r->heldout_psnr_db, 60.0);
  EXPECT_GE(*r->novel_light_psnr_db, 60.0);
  EXPECT_GE(*r->env_psnr_db, 60.0);
  ASSERT_TRUE(r->heldout_psnr_display_db && r->novel_light_psnr_display_db && r->lobe_err_energy);
  EXPECT_GE(*r->heldout_psnr_display_db, 60.0);
  EXPECT_GE(*r->novel_light_psnr_display_db, 60.0);
  EXPECT_LT(*r->lobe_err_energy, 1e-9);
  EXPECT_FALSE(r->novel_light.empty());

  // The JSON has the documented keys.
  const nlohmann::json j = nlohmann::json::parse(ReportToJson(*r));
  for (const char* key : {"camera_center_err_rel",
                          "geo_mean_dist_rel",
                          "geo_p95_dist_rel",
                          "normal_err_deg_mean",
                          "normal_err_deg_median",
                          "albedo_rmse",
                          "albedo_rmse_scaled",
                          "bases_truth",
                          "bases_result",
                          "lobe_err_rel",
                          "lobe_err_energy",
                          "heldout_psnr_db",
                          "novel_light_psnr_db",
                          "env_psnr_db",
                          "heldout_psnr_display_db",
                          "novel_light_psnr_display_db",
                          "novel_light",
                          "aligned_scale",
                          "matched_images",
                          "samples"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_FALSE(ReportToTable(*r).empty());
}

TEST(EvalTest, AlbedoScaledBy1Point1IsCaughtRawAndRemovedByTheRgbScale) {
  const NativeModel t = MakeTruth();
  NativeModel r_model = t;
  for (BasisBrdf& b : r_model.materials->bases) b.diffuse *= 1.1;
  const auto r = Evaluate(t, r_model, nullptr, FastOptions());
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_TRUE(r->albedo_rmse && r->albedo_rmse_scaled && r->albedo_scale && r->lobe_err_rel);
  // R's albedo is 1.1 a_T everywhere, so the RMSE is 0.1 RMS(a_T). Tolerance 5%: the reference
  // RMS is taken over vertices rather than 2000 area samples (both estimate the same integral;
  // the albedo varies smoothly, so they differ by about 1%).
  const double expected = 0.1 * TruthAlbedoRms(t);
  EXPECT_NEAR(*r->albedo_rmse, expected, 0.05 * expected);
  EXPECT_LT(*r->albedo_rmse_scaled, 1e-6);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR((*r->albedo_scale)[c], 1 / 1.1, 1e-6);
  // The same RGB scale is applied to R's (unchanged) lobes: they come out 1/1.1 of the truth's.
  EXPECT_NEAR(*r->lobe_err_rel, 1 - 1 / 1.1, 1e-6);
}

// A sharp measured-like peak (GGX alpha 0.03 on a broad lobe) that the result misses or gets a
// little narrow: the uniform-grid error is decided by the peak's height, the energy-weighted one
// by the light it reflects, and the display-referred PSNR by what shows once it clips.
TEST(EvalTest, EnergyWeightedLobeErrorCountsTheLightNotThePeak) {
  NativeModel t = MakeTruth();
  const LobeModel& model = t.materials->model;
  const auto two_lobes = [&](double sharp_alpha, double sharp_scale) {
    const auto sharp =
        TabulateLobe(AnalyticLobe::kGgx, sharp_alpha, Rgb::Constant(sharp_scale), model);
    const auto broad = TabulateLobe(AnalyticLobe::kGgx, 0.3, Rgb::Constant(0.05), model);
    std::vector<Rgb> table(sharp.size());
    for (size_t k = 0; k < table.size(); ++k) table[k] = sharp[k] + broad[k];
    return table;
  };
  t.materials->bases[0].specular = two_lobes(0.03, 0.1);
  const std::string truth_dir = Write("sharp_truth", t);
  NativeModel narrower = t, missing = t;
  narrower.materials->bases[0].specular = two_lobes(0.025, 0.1);
  missing.materials->bases[0].specular = two_lobes(0.03, 0.0);
  const auto r_narrow =
      EvaluateDirectories(truth_dir, Write("sharp_narrow", narrower), FastOptions());
  const auto r_missing =
      EvaluateDirectories(truth_dir, Write("sharp_missing", missing), FastOptions());
  ASSERT_TRUE(r_narrow.ok() && r_missing.ok());
  ASSERT_TRUE(r_narrow->lobe_err_energy && r_missing->lobe_err_energy && r_narrow->lobe_err_rel);
  // Peak 0.1 / (pi 0.03^2) = 35 against 0.1 / (pi 0.025^2) = 51: the peak is 44% higher ...
  EXPECT_GT(r_narrow->lobe_err_per_basis[0], 0.3);
  // ... but the narrower lobe reflects the same light, a little nearer the normal.
  EXPECT_LT(r_narrow->lobe_err_energy_per_basis[0], 0.25);
  // Without the peak its light, two thirds of the lobe's (0.1 of 0.15), is missing.
  EXPECT_GT(r_missing->lobe_err_energy_per_basis[0], 0.5);
  EXPECT_LT(r_missing->lobe_err_energy_per_basis[1], 1e-9);
  ASSERT_TRUE(r_missing->heldout_psnr_display_db && r_missing->heldout_psnr_db);
  EXPECT_LT(*r_missing->heldout_psnr_display_db, 60.0);
}

TEST(EvalTest, SimilarityTransformOfTheResultIsUndone) {
  const NativeModel t = MakeTruth();
  Similarity3d result_from_truth;
  result_from_truth.scale = 2.5;
  result_from_truth.rotation =
      Eigen::AngleAxisd(0.9, Eigen::Vector3d(0.3, -1, 0.5).normalized()).toRotationMatrix();
  result_from_truth.translation = Eigen::Vector3d(0.7, -0.4, 1.3);
  NativeModel r_model = t;
  r_model.mesh = result_from_truth.Apply(*t.mesh);
  for (auto& [id, image] : r_model.cameras->images) {
    image.cam_from_world = result_from_truth.Apply(image.cam_from_world);
  }
  // A reconstruction in units 2.5 times smaller fits its flash 2.5 times farther and 2.5^2
  // times brighter (inverse-square law): then it predicts the same photos.
  r_model.flash->position_in_cam *= 2.5;
  r_model.flash->intensity *= 2.5 * 2.5;
  const std::string truth_dir = Write("sim_truth", t);
  const std::string result_dir = Write("sim_result", r_model);
  const auto r = EvaluateDirectories(truth_dir, result_dir, FastOptions());
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_NEAR(r->aligned_scale, 1 / 2.5, 1e-9);
  EXPECT_LT(r->camera_center_err_rel, 1e-6);
  // PLY stores float positions (relative precision 6e-8 on coordinates of ~2 m): 1e-6 of the
  // 1.7 m diagonal leaves a margin of ~10.
  ASSERT_TRUE(r->geo_mean_dist_rel && r->geo_p95_dist_rel && r->normal_err_deg_mean);
  EXPECT_LT(*r->geo_mean_dist_rel, 1e-6);
  EXPECT_LT(*r->geo_p95_dist_rel, 1e-6);
  EXPECT_LT(*r->normal_err_deg_mean, 1e-3);
  EXPECT_LT(*r->albedo_rmse, 1e-6);
  ASSERT_TRUE(r->heldout_psnr_db && r->novel_light_psnr_db && r->env_psnr_db);
  // Rays hit float-rounded copies of the same triangles: agreement to ~1e-6 relative.
  EXPECT_GE(*r->heldout_psnr_db, 60.0);
  EXPECT_GE(*r->novel_light_psnr_db, 60.0);
  EXPECT_GE(*r->env_psnr_db, 60.0);
}

// SfM's pose errors mostly keep the object where the photos saw it: a camera off sideways is
// turned to still look at the object. Here the result is the truth with each camera moved 4 cm
// sideways (2% of its distance; alternately left and right, every third one also down) and
// turned back onto the sphere's centre, the mesh untouched. The alignment must keep the object in
// place: the centres alone shifted it by their errors' imbalance (geo_mean_dist_rel 0.0039; the
// object-seen fit gives 0.0003).
TEST(EvalTest, AlignmentKeepsTheObjectWhereTheCamerasLook) {
  const NativeModel t = MakeTruth();
  NativeModel r_model = t;
  int k = 0;
  for (auto& [id, image] : r_model.cameras->images) {
    const Rigid3d world_from_cam = image.cam_from_world.Inverse();
    const Eigen::Vector3d right = world_from_cam.rotation * Eigen::Vector3d::UnitX();
    const Eigen::Vector3d down = world_from_cam.rotation * Eigen::Vector3d::UnitY();
    const Eigen::Vector3d moved = world_from_cam.translation + (k % 2 ? 0.04 : -0.04) * right +
                                  (k % 3 == 0 ? 0.04 : 0.0) * down;
    image.cam_from_world = LookAt(moved, Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ());
    ++k;
  }
  const auto r = Evaluate(t, r_model, nullptr, FastOptions());
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_TRUE(r->geo_mean_dist_rel);
  std::printf("camera_center_err_rel %.5f, geo_mean_dist_rel %.6f\n", r->camera_center_err_rel,
              *r->geo_mean_dist_rel);
  EXPECT_GT(r->camera_center_err_rel, 0.005);  // the cameras really are off
  EXPECT_LT(*r->geo_mean_dist_rel, 1e-3);
}

// A result with a surface the truth lacks (a second sphere 3 radii away, as a floor left in the
// mesh would be) is far from the truth in the result-to-truth direction only.
TEST(EvalTest, ExtraSurfaceShowsResultToTruthOnly) {
  const NativeModel t = MakeTruth();
  NativeModel r_model = t;
  Mesh both = *t.mesh;
  const Mesh extra = MakeTruthMesh(kRadius);
  const int offset = static_cast<int>(both.positions.size());
  for (const Eigen::Vector3d& p : extra.positions) {
    both.positions.push_back(p + Eigen::Vector3d(3 * kRadius, 0, 0));
  }
  for (const Eigen::Vector3i& f : extra.triangles) {
    both.triangles.push_back(f + Eigen::Vector3i::Constant(offset));
  }
  both.normals.insert(both.normals.end(), extra.normals.begin(), extra.normals.end());
  for (size_t k = 0; k < both.vertex_properties.size(); ++k) {
    auto& values = both.vertex_properties[k].values;
    const auto& more = extra.vertex_properties[k].values;
    values.insert(values.end(), more.begin(), more.end());
  }
  r_model.mesh = std::move(both);
  const auto r = Evaluate(t, r_model, nullptr, FastOptions());
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_LT(*r->geo_p95_truth_to_result_seen, 1e-6);
  EXPECT_GT(*r->geo_p95_result_to_truth, 0.5 * kRadius / BoxDiagonal(*t.mesh));
}

TEST(EvalTest, LargerSphereGivesTheExpectedDistance) {
  const NativeModel t = MakeTruth();
  NativeModel r_model = t;
  r_model.mesh = MakeTruthMesh(1.05 * kRadius);
  const auto r = Evaluate(t, r_model, nullptr, FastOptions());
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_TRUE(r->geo_mean_dist_rel && r->normal_err_deg_mean);
  // Both meshes are the same icosphere scaled, so every point is 0.05 |p| from the other surface
  // and |p| lies within 1.5% below R (faces of subdivision 3 sag by at most ~1.5%): the mean is
  // 0.05 R / diagonal within 2%.
  const double expected = 0.05 * kRadius / BoxDiagonal(*t.mesh);
  EXPECT_NEAR(*r->geo_mean_dist_rel, expected, 0.02 * expected);
  EXPECT_LE(*r->geo_p95_dist_rel, 1.0 * expected * 1.001);
  EXPECT_GT(*r->geo_p95_dist_rel, 0.97 * expected);
  EXPECT_NEAR(*r->geo_p95_result_to_truth, *r->geo_p95_dist_rel, 0.03 * expected);
  EXPECT_NEAR(*r->geo_p95_truth_to_result_seen, *r->geo_p95_dist_rel, 0.03 * expected);
  // Scaled sphere: same normals at corresponding points (closest points shift slightly across
  // facets, which tilts the interpolated normal by well under a degree).
  EXPECT_LT(*r->normal_err_deg_mean, 0.5);
}

// R's albedo and lobes are relative to its flash: a result with half the reflectance and twice
// the flash predicts the same photos, so flash and environment PSNRs must not penalise it.
TEST(EvalTest, ReflectanceRelativeToTheFlashIsNotPenalised) {
  const NativeModel t = MakeTruth();
  NativeModel r_model = t;
  for (BasisBrdf& b : r_model.materials->bases) {
    b.diffuse *= 0.5;
    for (Rgb& v : b.specular) v *= 0.5;
  }
  r_model.flash->intensity *= 2.0;
  const auto r = Evaluate(t, r_model, nullptr, FastOptions());
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_TRUE(r->heldout_psnr_db && r->novel_light_psnr_db && r->env_psnr_db);
  EXPECT_GE(*r->heldout_psnr_db, 60.0);
  EXPECT_GE(*r->novel_light_psnr_db, 60.0);
  EXPECT_GE(*r->env_psnr_db, 60.0);
  EXPECT_LT(*r->albedo_rmse_scaled, 1e-6);
  EXPECT_LT(*r->lobe_err_rel, 1e-6);
  EXPECT_NEAR((*r->albedo_scale)[0], 2.0, 1e-6);
}

// A result with an extra, unused basis (and its bases in another order) is matched one to one.
TEST(EvalTest, BasesAreMatchedOneToOne) {
  const NativeModel t = MakeTruth();
  NativeModel r_model = t;
  BasisBrdf unused;
  unused.diffuse = Rgb(0.9, 0.9, 0.9);
  unused.specular.assign(t.materials->model.num_bins, Rgb::Zero());
  // Order in R: blue, unused, red; weights follow.
  r_model.materials->bases = {t.materials->bases[1], unused, t.materials->bases[0]};
  const VertexProperty w_red = t.mesh->vertex_properties[0], w_blue = t.mesh->vertex_properties[1];
  r_model.mesh->vertex_properties = {{"w0", w_blue.values},
                                     {"w1", std::vector<float>(w_red.values.size(), 0.f)},
                                     {"w2", w_red.values}};
  const auto r = Evaluate(t, r_model, nullptr, FastOptions());
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->bases_result, 3);
  EXPECT_EQ(r->basis_match, (std::vector<int>{2, 0}));
  ASSERT_TRUE(r->lobe_err_rel && r->albedo_rmse && r->heldout_psnr_db);
  EXPECT_LT(*r->lobe_err_rel, 1e-9);
  EXPECT_LT(*r->albedo_rmse, 1e-7);
  EXPECT_GE(*r->heldout_psnr_db, 60.0);
}

TEST(EvalTest, PartsMissingFromTheResultGiveNull) {
  const NativeModel t = MakeTruth();
  NativeModel r_model;
  r_model.cameras = t.cameras;
  r_model.mesh = t.mesh;
  const auto r = Evaluate(t, r_model, nullptr, FastOptions());
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_TRUE(r->geo_mean_dist_rel.has_value());
  EXPECT_FALSE(r->albedo_rmse.has_value());
  EXPECT_FALSE(r->heldout_psnr_db.has_value());
  const nlohmann::json j = nlohmann::json::parse(ReportToJson(*r));
  EXPECT_TRUE(j["albedo_rmse"].is_null());
  EXPECT_TRUE(j["bases_result"].is_null());
  EXPECT_TRUE(j["env_psnr_db"].is_null());
}

TEST(EvalTest, MissingDirectoryIsNamed) {
  const std::string truth_dir = Write("missing_truth", MakeTruth());
  const std::string nowhere = (fs::path(testing::TempDir()) / "eval_test" / "no_such_dir").string();
  const auto r = EvaluateDirectories(truth_dir, nowhere, FastOptions());
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(r.status().message().find(nowhere), std::string::npos) << r.status();
  EXPECT_NE(r.status().message().find("--result"), std::string::npos) << r.status();
}

TEST(EvalTest, MalformedFileIsNamed) {
  const std::string truth_dir = Write("malformed_truth", MakeTruth());
  const std::string result_dir = Write("malformed_result", MakeTruth());
  std::ofstream(fs::path(result_dir) / "materials.json") << "{ not json";
  const auto r = EvaluateDirectories(truth_dir, result_dir, FastOptions());
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("materials.json"), std::string::npos) << r.status();
}

TEST(EvalTest, FewerThanThreeMatchingImagesIsAnError) {
  const NativeModel t = MakeTruth();
  NativeModel r_model = t;
  int k = 0;
  for (auto& [id, image] : r_model.cameras->images) {
    if (k++ >= 2) image.name = absl::StrCat("OTHER_", image.name);
  }
  const auto r = Evaluate(t, r_model, nullptr, FastOptions());
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(r.status().message().find("only 2 image"), std::string::npos) << r.status();
}

TEST(EvalOptionsTest, DisplayGreyMustBeAFraction) {
  EvalOptions options;
  options.display_grey = 0;
  EXPECT_NE(options.Check().message().find("display_grey"), std::string::npos);
}

TEST(EvalOptionsTest, CheckNamesTheBadField) {
  EvalOptions options;
  options.samples = 3;
  const absl::Status s = options.Check();
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("EvalOptions.samples"), std::string::npos) << s;
}

}  // namespace
}  // namespace svbrdf::common

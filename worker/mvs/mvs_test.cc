#include "worker/mvs/mvs.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <type_traits>

namespace svbrdf::worker {
namespace {

TEST(MvsOptionsTest, DefaultsAreValidAndBadFieldsAreNamed) {
  EXPECT_TRUE(MvsOptions().Check().ok());
  MvsOptions options;
  options.iterations = 0;
  EXPECT_NE(options.Check().message().find("mvs.iterations"), std::string::npos);
  options = MvsOptions();
  options.use_colmap_cuda = "maybe";
  EXPECT_NE(options.Check().message().find("use_colmap_cuda"), std::string::npos);
  options = MvsOptions();
  options.patch_step_px = options.patch_radius_px + 1;
  EXPECT_FALSE(options.Check().ok());
  options = MvsOptions();
  options.poisson_point_weight = -1;
  EXPECT_NE(options.Check().message().find("poisson_point_weight"), std::string::npos);
  options = MvsOptions();
  options.free_space_margin = 0;
  EXPECT_NE(options.Check().message().find("free_space_margin"), std::string::npos);
  options = MvsOptions();
  options.free_space_min_views = -1;
  EXPECT_NE(options.Check().message().find("free_space_min_views"), std::string::npos);
}

TEST(MvsOptionsTest, VisitFieldsReachesEveryConfigurableField) {
  MvsOptions options;
  int count = 0;
  bool saw_poisson_threads = false;
  options.VisitFields([&](const char* name, auto& field, const char* help) {
    ++count;
    EXPECT_GT(std::string(help).size(), 5u) << name;
    if (std::string(name) == "poisson_num_threads") {
      if constexpr (std::is_same_v<std::decay_t<decltype(field)>, int>) field = 2;
      saw_poisson_threads = true;
    }
  });
  EXPECT_TRUE(saw_poisson_threads);
  EXPECT_EQ(options.poisson_num_threads, 2);
  EXPECT_EQ(count, 34);  // every field of MvsOptions: a new field needs a line in VisitFields
}

TEST(MeshPointCloudTest, AnEmptyCloudIsAnErrorAndNeverReachesColmap) {
  // colmap poisson_mesher segfaults on an empty cloud (docs/DESIGN.md, "Dependencies"). A colmap
  // that cannot exist proves that nothing is run: running it would fail differently.
  MvsOptions options;
  options.colmap = "/nonexistent/colmap";
  const std::string dir =
      (std::filesystem::temp_directory_path() / "mvs_test_empty_cloud").string();
  std::filesystem::create_directories(dir);
  absl::StatusOr<common::Mesh> mesh = MeshPointCloud(options, {{}, 0.01, dir + "/fused.ply", dir},
                                                     common::Progress(), nullptr, nullptr);
  EXPECT_EQ(mesh.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(mesh.status().message().find("no points"), std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(dir + "/fused.ply"));
  std::filesystem::remove_all(dir);
}

TEST(MeshPointCloudTest, PassesThreadsDepthAndTrimToColmap) {
  // Without --PoissonMeshing.num_threads colmap takes every core, and its spinning OpenMP threads
  // starved on a busy 2-core box (600 s timeout). A fake colmap records its arguments.
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / "mvs_test_poisson_args";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const std::string fake = (dir / "colmap").string();
  {
    std::ofstream script(fake);
    script << "#!/bin/sh\necho \"$@\" > " << (dir / "args.txt").string() << "\nexit 3\n";
  }
  std::filesystem::permissions(fake, std::filesystem::perms::owner_all);
  MvsOptions options;
  options.colmap = fake;
  options.poisson_num_threads = 1;
  options.poisson_depth = 7;
  std::vector<FusedPoint> points(1);
  absl::StatusOr<common::Mesh> mesh =
      MeshPointCloud(options, {points, 0.01, (dir / "fused.ply").string(), dir.string()},
                     common::Progress(), nullptr, nullptr);
  EXPECT_EQ(mesh.status().code(), absl::StatusCode::kInternal);
  EXPECT_NE(mesh.status().message().find("exit 3"), std::string::npos) << mesh.status();
  std::ifstream in(dir / "args.txt");
  std::stringstream args;
  args << in.rdbuf();
  EXPECT_NE(args.str().find("--PoissonMeshing.num_threads 1"), std::string::npos) << args.str();
  EXPECT_NE(args.str().find("--PoissonMeshing.depth 7"), std::string::npos) << args.str();
  EXPECT_NE(args.str().find("--PoissonMeshing.trim 5"), std::string::npos) << args.str();
  std::filesystem::remove_all(dir);
}

// An open surface (a half sphere, as an object's top or a bowl) wound against its points' normals
// is turned to face them, one wound with them is left alone; a signed volume cannot tell either.
TEST(OrientLikePointsTest, FollowsThePointsOnAnOpenSurface) {
  common::Mesh half;
  const int rings = 12, segments = 24;
  for (int r = 0; r <= rings; ++r) {
    const double theta = 0.5 * M_PI * r / rings;  // from the pole to the equator
    for (int s = 0; s < segments; ++s) {
      const double phi = 2 * M_PI * s / segments;
      half.positions.emplace_back(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi),
                                  std::cos(theta));
    }
  }
  for (int r = 0; r < rings; ++r) {
    for (int s = 0; s < segments; ++s) {
      const int a = r * segments + s, b = r * segments + (s + 1) % segments;
      const int c = a + segments, d = b + segments;
      half.triangles.emplace_back(a, c, d);  // outward (counter-clockwise seen from outside)
      half.triangles.emplace_back(a, d, b);
    }
  }
  // The points: the surface's vertices, normals outward (where the cameras were).
  std::vector<FusedPoint> points;
  for (const Eigen::Vector3d& p : half.positions) {
    FusedPoint point;
    point.position = p.cast<float>();
    point.normal = p.normalized().cast<float>();
    points.push_back(point);
  }
  const auto outward_fraction = [](const common::Mesh& mesh) {
    const std::vector<Eigen::Vector3d> normals = common::ComputeVertexNormals(mesh);
    int outward = 0;
    for (size_t v = 0; v < normals.size(); ++v) outward += normals[v].dot(mesh.positions[v]) > 0;
    return static_cast<double>(outward) / normals.size();
  };
  common::Mesh right = half;
  EXPECT_FALSE(OrientLikePoints(points, 0.3, &right));
  EXPECT_EQ(right.triangles, half.triangles);
  EXPECT_GT(outward_fraction(right), 0.99);
  common::Mesh reversed = half;
  for (Eigen::Vector3i& t : reversed.triangles) std::swap(t[1], t[2]);
  EXPECT_LT(outward_fraction(reversed), 0.01);
  EXPECT_TRUE(OrientLikePoints(points, 0.3, &reversed));
  EXPECT_GT(outward_fraction(reversed), 0.99);
  // Seen from inside (a bowl photographed from above its rim): the points' normals decide.
  for (FusedPoint& p : points) p.normal = -p.normal;
  common::Mesh bowl = half;
  EXPECT_TRUE(OrientLikePoints(points, 0.3, &bowl));
  EXPECT_LT(outward_fraction(bowl), 0.01);
}

TEST(RunMvsTest, RejectsAMissingModelAndTooFewImages) {
  common::CancelToken cancel;
  MvsInput input;
  EXPECT_EQ(RunMvs(MvsOptions(), input, "/tmp/mvs_test_ws", {}, cancel).status().code(),
            absl::StatusCode::kInvalidArgument);
  common::SparseModel model;
  model.cameras[1] = common::Camera::Pinhole(1, 64, 48, 50);
  common::Image image;
  image.image_id = 1;
  image.camera_id = 1;
  image.name = "IMG_0001.jpg";
  model.images[1] = image;
  input.model = &model;
  input.image_paths["IMG_0001.jpg"] = "/nonexistent.jpg";
  absl::StatusOr<MvsResult> result = RunMvs(MvsOptions(), input, "/tmp/mvs_test_ws", {}, cancel);
  EXPECT_EQ(result.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(result.status().message().find("at least 2"), std::string::npos);
  std::filesystem::remove_all("/tmp/mvs_test_ws");
}

TEST(MeshFromSparsePointsTest, TooFewPointsIsAnError) {
  common::SparseModel model;
  MvsOptions options;
  options.colmap = "/nonexistent/colmap";
  EXPECT_EQ(MeshFromSparsePoints(options, model, "/tmp/mvs_test_sparse").status().code(),
            absl::StatusCode::kFailedPrecondition);
  std::filesystem::remove_all("/tmp/mvs_test_sparse");
}

}  // namespace
}  // namespace svbrdf::worker

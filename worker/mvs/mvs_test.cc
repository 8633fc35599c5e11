#include "worker/mvs/mvs.h"

#include <gtest/gtest.h>

#include <filesystem>

namespace svbrdf::worker {
namespace {

TEST(MvsOptionsTest, DefaultsAreValidAndBadFieldsAreNamed) {
  EXPECT_TRUE(MvsOptions().Check().ok());
  MvsOptions options;
  options.iterations = 0;
  EXPECT_NE(options.Check().message().find("MvsOptions.iterations"), std::string::npos);
  options = MvsOptions();
  options.use_colmap_cuda = "maybe";
  EXPECT_NE(options.Check().message().find("use_colmap_cuda"), std::string::npos);
  options = MvsOptions();
  options.patch_step_px = options.patch_radius_px + 1;
  EXPECT_FALSE(options.Check().ok());
}

TEST(MeshPointCloudTest, AnEmptyCloudIsAnErrorAndNeverReachesColmap) {
  // colmap poisson_mesher segfaults on an empty cloud (ARCHITECTURE section 7). A colmap that
  // cannot exist proves that nothing is run: running it would fail differently.
  MvsOptions options;
  options.colmap = "/nonexistent/colmap";
  const std::string dir =
      (std::filesystem::temp_directory_path() / "mvs_test_empty_cloud").string();
  std::filesystem::create_directories(dir);
  absl::StatusOr<common::Mesh> mesh = MeshPointCloud(options, {}, 0.01, dir + "/fused.ply", dir,
                                                     common::Progress(), nullptr, nullptr);
  EXPECT_EQ(mesh.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(mesh.status().message().find("no points"), std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(dir + "/fused.ply"));
  std::filesystem::remove_all(dir);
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

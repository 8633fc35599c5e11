// Fast tests of the options/config, the report and the driver (no COLMAP: --cameras and --mesh
// replace SfM and MVS here; the real stages run in tests/pipeline).
#include "worker/pipeline/pipeline.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>

#include "common/formats/colmap_model.h"
#include "common/image/image_io.h"
#include "common/mesh/ply.h"

namespace svbrdf::worker {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

json ReadJson(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return json::parse(text.str());
}

TEST(PipelineOptionsTest, ListsEveryStageField) {
  PipelineOptions options;
  std::vector<OptionField> fields = ListOptions(&options);
  std::set<std::string> keys;
  for (const OptionField& f : fields) {
    keys.insert(f.key);
    EXPECT_FALSE(f.help.empty()) << f.key;
  }
  EXPECT_TRUE(keys.count("ingest.min_photos"));
  EXPECT_TRUE(keys.count("ingest.max_megapixels"));
  EXPECT_TRUE(keys.count("sfm.num_threads"));
  EXPECT_TRUE(keys.count("sfm.exhaustive_max_photos"));
  for (const OptionField& f : fields) {
    if (f.key == "ingest.min_photos") {
      EXPECT_EQ(f.DefaultText(), "8");
    }
    if (f.key == "sfm.use_exif_focal_prior") {
      EXPECT_EQ(f.DefaultText(), "true");
    }
  }
}

TEST(PipelineOptionsTest, ConfigAppliesAndNamesBadKeys) {
  PipelineOptions options;
  ASSERT_TRUE(ApplyConfigJson(R"({"ingest": {"min_photos": 5, "max_megapixels": 50},
                                  "sfm": {"colmap_binary": "/opt/colmap", "retry_unregistered": false}})",
                              "test.json", &options)
                  .ok());
  EXPECT_EQ(options.ingest.min_photos, 5);
  EXPECT_EQ(options.ingest.max_megapixels, 50);
  EXPECT_EQ(options.sfm.colmap_binary, "/opt/colmap");
  EXPECT_FALSE(options.sfm.retry_unregistered);
  EXPECT_EQ(options.sfm.num_threads, SfmOptions{}.num_threads);  // untouched

  absl::Status status = ApplyConfigJson(R"({"ingest": {"min_foto": 5}})", "test.json", &options);
  EXPECT_NE(status.message().find("unknown option \"ingest.min_foto\""), std::string::npos)
      << status;
  status = ApplyConfigJson(R"({"ingest": {"min_photos": "many"}})", "test.json", &options);
  EXPECT_NE(status.message().find("\"ingest.min_photos\" must be an integer"), std::string::npos)
      << status;
  status = ApplyConfigJson("{not json", "test.json", &options);
  EXPECT_NE(status.message().find("test.json: not valid JSON"), std::string::npos) << status;
  EXPECT_EQ(ApplyConfigFile("/no/such/config.json", &options).code(), absl::StatusCode::kNotFound);

  // Round trip through OptionsToJson.
  PipelineOptions again;
  ASSERT_TRUE(ApplyConfigJson(OptionsToJson(options), "dump", &again).ok());
  EXPECT_EQ(again.ingest.min_photos, 5);
  EXPECT_EQ(again.sfm.colmap_binary, "/opt/colmap");
}

TEST(PipelineOptionsTest, StageNames) {
  EXPECT_EQ(*PipelineStageFromName("sfm"), Stage::kSfm);
  EXPECT_EQ(StageName(Stage::kMvs), "mvs");
  EXPECT_NE(PipelineStageFromName("poisson").status().message().find("ingest, sfm, mvs, svbrdf"),
            std::string::npos);
  // The agent's own stages are not the pipeline's: --stop-after cannot name them.
  EXPECT_FALSE(PipelineStageFromName("upload").ok());
  EXPECT_FALSE(PipelineStageFromName("fetch").ok());
}

class PipelineTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() /
            ("pipeline_test_" +
             std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(root_);
    fs::create_directories(root_ / "photos");
    inputs_.photos_dir = (root_ / "photos").string();
    inputs_.out_dir = (root_ / "out").string();
  }
  void TearDown() override { fs::remove_all(root_); }

  void WritePhotos(int count) {
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> u(0.05f, 0.9f);
    for (int i = 0; i < count; ++i) {
      common::FloatImage image = common::FloatImage::Filled(256, 200, 3);
      for (float& v : image.pixels) v = u(rng);
      common::WriteOptions write;
      write.exif = common::ExifData{};
      write.exif->exposure_time_s = 0.01;
      write.exif->f_number = 2;
      write.exif->iso = 100;
      ASSERT_TRUE(common::WriteImage((root_ / "photos" / Name(i)).string(), image, write).ok());
    }
  }
  static std::string Name(int i) { return "IMG_" + std::to_string(1000 + i) + ".jpg"; }

  fs::path root_;
  PipelineInputs inputs_;
  PipelineOptions options_;
};

TEST_F(PipelineTest, StopAfterIngestWritesTheReport) {
  WritePhotos(8);
  std::ofstream(root_ / "photos" / "empty.jpg").close();
  inputs_.stop_after = Stage::kIngest;
  Report report;
  ASSERT_TRUE(RunPipeline(options_, inputs_, {}, {}, &report).ok());
  const json j = ReadJson(root_ / "out" / "report.json");
  EXPECT_EQ(j["status"], "ok");
  EXPECT_EQ(j["ingest"]["accepted"], 8);
  EXPECT_EQ(j["ingest"]["files"], 9);
  EXPECT_GE(j["ingest"]["seconds"].get<double>(), 0.0);
  EXPECT_GT(j["ingest"]["peak_rss_mb"].get<double>(), 0.0);
  ASSERT_EQ(j["rejected"].size(), 1u);
  EXPECT_EQ(j["rejected"][0]["name"], "empty.jpg");
  EXPECT_EQ(j["photos"].size(), 8u);
  EXPECT_NEAR(j["photos"][0]["exposure_scale"].get<double>(), 0.01 / 4, 1e-12);
  EXPECT_FALSE(j.contains("sfm"));
  EXPECT_TRUE(fs::exists(root_ / "out" / "sfm" / "images" / Name(0)));
}

TEST_F(PipelineTest, FailureStillWritesTheReport) {
  WritePhotos(3);
  Report report;
  absl::Status status = RunPipeline(options_, inputs_, {}, {}, &report);
  ASSERT_FALSE(status.ok());
  EXPECT_NE(status.message().find("ingest: only 3 usable photos"), std::string::npos) << status;
  const json j = ReadJson(root_ / "out" / "report.json");
  EXPECT_EQ(j["status"], "failed");
  EXPECT_EQ(j["failed_stage"], "ingest");
  EXPECT_EQ(j["ingest"]["status"], "failed");
  EXPECT_NE(j["error"].get<std::string>().find("only 3 usable photos"), std::string::npos);
}

TEST_F(PipelineTest, GivenCamerasAndMeshFillInit) {
  WritePhotos(9);
  // Known cameras for 8 of the 9 photos.
  common::SparseModel cameras;
  cameras.cameras[1] = common::Camera::Pinhole(1, 256, 200, 250);
  for (int i = 0; i < 8; ++i) {
    common::Image image;
    image.image_id = i + 1;
    image.camera_id = 1;
    image.name = Name(i);
    image.cam_from_world.translation = Eigen::Vector3d(0.1 * i, 0, 2);
    cameras.images[image.image_id] = image;
  }
  ASSERT_TRUE(common::WriteColmapText((root_ / "given").string(), cameras).ok());
  common::Mesh mesh;
  mesh.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  mesh.triangles = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  mesh.vertex_properties.push_back({"w0", {1, 1, 1, 1}});
  ASSERT_TRUE(common::WritePly((root_ / "mesh.ply").string(), mesh).ok());
  inputs_.cameras_dir = (root_ / "given").string();
  inputs_.mesh_path = (root_ / "mesh.ply").string();
  inputs_.stop_after = Stage::kMvs;
  absl::Status status = RunPipeline(options_, inputs_, {}, {});
  ASSERT_TRUE(status.ok()) << status;
  const json j = ReadJson(root_ / "out" / "report.json");
  EXPECT_EQ(j["sfm"]["source"], "given");
  EXPECT_EQ(j["sfm"]["registered"], 8);
  EXPECT_EQ(j["sfm"]["total"], 9);
  EXPECT_EQ(j["sfm"]["unregistered"], json::array({Name(8)}));
  EXPECT_EQ(j["mvs"]["status"], "given");
  EXPECT_EQ(j["mesh"]["vertices"], 4);
  EXPECT_EQ(j["mesh"]["source"], "given");
  absl::StatusOr<common::Mesh> init_mesh = common::ReadPly((root_ / "out/init/mesh.ply").string());
  ASSERT_TRUE(init_mesh.ok());
  EXPECT_EQ(init_mesh->NumTriangles(), 4u);
  EXPECT_EQ(init_mesh->normals.size(), 4u);           // computed: the input had none
  EXPECT_TRUE(init_mesh->vertex_properties.empty());  // no weights without materials
  EXPECT_TRUE(fs::exists(root_ / "out/init/sparse/images.txt"));
}

TEST_F(PipelineTest, CancelledBeforeStart) {
  WritePhotos(8);
  common::CancelToken cancel;
  cancel.Cancel();
  absl::Status status = RunPipeline(options_, inputs_, {}, cancel);
  EXPECT_EQ(status.code(), absl::StatusCode::kCancelled);
  EXPECT_EQ(ReadJson(root_ / "out" / "report.json")["status"], "cancelled");
}

}  // namespace
}  // namespace svbrdf::worker

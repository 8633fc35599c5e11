#include "worker/agent/lease_options.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <variant>

namespace svbrdf::worker {
namespace {

namespace fs = std::filesystem;

TEST(ApplyJobSpecTest, EmptySpecKeepsTheWorkersOptions) {
  PipelineOptions base;
  base.sfm.num_threads = 1;
  absl::StatusOr<JobConfig> config = ApplyJobSpec({}, base);
  ASSERT_TRUE(config.ok()) << config.status();
  EXPECT_EQ(config->options.sfm.num_threads, 1);
  EXPECT_EQ(config->stop_after, PipelineInputs{}.stop_after);
  EXPECT_TRUE(config->notes.empty());
}

TEST(ApplyJobSpecTest, OverridesApplyAfterThePresetAndStopAfterIsTakenOut) {
  JobSpec spec;
  spec.preset = "fast";
  spec.overrides_json =
      R"({"sfm": {"max_image_size_px": 1000}, "pipeline": {"stop_after": "sfm"}})";
  absl::StatusOr<JobConfig> config = ApplyJobSpec(spec, PipelineOptions{});
  ASSERT_TRUE(config.ok()) << config.status();
  EXPECT_EQ(config->options.sfm.max_image_size_px, 1000);  // override beats preset
  EXPECT_EQ(config->options.sfm.max_num_features, 4096);   // from the preset
  EXPECT_EQ(config->stop_after, Stage::kSfm);
  EXPECT_EQ(config->options.mvs.max_image_size_px, 320);
}

TEST(ApplyJobSpecTest, MvsOverridesReachTheMvsStage) {
  JobSpec spec;
  spec.overrides_json = R"({"mvs": {"max_image_size_px": 200}})";
  absl::StatusOr<JobConfig> config = ApplyJobSpec(spec, PipelineOptions{});
  ASSERT_TRUE(config.ok()) << config.status();
  EXPECT_EQ(config->options.mvs.max_image_size_px, 200);
}

TEST(ApplyJobSpecTest, AFlashCalibrationIsCheckedAndKept) {
  JobSpec spec;
  spec.flash_json = R"({"intensity": [3, 3, 3], "falloff_exponent": 2})";
  const absl::StatusOr<JobConfig> config = ApplyJobSpec(spec, {});
  ASSERT_TRUE(config.ok()) << config.status();
  EXPECT_EQ(config->flash_json, spec.flash_json);
  spec.flash_json = R"({"falloff_exponent": -1})";
  const absl::Status bad = ApplyJobSpec(spec, {}).status();
  EXPECT_EQ(bad.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(bad.message().find("flash_json"), std::string::npos) << bad;
  EXPECT_NE(bad.message().find("falloff_exponent must be >= 0"), std::string::npos) << bad;
  spec.flash_json = "{";
  EXPECT_NE(ApplyJobSpec(spec, {}).status().message().find("not valid JSON"), std::string::npos);
}

TEST(ApplyJobSpecTest, BadInputNamesTheProblem) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {R"({"sfm": )", "not valid JSON"},
      {R"([1, 2])", "must be a JSON object"},
      {R"({"sfm": {"no_such_option": 1}})", "sfm.no_such_option"},
      {R"({"sfm": {"max_num_features": "many"}})", "must be an integer"},
      {R"({"pipeline": {"stop_after": "poisson"}})", "unknown stage"},
      {R"({"pipeline": {"resume": true}})", "pipeline.resume"},
      {R"({"svbrdf": {"num_bases": 20}})", "num_bases"},  // the stage's Check()
      // The worker machine's own settings: never a job's (a job could run any program).
      {R"({"sfm": {"colmap_binary": "/bin/sh"}})",
       "sfm.colmap_binary\" is a setting of the worker"},
      {R"({"sfm": {"num_threads": 64}})", "sfm.num_threads"},
      {R"({"mvs": {"poisson_timeout_s": 0}})", "mvs.poisson_timeout_s"},
      {R"({"mvs": {"colmap": "/tmp/x"}})", "mvs.colmap"},
      {R"({"no_stage": {}})", "unknown section \"no_stage\""},
      {R"({"svbrdf": {"geometry_rounds": 4294967298}})", "an integer (32 bits)"},
  };
  for (const auto& [overrides, expected] : cases) {
    JobSpec spec;
    spec.overrides_json = overrides;
    absl::StatusOr<JobConfig> config = ApplyJobSpec(spec, PipelineOptions{});
    ASSERT_FALSE(config.ok()) << overrides;
    EXPECT_EQ(config.status().code(), absl::StatusCode::kInvalidArgument) << overrides;
    EXPECT_NE(config.status().message().find(expected), std::string::npos)
        << overrides << " -> " << config.status().message();
  }
  JobSpec preset;
  preset.preset = "turbo";
  EXPECT_EQ(ApplyJobSpec(preset, PipelineOptions{}).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(ApplyJobSpecTest, SvbrdfSettingsReachTheSvbrdfStageOrGiveANote) {
  JobSpec spec;
  spec.basis_count = 3;
  spec.max_iterations = 7;
  spec.test_fraction = 0.2;
  absl::StatusOr<JobConfig> config = ApplyJobSpec(spec, PipelineOptions{});
  ASSERT_TRUE(config.ok()) << config.status();
  std::map<std::string, std::string> values;
  for (const OptionField& f : ListOptions(&config->options)) values[f.key] = f.DefaultText();
  if (values.count("svbrdf.num_bases")) {
    EXPECT_EQ(values["svbrdf.num_bases"], "3");
    EXPECT_EQ(values["svbrdf.max_iterations"], "7");
    EXPECT_EQ(values["svbrdf.test_fraction"], "0.2");
    EXPECT_TRUE(config->notes.empty());
  } else {
    ASSERT_EQ(config->notes.size(), 3u);
    EXPECT_NE(config->notes[0].find("basis_count=3"), std::string::npos);
  }
}

// A text option either names a program or a machine capability (the worker's own) or is one of
// a job's choices that Check() holds to a fixed form. A new one must be added to
// kWorkerOnlyOptions or here, shown to refuse anything else.
TEST(IsWorkerOnlyOptionTest, EveryTextOptionIsTheWorkersOrChecked) {
  const std::vector<std::string> job_choices = {"sfm.camera_model", "mvs.object_region"};
  PipelineOptions options;
  int text_options = 0;
  for (const OptionField& f : ListOptions(&options)) {
    if (!std::holds_alternative<std::string*>(f.field)) continue;
    ++text_options;
    if (std::find(job_choices.begin(), job_choices.end(), f.key) != job_choices.end()) {
      EXPECT_FALSE(IsWorkerOnlyOption(f.key)) << f.key;
      std::string* field = std::get<std::string*>(f.field);
      const std::string kept = *field;
      *field = "/bin/sh -c id";
      EXPECT_EQ(options.Check().code(), absl::StatusCode::kInvalidArgument) << f.key;
      *field = kept;
      EXPECT_TRUE(options.Check().ok()) << f.key;
      continue;
    }
    EXPECT_TRUE(IsWorkerOnlyOption(f.key)) << f.key;
  }
  EXPECT_GE(text_options, 2);
  EXPECT_FALSE(IsWorkerOnlyOption("svbrdf.num_bases"));
  EXPECT_FALSE(IsWorkerOnlyOption("sfm.max_image_size_px"));
}

TEST(IsTransientTransferFaultTest, ServerAndNetworkFaultsAreRetriedBadRequestsAreNot) {
  EXPECT_TRUE(IsTransientTransferFault(absl::StatusCode::kInternal));
  EXPECT_TRUE(IsTransientTransferFault(absl::StatusCode::kResourceExhausted));
  EXPECT_TRUE(IsTransientTransferFault(absl::StatusCode::kUnavailable));
  EXPECT_TRUE(IsTransientTransferFault(absl::StatusCode::kDeadlineExceeded));
  EXPECT_FALSE(IsTransientTransferFault(absl::StatusCode::kInvalidArgument));
  EXPECT_FALSE(IsTransientTransferFault(absl::StatusCode::kFailedPrecondition));
  EXPECT_FALSE(IsTransientTransferFault(absl::StatusCode::kNotFound));
  EXPECT_FALSE(IsTransientTransferFault(absl::StatusCode::kUnimplemented));
  EXPECT_FALSE(IsTransientTransferFault(absl::StatusCode::kOk));
  EXPECT_FALSE(IsTransientTransferFault(absl::StatusCode::kCancelled));
}

TEST(DiskNearlyFullTest, ComparesTheFreeSpace) {
  EXPECT_FALSE(DiskNearlyFull(testing::TempDir(), 1));
  EXPECT_TRUE(DiskNearlyFull(testing::TempDir(), int64_t{1} << 62));
  EXPECT_FALSE(DiskNearlyFull("/no/such/dir", int64_t{1} << 62));  // cannot tell
}

TEST(WithoutWorkerPathsTest, LeavesTheNamesInsideTheJob) {
  const std::string reason =
      "ingest: cannot read /tmp/svbrdf-worker.w1/12-1/photos/a.jpg; see /tmp/svbrdf-worker.w1/"
      "12-1/out/sfm/mapper.log (in /tmp/svbrdf-worker.w1/12-1)";
  EXPECT_EQ(WithoutWorkerPaths(reason, {"/tmp/svbrdf-worker.w1", "/tmp/svbrdf-worker.w1/12-1/"}),
            "ingest: cannot read photos/a.jpg; see out/sfm/mapper.log (in .)");
  EXPECT_EQ(WithoutWorkerPaths("/tmp/svbrdf-worker.w1/other", {"/tmp/svbrdf-worker.w1"}), "other");
  EXPECT_EQ(WithoutWorkerPaths("no paths", {"", "/"}), "no paths");
}

TEST(ListResultFilesTest, SkipsWorkFoldersAndPutsTheReportLast) {
  const fs::path out = fs::path(testing::TempDir()) / "list_result_files";
  fs::remove_all(out);
  for (const char* dir : {"init/sparse", "sfm/images", "mvs", "renders"}) {
    fs::create_directories(out / dir);
  }
  for (const char* file :
       {"report.json", "init/mesh.ply", "init/sparse/cameras.txt", "sfm/database.db",
        "sfm/images/a.jpg", "mvs/fused.ply", "renders/novel_000.png", "model.glb"}) {
    std::ofstream(out / file) << "x";
  }
  fs::create_symlink(out / "model.glb", out / "link.glb");
  absl::StatusOr<std::vector<ResultFile>> files = ListResultFiles(out.string(), {"sfm", "mvs"});
  ASSERT_TRUE(files.ok()) << files.status();
  std::vector<std::string> names;
  for (const ResultFile& f : *files) names.push_back(f.name);
  EXPECT_EQ(names, (std::vector<std::string>{"init/mesh.ply", "init/sparse/cameras.txt",
                                             "model.glb", "renders/novel_000.png", "report.json"}));
  EXPECT_EQ((*files)[0].media_type, "application/x-ply");
  EXPECT_EQ((*files)[0].size_bytes, 1);
  EXPECT_EQ(files->back().media_type, "application/json");
  EXPECT_EQ(ListResultFiles((out / "missing").string(), {}).status().code(),
            absl::StatusCode::kNotFound);
}

TEST(MediaTypeForTest, ByExtension) {
  EXPECT_EQ(MediaTypeFor("model.glb"), "model/gltf-binary");
  EXPECT_EQ(MediaTypeFor("obj/model.OBJ"), "model/obj");
  EXPECT_EQ(MediaTypeFor("renders/a.PNG"), "image/png");
  EXPECT_EQ(MediaTypeFor("init/sparse/cameras.txt"), "text/plain");
  EXPECT_EQ(MediaTypeFor("blob"), "application/octet-stream");
}

}  // namespace
}  // namespace svbrdf::worker

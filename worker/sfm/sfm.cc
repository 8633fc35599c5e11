#include "worker/sfm/sfm.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <regex>
#include <set>
#include <system_error>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "common/logging/logging.h"
#include "common/status/status_macros.h"
#include "common/subprocess/subprocess.h"

namespace svbrdf::worker {
namespace {

namespace fs = std::filesystem;

// Share of the stage's progress per step: features, matching, mapping.
constexpr double kFeatureShare = 0.15;
constexpr double kMatchingShare = 0.55;

struct Step {
  std::string name;  // "feature_extractor", also the log file's name
  std::vector<std::string> args;
  double timeout_s = 0;
  std::function<void(const std::string&)> on_line;
};

// Runs one COLMAP call; Internal/DeadlineExceeded/Cancelled/NotFound as RunSfm documents.
absl::StatusOr<double> RunColmap(const SfmOptions& options, const Step& step,
                                 const std::string& workspace_dir,
                                 const common::CancelToken& cancel) {
  common::SubprocessOptions sub;
  sub.argv = {options.colmap_binary, step.name};
  sub.argv.insert(sub.argv.end(), step.args.begin(), step.args.end());
  // COLMAP's own option resets glog's: without it every mapper run leaves a log file in $TMPDIR.
  sub.argv.insert(sub.argv.end(), {"--log_to_stderr", "1"});
  sub.env = common::kGlogToStderrEnv;
  sub.timeout_s = step.timeout_s;
  sub.log_path = (fs::path(workspace_dir) / (step.name + ".log")).string();
  sub.on_line = step.on_line;
  sub.cancel = &cancel;
  {
    std::ofstream log(sub.log_path, std::ios::app);
    log << "$ " << absl::StrJoin(sub.argv, " ") << "\n";
  }
  common::GetLogger("sfm")->debug("running {}", absl::StrJoin(sub.argv, " "));
  absl::StatusOr<common::SubprocessResult> result = common::RunSubprocess(sub);
  if (!result.ok()) {
    return absl::NotFoundError(absl::StrCat(
        "cannot run ", options.colmap_binary, " ", step.name, ": ", result.status().message(),
        "; install COLMAP (deploy/install-deps.sh) or set sfm.colmap_binary"));
  }
  if (result->cancelled) return absl::CancelledError(absl::StrCat("sfm ", step.name, " cancelled"));
  if (result->timed_out) {
    // A busy machine is one cause: another attempt may finish in time.
    return common::MarkRetryable(absl::DeadlineExceededError(absl::StrFormat(
        "colmap %s took longer than its limit of %.0f s and was stopped; use fewer or smaller "
        "photos, or raise sfm.%s",
        step.name, step.timeout_s,
        step.name == "mapper"              ? "mapper_timeout_s"
        : step.name == "feature_extractor" ? "feature_timeout_s"
                                           : "matching_timeout_s")));
  }
  if (!result->Succeeded()) {
    absl::Status failed = absl::InternalError(
        absl::StrCat("colmap ", step.name, " failed (",
                     result->term_signal ? absl::StrCat("signal ", result->term_signal)
                                         : absl::StrCat("exit code ", result->exit_code),
                     result->KilledFromOutside() ? ", killed: out of memory?" : "", "); see ",
                     sub.log_path, ". Last lines:\n", result->TailText()));
    return result->KilledFromOutside() ? common::MarkRetryable(failed) : failed;
  }
  return result->seconds;
}

// How far apart neighbouring photos may be, measured on rodin-a (a dark bronze, DSLR): every
// photo of it (5 degrees apart) registered 85 of 86, every 2nd (10 degrees) 31 of 43, every 3rd
// (15 degrees) 16 of 29, every 4th (20 degrees) none of 22 (docs/ACCURACY.md).
constexpr char kCaptureDensity[] =
    "neighbouring photos about 5 degrees apart (72 to a full circle) register; at 10 degrees a "
    "real bronze lost 28% of its photos, at 15 degrees 45%, at 20 degrees all";

std::string PhotographerMessage(int registered, int total) {
  return absl::StrCat("only ", registered, " of ", total,
                      " photos could be matched: take photos with more overlap (about 70%) and "
                      "more texture (a plain, shiny or dark object gives SfM nothing to match; "
                      "put it on a patterned surface); ",
                      kCaptureDensity);
}

// Fills the derived figures of `result` from result->model and `photos`.
void Summarise(const IngestResult& photos, SfmResult* result) {
  result->registered = static_cast<int>(result->model.images.size());
  result->total = static_cast<int>(photos.photos.size());
  result->points = static_cast<int>(result->model.points3d.size());
  result->reproj_err_px = MeanReprojectionError(result->model);
  result->unregistered.clear();
  for (const IngestedPhoto& photo : photos.photos) {
    if (result->model.FindImageByName(photo.name) == nullptr) {
      result->unregistered.push_back(photo.name);
    }
  }
  std::sort(result->unregistered.begin(), result->unregistered.end());
}

absl::Status CheckEnough(const SfmOptions& options, const SfmResult& result) {
  const int needed =
      std::max(options.min_registered,
               static_cast<int>(std::ceil(options.min_registered_fraction * result.total - 1e-9)));
  if (result.registered < needed) {
    return absl::FailedPreconditionError(PhotographerMessage(result.registered, result.total));
  }
  return absl::OkStatus();
}

// What every step of one RunSfm call shares; all of it outlives the call.
struct SfmRun {
  const SfmOptions& options;
  const IngestResult& photos;
  const std::string& workspace_dir;
  const common::Progress& progress;
  const common::CancelToken& cancel;
};

// The SfM workspace's files and folders.
struct SfmPaths {
  fs::path workspace;
  fs::path database;  // COLMAP's features and matches
  fs::path sparse;    // the mapper's models, one folder per attempt
  fs::path lists;     // the photo list of each camera group
};

// Step 4 (SfmOptions::refine_filter_factor): point_filtering at that many times the mean
// reprojection error, then bundle_adjuster, from `model_dir` to `out`; the result replaces
// result->model when it keeps every registered photo. A failure here is a warning: the mapper's
// model stands.
absl::Status RefineModel(const SfmRun& run, const fs::path& model_dir, const fs::path& out,
                         SfmResult* result) {
  const SfmOptions& options = run.options;
  const double threshold =
      std::min(options.max_reproj_error_px,
               options.refine_filter_factor * MeanReprojectionError(result->model));
  if (!(threshold > 0)) return absl::OkStatus();
  std::error_code error;
  fs::remove_all(out, error);
  const fs::path filtered = out / "filtered", adjusted = out / "adjusted";
  fs::create_directories(filtered, error);
  fs::create_directories(adjusted, error);
  run.progress.Report(common::Stage::kSfm, 1.0,
                      absl::StrFormat("refining: observations beyond %.2f px dropped, bundle "
                                      "adjustment",
                                      threshold));
  Step filter;
  filter.name = "point_filtering";
  filter.args = {"--input_path",    model_dir.string(),   "--output_path",
                 filtered.string(), "--max_reproj_error", absl::StrCat(threshold)};
  filter.timeout_s = options.mapper_timeout_s;
  Step adjust;
  adjust.name = "bundle_adjuster";
  adjust.args = {"--input_path",
                 filtered.string(),
                 "--output_path",
                 adjusted.string(),
                 "--BundleAdjustment.refine_principal_point",
                 "0",
                 "--BundleAdjustment.refine_extra_params",
                 "1"};
  adjust.timeout_s = options.mapper_timeout_s;
  std::string failure;
  for (const Step* step : {&filter, &adjust}) {
    absl::StatusOr<double> seconds = RunColmap(options, *step, run.workspace_dir, run.cancel);
    if (seconds.status().code() == absl::StatusCode::kCancelled) return seconds.status();
    if (!seconds.ok()) {
      failure = std::string(seconds.status().message());
      break;
    }
    result->mapper_seconds += *seconds;
  }
  if (failure.empty()) {
    absl::StatusOr<common::SparseModel> model = common::ReadColmapModel(adjusted.string());
    if (!model.ok()) {
      failure = absl::StrCat("its model is unreadable: ", model.status().message());
    } else if (model->images.size() != result->model.images.size()) {
      failure = absl::StrCat("it kept ", model->images.size(), " of ", result->model.images.size(),
                             " photos");
    } else {
      common::GetLogger("sfm")->info(
          "refined: observations beyond {:.2f} px dropped, {} -> {} points, reprojection error "
          "{:.3f} -> {:.3f} px",
          threshold, result->model.points3d.size(), model->points3d.size(),
          MeanReprojectionError(result->model), MeanReprojectionError(*model));
      result->model = *std::move(model);
      return absl::OkStatus();
    }
  }
  result->warnings.push_back(
      absl::StrCat("the SfM refinement (filtering at ", absl::StrFormat("%.2f", threshold),
                   " px, bundle adjustment) failed, the mapper's model is kept: ", failure));
  return absl::OkStatus();
}

// Empties the workspace of a previous run's database, models, lists and logs, and creates it.
absl::StatusOr<SfmPaths> PrepareWorkspace(const std::string& workspace_dir) {
  std::error_code error;
  SfmPaths paths;
  paths.workspace = fs::path(workspace_dir);
  const fs::path& workspace = paths.workspace;
  paths.database = workspace / "database.db";
  paths.sparse = workspace / "sparse";
  paths.lists = workspace / "image_lists";
  fs::create_directories(workspace, error);
  fs::remove(paths.database, error);
  fs::remove(workspace / "database.db-shm", error);
  fs::remove(workspace / "database.db-wal", error);
  fs::remove_all(paths.sparse, error);
  fs::remove_all(paths.lists, error);
  for (const char* step :
       {"feature_extractor", "exhaustive_matcher", "sequential_matcher", "mapper"}) {
    fs::remove(workspace / absl::StrCat(step, ".log"), error);
  }
  fs::create_directories(paths.sparse, error);
  fs::create_directories(paths.lists, error);
  if (error) {
    return absl::PermissionDeniedError(
        absl::StrCat("cannot create the SfM workspace ", workspace_dir, ": ", error.message()));
  }
  return paths;
}

// --ImageReader.camera_params for `model` with focal length f and the principal point at the
// image centre, distortion 0.
std::string InitialParams(const std::string& model, double f, const CameraGroup& group) {
  const double cx = group.width / 2.0, cy = group.height / 2.0;
  if (model == "SIMPLE_PINHOLE") return absl::StrFormat("%.6f,%.6f,%.6f", f, cx, cy);
  if (model == "SIMPLE_RADIAL") return absl::StrFormat("%.6f,%.6f,%.6f,0", f, cx, cy);
  if (model == "RADIAL") return absl::StrFormat("%.6f,%.6f,%.6f,0,0", f, cx, cy);
  return absl::StrFormat("%.6f,%.6f,%.6f,%.6f,0,0,0,0", f, f, cx, cy);  // OPENCV
}

// The SfmCamera entry of `group` before extraction: model and the prior COLMAP gets.
SfmCamera PlanCamera(const SfmOptions& options, const CameraGroup& group, int index) {
  SfmCamera camera;
  camera.group = index;
  const CameraModelChoice choice = ChooseCameraModel(options, group);
  camera.model = choice.model;
  camera.model_reason = choice.reason;
  camera.prior_focal_px = group.focal_px.value_or(0);
  camera.prior_source = FocalSourceName(group.focal_source);
  camera.prior_weak = group.focal_weak || !group.focal_px || !options.use_exif_focal_prior;
  return camera;
}

// 1. Features, one COLMAP camera per ingest group.
absl::Status ExtractFeatures(const SfmRun& run, const SfmPaths& paths, SfmResult* result) {
  const SfmOptions& options = run.options;
  const IngestResult& photos = run.photos;
  const int total = static_cast<int>(photos.photos.size());
  const std::string threads = absl::StrCat(options.num_threads);
  int extracted_before = 0;
  result->cameras.clear();
  result->cameras.reserve(photos.groups.size());  // `camera` below stays valid
  for (size_t g = 0; g < photos.groups.size(); ++g) {
    const CameraGroup& group = photos.groups[g];
    result->cameras.push_back(PlanCamera(options, group, static_cast<int>(g)));
    SfmCamera& camera = result->cameras.back();
    const fs::path list = paths.lists / absl::StrCat("group_", g, ".txt");
    {
      std::ofstream out(list);
      for (const std::string& name : group.members) out << name << "\n";
    }
    Step step;
    step.name = "feature_extractor";
    step.args = {"--database_path",
                 paths.database.string(),
                 "--image_path",
                 photos.images_dir,
                 "--image_list_path",
                 list.string(),
                 "--ImageReader.single_camera",
                 "1",
                 "--ImageReader.camera_model",
                 camera.model,
                 "--SiftExtraction.use_gpu",
                 "0",
                 "--SiftExtraction.num_threads",
                 threads,
                 "--SiftExtraction.max_image_size",
                 absl::StrCat(options.max_image_size_px),
                 "--SiftExtraction.max_num_features",
                 absl::StrCat(options.max_num_features)};
    if (!camera.prior_weak) {
      step.args.push_back("--ImageReader.camera_params");
      step.args.push_back(InitialParams(camera.model, camera.prior_focal_px, group));
    } else if (group.focal_weak && group.focal_px) {
      // No camera_params: COLMAP's EXIF reader tries its sensor database, else this factor.
      step.args.push_back("--ImageReader.default_focal_length_factor");
      step.args.push_back(
          absl::StrFormat("%.6f", *group.focal_px / std::max(group.width, group.height)));
    }
    step.timeout_s = options.feature_timeout_s;
    static const std::regex kProcessed(R"(Processed file \[(\d+)/(\d+)\])");
    static const std::regex kFocal(R"(Focal Length:\s+([0-9.]+)px( \(Prior\))?)");
    bool focal_seen = false;
    step.on_line = [&, before = extracted_before](const std::string& line) {
      std::smatch m;
      if (std::regex_search(line, m, kProcessed)) {
        const int done = before + std::stoi(m[1]);
        run.progress.Report(common::Stage::kSfm, kFeatureShare * done / total,
                            absl::StrCat("[", done, "/", total, "] features"));
      } else if (!focal_seen && camera.prior_weak && std::regex_search(line, m, kFocal)) {
        // What COLMAP started the group's shared camera from (its first photo).
        focal_seen = true;
        camera.prior_focal_px = std::stod(m[1]);
        if (m[2].matched) {
          camera.prior_source = "colmap_sensor_database";
          camera.prior_weak = false;
        }
      }
    };
    SVBRDF_ASSIGN_OR_RETURN(const double seconds,
                            RunColmap(options, step, run.workspace_dir, run.cancel));
    result->feature_seconds += seconds;
    extracted_before += static_cast<int>(group.members.size());
  }
  return absl::OkStatus();
}

// 2. Matching: exhaustive up to options.exhaustive_max_photos photos, else sequential.
absl::Status MatchFeatures(const SfmRun& run, const SfmPaths& paths, SfmResult* result) {
  const SfmOptions& options = run.options;
  const int total = static_cast<int>(run.photos.photos.size());
  Step step;
  const bool exhaustive = total <= options.exhaustive_max_photos;
  step.name = exhaustive ? "exhaustive_matcher" : "sequential_matcher";
  step.args = {"--database_path",
               paths.database.string(),
               "--SiftMatching.use_gpu",
               "0",
               "--SiftMatching.num_threads",
               absl::StrCat(options.num_threads)};
  if (!exhaustive) {
    step.args.insert(step.args.end(),
                     {"--SequentialMatching.overlap", absl::StrCat(options.sequential_overlap),
                      "--SequentialMatching.quadratic_overlap", "1",
                      "--SequentialMatching.loop_detection", "0"});
  }
  step.timeout_s = options.matching_timeout_s;
  static const std::regex kBlock(R"(Matching block \[(\d+)/(\d+), (\d+)/(\d+)\])");
  static const std::regex kImage(R"(Matching image \[(\d+)/(\d+)\])");
  step.on_line = [&](const std::string& line) {
    std::smatch m;
    double fraction = -1;
    if (std::regex_search(line, m, kBlock)) {
      const double a = std::stod(m[1]), na = std::stod(m[2]);
      const double b = std::stod(m[3]), nb = std::stod(m[4]);
      fraction = ((a - 1) * nb + b) / (na * nb);
    } else if (std::regex_search(line, m, kImage)) {
      fraction = std::stod(m[1]) / std::stod(m[2]);
    }
    if (fraction >= 0) {
      run.progress.Report(common::Stage::kSfm, kFeatureShare + kMatchingShare * fraction,
                          absl::StrFormat("matching %.0f%%", 100 * fraction));
    }
  };
  common::GetLogger("sfm")->info("{} matching of {} photos",
                                 exhaustive ? "exhaustive" : "sequential", total);
  SVBRDF_ASSIGN_OR_RETURN(result->matching_seconds,
                          RunColmap(options, step, run.workspace_dir, run.cancel));
  return absl::OkStatus();
}

// One mapper attempt's parameters: the looser retry halves the angle and the inliers.
struct MapperAttempt {
  double init_angle_deg;
  int abs_pose_min_inliers;
};

// The mapper call of one attempt, writing its models into `out`.
Step MapperStep(const SfmRun& run, const SfmPaths& paths, const fs::path& out,
                const MapperAttempt& attempt) {
  const SfmOptions& options = run.options;
  const int total = static_cast<int>(run.photos.photos.size());
  Step step;
  step.name = "mapper";
  step.args = {"--database_path", paths.database.string(), "--image_path", run.photos.images_dir,
               "--output_path", out.string(), "--Mapper.num_threads",
               absl::StrCat(options.num_threads), "--Mapper.init_min_tri_angle",
               absl::StrCat(attempt.init_angle_deg), "--Mapper.abs_pose_min_num_inliers",
               absl::StrCat(attempt.abs_pose_min_inliers), "--Mapper.min_model_size",
               absl::StrCat(std::min(10, std::max(3, total / 2))),
               "--Mapper.filter_max_reproj_error", absl::StrCat(options.max_reproj_error_px),
               // Per group through the camera model: pinhole models have no extra parameters.
               "--Mapper.ba_refine_extra_params", "1"};
  step.timeout_s = options.mapper_timeout_s;
  static const std::regex kRegistering(R"(Registering image #(\d+) \((\d+)\))");
  const common::Progress& progress = run.progress;
  step.on_line = [&progress, total](const std::string& line) {
    std::smatch m;
    if (std::regex_search(line, m, kRegistering)) {
      const int count = std::stoi(m[2]);
      progress.Report(common::ProgressEvent{
          common::Stage::kSfm,
          kFeatureShare + kMatchingShare +
              (1 - kFeatureShare - kMatchingShare) * std::min(1.0, 1.0 * count / total),
          absl::StrCat("[", count, "/", total, "] registering image #", std::string(m[1])),
          {{"registered", static_cast<double>(count)}}});
    }
  };
  return step;
}

// 3. Mapping, with one looser retry when photos stay unregistered. Keeps the largest model in
// result->model and returns its folder (empty when the mapper built none).
absl::StatusOr<fs::path> MapModels(const SfmRun& run, const SfmPaths& paths, SfmResult* result) {
  const SfmOptions& options = run.options;
  const int total = static_cast<int>(run.photos.photos.size());
  auto log = common::GetLogger("sfm");
  std::error_code error;
  std::vector<MapperAttempt> attempts = {{options.init_min_tri_angle_deg, 30}};
  if (options.retry_unregistered) attempts.push_back({options.init_min_tri_angle_deg / 2, 15});
  int best_registered = -1;
  int best_attempt_models = 0;  // how many models the attempt with the best one built
  fs::path best_dir;            // COLMAP's binary model of the best one
  for (size_t a = 0; a < attempts.size(); ++a) {
    const fs::path out = paths.sparse / absl::StrCat("attempt_", a);
    fs::create_directories(out, error);
    const Step step = MapperStep(run, paths, out, attempts[a]);
    absl::StatusOr<double> seconds = RunColmap(options, step, run.workspace_dir, run.cancel);
    if (seconds.status().code() == absl::StatusCode::kInternal) {
      // The mapper exits with an error when nothing can be reconstructed ("No images with
      // matches found in the database", "failed to create sparse model"): that is the photos'
      // fault, reported below as too few registered photos; the log keeps COLMAP's words.
      log->warn("{}", std::string(seconds.status().message()));
      break;
    }
    if (!seconds.ok()) return seconds.status();
    result->mapper_seconds += *seconds;

    // Keep the largest model of this attempt if it beats the best so far.
    int models = 0;
    for (const fs::directory_entry& entry : fs::directory_iterator(out, error)) {
      if (!entry.is_directory()) continue;
      absl::StatusOr<common::SparseModel> model = common::ReadColmapModel(entry.path().string());
      if (!model.ok()) {
        result->warnings.push_back(absl::StrCat("COLMAP model ", entry.path().string(),
                                                " unreadable: ", model.status().message()));
        continue;
      }
      ++models;
      const int registered = static_cast<int>(model->images.size());
      if (registered > best_registered) {
        best_registered = registered;
        best_dir = entry.path();
        result->model = *std::move(model);
        best_attempt_models = -1;  // this attempt holds the best: count its models
      }
    }
    if (best_attempt_models < 0) best_attempt_models = models;
    log->info("mapper attempt {} (init angle {} deg): {} model(s), best so far {}/{} registered",
              a + 1, attempts[a].init_angle_deg, models, std::max(0, best_registered), total);
    if (best_registered >= total) break;
    SVBRDF_RETURN_IF_ERROR(run.cancel.Check("sfm"));
  }
  result->num_models = best_attempt_models;
  return best_dir;
}

// What the model found per camera group: registered photos, focal length, distortion.
void DescribeCameras(const IngestResult& photos, SfmResult* result) {
  for (SfmCamera& camera : result->cameras) {
    camera.registered = 0;
    camera.focal_px = camera.k1 = camera.k2 = 0;
  }
  for (const auto& [id, image] : result->model.images) {
    const IngestedPhoto* photo = photos.Find(image.name);
    if (photo == nullptr || photo->group >= static_cast<int>(result->cameras.size())) continue;
    SfmCamera& camera = result->cameras[photo->group];
    ++camera.registered;
    const auto found = result->model.cameras.find(image.camera_id);
    if (found == result->model.cameras.end()) continue;
    const common::Camera& model_camera = found->second;
    camera.focal_px = model_camera.FocalLength();
    // The reader keeps SIMPLE_RADIAL (f, cx, cy, k) and turns RADIAL into OPENCV (k1 at 4).
    if (model_camera.model == common::CameraModel::kSimpleRadial) {
      camera.k1 = model_camera.params[3];
    } else if (model_camera.model == common::CameraModel::kOpenCV) {
      camera.k1 = model_camera.params[4];
      camera.k2 = model_camera.params[5];
    }
  }
  auto log = common::GetLogger("sfm");
  for (const SfmCamera& camera : result->cameras) {
    log->info(
        "camera group {}: {} ({}), prior {:.1f} px from {}{}, {} registered, f = {:.1f} px, k1 "
        "= {:.4f}, k2 = {:.4f}",
        camera.group, camera.model, camera.model_reason, camera.prior_focal_px, camera.prior_source,
        camera.prior_weak ? " (weak: estimated)" : "", camera.registered, camera.focal_px,
        camera.k1, camera.k2);
  }
}

// Warnings about separate models and unregistered photos.
void AddModelWarnings(int total, SfmResult* result) {
  if (result->num_models > 1) {
    result->warnings.push_back(absl::StrCat("COLMAP built ", result->num_models,
                                            " separate models (the photos do not form one "
                                            "connected capture); kept the largest, with ",
                                            result->registered, " photos"));
  }
  if (!result->unregistered.empty()) {
    // More than a tenth lost: the capture is too sparse (or the object too plain) somewhere.
    const bool many = 10 * result->unregistered.size() > static_cast<size_t>(total);
    result->warnings.push_back(absl::StrCat(
        result->unregistered.size(), " of ", total,
        " photos could not be registered and are not used: ",
        absl::StrJoin(result->unregistered, ", "),
        many
            ? absl::StrCat("; the parts of the object only they saw are missing: ", kCaptureDensity)
            : ""));
  }
}

}  // namespace

CameraModelChoice ChooseCameraModel(const SfmOptions& options, const CameraGroup& group) {
  if (options.camera_model != "auto") return {options.camera_model, "sfm.camera_model"};
  if (group.sensor_width_mm) {
    const double mm = *group.sensor_width_mm;
    if (mm >= options.distortion_min_sensor_mm) {
      return {"RADIAL", absl::StrFormat("sensor %.1f mm wide: a large-sensor camera", mm)};
    }
    return {"SIMPLE_PINHOLE",
            absl::StrFormat("sensor %.1f mm wide: phone-like, distortion corrected in camera", mm)};
  }
  if (group.focal_length_mm && *group.focal_length_mm >= options.distortion_min_focal_mm) {
    return {"RADIAL", absl::StrFormat("%.0f mm lens: a large-sensor camera (sensor size unknown)",
                                      *group.focal_length_mm)};
  }
  return {"SIMPLE_PINHOLE", "no sensor size or long lens in EXIF"};
}

absl::Status SfmOptions::Check() const {
  auto bad = [](const std::string& field, const std::string& rule, const std::string& value) {
    return absl::InvalidArgumentError(
        absl::StrCat("sfm.", field, " must be ", rule, ", got ", value));
  };
  if (colmap_binary.empty()) return bad("colmap_binary", "a program name or path", "\"\"");
  static const std::set<std::string> kModels = {"auto", "SIMPLE_PINHOLE", "SIMPLE_RADIAL", "RADIAL",
                                                "OPENCV"};
  if (kModels.count(camera_model) == 0) {
    return bad("camera_model", "auto, SIMPLE_PINHOLE, SIMPLE_RADIAL, RADIAL or OPENCV",
               absl::StrCat("\"", camera_model, "\""));
  }
  for (const auto& [field, value] :
       {std::pair{"distortion_min_sensor_mm", distortion_min_sensor_mm},
        {"distortion_min_focal_mm", distortion_min_focal_mm}}) {
    if (!(value > 0) || !std::isfinite(value)) return bad(field, "> 0", absl::StrCat(value));
  }
  if (num_threads == 0 || num_threads < -1) {
    return bad("num_threads", "-1 or >= 1", absl::StrCat(num_threads));
  }
  if (!(refine_filter_factor == 0 || refine_filter_factor >= 1)) {
    return bad("refine_filter_factor", "0 (off) or >= 1", absl::StrCat(refine_filter_factor));
  }
  if (max_image_size_px < 100) {
    return bad("max_image_size_px", ">= 100", absl::StrCat(max_image_size_px));
  }
  if (max_num_features < 100) {
    return bad("max_num_features", ">= 100", absl::StrCat(max_num_features));
  }
  if (exhaustive_max_photos < 0) {
    return bad("exhaustive_max_photos", ">= 0", absl::StrCat(exhaustive_max_photos));
  }
  if (sequential_overlap < 1) {
    return bad("sequential_overlap", ">= 1", absl::StrCat(sequential_overlap));
  }
  if (!(init_min_tri_angle_deg > 0 && init_min_tri_angle_deg < 90)) {
    return bad("init_min_tri_angle_deg", "in (0, 90)", absl::StrCat(init_min_tri_angle_deg));
  }
  if (!(max_reproj_error_px > 0) || !std::isfinite(max_reproj_error_px)) {
    return bad("max_reproj_error_px", "> 0", absl::StrCat(max_reproj_error_px));
  }
  for (const auto& [field, value] : {std::pair{"feature_timeout_s", feature_timeout_s},
                                     {"matching_timeout_s", matching_timeout_s},
                                     {"mapper_timeout_s", mapper_timeout_s}}) {
    if (!(value >= 0) || !std::isfinite(value)) {
      return bad(field, ">= 0 (0 = no limit)", absl::StrCat(value));
    }
  }
  if (!(min_registered_fraction >= 0 && min_registered_fraction <= 1)) {
    return bad("min_registered_fraction", "in [0, 1]", absl::StrCat(min_registered_fraction));
  }
  if (min_registered < 2) return bad("min_registered", ">= 2", absl::StrCat(min_registered));
  return absl::OkStatus();
}

double MeanReprojectionError(const common::SparseModel& model) {
  double sum = 0;
  double count = 0;
  for (const common::Point3D& point : model.points3d) {
    sum += point.error * static_cast<double>(point.track.size());
    count += static_cast<double>(point.track.size());
  }
  return count > 0 ? sum / count : 0.0;
}

absl::StatusOr<SfmResult> RunSfm(const SfmOptions& options, const IngestResult& photos,
                                 const std::string& workspace_dir, const common::Progress& progress,
                                 const common::CancelToken& cancel, SfmResult* partial_result) {
  SVBRDF_RETURN_IF_ERROR(options.Check());
  auto log = common::GetLogger("sfm");
  const int total = static_cast<int>(photos.photos.size());
  if (total < 2) {
    return absl::FailedPreconditionError(PhotographerMessage(0, total));
  }
  SVBRDF_ASSIGN_OR_RETURN(const SfmPaths paths, PrepareWorkspace(workspace_dir));
  const SfmRun run{options, photos, workspace_dir, progress, cancel};
  SfmResult result;
  SVBRDF_RETURN_IF_ERROR(ExtractFeatures(run, paths, &result));
  SVBRDF_RETURN_IF_ERROR(MatchFeatures(run, paths, &result));
  SVBRDF_ASSIGN_OR_RETURN(const fs::path best_dir, MapModels(run, paths, &result));

  if (options.refine_filter_factor > 0 && !best_dir.empty()) {
    SVBRDF_RETURN_IF_ERROR(RefineModel(run, best_dir, paths.sparse / "refined", &result));
  }
  Summarise(photos, &result);
  DescribeCameras(photos, &result);
  AddModelWarnings(total, &result);
  if (absl::Status enough = CheckEnough(options, result); !enough.ok()) {
    if (partial_result != nullptr) *partial_result = result;
    return enough;
  }
  result.model_dir = (paths.workspace / "model").string();
  SVBRDF_RETURN_IF_ERROR(common::Annotate(common::WriteColmapText(result.model_dir, result.model),
                                          "writing the SfM model"));
  for (const std::string& warning : result.warnings) log->warn("{}", warning);
  progress.Report(common::ProgressEvent{
      common::Stage::kSfm,
      1.0,
      absl::StrFormat("%d/%d photos registered, %d points, reprojection error %.3f px",
                      result.registered, total, result.points, result.reproj_err_px),
      {{"registered", static_cast<double>(result.registered)},
       {"total", static_cast<double>(total)},
       {"reproj_err_px", result.reproj_err_px}}});
  return result;
}

absl::StatusOr<SfmResult> LoadKnownCameras(const std::string& model_dir, const IngestResult& photos,
                                           const std::string& workspace_dir) {
  absl::StatusOr<common::SparseModel> model = common::ReadColmapModel(model_dir);
  if (!model.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("--cameras ", model_dir, ": ", model.status().message()));
  }
  SfmResult result;
  // Drop images that are not accepted photos, with the track elements that refer to them.
  std::set<int> dropped;
  std::vector<std::string> dropped_names;
  for (const auto& [id, image] : model->images) {
    if (photos.Find(image.name) == nullptr) {
      dropped.insert(id);
      dropped_names.push_back(image.name);
    }
  }
  for (int id : dropped) {
    model->images.erase(id);
    model->points2d.erase(id);
  }
  if (!dropped.empty()) {
    for (common::Point3D& point : model->points3d) {
      std::erase_if(point.track, [&](const auto& element) { return dropped.count(element.first); });
    }
    std::erase_if(model->points3d, [](const common::Point3D& p) { return p.track.empty(); });
    result.warnings.push_back(absl::StrCat(dropped.size(),
                                           " images of the given cameras are not among the "
                                           "accepted photos and are ignored: ",
                                           absl::StrJoin(dropped_names, ", ")));
  }
  if (model->images.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "--cameras ", model_dir,
        ": no image name in images.txt matches an accepted photo; the names must be the photo "
        "file names (e.g. IMG_0001.jpg)"));
  }
  result.model = *std::move(model);
  result.num_models = 1;
  Summarise(photos, &result);
  if (!result.unregistered.empty()) {
    result.warnings.push_back(absl::StrCat(result.unregistered.size(),
                                           " photos have no camera in the given model and are "
                                           "not used: ",
                                           absl::StrJoin(result.unregistered, ", ")));
  }
  result.model_dir = (fs::path(workspace_dir) / "model").string();
  SVBRDF_RETURN_IF_ERROR(common::Annotate(common::WriteColmapText(result.model_dir, result.model),
                                          "writing the given cameras"));
  return result;
}

}  // namespace svbrdf::worker

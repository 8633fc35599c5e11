#include "worker/pipeline/pipeline.h"

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <system_error>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/formats/native_model.h"
#include "common/image/image_io.h"
#include "common/logging/logging.h"
#include "common/mesh/ply.h"
#include "common/status/status_macros.h"
#include "worker/export/export.h"
#include "worker/svbrdf/method.h"

namespace svbrdf::worker {
namespace {

namespace fs = std::filesystem;

// Below these the report warns: held-out light explained, and vertices observed (figures:
// docs/ACCURACY.md).
constexpr double kPoorlyExplained = 0.8;
constexpr double kPoorlyObserved = 0.6;

// Runs the stages and keeps the report current. Each Run* returns the stage's status; the caller
// stops at the first error.
class Driver {
 public:
  Driver(const PipelineOptions& options, const PipelineInputs& inputs,
         const common::Progress& progress, const common::CancelToken& cancel)
      : options_(options),
        inputs_(inputs),
        progress_(progress),
        cancel_(cancel),
        out_(inputs.out_dir),
        report_path_((out_ / "report.json").string()),
        log_(common::GetLogger("pipeline")) {
    report_.stop_after = common::StageName(inputs.stop_after);
  }

  absl::Status Run() {
    SVBRDF_RETURN_IF_ERROR(Prepare());
    SVBRDF_RETURN_IF_ERROR(Timed("ingest", [&] { return RunIngestStage(); }));
    if (inputs_.stop_after == Stage::kIngest) return Done();
    SVBRDF_RETURN_IF_ERROR(Timed("sfm", [&] { return RunSfmStage(); }));
    // A given mesh is an input, not a stage: init/ gets it even when stopping after sfm.
    if (!inputs_.mesh_path.empty()) {
      SVBRDF_RETURN_IF_ERROR(Timed("mvs", [&] { return UseGivenMesh(); }));
    } else if (inputs_.stop_after != Stage::kSfm) {
      SVBRDF_RETURN_IF_ERROR(Timed("mvs", [&] { return RunMvsStage(); }));
    }
    if (inputs_.stop_after >= Stage::kSvbrdf) {
      SVBRDF_RETURN_IF_ERROR(Timed("svbrdf", [&] { return RunSvbrdfStage(); }));
    }
    if (inputs_.stop_after >= Stage::kExport) {
      SVBRDF_RETURN_IF_ERROR(Timed("export", [&] { return RunExportStage(); }));
    }
    return Done();
  }

  // Records a failure of `stage` (or of the set-up when empty) and writes the report.
  absl::Status Fail(const std::string& stage, const absl::Status& status) {
    report_.status = status.code() == absl::StatusCode::kCancelled ? "cancelled" : "failed";
    report_.failed_stage = stage;
    const absl::Status annotated = stage.empty() ? status : common::Annotate(status, stage);
    report_.error = std::string(annotated.message());
    log_->error("{}", report_.error);
    WriteReportLogged();
    return annotated;
  }

  const Report& report() const { return report_; }

 private:
  absl::Status Prepare() {
    if (inputs_.photos_dir.empty() || inputs_.out_dir.empty()) {
      return absl::InvalidArgumentError("both --photos and --out are required");
    }
    std::error_code error;
    fs::create_directories(out_ / "sfm", error);
    if (error) {
      return absl::PermissionDeniedError(
          absl::StrCat("cannot create the output folder ", out_.string(), ": ", error.message()));
    }
    // Results of an earlier run in the same folder would mix with this one's.
    fs::remove_all(out_ / "init", error);
    fs::remove_all(out_ / "result", error);
    fs::remove_all(out_ / "sfm" / "images", error);
    fs::remove(report_path_, error);
    SVBRDF_RETURN_IF_ERROR(options_.Check());
    if (!inputs_.mesh_path.empty() && !fs::is_regular_file(inputs_.mesh_path)) {
      return absl::NotFoundError(
          absl::StrCat("--mesh ", inputs_.mesh_path, ": no such file; pass a PLY mesh"));
    }
    if (!inputs_.cameras_dir.empty() && !fs::is_directory(inputs_.cameras_dir)) {
      return absl::NotFoundError(absl::StrCat("--cameras ", inputs_.cameras_dir,
                                              ": no such folder; pass a COLMAP text model folder "
                                              "(cameras.txt, images.txt, points3D.txt)"));
    }
    return absl::OkStatus();
  }

  // Runs `body` as stage `name`: times it, records status and memory, writes the report.
  template <typename Body>
  absl::Status Timed(const std::string& name, Body body) {
    if (absl::Status cancelled = cancel_.Check(name); !cancelled.ok()) {
      return Fail(name, cancelled);
    }
    log_->info("stage {} starting", name);
    StageMeter meter;
    absl::Status status = body();
    StageReport& stage = report_.Stage(name);
    stage.seconds = meter.Seconds();
    stage.peak_rss_mb = meter.PeakRssMb();
    if (stage.status.empty() || !status.ok()) stage.status = status.ok() ? "ok" : "failed";
    if (!status.ok()) {
      stage.error = std::string(status.message());
      return Fail(name, status);
    }
    log_->info("stage {} done in {:.1f} s, peak {:.0f} MB", name, stage.seconds, stage.peak_rss_mb);
    WriteReportLogged();
    return absl::OkStatus();
  }

  absl::Status RunIngestStage() {
    IngestResult partial;
    absl::StatusOr<IngestResult> result =
        RunIngest(options_.ingest, inputs_.photos_dir, (out_ / "sfm" / "images").string(),
                  progress_, cancel_, &partial);
    const IngestResult& seen = result.ok() ? *result : partial;
    report_.files_seen = seen.files_seen;
    report_.photos = seen.photos;
    report_.cameras = seen.groups;
    report_.rejected = seen.rejected;
    AddWarnings(seen.warnings);
    StageReport& stage = report_.Stage("ingest");
    stage.figures["accepted"] = static_cast<double>(seen.photos.size());
    stage.figures["rejected"] = static_cast<double>(seen.rejected.size());
    if (!result.ok()) return result.status();
    ingest_ = *std::move(result);
    return absl::OkStatus();
  }

  absl::Status RunSfmStage() {
    SfmResult partial;
    absl::StatusOr<SfmResult> result;
    StageReport& stage = report_.Stage("sfm");
    if (!inputs_.cameras_dir.empty()) {
      stage.source = "given";
      stage.status = "given";
      result = LoadKnownCameras(inputs_.cameras_dir, ingest_, (out_ / "sfm").string());
    } else {
      stage.source = "colmap";
      result = RunSfm(options_.sfm, ingest_, (out_ / "sfm").string(), progress_, cancel_, &partial);
    }
    const SfmResult& seen = result.ok() ? *result : partial;
    StageReport& s = report_.Stage("sfm");  // (re-fetched: the vector may have grown)
    s.figures["registered"] = seen.registered;
    s.figures["total"] = seen.total > 0 ? seen.total : static_cast<double>(ingest_.photos.size());
    s.figures["reproj_err_px"] = seen.reproj_err_px;
    s.figures["points"] = seen.points;
    s.figures["models"] = seen.num_models;
    if (stage.source == "colmap") {
      s.figures["feature_seconds"] = seen.feature_seconds;
      s.figures["matching_seconds"] = seen.matching_seconds;
      s.figures["mapper_seconds"] = seen.mapper_seconds;
    }
    s.unregistered = seen.unregistered;
    report_.sfm_cameras = seen.cameras;
    AddWarnings(seen.warnings);
    if (!result.ok()) return result.status();
    sfm_ = *std::move(result);
    common::NativeModel init;
    init.cameras = sfm_.model;
    SVBRDF_RETURN_IF_ERROR(common::Annotate(
        common::WriteNativeModel((out_ / "init").string(), init), "writing OUT/init"));
    return absl::OkStatus();
  }

  absl::Status UseGivenMesh() {
    report_.Stage("mvs").status = "given";
    absl::StatusOr<common::Mesh> read = common::ReadPly(inputs_.mesh_path);
    if (!read.ok()) return common::Annotate(read.status(), "--mesh");
    // init/ has no materials yet: keep geometry and normals, drop other vertex properties
    // (e.g. the blending weights of a ground-truth model).
    common::Mesh mesh;
    mesh.positions = std::move(read->positions);
    mesh.triangles = std::move(read->triangles);
    mesh.normals = read->normals.empty() ? common::ComputeVertexNormals(mesh) : read->normals;
    return WriteMesh(mesh, "given");
  }

  absl::Status RunMvsStage() {
    MvsInput input;
    input.model = &sfm_.model;
    for (const auto& [id, image] : sfm_.model.images) {
      if (const IngestedPhoto* photo = ingest_.Find(image.name)) {
        input.image_paths[image.name] = photo->sfm_path;
      }
    }
    absl::StatusOr<MvsResult> result =
        RunMvs(options_.mvs, input, (out_ / "mvs").string(), progress_, cancel_);
    if (!result.ok()) return result.status();
    StageReport& stage = report_.Stage("mvs");
    stage.figures["points"] = result->points;
    stage.figures["depth_maps"] = result->depth_maps;
    stage.figures["seconds_per_depth_map"] = result->seconds_per_depth_map;
    stage.figures["points_outside_region"] = result->points_outside_region;
    stage.figures["faces_seen_through"] = result->faces_seen_through;
    region_ = result->region;
    depth_views_ = result->depth_views;
    support_points_ = std::move(result->support_points);
    if (result->region) {
      stage.details_json = absl::StrCat("{\"object_region\": ", RegionToJson(*result->region), "}");
    }
    AddWarnings(result->warnings);
    return WriteMesh(result->mesh, "mvs");
  }

  // The svbrdf stage (worker/svbrdf/method.h) on the photos of the registered images, upright
  // linear RGB at the cameras' size, one at a time; the geometry rounds' Poisson is the mvs
  // stage's (PoissonRound).
  absl::Status RunSvbrdfStage() {
    std::vector<PhotoView> views;
    std::vector<std::string> paths;
    for (const auto& [id, image] : sfm_.model.images) {
      const IngestedPhoto* photo = ingest_.Find(image.name);
      if (photo == nullptr) continue;  // a given camera without a photo
      PhotoView view;
      view.name = image.name;
      view.camera = sfm_.model.cameras.at(image.camera_id);
      view.cam_from_world = image.cam_from_world;
      view.exposure_scale = photo->exposure_scale;
      view.clips = photo->clips;
      views.push_back(view);
      paths.push_back(photo->source_path);
    }
    SVBRDF_ASSIGN_OR_RETURN(const common::Flash flash, GivenFlash());
    const PhotoLoader load = [&](size_t k) -> absl::StatusOr<common::FloatImage> {
      common::ReadImageOptions read;
      read.apply_exif_orientation = true;  // the cameras are of the upright copies
      SVBRDF_ASSIGN_OR_RETURN(common::FloatImage image, common::ReadImage(paths[k], nullptr, read));
      if (image.width != views[k].camera.width || image.height != views[k].camera.height) {
        return absl::FailedPreconditionError(absl::StrCat(
            views[k].name, " is ", image.width, "x", image.height, " but its camera is ",
            views[k].camera.width, "x", views[k].camera.height, "; the photo changed since SfM"));
      }
      // A calibrated lens's vignetting divided out: the fit's radiometry has no term for it.
      common::RemoveVignetting(flash.vignetting, &image);
      return image;
    };
    const SurfaceFromPoints surface = [this](const OrientedPoints& points,
                                             const common::Progress& progress) {
      return PoissonRound(points, progress);
    };
    SVBRDF_ASSIGN_OR_RETURN(
        MethodResult method,
        RunSvbrdfMethod(options_.svbrdf, {mesh_, views, load, flash, surface}, progress_, cancel_));
    AddWarnings(method.warnings);
    const SvbrdfResult& fit = method.fit;
    common::NativeModel result;
    // Resampled (vertex sampling), with the shading normals and the weights.
    result.mesh = MeshWithWeights(fit.mesh, fit.weights);
    result.materials = fit.materials;
    result.cameras = sfm_.model;
    result.flash = fit.flash;  // calibrated (SvbrdfOptions::calibrate_flash) unless off
    result.flash->intensity *= fit.radiance_scale;  // renders the result as the photos look
    result.flash->ambient = fit.ambient.cast<double>().array() * result.flash->intensity;
    const fs::path result_dir = out_ / "result";
    SVBRDF_RETURN_IF_ERROR(common::Annotate(common::WriteNativeModel(result_dir.string(), result),
                                            "writing OUT/result"));
    result_ = result;
    result_split_test_ = fit.test;
    {
      std::ofstream split(result_dir / "split.json");
      split << nlohmann::json{{"train", fit.train}, {"test", fit.test}}.dump(2) << "\n";
      if (!split) return absl::InternalError("cannot write OUT/result/split.json");
    }
    ReportSvbrdf(method);
    return absl::OkStatus();
  }

  // The flash of --flash, or at the lens with unit intensity (albedo is then known up to the
  // flash's intensity, and svbrdf.calibrate_flash finds its offset).
  absl::StatusOr<common::Flash> GivenFlash() {
    if (inputs_.flash_path.empty()) {
      report_.warnings.push_back(
          "no flash calibration (--flash): the flash starts at the lens with unit intensity "
          "(svbrdf.calibrate_flash then finds its offset), so albedos are known up to one RGB "
          "scale (the flash's intensity)");
      return common::Flash();
    }
    absl::StatusOr<common::Flash> given = common::ReadFlashJson(inputs_.flash_path);
    if (!given.ok()) return common::Annotate(given.status(), "--flash");
    return given;
  }

  // The svbrdf stage's figures and tables in the report: the fit written, every round judged
  // (geometry_rounds), every alternation of every round (iterations; round 0: the B trial's
  // and the final fit's), and the B trials.
  void ReportSvbrdf(const MethodResult& method) {
    const SvbrdfResult& fit = method.fit;
    StageReport& stage = report_.Stage("svbrdf");
    auto& f = stage.figures;
    f["bases"] = static_cast<double>(fit.materials.bases.size());
    f["best_iteration"] = fit.best_iteration;
    f["train_photos"] = static_cast<double>(fit.train.size());
    f["test_photos"] = static_cast<double>(fit.test.size());
    f["train_samples"] = static_cast<double>(fit.train_samples);
    f["test_samples"] = static_cast<double>(fit.test_samples);
    f["weight_holes"] = fit.weight_holes;
    f["observed_vertex_fraction"] = fit.observed_vertex_fraction;
    f["normal_holes"] = fit.normal_holes;
    f["radiance_scale"] = fit.radiance_scale;
    f["working_scale"] = method.working_scale;  // of the photos (RunSvbrdfMethod)
    f["working_width"] = method.working_width;
    f["working_height"] = method.working_height;
    // The room light (SvbrdfOptions::fit_ambient): per unit of the flash's intensity, and its
    // share of the light the model predicts for the training photos.
    f["ambient_r"] = fit.ambient[0];
    f["ambient_g"] = fit.ambient[1];
    f["ambient_b"] = fit.ambient[2];
    f["ambient_share"] = fit.ambient_share;
    f["deblur_alpha"] = fit.deblur_alpha;
    f["flash_calibrated"] = fit.flash_calibrated ? 1 : 0;
    f["flash_falloff_exponent"] = fit.flash.falloff_exponent;
    f["flash_x"] = fit.flash.position_in_cam.x();  // model units, camera frame
    f["flash_y"] = fit.flash.position_in_cam.y();
    if (fit.flash_calibrated) {
      f["flash_train_rmse_before"] = fit.flash_rmse_before;
      f["flash_train_rmse_after"] = fit.flash_rmse_after;
    }
    f["visibility_rays"] = static_cast<double>(fit.occlusion_rays);
    f["visibility_seconds"] = fit.occlusion_seconds;
    if (fit.occlusion_seconds > 0) {
      f["visibility_rays_per_s"] = fit.occlusion_rays / fit.occlusion_seconds;
    }
    f["coverage_min_theta_h_deg_median"] = fit.coverage_min_theta_h_deg;
    f["coverage_max_theta_h_deg_median"] = fit.coverage_max_theta_h_deg;
    f["coverage_near_peak_fraction"] = fit.coverage_near_peak_fraction;
    f["geometry_rounds_kept"] = static_cast<double>(
        std::count_if(method.rounds.begin(), method.rounds.end(),
                      [](const GeometryRound& r) { return r.round > 0 && r.kept; }));
    f["polished"] = method.polished ? 1 : 0;
    const SampleCounts& counts = fit.sample_counts;
    f["samples_in_frame"] = static_cast<double>(counts.in_frame);
    f["samples_kept"] = static_cast<double>(counts.kept);
    f["samples_facing_away"] = static_cast<double>(counts.facing_away);
    f["samples_occluded"] = static_cast<double>(counts.occluded);
    f["samples_bad_pixel"] = static_cast<double>(counts.bad_pixel);
    f["samples_censored"] = static_cast<double>(counts.censored);
    std::optional<double> explained;
    if (method.heldout_black_rmse > 0) {
      // What the model explains of the held-out photos' light inside the object: 1 - (RMSE /
      // black RMSE)^2.
      const double ratio = method.heldout_rmse / method.heldout_black_rmse;
      explained = 1 - ratio * ratio;
      f["heldout_rmse_rendered"] = method.heldout_rmse;
      f["heldout_rmse_black"] = method.heldout_black_rmse;
      f["heldout_explained"] = *explained;
    }
    WarnIfPoorlyFitted(fit, explained);
    auto& rounds = stage.tables["geometry_rounds"];
    for (const GeometryRound& r : method.rounds) {
      std::map<std::string, double> row{{"round", r.round},
                                        {"vertices", static_cast<double>(r.vertices)},
                                        {"test_rmse", r.test_rmse},
                                        {"test_rmse_rendered", r.rendered},
                                        {"test_rmse_rendered_unpolished", r.rendered_unpolished},
                                        {"polished", r.polished ? 1.0 : 0.0},
                                        {"flash_x", r.flash_in_cam.x()},
                                        {"flash_y", r.flash_in_cam.y()}};
      if (r.round > 0) row["kept"] = r.kept ? 1.0 : 0.0;
      if (r.offset_moved >= 0) {  // the vertices the photos moved, and by how much
        row["offset_moved"] = r.offset_moved;
        row["offset_moved_median_px"] = r.offset_moved_median_px;
      }
      rounds.push_back(std::move(row));
    }
    auto& iterations = stage.tables["iterations"];
    for (const RoundIteration& it : method.iterations) {
      iterations.push_back({{"round", it.round},
                            {"iteration", it.iteration.iteration},
                            {"train_rmse", it.iteration.train_rmse},
                            {"test_rmse", it.iteration.test_rmse},
                            {"best", it.best ? 1.0 : 0.0}});
    }
    auto& trials = stage.tables["bases_trials"];
    for (const auto& [b, rmse] : method.bases_trials) {
      trials.push_back({{"bases", b}, {"test_rmse", rmse}});
    }
    if (fit.weight_holes > 0) {
      report_.warnings.push_back(
          absl::StrCat(fit.weight_holes,
                       " vertices had too few observations (coverage holes): their "
                       "materials come from their neighbours"));
    }
  }

  // A fit that explains little of the held-out photos, or saw little of the mesh, is a result
  // only in name: the report says so loudly, with why samples were missing.
  // `explained`: none when no held-out photo was rendered.
  void WarnIfPoorlyFitted(const SvbrdfResult& fit, std::optional<double> explained) {
    const SampleCounts& c = fit.sample_counts;
    const auto share = [&](size_t n) { return c.in_frame ? 100.0 * n / c.in_frame : 0.0; };
    const std::string samples = absl::StrFormat(
        "of the vertices in the photos' frames, %.0f%% gave samples, %.0f%% faced away from the "
        "camera or flash, %.0f%% were occluded, %.0f%% clipped or outside the flash's beam",
        share(c.kept), share(c.facing_away), share(c.occluded), share(c.bad_pixel));
    if (explained && *explained < kPoorlyExplained) {
      report_.warnings.push_back(absl::StrFormat(
          "the model explains only %.0f%% of the held-out photos' light inside the object "
          "(svbrdf heldout_explained; simulated captures give 99%%): look at result/renders "
          "(photo | render | difference). Light the model has no term for (room light on the "
          "object, a second light), a flash that did not fire, or a mesh and cameras that miss "
          "the object lower it; %s",
          100 * *explained, samples));
      log_->warn("{}", report_.warnings.back());
    }
    if (fit.observed_vertex_fraction < kPoorlyObserved) {
      report_.warnings.push_back(absl::StrFormat(
          "only %.0f%% of the mesh's vertices have enough samples: the rest take their materials "
          "from their neighbours; photograph the object from all sides, with the flash on "
          "(%s)",
          100 * fit.observed_vertex_fraction, samples));
      log_->warn("{}", report_.warnings.back());
    }
  }

  // Screened Poisson of a geometry round: the mvs stage's MeshPointCloud, in
  // OUT/mvs/refine_<round>, at the svbrdf stage's point weight, with the floor's fused points
  // added, then cut to the region and carved by the mvs stage's depth maps as its mesh was.
  absl::StatusOr<common::Mesh> PoissonRound(const OrientedPoints& oriented,
                                            const common::Progress& progress) {
    std::vector<FusedPoint> points(oriented.positions.size());
    for (size_t v = 0; v < points.size(); ++v) {
      points[v].position = oriented.positions[v].cast<float>();
      points[v].normal = oriented.normals[v].cast<float>();
      points[v].rgb = {128, 128, 128};
    }
    points.insert(points.end(), support_points_.begin(), support_points_.end());
    const fs::path dir = out_ / "mvs" / absl::StrCat("refine_", oriented.round);
    std::error_code error;
    fs::create_directories(dir, error);
    MvsOptions mvs = options_.mvs;
    mvs.target_vertices = 0;  // the svbrdf stage's vertex sampling sets the resolution
    mvs.poisson_point_weight = oriented.point_weight;
    std::vector<std::string> warnings;
    absl::StatusOr<common::Mesh> mesh =
        MeshPointCloud(mvs,
                       {points, oriented.spacing, (dir / "points.ply").string(), dir.string(),
                        region_ ? &*region_ : nullptr, depth_views_.get()},
                       progress, &cancel_, &warnings);
    AddWarnings(warnings);
    return mesh;
  }

  // model.glb, obj/ and renders/ of OUT/result (renders of the held-out photos against the
  // upright copies in OUT/sfm/images, which match the cameras).
  absl::Status RunExportStage() {
    HeldOutPhotos held_out{(out_ / "sfm" / "images").string(), result_split_test_};
    absl::StatusOr<ExportSummary> summary = ExportModel(
        options_.exported, result_, held_out, (out_ / "result").string(), progress_, cancel_);
    if (!summary.ok()) return summary.status();
    report_.Stage("export").details_json = ExportSummaryJson(*summary);
    return absl::OkStatus();
  }

  absl::Status WriteMesh(const common::Mesh& mesh, const std::string& source) {
    SVBRDF_RETURN_IF_ERROR(mesh.Validate());
    if (mesh.NumTriangles() == 0) {
      return absl::FailedPreconditionError(
          "the initial mesh has no triangles; the photos did not give enough dense geometry");
    }
    common::NativeModel init;
    init.cameras = sfm_.model;
    init.mesh = mesh;
    mesh_ = mesh;
    SVBRDF_RETURN_IF_ERROR(common::Annotate(
        common::WriteNativeModel((out_ / "init").string(), init), "writing OUT/init"));
    StageReport& m = report_.Stage("mesh");
    m.source = source;
    m.figures["vertices"] = static_cast<double>(mesh.NumVertices());
    m.figures["triangles"] = static_cast<double>(mesh.NumTriangles());
    return absl::OkStatus();
  }

  absl::Status Done() {
    report_.status = "ok";
    WriteReportLogged();
    progress_.Report(inputs_.stop_after, 1.0, absl::StrCat("done; report in ", report_path_));
    return absl::OkStatus();
  }

  void AddWarnings(const std::vector<std::string>& warnings) {
    report_.warnings.insert(report_.warnings.end(), warnings.begin(), warnings.end());
  }

  void WriteReportLogged() {
    if (absl::Status written = WriteReport(report_path_, report_); !written.ok()) {
      log_->error("cannot write the report: {}", std::string(written.message()));
    }
  }

  const PipelineOptions& options_;
  const PipelineInputs& inputs_;
  const common::Progress& progress_;
  const common::CancelToken& cancel_;
  const fs::path out_;
  const std::string report_path_;
  std::shared_ptr<spdlog::logger> log_;
  Report report_;
  IngestResult ingest_;
  SfmResult sfm_;
  common::Mesh mesh_;  // the initial mesh, once written to init/
  // The object's region the mvs stage found; the geometry rounds' meshes are cut to it too.
  std::optional<ObjectRegion> region_;
  // Its depth maps: the geometry rounds' meshes lose the faces they saw past (free_space.h).
  std::shared_ptr<const std::vector<DepthView>> depth_views_;
  std::vector<FusedPoint> support_points_;  // and the floor's fused points (MvsResult)
  common::NativeModel result_;              // OUT/result, once the svbrdf stage wrote it
  std::vector<std::string> result_split_test_;
};

}  // namespace

absl::StatusOr<Stage> PipelineStageFromName(const std::string& name) {
  const std::optional<Stage> stage = common::StageFromName(name);
  if (stage && *stage >= Stage::kIngest && *stage <= Stage::kExport) return *stage;
  return absl::InvalidArgumentError(
      absl::StrCat("unknown stage \"", name, "\"; use one of ingest, sfm, mvs, svbrdf, export"));
}

absl::Status RunPipeline(const PipelineOptions& options, const PipelineInputs& inputs,
                         const common::Progress& progress, const common::CancelToken& cancel,
                         Report* report) {
  Driver driver(options, inputs, progress, cancel);
  absl::Status status = driver.Run();
  // Set-up failures (before any stage) still leave a report when the folder exists.
  if (!status.ok() && driver.report().status == "running") status = driver.Fail("", status);
  if (report != nullptr) *report = driver.report();
  return status;
}

}  // namespace svbrdf::worker

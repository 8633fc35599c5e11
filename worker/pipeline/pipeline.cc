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
#include "worker/svbrdf/heldout.h"

namespace svbrdf::worker {
namespace {

namespace fs = std::filesystem;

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
    report_.stop_after = StageName(inputs.stop_after);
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
    AddWarnings(result->warnings);
    return WriteMesh(result->mesh, "mvs");
  }

  // The photos of the registered images as the svbrdf stage sees them: upright linear RGB at the
  // cameras' size, one at a time.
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
      views.push_back(view);
      paths.push_back(photo->source_path);
    }
    const PhotoLoader load = [&](size_t k) -> absl::StatusOr<common::FloatImage> {
      common::ReadImageOptions read;
      read.apply_exif_orientation = true;  // the cameras are of the upright copies
      SVBRDF_ASSIGN_OR_RETURN(common::FloatImage image, common::ReadImage(paths[k], nullptr, read));
      if (image.width != views[k].camera.width || image.height != views[k].camera.height) {
        return absl::FailedPreconditionError(absl::StrCat(
            views[k].name, " is ", image.width, "x", image.height, " but its camera is ",
            views[k].camera.width, "x", views[k].camera.height, "; the photo changed since SfM"));
      }
      return image;
    };
    common::Flash flash;  // at the lens, unit intensity: albedo is known up to the flash's kappa
    if (!inputs_.flash_path.empty()) {
      absl::StatusOr<common::Flash> given = common::ReadFlashJson(inputs_.flash_path);
      if (!given.ok()) return common::Annotate(given.status(), "--flash");
      flash = *given;
    } else {
      report_.warnings.push_back(
          "no flash calibration (--flash): the flash starts at the lens with unit intensity "
          "(svbrdf.calibrate_flash then finds its offset), so albedos are known up to one RGB "
          "scale (the flash's intensity)");
    }
    absl::StatusOr<SvbrdfResult> fit =
        RunSvbrdf(RoundOptions(0), mesh_, views, flash, load, progress_, cancel_);
    if (!fit.ok()) return fit.status();
    // The outer loop: geometry rounds while the held-out error falls, as rendered over the same
    // pixels of the test photos (heldout.h: the samples' RMSE differs from mesh to mesh). The
    // report's iterations table has every alternation of every round (round 0: the B trial's
    // and the final fit's).
    SVBRDF_ASSIGN_OR_RETURN(
        HeldOutScorer scorer,
        HeldOutScorer::Create(views, fit->test, load, options_.svbrdf.observations.saturation));
    const auto rendered = [&](const SvbrdfResult& f) -> absl::StatusOr<double> {
      if (scorer.Empty()) return BestTestRmse(f);  // no test photo: the samples' figure
      progress_.Report("svbrdf", 1.0, "rendering the held-out photos");
      SVBRDF_ASSIGN_OR_RETURN(const RenderedHeldOut scored, scorer.Score(f, cancel_));
      if (scored.pixels == 0) return BestTestRmse(f);
      progress_.Report("svbrdf", 1.0,
                       absl::StrFormat("held-out photos rendered: RMSE %.5f over %d pixels",
                                       scored.rmse, static_cast<int>(scored.pixels)));
      return scored.rmse;
    };
    // Each geometry's fit is judged as it would be written: polished (Polish) when that renders
    // the held-out photos closer. The rounds carry the unpolished fit, whose looser normals move
    // the surface.
    struct Judged {
      std::optional<SvbrdfResult> polished;  // empty: the fit itself is the output
      double rendered = 0;                   // of the output
      double unpolished = 0;                 // of the fit itself
    };
    const auto judge = [&](const SvbrdfResult& f) -> absl::StatusOr<Judged> {
      Judged judged;
      SVBRDF_ASSIGN_OR_RETURN(judged.unpolished, rendered(f));
      judged.rendered = judged.unpolished;
      if (options_.svbrdf.polish_normal_geometric_weight <= 0) return judged;
      absl::StatusOr<SvbrdfResult> polished = Polish(f, views, f.flash, load);
      if (!polished.ok()) {
        if (polished.status().code() == absl::StatusCode::kCancelled) return polished.status();
        report_.warnings.push_back(absl::StrCat("the polish failed, the fit is kept unpolished: ",
                                                polished.status().message()));
        return judged;
      }
      SVBRDF_ASSIGN_OR_RETURN(const double polished_rendered, rendered(*polished));
      progress_.Report("svbrdf", 1.0,
                       absl::StrFormat("polished (firmer shading normals): held-out rendered "
                                       "%.5f against %.5f unpolished",
                                       polished_rendered, judged.unpolished));
      if (polished_rendered < judged.unpolished) {
        judged.polished = std::move(*polished);
        judged.rendered = polished_rendered;
      }
      return judged;
    };
    SVBRDF_ASSIGN_OR_RETURN(Judged best, judge(*fit));
    const auto round_row = [](const SvbrdfResult& f, int round, const Judged& judged) {
      std::map<std::string, double> row{{"round", static_cast<double>(round)},
                                        {"vertices", static_cast<double>(f.mesh.NumVertices())},
                                        {"test_rmse", BestTestRmse(f)},
                                        {"test_rmse_rendered", judged.rendered},
                                        {"test_rmse_rendered_unpolished", judged.unpolished},
                                        {"polished", judged.polished ? 1.0 : 0.0},
                                        {"flash_x", f.flash.position_in_cam.x()},
                                        {"flash_y", f.flash.position_in_cam.y()}};
      if (!f.offsets.offsets.empty()) {  // the vertices the photos moved, and by how much
        row["offset_moved"] = static_cast<double>(f.offsets.significant);
        row["offset_moved_median_px"] = f.offsets.median_abs_measured_px;
      }
      return row;
    };
    std::vector<std::map<std::string, double>> rounds = {round_row(*fit, 0, best)};
    std::vector<std::map<std::string, double>> iterations;
    const auto add_iterations = [&](const SvbrdfResult& f, int round) {
      for (const SvbrdfIteration& it : f.history) {
        iterations.push_back({{"round", static_cast<double>(round)},
                              {"iteration", static_cast<double>(it.iteration)},
                              {"train_rmse", it.train_rmse},
                              {"test_rmse", it.test_rmse},
                              {"best", it.iteration == f.best_iteration ? 1.0 : 0.0}});
      }
    };
    add_iterations(*fit, 0);
    const std::vector<std::pair<int, double>> bases_trials = fit->bases_trials;
    for (int round = 1; round <= options_.svbrdf.geometry_rounds; ++round) {
      absl::StatusOr<SvbrdfResult> refined = RefineGeometry(*fit, round, views, fit->flash, load);
      if (!refined.ok()) {
        if (refined.status().code() == absl::StatusCode::kCancelled) return refined.status();
        report_.warnings.push_back(
            absl::StrCat("geometry refinement round ", round,
                         " failed, the previous mesh is kept: ", refined.status().message()));
        break;
      }
      SVBRDF_ASSIGN_OR_RETURN(Judged judged, judge(*refined));
      const bool better = judged.rendered < best.rendered;
      rounds.push_back(round_row(*refined, round, judged));
      rounds.back()["kept"] = better ? 1.0 : 0.0;
      add_iterations(*refined, round);
      if (!better) break;
      fit = std::move(refined);
      best = std::move(judged);
    }
    const bool polished = best.polished.has_value();
    if (polished) fit = std::move(*best.polished);

    const int num_bases = static_cast<int>(fit->materials.bases.size());
    common::NativeModel result;
    // Resampled (vertex sampling), with the shading normals and the weights.
    result.mesh = MeshWithWeights(fit->mesh, fit->weights);
    result.materials = fit->materials;
    result.cameras = sfm_.model;
    result.flash = fit->flash;  // calibrated (SvbrdfOptions::calibrate_flash) unless off
    result.flash->intensity *= fit->radiance_scale;  // renders the result as the photos look
    const fs::path result_dir = out_ / "result";
    SVBRDF_RETURN_IF_ERROR(common::Annotate(common::WriteNativeModel(result_dir.string(), result),
                                            "writing OUT/result"));
    result_ = result;
    result_split_test_ = fit->test;
    {
      std::ofstream split(result_dir / "split.json");
      split << nlohmann::json{{"train", fit->train}, {"test", fit->test}}.dump(2) << "\n";
      if (!split) return absl::InternalError("cannot write OUT/result/split.json");
    }

    StageReport& stage = report_.Stage("svbrdf");
    stage.figures["bases"] = num_bases;
    stage.figures["best_iteration"] = fit->best_iteration;
    stage.figures["train_photos"] = static_cast<double>(fit->train.size());
    stage.figures["test_photos"] = static_cast<double>(fit->test.size());
    stage.figures["train_samples"] = static_cast<double>(fit->train_samples);
    stage.figures["test_samples"] = static_cast<double>(fit->test_samples);
    stage.figures["weight_holes"] = fit->weight_holes;
    stage.figures["normal_holes"] = fit->normal_holes;
    stage.figures["radiance_scale"] = fit->radiance_scale;
    stage.figures["deblur_alpha"] = fit->deblur_alpha;
    stage.figures["flash_calibrated"] = fit->flash_calibrated ? 1 : 0;
    stage.figures["flash_x"] = fit->flash.position_in_cam.x();  // model units, camera frame
    stage.figures["flash_y"] = fit->flash.position_in_cam.y();
    if (fit->flash_calibrated) {
      stage.figures["flash_train_rmse_before"] = fit->flash_rmse_before;
      stage.figures["flash_train_rmse_after"] = fit->flash_rmse_after;
    }
    stage.figures["visibility_rays"] = static_cast<double>(fit->occlusion_rays);
    stage.figures["visibility_seconds"] = fit->occlusion_seconds;
    if (fit->occlusion_seconds > 0) {
      stage.figures["visibility_rays_per_s"] = fit->occlusion_rays / fit->occlusion_seconds;
    }
    stage.figures["coverage_min_theta_h_deg_median"] = fit->coverage_min_theta_h_deg;
    stage.figures["coverage_max_theta_h_deg_median"] = fit->coverage_max_theta_h_deg;
    stage.figures["coverage_near_peak_fraction"] = fit->coverage_near_peak_fraction;
    stage.figures["geometry_rounds_kept"] =
        static_cast<double>(std::count_if(rounds.begin(), rounds.end(), [](const auto& r) {
          return r.count("kept") && r.at("kept") > 0;
        }));
    stage.figures["polished"] = polished ? 1 : 0;
    stage.tables["iterations"] = iterations;
    stage.tables["geometry_rounds"] = rounds;
    auto& trials = stage.tables["bases_trials"];
    for (const auto& [b, rmse] : bases_trials) {
      trials.push_back({{"bases", b}, {"test_rmse", rmse}});
    }
    if (fit->weight_holes > 0) {
      report_.warnings.push_back(
          absl::StrCat(fit->weight_holes,
                       " vertices had too few observations (coverage holes): their "
                       "materials come from their neighbours"));
    }
    return absl::OkStatus();
  }

  static double BestTestRmse(const SvbrdfResult& fit) {
    return fit.best_iteration > 0 ? fit.history[fit.best_iteration - 1].test_rmse : 1e300;
  }

  // One geometry round: the fitted vertices with their shading normals as an oriented cloud,
  // screened Poisson (the mvs stage's MeshPointCloud, in OUT/mvs/refine_<round>), then the fit
  // goes on on that mesh from the previous one's bases, weights and normals (carried over).
  absl::StatusOr<SvbrdfResult> RefineGeometry(const SvbrdfResult& fit, int round,
                                              std::span<const PhotoView> views,
                                              const common::Flash& flash, const PhotoLoader& load) {
    std::vector<FusedPoint> points(fit.mesh.NumVertices());
    for (size_t v = 0; v < points.size(); ++v) {
      // Moved to where the photos agree (SvbrdfOptions::offsets), when measured.
      points[v].position =
          (fit.refined_positions.empty() ? fit.mesh.positions[v] : fit.refined_positions[v])
              .cast<float>();
      points[v].normal = fit.normals[v].cast<float>();
      points[v].rgb = {128, 128, 128};
    }
    const fs::path dir = out_ / "mvs" / absl::StrCat("refine_", round);
    std::error_code error;
    fs::create_directories(dir, error);
    MvsOptions mvs = options_.mvs;
    mvs.target_vertices = 0;  // the svbrdf stage's vertex sampling sets the resolution
    mvs.poisson_point_weight = options_.svbrdf.refine_point_weight;
    std::vector<std::string> warnings;
    SVBRDF_ASSIGN_OR_RETURN(
        common::Mesh mesh,
        MeshPointCloud(mvs, points, common::MeanEdgeLength(fit.mesh), (dir / "points.ply").string(),
                       dir.string(), progress_, &cancel_, &warnings));
    AddWarnings(warnings);
    const SvbrdfStart start = StartFrom(fit, /*same_mesh=*/false);
    return RunSvbrdf(RoundOptions(round), mesh, views, flash, load, progress_, cancel_, &start);
  }

  // A fit once more on its own mesh, its shading normals pulled firmly toward the geometric ones
  // (SvbrdfOptions::polish_normal_geometric_weight); the flash and the offsets stay as they are.
  absl::StatusOr<SvbrdfResult> Polish(const SvbrdfResult& fit, std::span<const PhotoView> views,
                                      const common::Flash& flash, const PhotoLoader& load) {
    const SvbrdfStart start = StartFrom(fit, /*same_mesh=*/true);
    SvbrdfOptions options = options_.svbrdf;
    options.offsets.range_px = 0;
    options.calibrate_flash = false;  // the rounds calibrated it
    options.normal_fit.geometric_weight = options.polish_normal_geometric_weight;
    return RunSvbrdf(options, fit.mesh, views, flash, load, progress_, cancel_, &start);
  }

  // The svbrdf options of geometry round `round` (0: the first fit). The photometric offsets
  // only move the points of the next round's Poisson, so the last round does not measure them
  // (3 s of the stage's 265 on `demo`, the same result).
  SvbrdfOptions RoundOptions(int round) const {
    SvbrdfOptions options = options_.svbrdf;
    if (round >= options.geometry_rounds) options.offsets.range_px = 0;
    return options;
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
    progress_.Report("pipeline", 1.0, absl::StrCat("done; report in ", report_path_));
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
  common::Mesh mesh_;           // the initial mesh, once written to init/
  common::NativeModel result_;  // OUT/result, once the svbrdf stage wrote it
  std::vector<std::string> result_split_test_;
};

}  // namespace

std::string StageName(Stage stage) {
  switch (stage) {
    case Stage::kIngest:
      return "ingest";
    case Stage::kSfm:
      return "sfm";
    case Stage::kMvs:
      return "mvs";
    case Stage::kSvbrdf:
      return "svbrdf";
    case Stage::kExport:
      return "export";
  }
  return "?";
}

absl::StatusOr<Stage> StageFromName(const std::string& name) {
  for (Stage stage : {Stage::kIngest, Stage::kSfm, Stage::kMvs, Stage::kSvbrdf, Stage::kExport}) {
    if (StageName(stage) == name) return stage;
  }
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

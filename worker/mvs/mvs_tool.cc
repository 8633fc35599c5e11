// mvs_tool: runs the mvs stage alone on a COLMAP model and a photo folder, for tests and
// measurements (the pipeline driver calls RunMvs directly).
//
//   mvs_tool --sparse DIR --images DIR --out DIR [--baseline DIR] [--max-image-size N] ...
//   mvs_tool --sparse DIR --images DIR --baseline DIR     (the sparse-points baseline alone)
//   mvs_tool --sparse DIR --region-only                   (the object's region as JSON)
//
// Writes OUT/mesh.ply and OUT/sparse/ (the input model as COLMAP text): a native model directory
// without materials, which svbrdf-eval compares with ground truth. --baseline DIR writes the
// sparse-points baseline (MeshFromSparsePoints) the same way. Prints a JSON summary on stdout.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>

#include "common/formats/colmap_model.h"
#include "common/mesh/ply.h"
#include "worker/mvs/mvs.h"

namespace {

namespace fs = std::filesystem;
using svbrdf::common::Mesh;
using svbrdf::common::SparseModel;

absl::Status WriteModelDir(const std::string& dir, const Mesh& mesh, const SparseModel& model) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return absl::PermissionDeniedError("cannot create " + dir + ": " + ec.message());
  absl::Status status = svbrdf::common::WritePly((fs::path(dir) / "mesh.ply").string(), mesh);
  if (!status.ok()) return status;
  SparseModel cameras_only = model;  // the evaluator aligns by cameras; points are not needed
  cameras_only.points3d.clear();
  cameras_only.points2d.clear();
  return svbrdf::common::WriteColmapText((fs::path(dir) / "sparse").string(), cameras_only);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Dense initial geometry (mvs stage) from a COLMAP model and its photos."};
  std::string sparse_dir, images_dir, out_dir, baseline_dir, workspace;
  svbrdf::worker::MvsOptions options;
  app.add_option("--sparse", sparse_dir, "COLMAP model (text or binary)")->required();
  app.add_option("--images", images_dir, "folder of the photos named in the model");
  app.add_option("--out", out_dir, "output model directory of the dense mesh (mesh.ply, sparse/)");
  app.add_option("--baseline", baseline_dir, "also write the sparse-points baseline model here");
  app.add_option("--workspace", workspace, "scratch folder (default OUT/mvs)");
  app.add_option("--max-image-size", options.max_image_size_px, "PatchMatch image size, px")
      ->capture_default_str();
  app.add_option("--iterations", options.iterations, "PatchMatch sweeps")->capture_default_str();
  app.add_option("--neighbours", options.num_neighbours, "source views")->capture_default_str();
  app.add_option("--poisson-depth", options.poisson_depth, "Poisson octree depth")
      ->capture_default_str();
  app.add_option("--poisson-trim", options.poisson_trim, "Poisson density trim")
      ->capture_default_str();
  app.add_option("--target-vertices", options.target_vertices, "final vertex count (0: keep)")
      ->capture_default_str();
  app.add_option("--max-face-distance", options.max_face_distance_voxels,
                 "drop faces farther than this many voxels from points (0: keep)")
      ->capture_default_str();
  app.add_option("--min-consistent", options.min_consistent_views, "agreeing views for fusion")
      ->capture_default_str();
  app.add_option("--fusion-voxel", options.fusion_voxel_px, "fusion voxel, pixel footprints")
      ->capture_default_str();
  app.add_option("--max-cost", options.max_cost, "max 1 - NCC")->capture_default_str();
  app.add_option("--use-colmap-cuda", options.use_colmap_cuda, "auto, on or off")
      ->capture_default_str();
  app.add_option("--object-region", options.object_region,
                 "auto, off or xmin,ymin,zmin,xmax,ymax,zmax")
      ->capture_default_str();
  app.add_flag("--keep-support", options.keep_support, "keep the floor under the object");
  bool region_only = false;
  app.add_flag("--region-only", region_only, "print the object's region (JSON) and stop");
  bool quiet = false;
  app.add_flag("--quiet", quiet, "no progress lines on stderr");
  CLI11_PARSE(app, argc, argv);
  if (!region_only && (out_dir.empty() && baseline_dir.empty() || images_dir.empty())) {
    std::cerr << "mvs_tool: give --images DIR and --out DIR (dense mesh), --baseline DIR (sparse "
                 "baseline) or both, or --region-only\n";
    return 2;
  }
  if (workspace.empty() && !out_dir.empty()) workspace = (fs::path(out_dir) / "mvs").string();

  absl::StatusOr<SparseModel> model = svbrdf::common::ReadColmapModel(sparse_dir);
  if (!model.ok()) {
    std::cerr << "mvs_tool: " << model.status().message() << "\n";
    return 2;
  }
  if (region_only) {
    std::vector<std::string> warnings;
    absl::StatusOr<std::optional<svbrdf::worker::ObjectRegion>> region =
        svbrdf::worker::FindObjectRegion(*model, options.Region(), &warnings);
    if (!region.ok()) {
      std::cerr << "mvs_tool: " << region.status().message() << "\n";
      return 2;
    }
    for (const std::string& warning : warnings) std::cerr << "mvs_tool: " << warning << "\n";
    std::cout << (region->has_value() ? svbrdf::worker::RegionToJson(**region) : "null")
              << std::endl;
    return 0;
  }
  svbrdf::worker::MvsInput input;
  input.model = &*model;
  for (const auto& [id, image] : model->images) {
    input.image_paths[image.name] = (fs::path(images_dir) / image.name).string();
  }
  const svbrdf::common::Progress progress([quiet](const svbrdf::common::ProgressEvent& event) {
    if (!quiet) std::cerr << "mvs: " << event.message << std::endl;
  });
  svbrdf::common::CancelToken cancel;
  nlohmann::json summary;
  absl::Status written;
  if (!out_dir.empty()) {
    absl::StatusOr<svbrdf::worker::MvsResult> result =
        svbrdf::worker::RunMvs(options, input, workspace, progress, cancel);
    if (!result.ok()) {
      std::cerr << "mvs_tool: " << result.status().ToString() << "\n";
      return 1;
    }
    written = WriteModelDir(out_dir, result->mesh, *model);
    if (!written.ok()) {
      std::cerr << "mvs_tool: " << written.message() << "\n";
      return 1;
    }
    summary["points"] = result->points;
    summary["depth_maps"] = result->depth_maps;
    summary["seconds_per_depth_map"] = result->seconds_per_depth_map;
    summary["vertices"] = result->mesh.NumVertices();
    summary["warnings"] = result->warnings;
  }
  if (!baseline_dir.empty()) {
    absl::StatusOr<Mesh> baseline = svbrdf::worker::MeshFromSparsePoints(
        options, *model, (fs::path(baseline_dir) / "mvs").string(), progress, &cancel);
    if (!baseline.ok()) {
      std::cerr << "mvs_tool: baseline: " << baseline.status().ToString() << "\n";
      return 1;
    }
    written = WriteModelDir(baseline_dir, *baseline, *model);
    if (!written.ok()) {
      std::cerr << "mvs_tool: " << written.message() << "\n";
      return 1;
    }
    summary["baseline_vertices"] = baseline->NumVertices();
  }
  std::cout << summary.dump(2) << std::endl;
  return 0;
}

// Stage `mvs`: dense initial geometry on the CPU. COLMAP's patch_match_stereo needs CUDA, which
// the Debian build lacks (docs/DESIGN.md, "Dependencies"), so this stage computes depth and normal
// maps itself:
//
//   1. per registered photo, an undistorted grey view at reduced resolution with a foreground mask
//      (flash photos have a near-black background, which carries no texture);
//   2. per reference view, neighbour views from SfM co-visibility (shared 3D points, each weighted
//      by its triangulation angle: 0 below min_triangulation_angle_deg, rising to full weight at
//      10 degrees), with a small camera-layout term (peak at 15 degrees around the aim point)
//      that ranks views sharing no points, e.g. known poses without points (`--cameras`);
//      depth ranges from the points seen in the view, else from the silhouettes;
//   3. PatchMatch stereo (random init in the view's depth range, red-black propagation of planes,
//      random refinement of depth and normal; NCC over a window, mean of the best K neighbours);
//   4. geometric consistency filtering across views and fusion into an oriented point cloud,
//      written as WORKSPACE/fused.ply in COLMAP's layout;
//   5. screened Poisson meshing with `colmap poisson_mesher` (trim set explicitly; an empty cloud
//      is an error, never passed on), cleanup (largest component, faces far from every fused
//      point, degenerate triangles) and isotropic remeshing to a target vertex count.
//
// Where `colmap -h` reports CUDA and use_colmap_cuda allows it, steps 1-4 are COLMAP's
// image_undistorter, patch_match_stereo and stereo_fusion instead.
//
// Units: lengths are in the sparse model's unit (metres for known poses; arbitrary after SfM),
// so every distance threshold below is relative (to depth, to pixel footprint) or in pixels.
#pragma once

#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/formats/colmap_model.h"
#include "common/mesh/mesh.h"
#include "common/progress/progress.h"
#include "worker/mvs/free_space.h"
#include "worker/mvs/stereo.h"
#include "worker/region/object_region.h"

namespace svbrdf::worker {

struct MvsOptions {
  // --- Views ---
  // Longer side of the images PatchMatch works on, pixels (photos are shrunk, never enlarged).
  // Default 480.
  int max_image_size_px = 480;
  // Grey level (sRGB-encoded, 0-1) below which a pixel is background: no depth is estimated
  // there. Default 0.06 (about 15/255).
  double black_level = 0.06;
  // Foreground mask erosion, pixels of the reduced image. Default 1.
  int mask_erode_px = 1;

  // --- The object's region (worker/region) ---
  // "auto": found from the SfM points (framed by the cameras, above the support planes); "off":
  // the whole scene; or a box "xmin,ymin,zmin,xmax,ymax,zmax" in SfM's frame. Stereo looks only
  // through it and the mesh keeps only the points inside. Default auto.
  std::string object_region = "auto";
  // Keep the floor or table under the object in the mesh instead of cutting it. Default false.
  bool keep_support = false;
  // The region options these two set (the others at their defaults).
  RegionOptions Region() const;

  // --- Neighbour selection ---
  // Source views per reference view, the best by co-visibility. Default 5: more gain little
  // accuracy for much more time (figures: docs/ACCURACY.md).
  int num_neighbours = 5;
  // Shared points (or view-angle pairs without points) below this triangulation angle do not
  // count, degrees. Default 2.
  double min_triangulation_angle_deg = 2.0;
  // Views looking more than this far apart are never neighbours, degrees. Default 60.
  double max_view_angle_deg = 60.0;

  // --- PatchMatch ---
  // NCC window half size, pixels of the reduced image (window = 2r+1). Default 5.
  int patch_radius_px = 5;
  // Sampling step inside the window, pixels. Default 2 (6x6 samples for radius 5).
  int patch_step_px = 2;
  // Red-black sweeps (propagation + refinement). Default 4.
  int iterations = 4;
  // Aggregated cost: mean over the best this many source views. Default 3.
  int num_best_views = 3;
  // Random perturbation rounds per pixel and sweep (the first tries depth, normal and both; the
  // others both), each half the size of the previous. Default 3.
  int refinement_steps = 3;
  // Depth range margin around the sparse points' depths (fraction of the range). Default 0.3.
  double depth_margin = 0.3;
  // Random seed (same seed, same depth maps). Default 1.
  uint64_t seed = 1;

  // --- Filtering and fusion ---
  // Pixels with aggregated cost 1 - NCC above this are dropped (so NCC >= 1 - this). Default 0.5.
  double max_cost = 0.5;
  // Other views whose depth maps must agree with a pixel for it to be fused. Default 2.
  int min_consistent_views = 2;
  // Forward-backward reprojection error allowed for agreement, pixels. Default 1.
  double max_reprojection_px = 1.0;
  // Relative depth difference allowed for agreement. Default 0.01.
  double max_relative_depth = 0.01;
  // Normal angle difference allowed for agreement, degrees. Default 30.
  double max_normal_angle_deg = 30.0;
  // Fusion voxel, in multiples of the median pixel footprint (depth / focal). Default 2: a finer
  // voxel gives many more points and Poisson time for the same accuracy (figures:
  // docs/ACCURACY.md).
  double fusion_voxel_px = 2.0;
  // Fewer fused points than this is an error ("not enough texture/overlap"). Default 500.
  int min_points = 500;

  // --- Meshing ---
  // Octree depth of screened Poisson (colmap's --PoissonMeshing.depth). Default 8.
  int poisson_depth = 8;
  // Density trim of colmap's poisson_mesher (--PoissonMeshing.trim); colmap's own default 10
  // returns an EMPTY mesh on our clouds. 0 = none. Default 5.
  double poisson_trim = 5.0;
  // Screened Poisson's screening weight, how closely the surface keeps to the points against the
  // smoothness of their normal field (colmap's --PoissonMeshing.point_weight). Default 1,
  // colmap's; higher weights and depths did not change the result (figures: docs/ACCURACY.md).
  double poisson_point_weight = 1.0;
  // Faces whose centroid is farther than this from every fused point are removed, in multiples of
  // the fusion voxel. 0 keeps them all. Default 10.
  double max_face_distance_voxels = 10.0;
  // Faces the depth maps rule out (free_space.h: at least free_space_min_views views saw beyond
  // the face by more than free_space_margin of its depth and more of them than saw on it, or
  // saw something in front of it and none saw it) are removed, from the initial mesh and from
  // the geometry rounds' meshes: Poisson's tent from an object's bulge down to its floor, and
  // what it hangs unseen in the gap under the bulge. 0 views = off. Defaults 3 and 0.03.
  int free_space_min_views = 3;
  double free_space_margin = 0.03;
  // Where the object's region found a support plane, also remove the faces that point down and
  // that no view faces (FreeSpaceOptions::support_up): the cap Poisson closes the object's
  // underside with above the floor's cut. Default true.
  bool cut_unfaced_on_support = true;
  // Vertex count of the final mesh (isotropic remeshing); 0 keeps Poisson's mesh. Default 30000.
  int target_vertices = 30000;
  // poisson_mesher threads (--PoissonMeshing.num_threads; -1 = all cores). Default 1: its OpenMP
  // threads spin while they wait, which costs far more CPU on a shared box (figures:
  // docs/ACCURACY.md).
  int poisson_num_threads = 1;
  // poisson_mesher wall-clock limit, seconds. Default 600.
  double poisson_timeout_s = 600;

  // --- COLMAP dense stereo ---
  // "auto": use COLMAP's patch_match_stereo + stereo_fusion when `colmap -h` reports CUDA;
  // "on": require it (error without CUDA); "off": always the CPU PatchMatch above. Default auto.
  std::string use_colmap_cuda = "auto";
  // Program name or path of COLMAP. Default "colmap".
  std::string colmap = "colmap";

  // OK, or InvalidArgument naming the first bad field by its config key ("mvs.iterations must be
  // >= 1, got 0").
  absl::Status Check() const;

  // Calls f(name, field, help) for every field (config files, --help; worker/pipeline/options).
  template <typename F>
  void VisitFields(F&& f) {
    f("max_image_size_px", max_image_size_px, "longer side of the images PatchMatch uses (px)");
    f("black_level", black_level, "grey level (sRGB 0-1) below which a pixel is background");
    f("mask_erode_px", mask_erode_px, "foreground mask erosion (px of the reduced image)");
    f("object_region", object_region,
      "the object's region: auto, off, or a box xmin,ymin,zmin,xmax,ymax,zmax in SfM's frame");
    f("keep_support", keep_support, "keep the floor or table under the object in the mesh");
    f("num_neighbours", num_neighbours, "source views per reference view");
    f("min_triangulation_angle_deg", min_triangulation_angle_deg,
      "shared points below this triangulation angle do not count (degrees)");
    f("max_view_angle_deg", max_view_angle_deg, "views further apart are never neighbours (deg)");
    f("patch_radius_px", patch_radius_px, "NCC window half size (px)");
    f("patch_step_px", patch_step_px, "sampling step inside the NCC window (px)");
    f("iterations", iterations, "PatchMatch red-black sweeps");
    f("num_best_views", num_best_views, "cost = mean over the best this many source views");
    f("refinement_steps", refinement_steps, "random perturbations per pixel and sweep");
    f("depth_margin", depth_margin, "depth range margin around the sparse points (fraction)");
    f("seed", seed, "random seed of PatchMatch");
    f("max_cost", max_cost, "pixels with cost 1 - NCC above this are dropped");
    f("min_consistent_views", min_consistent_views, "views that must agree for fusion");
    f("max_reprojection_px", max_reprojection_px, "forward-backward reprojection error (px)");
    f("max_relative_depth", max_relative_depth, "relative depth difference allowed");
    f("max_normal_angle_deg", max_normal_angle_deg, "normal difference allowed (degrees)");
    f("fusion_voxel_px", fusion_voxel_px, "fusion voxel in pixel footprints");
    f("min_points", min_points, "fewer fused points than this is an error");
    f("poisson_depth", poisson_depth, "screened Poisson octree depth");
    f("poisson_trim", poisson_trim, "poisson_mesher density trim (0 = none)");
    f("poisson_point_weight", poisson_point_weight,
      "screened Poisson's weight of the points against the normals' smoothness");
    f("max_face_distance_voxels", max_face_distance_voxels,
      "faces farther than this from every point are removed (fusion voxels; 0 keeps all)");
    f("free_space_min_views", free_space_min_views,
      "faces this many depth maps saw past, or none saw, are removed (0 = off)");
    f("free_space_margin", free_space_margin,
      "a depth map saw past a face when deeper by more than this fraction of its depth");
    f("cut_unfaced_on_support", cut_unfaced_on_support,
      "on an object standing on a support, also remove the downward faces no photo faces "
      "(Poisson's cap over the unseen underside)");
    f("target_vertices", target_vertices, "vertex count after remeshing (0 keeps Poisson's)");
    f("poisson_num_threads", poisson_num_threads,
      "poisson_mesher threads (-1 = all cores; its OpenMP threads spin on a busy box)");
    f("poisson_timeout_s", poisson_timeout_s, "poisson_mesher time limit (s)");
    f("use_colmap_cuda", use_colmap_cuda, "COLMAP's CUDA dense stereo: auto, on or off");
    f("colmap", colmap, "COLMAP executable for the mvs stage");
  }
};

struct MvsInput {
  // Registered cameras and images; points3d with tracks drive neighbour selection and depth
  // ranges (a model without points falls back on the camera layout and the silhouettes).
  const common::SparseModel* model = nullptr;
  // Image name (as in the model) -> file ReadImage can read, pixels exactly as COLMAP saw them.
  // Images of the model without an entry are skipped with a warning.
  std::map<std::string, std::string> image_paths;
};

struct MvsResult {
  common::Mesh mesh;  // closed-ish triangle mesh with vertex normals, model units and frame
  int points = 0;     // fused points meshed (fused.ply's vertex count)
  // Fused points dropped outside the object's region's box. Those of the support inside the box
  // are meshed (Poisson then meets the floor instead of closing the object above it in a skirt)
  // and cut off the mesh with it.
  int points_outside_region = 0;
  std::optional<ObjectRegion> region;  // the object's region, none when the scene was kept
  // The depth maps, for carving the geometry rounds' meshes (PointCloudInputs::free_space);
  // empty when COLMAP's stereo made the cloud.
  std::shared_ptr<const std::vector<DepthView>> depth_views;
  int faces_seen_through = 0;  // removed from the mesh (free_space_min_views): seen past or unseen
  // The fused points on the support (the floor inside the region's box): the geometry rounds'
  // Poisson gets them too, so that it meets the floor as this stage's did instead of closing the
  // object's unseen underside in a cap above the cut.
  std::vector<FusedPoint> support_points;
  int depth_maps = 0;
  double seconds_per_depth_map = 0;  // wall clock of PatchMatch, averaged
  std::vector<std::string> warnings;
};

// Runs the stage. Writes WORKSPACE/fused.ply and WORKSPACE/meshed.ply (Poisson, before cleanup)
// and poisson.log; `workspace_dir` is created if needed. Progress: stage "mvs",
// "[i/n] depth map of IMG_0012.jpg", then fusion and meshing. Errors: InvalidArgument for bad
// options or input (no model, fewer than 2 usable images, size mismatch), FailedPrecondition with
// what to do when the photos give too few consistent points or Poisson yields an empty mesh,
// Cancelled on cancel, DeadlineExceeded on the Poisson timeout, Internal when colmap fails (with
// its last output lines), RunSubprocess's error when colmap cannot be started.
//
// The dense mesh is about twice as close to the truth as MeshFromSparsePoints', and only as good
// as SfM's focal length (figures: docs/ACCURACY.md, "What the mvs stage reaches").
absl::StatusOr<MvsResult> RunMvs(const MvsOptions& options, const MvsInput& input,
                                 const std::string& workspace_dir, const common::Progress& progress,
                                 const common::CancelToken& cancel);

// The baseline: screened Poisson on the SfM points (track length >= 2), normals from a PCA of
// each point's 12 nearest neighbours, oriented toward the cameras that see the point; then the
// same cleanup and remeshing as RunMvs. Writes WORKSPACE/sparse_points.ply. Fails with
// FailedPrecondition when the model has fewer than options.min_points / 10 (at least 20) points.
absl::StatusOr<common::Mesh> MeshFromSparsePoints(const MvsOptions& options,
                                                  const common::SparseModel& model,
                                                  const std::string& workspace_dir,
                                                  const common::Progress& progress = {},
                                                  const common::CancelToken* cancel = nullptr);

// The oriented cloud MeshPointCloud meshes and where its files go; all of it outlives the call.
struct PointCloudInputs {
  const std::vector<FusedPoint>& points;
  // The cloud's typical point distance (model units), used for removing faces far from points.
  double point_spacing;
  const std::string& ply_path;       // written, in COLMAP's fused.ply layout
  const std::string& workspace_dir;  // WORKSPACE/meshed.ply is read back from here
  // The object's region: the mesh is cut to it (ObjectRegion::Contains), the support under the
  // object and whatever else the cloud held outside it. None: the whole mesh is kept.
  const ObjectRegion* region = nullptr;
  // The depth maps: faces they saw past are removed (MvsOptions::free_space_min_views). None:
  // no carving.
  const std::vector<DepthView>* free_space = nullptr;
  int* faces_seen_through = nullptr;  // receives how many, when given
};

// Reverses every triangle of `mesh` when most faces (near a point, within `radius`) point against
// the nearest oriented point's normal; returns whether it did. Oriented points know which side
// the cameras saw; a mesh's signed volume does not, for an open surface.
bool OrientLikePoints(const std::vector<FusedPoint>& points, double radius, common::Mesh* mesh);

// Screened Poisson of an oriented cloud via `colmap poisson_mesher`, then cleanup and remeshing
// (steps 5 above). Never runs colmap on an empty cloud: FailedPrecondition instead.
// `cloud.ply_path` is written (COLMAP's fused.ply layout) and WORKSPACE/meshed.ply read back.
absl::StatusOr<common::Mesh> MeshPointCloud(const MvsOptions& options,
                                            const PointCloudInputs& cloud,
                                            const common::Progress& progress,
                                            const common::CancelToken* cancel,
                                            std::vector<std::string>* warnings);

}  // namespace svbrdf::worker

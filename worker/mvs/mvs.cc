#include "worker/mvs/mvs.h"

#include <tbb/parallel_for.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <nanoflann.hpp>
#include <numbers>
#include <unordered_map>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/image/image_io.h"
#include "common/mesh/ply.h"
#include "common/stats/stats.h"
#include "common/status/status_macros.h"
#include "common/subprocess/subprocess.h"
#include "worker/region/object_region.h"

namespace svbrdf::worker {
namespace {

constexpr common::Stage kStage = common::Stage::kMvs;

double Deg(double rad) { return rad * 180.0 / std::numbers::pi; }

double AngleBetween(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const double c = a.dot(b) / std::max(1e-300, a.norm() * b.norm());
  return std::acos(std::clamp(c, -1.0, 1.0));
}

absl::StatusOr<bool> ColmapHasCuda(const MvsOptions& options, const common::CancelToken* cancel) {
  common::SubprocessOptions sub;
  sub.argv = {options.colmap, "-h"};
  sub.env = common::kGlogToStderrEnv;
  sub.timeout_s = 60;
  sub.cancel = cancel;
  SVBRDF_ASSIGN_OR_RETURN(common::SubprocessResult result, common::RunSubprocess(sub));
  const std::string text = result.TailText();
  return text.find("with CUDA") != std::string::npos;
}

// Neighbour scores: shared SfM points weighted by triangulation angle (full weight from 10
// degrees up), plus a small camera-layout term so that views without shared points still get
// neighbours looking at the object from about 15 degrees away.
std::vector<std::vector<int>> SelectNeighbours(const MvsOptions& options,
                                               const common::SparseModel& model,
                                               const std::vector<const common::Image*>& images,
                                               const Eigen::Vector3d& aim_point) {
  const int n = static_cast<int>(images.size());
  std::unordered_map<int, int> index_of;
  for (int i = 0; i < n; ++i) index_of[images[i]->image_id] = i;
  std::vector<Eigen::Vector3d> centers(n);
  for (int i = 0; i < n; ++i) centers[i] = images[i]->CenterInWorld();
  const double min_angle = options.min_triangulation_angle_deg * std::numbers::pi / 180;
  const double max_angle = options.max_view_angle_deg * std::numbers::pi / 180;
  std::vector<double> score(static_cast<size_t>(n) * n, 0.0);
  for (const common::Point3D& point : model.points3d) {
    std::vector<int> seen;
    for (const auto& [image_id, unused] : point.track) {
      auto it = index_of.find(image_id);
      if (it != index_of.end()) seen.push_back(it->second);
    }
    std::sort(seen.begin(), seen.end());
    seen.erase(std::unique(seen.begin(), seen.end()), seen.end());
    for (size_t a = 0; a < seen.size(); ++a) {
      for (size_t b = a + 1; b < seen.size(); ++b) {
        const double angle =
            AngleBetween(centers[seen[a]] - point.xyz, centers[seen[b]] - point.xyz);
        if (angle < min_angle || angle > max_angle) continue;
        const double w = std::min(1.0, angle / (10 * std::numbers::pi / 180));
        score[seen[a] * n + seen[b]] += w;
        score[seen[b] * n + seen[a]] += w;
      }
    }
  }
  std::vector<std::vector<int>> neighbours(n);
  for (int i = 0; i < n; ++i) {
    std::vector<std::pair<double, int>> ranked;
    for (int j = 0; j < n; ++j) {
      if (j == i) continue;
      const double view_angle =
          AngleBetween(images[i]->ViewDirectionInWorld(), images[j]->ViewDirectionInWorld());
      const double tri_angle = AngleBetween(centers[i] - aim_point, centers[j] - aim_point);
      if (view_angle > max_angle || tri_angle < min_angle) continue;
      const double x = (Deg(tri_angle) - 15.0) / 15.0;
      const double s = score[i * n + j] + 1e-3 * std::exp(-x * x);
      ranked.push_back({-s, j});
    }
    std::sort(ranked.begin(), ranked.end());
    for (size_t k = 0; k < ranked.size() && static_cast<int>(k) < options.num_neighbours; ++k) {
      neighbours[i].push_back(ranked[k].second);
    }
  }
  return neighbours;
}

// Depth range of a view: the sparse points (of the object, when its region is known) that project
// into it, widened by depth_margin; with fewer than 20 such points, the aim point's depth +- 1.5
// object radii.
std::pair<double, double> DepthRange(const MvsOptions& options,
                                     const std::vector<Eigen::Vector3d>& points,
                                     const StereoView& view, const Eigen::Vector3d& aim_point,
                                     double object_radius) {
  std::vector<double> depths;
  for (const Eigen::Vector3d& point : points) {
    const Eigen::Vector3d in_cam = view.R * point + view.t;
    if (in_cam.z() <= 0) continue;
    const Eigen::Vector3d h = view.K * in_cam;
    const double u = h.x() / h.z(), v = h.y() / h.z();
    if (u < 0 || v < 0 || u >= view.width || v >= view.height) continue;
    depths.push_back(in_cam.z());
  }
  if (depths.size() >= 20) {
    const double lo = common::Quantile(&depths, 0.01), hi = common::Quantile(&depths, 0.99);
    const double margin = options.depth_margin * std::max(hi - lo, 0.05 * hi);
    return {std::max(lo - margin, 0.2 * lo), hi + margin};
  }
  const double d = (view.R * aim_point + view.t).z();
  return {std::max(d - 1.5 * object_radius, 0.05 * std::abs(d)), d + 1.5 * object_radius};
}

// Object radius from the silhouettes: per view, the widest angle between the ray to the aim
// point and a foreground pixel's ray, times the aim point's distance; the median over views.
double SilhouetteRadius(const std::vector<StereoView>& views, const Eigen::Vector3d& aim_point) {
  std::vector<double> radii;
  for (const StereoView& view : views) {
    const Eigen::Vector3d aim_in_cam = view.R * aim_point + view.t;
    if (aim_in_cam.z() <= 0) continue;
    double max_angle = 0;
    for (int y = 0; y < view.height; y += 2) {
      for (int x = 0; x < view.width; x += 2) {
        if (!view.Foreground(x, y)) continue;
        const Eigen::Vector3d ray = view.K_inv * Eigen::Vector3d(x + 0.5, y + 0.5, 1.0);
        max_angle = std::max(max_angle, AngleBetween(ray, aim_in_cam));
      }
    }
    radii.push_back(aim_in_cam.norm() * std::sin(std::min(max_angle, std::numbers::pi / 2)));
  }
  return common::Median(radii);
}

// Removes triangles that repeat a corner or have (numerically) no area.
common::Mesh RemoveDegenerate(const common::Mesh& mesh) {
  common::Mesh out;
  out.positions = mesh.positions;
  double mean_edge2 = 0;
  for (const Eigen::Vector3i& t : mesh.triangles) {
    mean_edge2 += (mesh.positions[t[1]] - mesh.positions[t[0]]).squaredNorm();
  }
  mean_edge2 /= std::max<size_t>(1, mesh.triangles.size());
  for (size_t f = 0; f < mesh.triangles.size(); ++f) {
    const Eigen::Vector3i& t = mesh.triangles[f];
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) continue;
    if (common::FaceNormalScaled(mesh, static_cast<int>(f)).norm() < 1e-10 * mean_edge2) continue;
    out.triangles.push_back(t);
  }
  return out;
}

// Removes faces whose centroid is farther than max_distance from every point.
// The points hashed into cells of `cell` size, for the nearest point within that distance.
class PointGrid {
 public:
  PointGrid(const std::vector<FusedPoint>& points, double cell) : points_(points), cell_(cell) {
    for (size_t i = 0; i < points.size(); ++i) {
      cells_[Hash(Key(points[i].position.cast<double>()))].push_back(i);
    }
  }
  // The nearest point within `cell` of c, or -1.
  int Nearest(const Eigen::Vector3d& c) const {
    const auto k = Key(c);
    int best = -1;
    double best2 = cell_ * cell_;
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          auto it = cells_.find(Hash({k[0] + dx, k[1] + dy, k[2] + dz}));
          if (it == cells_.end()) continue;
          for (size_t i : it->second) {
            const double d2 = (points_[i].position.cast<double>() - c).squaredNorm();
            if (d2 <= best2) {
              best2 = d2;
              best = static_cast<int>(i);
            }
          }
        }
    return best;
  }

 private:
  std::array<int64_t, 3> Key(const Eigen::Vector3d& p) const {
    const Eigen::Vector3d g = (p / cell_).array().floor();
    return {static_cast<int64_t>(g.x()), static_cast<int64_t>(g.y()), static_cast<int64_t>(g.z())};
  }
  static uint64_t Hash(const std::array<int64_t, 3>& k) {
    return static_cast<uint64_t>(k[0] * 73856093LL) ^ static_cast<uint64_t>(k[1] * 19349663LL) ^
           static_cast<uint64_t>(k[2] * 83492791LL);
  }
  const std::vector<FusedPoint>& points_;
  double cell_;
  std::unordered_map<uint64_t, std::vector<size_t>> cells_;
};

Eigen::Vector3d FaceCentre(const common::Mesh& mesh, const Eigen::Vector3i& t) {
  return (mesh.positions[t[0]] + mesh.positions[t[1]] + mesh.positions[t[2]]) / 3.0;
}

common::Mesh RemoveFacesFarFromPoints(const common::Mesh& mesh,
                                      const std::vector<FusedPoint>& points, double max_distance) {
  const PointGrid grid(points, max_distance);
  std::vector<uint8_t> keep(mesh.triangles.size(), 0);
  tbb::parallel_for(size_t{0}, mesh.triangles.size(), [&](size_t f) {
    keep[f] = grid.Nearest(FaceCentre(mesh, mesh.triangles[f])) >= 0;
  });
  common::Mesh out;
  out.positions = mesh.positions;
  for (size_t f = 0; f < mesh.triangles.size(); ++f) {
    if (keep[f]) out.triangles.push_back(mesh.triangles[f]);
  }
  return out;
}

// The faces of `mesh` whose centre is in the object's region.
common::Mesh CutToRegion(const ObjectRegion& region, const common::Mesh& mesh) {
  std::vector<bool> keep(mesh.triangles.size());
  for (size_t f = 0; f < mesh.triangles.size(); ++f) {
    keep[f] = region.Contains(FaceCentre(mesh, mesh.triangles[f]));
  }
  return common::KeepTriangles(mesh, keep);
}

}  // namespace

bool OrientLikePoints(const std::vector<FusedPoint>& points, double radius, common::Mesh* mesh) {
  if (points.empty() || !(radius > 0) || mesh->triangles.empty()) return false;
  const PointGrid grid(points, radius);
  // At most ~20000 faces vote: plenty for a majority, cheap on a million-face mesh.
  const size_t stride = std::max<size_t>(1, mesh->triangles.size() / 20000);
  int64_t agree = 0, disagree = 0;
  for (size_t f = 0; f < mesh->triangles.size(); f += stride) {
    const Eigen::Vector3i& t = mesh->triangles[f];
    const Eigen::Vector3d c = FaceCentre(*mesh, t);
    const int nearest = grid.Nearest(c);
    if (nearest < 0) continue;
    const Eigen::Vector3d n = (mesh->positions[t[1]] - mesh->positions[t[0]])
                                  .cross(mesh->positions[t[2]] - mesh->positions[t[0]]);
    const double dot = n.dot(points[nearest].normal.cast<double>());
    if (dot > 0) ++agree;
    if (dot < 0) ++disagree;
  }
  if (disagree <= agree) return false;
  for (Eigen::Vector3i& t : mesh->triangles) std::swap(t[1], t[2]);
  return true;
}

RegionOptions MvsOptions::Region() const {
  RegionOptions region;
  region.object_region = object_region;
  region.keep_support = keep_support;
  return region;
}

absl::Status MvsOptions::Check() const {
  auto bad = [](const std::string& field, const std::string& need, auto value) {
    return absl::InvalidArgumentError(
        absl::StrCat("mvs.", field, " must be ", need, ", got ", value));
  };
  if (max_image_size_px < 32) return bad("max_image_size_px", ">= 32", max_image_size_px);
  if (!(black_level >= 0 && black_level < 1)) return bad("black_level", "in [0, 1)", black_level);
  if (mask_erode_px < 0) return bad("mask_erode_px", ">= 0", mask_erode_px);
  if (object_region != "auto" && object_region != "off") {
    SVBRDF_RETURN_IF_ERROR(ParseRegionBox(object_region).status());
  }
  if (num_neighbours < 1) return bad("num_neighbours", ">= 1", num_neighbours);
  if (!(min_triangulation_angle_deg >= 0 && min_triangulation_angle_deg < 90))
    return bad("min_triangulation_angle_deg", "in [0, 90)", min_triangulation_angle_deg);
  if (!(max_view_angle_deg > min_triangulation_angle_deg && max_view_angle_deg <= 180))
    return bad("max_view_angle_deg", "in (min_triangulation_angle_deg, 180]", max_view_angle_deg);
  if (patch_radius_px < 1 || patch_radius_px > 15)
    return bad("patch_radius_px", "in [1, 15]", patch_radius_px);
  if (patch_step_px < 1 || patch_step_px > patch_radius_px)
    return bad("patch_step_px", "in [1, patch_radius_px]", patch_step_px);
  if (iterations < 1) return bad("iterations", ">= 1", iterations);
  if (num_best_views < 1) return bad("num_best_views", ">= 1", num_best_views);
  if (refinement_steps < 0) return bad("refinement_steps", ">= 0", refinement_steps);
  if (!(depth_margin >= 0)) return bad("depth_margin", ">= 0", depth_margin);
  if (!(max_cost > 0 && max_cost <= 2)) return bad("max_cost", "in (0, 2]", max_cost);
  if (min_consistent_views < 0) return bad("min_consistent_views", ">= 0", min_consistent_views);
  if (!(max_reprojection_px > 0)) return bad("max_reprojection_px", "> 0", max_reprojection_px);
  if (!(max_relative_depth > 0)) return bad("max_relative_depth", "> 0", max_relative_depth);
  if (!(max_normal_angle_deg > 0 && max_normal_angle_deg <= 180))
    return bad("max_normal_angle_deg", "in (0, 180]", max_normal_angle_deg);
  if (!(fusion_voxel_px > 0)) return bad("fusion_voxel_px", "> 0", fusion_voxel_px);
  if (min_points < 1) return bad("min_points", ">= 1", min_points);
  if (poisson_depth < 5 || poisson_depth > 13)
    return bad("poisson_depth", "in [5, 13]", poisson_depth);
  if (!(poisson_trim >= 0 && poisson_trim < 20))
    return bad("poisson_trim", "in [0, 20)", poisson_trim);
  if (!(poisson_point_weight >= 0 && poisson_point_weight <= 1000))
    return bad("poisson_point_weight", "in [0, 1000]", poisson_point_weight);
  if (!(max_face_distance_voxels >= 0))
    return bad("max_face_distance_voxels", ">= 0", max_face_distance_voxels);
  if (free_space_min_views < 0)
    return bad("free_space_min_views", ">= 0 (0 = off)", free_space_min_views);
  if (!(free_space_margin > 0 && free_space_margin < 1))
    return bad("free_space_margin", "in (0, 1)", free_space_margin);
  if (target_vertices != 0 && target_vertices < 100)
    return bad("target_vertices", "0 or >= 100", target_vertices);
  if (poisson_num_threads < 1 && poisson_num_threads != -1)
    return bad("poisson_num_threads", ">= 1 or -1 (all cores)", poisson_num_threads);
  if (!(poisson_timeout_s > 0)) return bad("poisson_timeout_s", "> 0", poisson_timeout_s);
  if (use_colmap_cuda != "auto" && use_colmap_cuda != "on" && use_colmap_cuda != "off")
    return bad("use_colmap_cuda", "\"auto\", \"on\" or \"off\"", "\"" + use_colmap_cuda + "\"");
  if (colmap.empty()) return bad("colmap", "a program name or path", "\"\"");
  return absl::OkStatus();
}

absl::StatusOr<common::Mesh> MeshPointCloud(const MvsOptions& options,
                                            const PointCloudInputs& cloud,
                                            const common::Progress& progress,
                                            const common::CancelToken* cancel,
                                            std::vector<std::string>* warnings) {
  const std::vector<FusedPoint>& points = cloud.points;
  const double point_spacing = cloud.point_spacing;
  const std::string& ply_path = cloud.ply_path;
  const std::string& workspace_dir = cloud.workspace_dir;
  // colmap poisson_mesher segfaults on an empty cloud (docs/DESIGN.md, "Dependencies"): never
  // call it so.
  if (points.empty()) {
    return absl::FailedPreconditionError(
        "no points to mesh: the photos gave no consistent depth; take more photos with more "
        "overlap (about 70%) of a textured, well lit object");
  }
  SVBRDF_RETURN_IF_ERROR(WriteFusedPly(ply_path, points));
  const std::string meshed = (std::filesystem::path(workspace_dir) / "meshed.ply").string();
  std::filesystem::remove(meshed);
  progress.Report(kStage, 0.92,
                  absl::StrCat("screened Poisson on ", points.size(), " points (depth ",
                               options.poisson_depth, ", trim ", options.poisson_trim,
                               ", point weight ", options.poisson_point_weight, ")"));
  common::SubprocessOptions sub;
  sub.argv = {options.colmap, "poisson_mesher", "--input_path", ply_path, "--output_path", meshed,
              "--PoissonMeshing.depth", std::to_string(options.poisson_depth),
              "--PoissonMeshing.trim", absl::StrFormat("%g", options.poisson_trim),
              "--PoissonMeshing.point_weight", absl::StrFormat("%g", options.poisson_point_weight),
              // Unset, colmap takes every core and its spinning OpenMP threads starve on a
              // shared box: a CI run with another test busy timed out at 600 s.
              "--PoissonMeshing.num_threads", std::to_string(options.poisson_num_threads),
              // COLMAP's own option resets glog's: without it a log file is left in $TMPDIR.
              "--log_to_stderr", "1"};
  sub.timeout_s = options.poisson_timeout_s;
  sub.env = common::kGlogToStderrEnv;
  sub.cancel = cancel;
  sub.log_path = (std::filesystem::path(workspace_dir) / "poisson.log").string();
  SVBRDF_ASSIGN_OR_RETURN(common::SubprocessResult run, common::RunSubprocess(sub));
  if (run.cancelled) return absl::CancelledError("mvs: Poisson meshing cancelled");
  if (run.timed_out) {
    // A busy machine is one cause: another attempt may finish in time.
    return common::MarkRetryable(absl::DeadlineExceededError(
        absl::StrCat("colmap poisson_mesher took longer than ", options.poisson_timeout_s,
                     " s; lower poisson_depth or raise poisson_timeout_s")));
  }
  if (!run.Succeeded()) {
    absl::Status failed =
        absl::InternalError(absl::StrCat("colmap poisson_mesher failed (exit ", run.exit_code,
                                         ", signal ", run.term_signal, "): ", run.TailText()));
    return run.KilledFromOutside() ? common::MarkRetryable(failed) : failed;
  }
  // colmap's Poisson now and then writes a NaN vertex (a CI run met one in 62k): drop it.
  int non_finite = 0;
  absl::StatusOr<common::Mesh> poisson = common::ReadPlyDroppingNonFinite(meshed, &non_finite);
  if (!poisson.ok()) return common::Annotate(poisson.status(), "reading colmap's Poisson mesh");
  if (non_finite > 0 && warnings != nullptr) {
    warnings->push_back(absl::StrCat("colmap poisson_mesher wrote ", non_finite,
                                     " vertices with a non-finite position; dropped them and "
                                     "their triangles"));
  }
  if (poisson->NumVertices() == 0 || poisson->NumTriangles() == 0) {
    return absl::FailedPreconditionError(
        absl::StrCat("colmap poisson_mesher returned an empty mesh from ", points.size(),
                     " points with trim ", options.poisson_trim, ": lower mvs.poisson_trim"));
  }
  // Cleanup: degenerate triangles, far faces, largest component.
  common::Mesh mesh = RemoveDegenerate(*poisson);
  if (options.max_face_distance_voxels > 0 && point_spacing > 0) {
    mesh = RemoveFacesFarFromPoints(mesh, points, options.max_face_distance_voxels * point_spacing);
  }
  if (cloud.region != nullptr) mesh = CutToRegion(*cloud.region, mesh);
  mesh = common::LargestComponent(mesh);
  if (mesh.NumTriangles() == 0) {
    return absl::FailedPreconditionError(
        "the Poisson mesh has no faces near the fused points; raise "
        "mvs.max_face_distance_voxels or lower poisson_trim");
  }
  // Poisson keeps its points' orientation; should the winding come out reversed, the points'
  // normals (facing their cameras, or a geometry round's fitted shading normals) turn it back.
  // A signed volume cannot: an open, trimmed surface (an object on its floor) has none.
  OrientLikePoints(
      points, std::max(3 * point_spacing, options.max_face_distance_voxels * point_spacing), &mesh);
  if (cloud.free_space != nullptr && options.free_space_min_views > 0) {  // needs the orientation
    int removed = 0;
    FreeSpaceOptions free_space{options.free_space_margin, options.free_space_min_views};
    if (options.cut_unfaced_on_support && cloud.region != nullptr &&
        !cloud.region->support.empty()) {
      free_space.support_up = cloud.region->support.front().normal;
    }
    mesh = common::LargestComponent(
        RemoveFacesSeenThrough(*cloud.free_space, free_space, mesh, &removed));
    if (cloud.faces_seen_through != nullptr) *cloud.faces_seen_through = removed;
    if (mesh.NumTriangles() == 0) {
      return absl::FailedPreconditionError(
          "the depth maps rule out every face of the Poisson mesh; set "
          "mvs.free_space_min_views 0");
    }
  }
  if (options.target_vertices > 0) {
    progress.Report(kStage, 0.97,
                    absl::StrCat("remeshing ", mesh.NumVertices(), " vertices to about ",
                                 options.target_vertices));
    const double area = common::SurfaceArea(mesh);
    const double edge = std::sqrt(2.0 * area / (std::sqrt(3.0) * options.target_vertices));
    absl::StatusOr<common::Mesh> remeshed = common::RemeshToEdgeLength(mesh, edge);
    if (remeshed.ok()) {
      mesh = common::LargestComponent(*remeshed);
    } else if (warnings != nullptr) {
      warnings->push_back(
          absl::StrCat("remeshing skipped (kept Poisson's mesh): ", remeshed.status().message()));
    }
  }
  mesh.vertex_properties.clear();
  mesh.normals = common::ComputeVertexNormals(mesh);
  return mesh;
}

namespace {

// COLMAP's own dense stereo (CUDA builds only): undistort, patch_match_stereo, stereo_fusion.
absl::Status RunColmapDense(const MvsOptions& options, const MvsInput& input,
                            const std::string& workspace_dir, const std::string& fused_path,
                            const common::Progress& progress, const common::CancelToken& cancel) {
  namespace fs = std::filesystem;
  const fs::path ws(workspace_dir);
  const fs::path images = ws / "colmap_images", sparse = ws / "colmap_sparse",
                 dense = ws / "colmap_dense";
  fs::create_directories(images);
  for (const auto& [name, path] : input.image_paths) {
    const fs::path link = images / name;
    fs::create_directories(link.parent_path());
    std::error_code ec;
    fs::remove(link, ec);
    fs::create_symlink(fs::absolute(path), link, ec);
    if (ec) return absl::InternalError(absl::StrCat("cannot link ", path, ": ", ec.message()));
  }
  SVBRDF_RETURN_IF_ERROR(common::WriteColmapText(sparse.string(), *input.model));
  const std::string size = std::to_string(options.max_image_size_px);
  const std::vector<std::vector<std::string>> steps = {
      {options.colmap, "image_undistorter", "--image_path", images.string(), "--input_path",
       sparse.string(), "--output_path", dense.string(), "--max_image_size", size},
      {options.colmap, "patch_match_stereo", "--workspace_path", dense.string(),
       "--PatchMatchStereo.geom_consistency", "true", "--PatchMatchStereo.max_image_size", size},
      {options.colmap, "stereo_fusion", "--workspace_path", dense.string(), "--output_path",
       fused_path, "--StereoFusion.min_num_pixels",
       std::to_string(std::max(2, options.min_consistent_views + 1))}};
  for (size_t i = 0; i < steps.size(); ++i) {
    progress.Report(kStage, 0.1 + 0.25 * i, absl::StrCat("colmap ", steps[i][1]));
    common::SubprocessOptions sub;
    sub.argv = steps[i];
    sub.env = common::kGlogToStderrEnv;
    sub.cancel = &cancel;
    sub.log_path = (ws / "colmap_dense.log").string();
    SVBRDF_ASSIGN_OR_RETURN(common::SubprocessResult run, common::RunSubprocess(sub));
    if (run.cancelled) return absl::CancelledError("mvs cancelled");
    if (!run.Succeeded()) {
      absl::Status failed =
          absl::InternalError(absl::StrCat("colmap ", steps[i][1], " failed: ", run.TailText()));
      return run.KilledFromOutside() ? common::MarkRetryable(failed) : failed;
    }
  }
  return absl::OkStatus();
}

// What every step of one RunMvs call shares; all of it outlives the call.
struct MvsRun {
  const MvsOptions& options;
  const MvsInput& input;
  const std::vector<const common::Image*>& images;  // with a file, in name order
  const std::optional<ObjectRegion>& region;        // the object's; none: the whole scene
  const common::Progress& progress;
  const common::CancelToken& cancel;
};

// The SfM points stereo takes its depth ranges from: the object's, when its region is known.
std::vector<Eigen::Vector3d> ObjectPoints(const MvsRun& run) {
  std::vector<Eigen::Vector3d> points;
  for (const common::Point3D& point : run.input.model->points3d) {
    if (!run.region || run.region->Contains(point.xyz)) points.push_back(point.xyz);
  }
  return points;
}

// Pixels whose ray misses the object's box are background: no depth is estimated there.
void MaskOutsideRegion(const ObjectRegion& region, StereoView* view) {
  const Eigen::Vector3d origin = -view->R.transpose() * view->t;
  for (int y = 0; y < view->height; ++y) {
    for (int x = 0; x < view->width; ++x) {
      uint8_t& m = view->mask[static_cast<size_t>(y) * view->width + x];
      if (m == 0) continue;
      const Eigen::Vector3d ray =
          view->R.transpose() * (view->K_inv * Eigen::Vector3d(x + 0.5, y + 0.5, 1));
      if (!region.RayMayHit(origin, ray)) m = 0;
    }
  }
}

// Drops the fused points outside the object's region's box (the room around it). The support
// inside the box stays for Poisson and is cut off its mesh.
void KeepPointsInBox(const std::optional<ObjectRegion>& region, std::vector<FusedPoint>* points) {
  if (!region) return;
  std::erase_if(*points,
                [&](const FusedPoint& p) { return !region->InBox(p.position.cast<double>()); });
}

// The fused cloud and its typical point distance (model units; 0 when unknown).
struct DenseCloud {
  std::vector<FusedPoint> points;
  double spacing = 0;
  std::shared_ptr<const std::vector<DepthView>> depth_views;  // our stereo's (free_space.h)
};

// The depth maps as free space sees them: the pixels whose cost passes max_cost.
std::shared_ptr<const std::vector<DepthView>> DepthViews(const MvsOptions& options,
                                                         const std::vector<StereoView>& views,
                                                         const std::vector<DepthMap>& maps) {
  auto out = std::make_shared<std::vector<DepthView>>(views.size());
  for (size_t i = 0; i < views.size(); ++i) {
    DepthView& d = (*out)[i];
    d.K = views[i].K;
    d.R = views[i].R;
    d.t = views[i].t;
    d.width = maps[i].width;
    d.height = maps[i].height;
    d.depth = maps[i].depth;
    for (size_t p = 0; p < d.depth.size(); ++p) {
      if (!(maps[i].cost[p] <= options.max_cost)) d.depth[p] = 0;
    }
  }
  return out;
}

// Images with a file, in name order; warns about registered images without one.
absl::StatusOr<std::vector<const common::Image*>> ImagesWithFiles(
    const MvsInput& input, std::vector<std::string>* warnings) {
  std::vector<const common::Image*> images;
  for (const auto& [id, image] : input.model->images) {
    if (input.image_paths.count(image.name) == 0) {
      warnings->push_back(
          absl::StrCat("mvs: no file for registered image ", image.name, "; skipped"));
      continue;
    }
    images.push_back(&image);
  }
  std::sort(images.begin(), images.end(),
            [](const common::Image* a, const common::Image* b) { return a->name < b->name; });
  if (images.size() < 2) {
    return absl::InvalidArgumentError(
        absl::StrCat("mvs needs at least 2 registered photos with files, got ", images.size()));
  }
  return images;
}

// Whether COLMAP's CUDA stereo is used: options.use_colmap_cuda, "auto" asking `colmap -h`.
absl::StatusOr<bool> UseColmapDense(const MvsOptions& options, const common::CancelToken& cancel) {
  bool use_colmap = false;
  if (options.use_colmap_cuda != "off") {
    absl::StatusOr<bool> cuda = ColmapHasCuda(options, &cancel);
    use_colmap = cuda.ok() && *cuda;
    if (options.use_colmap_cuda == "on" && !use_colmap) {
      return absl::FailedPreconditionError(
          "mvs.use_colmap_cuda is \"on\" but `colmap -h` does not report CUDA; set it to "
          "\"auto\" or \"off\" to use the CPU PatchMatch");
    }
  }
  return use_colmap;
}

// The cloud of COLMAP's dense stereo, read back from fused_path; the spacing is the median
// pixel footprint at the aim point.
absl::Status ColmapDenseCloud(const MvsRun& run, const std::string& workspace_dir,
                              const std::string& fused_path, DenseCloud* dense, MvsResult* result) {
  const std::vector<const common::Image*>& images = run.images;
  const common::SparseModel& model = *run.input.model;
  SVBRDF_RETURN_IF_ERROR(
      RunColmapDense(run.options, run.input, workspace_dir, fused_path, run.progress, run.cancel));
  SVBRDF_ASSIGN_OR_RETURN(common::Mesh cloud, common::ReadPly(fused_path));
  for (size_t i = 0; i < cloud.positions.size(); ++i) {
    FusedPoint p;
    p.position = cloud.positions[i].cast<float>();
    if (i < cloud.normals.size()) p.normal = cloud.normals[i].cast<float>();
    dense->points.push_back(p);
  }
  result->depth_maps = static_cast<int>(images.size());
  const Eigen::Vector3d aim = AimPoint(images);
  std::vector<double> depths;
  for (const common::Image* image : images) {
    depths.push_back((image->CenterInWorld() - aim).norm() /
                     model.cameras.at(image->camera_id).FocalLength());
  }
  dense->spacing = common::Median(depths);
  return absl::OkStatus();
}

// 1. Views: each image read and prepared for stereo, in parallel.
absl::StatusOr<std::vector<StereoView>> LoadStereoViews(const MvsRun& run) {
  const MvsOptions& options = run.options;
  const common::SparseModel& model = *run.input.model;
  const int n = static_cast<int>(run.images.size());
  std::vector<StereoView> views(n);
  std::vector<absl::Status> load_status(n);
  run.progress.Report(kStage, 0.0, absl::StrCat("preparing ", n, " views"));
  tbb::parallel_for(0, n, [&](int i) {
    if (run.cancel.IsCancelled()) return;
    const common::Image& image = *run.images[i];
    auto camera = model.cameras.find(image.camera_id);
    if (camera == model.cameras.end()) {
      load_status[i] = absl::InvalidArgumentError(
          absl::StrCat("image ", image.name, " names missing camera ", image.camera_id));
      return;
    }
    absl::StatusOr<common::FloatImage> photo =
        common::ReadImage(run.input.image_paths.at(image.name));
    if (!photo.ok()) {
      load_status[i] = photo.status();
      return;
    }
    absl::StatusOr<StereoView> view =
        PrepareStereoView(camera->second, image, *photo, options.max_image_size_px,
                          static_cast<float>(options.black_level), options.mask_erode_px);
    if (!view.ok()) {
      load_status[i] = view.status();
      return;
    }
    if (run.region) MaskOutsideRegion(*run.region, &*view);
    views[i] = std::move(*view);
  });
  SVBRDF_RETURN_IF_ERROR(run.cancel.Check("mvs"));
  for (const absl::Status& s : load_status) SVBRDF_RETURN_IF_ERROR(s);
  return views;
}

// A depth map of a view that has no neighbour: no depth anywhere, the worst cost.
DepthMap EmptyDepthMap(const StereoView& view) {
  DepthMap map;
  map.width = view.width;
  map.height = view.height;
  map.depth.assign(view.grey.size(), 0.0f);
  map.normal.assign(view.grey.size(), Eigen::Vector3f::Zero());
  map.cost.assign(view.grey.size(), 2.0f);
  return map;
}

// 3. PatchMatch per view, with each view's depth range from the sparse points around `aim`.
absl::StatusOr<std::vector<DepthMap>> ComputeDepthMaps(
    const MvsRun& run, const std::vector<StereoView>& views,
    const std::vector<std::vector<int>>& neighbours, const Eigen::Vector3d& aim, double radius,
    MvsResult* result) {
  const MvsOptions& options = run.options;
  const int n = static_cast<int>(views.size());
  std::vector<DepthMap> maps(n);
  const std::vector<Eigen::Vector3d> object_points = ObjectPoints(run);
  double patch_match_seconds = 0;
  for (int i = 0; i < n; ++i) {
    SVBRDF_RETURN_IF_ERROR(run.cancel.Check("mvs"));
    common::ProgressEvent event;
    event.stage = kStage;
    event.fraction = 0.05 + 0.8 * i / n;
    event.message = absl::StrCat("[", i + 1, "/", n, "] depth map of ", views[i].name);
    run.progress.Report(event);
    if (neighbours[i].empty()) {
      result->warnings.push_back(
          absl::StrCat("mvs: ", views[i].name, " has no neighbour view; no depth map"));
      maps[i] = EmptyDepthMap(views[i]);
      continue;
    }
    std::vector<const StereoView*> sources;
    for (int j : neighbours[i]) sources.push_back(&views[j]);
    PatchMatchParams params;
    std::tie(params.min_depth, params.max_depth) =
        DepthRange(options, object_points, views[i], aim, radius);
    params.patch_radius_px = options.patch_radius_px;
    params.patch_step_px = options.patch_step_px;
    params.iterations = options.iterations;
    params.num_best = options.num_best_views;
    params.refinement_steps = options.refinement_steps;
    params.min_triangulation_angle_deg = options.min_triangulation_angle_deg;
    params.seed = options.seed * 1000003 + i;
    const auto start = std::chrono::steady_clock::now();
    SVBRDF_ASSIGN_OR_RETURN(maps[i], RunPatchMatch(views[i], sources, params, &run.cancel));
    patch_match_seconds +=
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    ++result->depth_maps;
  }
  result->seconds_per_depth_map = patch_match_seconds / std::max(1, result->depth_maps);
  return maps;
}

// 4. Consistency filtering and fusion; the voxel is fusion_voxel_px median pixel footprints.
DenseCloud FuseCloud(const MvsOptions& options, const std::vector<StereoView>& views,
                     const std::vector<DepthMap>& maps,
                     const std::vector<std::vector<int>>& neighbours) {
  const int n = static_cast<int>(views.size());
  std::vector<double> footprints;
  for (int i = 0; i < n; ++i) {
    std::vector<double> depths;
    for (size_t p = 0; p < maps[i].depth.size(); p += 7) {
      if (maps[i].depth[p] > 0 && maps[i].cost[p] <= options.max_cost)
        depths.push_back(maps[i].depth[p]);
    }
    if (!depths.empty()) footprints.push_back(common::Median(depths) / views[i].K(0, 0));
  }
  FusionParams fusion;
  fusion.max_cost = static_cast<float>(options.max_cost);
  fusion.min_consistent_views = options.min_consistent_views;
  fusion.max_reprojection_px = options.max_reprojection_px;
  fusion.max_relative_depth = options.max_relative_depth;
  fusion.max_normal_angle_deg = options.max_normal_angle_deg;
  DenseCloud dense;
  dense.spacing = options.fusion_voxel_px * common::Median(footprints);
  fusion.voxel_size = dense.spacing;
  if (dense.spacing > 0) dense.points = FuseDepthMaps(views, maps, neighbours, fusion);
  return dense;
}

// Our CPU stereo: views, neighbours and depth ranges, PatchMatch, fusion (steps 1-4).
absl::Status PatchMatchCloud(const MvsRun& run, DenseCloud* dense, MvsResult* result) {
  SVBRDF_ASSIGN_OR_RETURN(const std::vector<StereoView> views, LoadStereoViews(run));
  const int n = static_cast<int>(views.size());

  // 2. Neighbours and depth ranges.
  const Eigen::Vector3d aim = AimPoint(run.images);
  const std::vector<std::vector<int>> neighbours =
      SelectNeighbours(run.options, *run.input.model, run.images, aim);
  const double radius = run.region ? run.region->Radius() : SilhouetteRadius(views, aim);

  SVBRDF_ASSIGN_OR_RETURN(const std::vector<DepthMap> maps,
                          ComputeDepthMaps(run, views, neighbours, aim, radius, result));
  run.progress.Report(kStage, 0.86, absl::StrCat("fusing ", n, " depth maps"));
  *dense = FuseCloud(run.options, views, maps, neighbours);
  dense->depth_views = DepthViews(run.options, views, maps);
  return absl::OkStatus();
}

// The final progress event of the stage, with its metrics.
void ReportMvsDone(const MvsResult& result, const common::Progress& progress) {
  common::ProgressEvent done;
  done.stage = kStage;
  done.fraction = 1.0;
  done.message = absl::StrCat("mesh of ", result.mesh.NumVertices(), " vertices from ",
                              result.points, " points");
  done.metrics = {{"points", result.points},
                  {"depth_maps", result.depth_maps},
                  {"seconds_per_depth_map", result.seconds_per_depth_map},
                  {"vertices", static_cast<double>(result.mesh.NumVertices())}};
  progress.Report(done);
}

}  // namespace

absl::StatusOr<MvsResult> RunMvs(const MvsOptions& options, const MvsInput& input,
                                 const std::string& workspace_dir, const common::Progress& progress,
                                 const common::CancelToken& cancel) {
  SVBRDF_RETURN_IF_ERROR(options.Check());
  if (input.model == nullptr) return absl::InvalidArgumentError("MvsInput.model is null");
  MvsResult result;
  std::error_code ec;
  std::filesystem::create_directories(workspace_dir, ec);
  if (ec) {
    return absl::PermissionDeniedError(
        absl::StrCat("cannot create the mvs workspace ", workspace_dir, ": ", ec.message()));
  }
  const std::string fused_path = (std::filesystem::path(workspace_dir) / "fused.ply").string();
  SVBRDF_ASSIGN_OR_RETURN(const std::vector<const common::Image*> images,
                          ImagesWithFiles(input, &result.warnings));
  SVBRDF_ASSIGN_OR_RETURN(const bool use_colmap, UseColmapDense(options, cancel));

  SVBRDF_ASSIGN_OR_RETURN(result.region,
                          FindObjectRegion(*input.model, options.Region(), &result.warnings));
  if (result.region) progress.Report(kStage, 0.0, DescribeRegion(*result.region));

  const MvsRun run{options, input, images, result.region, progress, cancel};
  DenseCloud dense;
  if (use_colmap) {
    SVBRDF_RETURN_IF_ERROR(ColmapDenseCloud(run, workspace_dir, fused_path, &dense, &result));
  } else {
    SVBRDF_RETURN_IF_ERROR(PatchMatchCloud(run, &dense, &result));
  }
  const size_t fused = dense.points.size();
  KeepPointsInBox(result.region, &dense.points);
  if (result.region) {
    for (const FusedPoint& p : dense.points) {
      if (result.region->OnSupport(p.position.cast<double>())) result.support_points.push_back(p);
    }
  }
  result.points = static_cast<int>(dense.points.size());
  result.points_outside_region = static_cast<int>(fused - dense.points.size());
  SVBRDF_RETURN_IF_ERROR(cancel.Check("mvs"));
  if (result.points < options.min_points) {
    return absl::FailedPreconditionError(absl::StrCat(
        "dense stereo found only ", result.points, " consistent points",
        result.region ? absl::StrCat(" on the object (", result.points_outside_region,
                                     " more outside its region)")
                      : "",
        " (need ", options.min_points,
        "): the photos need more overlap (about 70% between neighbours), texture and light",
        result.region ? "; if the object's region is wrong, give mvs.object_region as a box" : ""));
  }

  // 5. Poisson, cleanup, remeshing.
  SVBRDF_ASSIGN_OR_RETURN(result.mesh,
                          MeshPointCloud(options,
                                         {dense.points, dense.spacing, fused_path, workspace_dir,
                                          result.region ? &*result.region : nullptr,
                                          dense.depth_views.get(), &result.faces_seen_through},
                                         progress, &cancel, &result.warnings));
  result.depth_views = dense.depth_views;
  ReportMvsDone(result, progress);
  return result;
}

absl::StatusOr<common::Mesh> MeshFromSparsePoints(const MvsOptions& options,
                                                  const common::SparseModel& model,
                                                  const std::string& workspace_dir,
                                                  const common::Progress& progress,
                                                  const common::CancelToken* cancel) {
  SVBRDF_RETURN_IF_ERROR(options.Check());
  std::error_code ec;
  std::filesystem::create_directories(workspace_dir, ec);
  std::vector<Eigen::Vector3d> xyz;
  std::vector<Eigen::Vector3d> to_cameras;  // mean unit direction toward the observing cameras
  std::vector<std::array<uint8_t, 3>> rgb;
  for (const common::Point3D& point : model.points3d) {
    Eigen::Vector3d dir = Eigen::Vector3d::Zero();
    std::vector<int> ids;
    for (const auto& [image_id, unused] : point.track) {
      auto it = model.images.find(image_id);
      if (it == model.images.end()) continue;
      ids.push_back(image_id);
      dir += (it->second.CenterInWorld() - point.xyz).normalized();
    }
    std::sort(ids.begin(), ids.end());
    if (std::unique(ids.begin(), ids.end()) - ids.begin() < 2) continue;
    xyz.push_back(point.xyz);
    to_cameras.push_back(dir.normalized());
    rgb.push_back({static_cast<uint8_t>(std::clamp(point.rgb[0], 0, 255)),
                   static_cast<uint8_t>(std::clamp(point.rgb[1], 0, 255)),
                   static_cast<uint8_t>(std::clamp(point.rgb[2], 0, 255))});
  }
  const size_t min_points = std::max(20, options.min_points / 10);
  if (xyz.size() < min_points) {
    return absl::FailedPreconditionError(
        absl::StrCat("the sparse model has ", xyz.size(), " points seen by 2 or more images (need ",
                     min_points, "); run SfM with more overlapping photos"));
  }
  progress.Report(kStage, 0.5, absl::StrCat("normals of ", xyz.size(), " sparse points"));
  using Matrix = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
  Matrix data(xyz.size(), 3);
  for (size_t i = 0; i < xyz.size(); ++i) data.row(i) = xyz[i].transpose();
  nanoflann::KDTreeEigenMatrixAdaptor<Matrix> tree(3, std::cref(data), 10);
  tree.index->buildIndex();
  const size_t k = std::min<size_t>(12, xyz.size());
  std::vector<FusedPoint> points(xyz.size());
  std::vector<double> nn_distance(xyz.size(), 0);
  tbb::parallel_for(size_t{0}, xyz.size(), [&](size_t i) {
    std::vector<Eigen::Index> idx(k);
    std::vector<double> d2(k);
    tree.query(xyz[i].data(), k, idx.data(), d2.data());
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (size_t j = 0; j < k; ++j) mean += xyz[idx[j]];
    mean /= k;
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (size_t j = 0; j < k; ++j) {
      const Eigen::Vector3d d = xyz[idx[j]] - mean;
      cov += d * d.transpose();
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(cov);
    Eigen::Vector3d normal = solver.eigenvectors().col(0);
    if (normal.dot(to_cameras[i]) < 0) normal = -normal;
    points[i].position = xyz[i].cast<float>();
    points[i].normal = normal.cast<float>();
    points[i].rgb = rgb[i];
    nn_distance[i] = k > 1 ? std::sqrt(d2[1]) : 0;
  });
  if (cancel != nullptr) SVBRDF_RETURN_IF_ERROR(cancel->Check("sparse meshing"));
  const std::string ply = (std::filesystem::path(workspace_dir) / "sparse_points.ply").string();
  return MeshPointCloud(options, {points, common::Median(nn_distance), ply, workspace_dir},
                        progress, cancel, nullptr);
}

}  // namespace svbrdf::worker

#include "common/eval/eval.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <numbers>
#include <numeric>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "common/eval/geometry.h"
#include "common/image/float_image.h"
#include "common/raytrace/raytrace.h"
#include "common/render/render.h"
#include "common/render/sky.h"
#include "common/stats/stats.h"
#include "common/status/status_macros.h"

namespace svbrdf::common {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
constexpr double kDegPerRad = 180.0 / std::numbers::pi;
// Angles of the energy-weighted lobe comparison: 0.03 degrees apart over 60, so that a measured
// peak a degree wide is resolved.
constexpr int kLobeEnergyGrid = 2001;

// One registered photo with its intrinsics.
struct View {
  std::string name;
  Camera camera;
  Rigid3d cam_from_world;
  Eigen::Vector3d CenterInWorld() const { return cam_from_world.Inverse().translation; }
};

// The photos of a sparse model sorted by name; fails when an image refers to a missing camera.
absl::StatusOr<std::vector<View>> ViewsOf(const SparseModel& model, const std::string& which) {
  std::vector<View> views;
  for (const auto& [image_id, image] : model.images) {
    const auto camera = model.cameras.find(image.camera_id);
    if (camera == model.cameras.end()) {
      return absl::InvalidArgumentError(
          absl::StrCat(which, " sparse/images.txt: image ", image.name, " refers to camera ",
                       image.camera_id, ", which cameras.txt does not list; fix the model"));
    }
    views.push_back({image.name, camera->second, image.cam_from_world});
  }
  std::sort(views.begin(), views.end(),
            [](const View& a, const View& b) { return a.name < b.name; });
  return views;
}

// `count` indices evenly spread over [0, n), in increasing order (all of them when count >= n).
std::vector<int> EvenlySpread(int n, int count) {
  std::vector<int> out;
  if (count >= n) {
    out.resize(n);
    std::iota(out.begin(), out.end(), 0);
    return out;
  }
  for (int i = 0; i < count; ++i) out.push_back(static_cast<int>((i + 0.5) * n / count));
  return out;
}

// 1 where at least `min_views` of `views` see the sample point: inside the image, in front of
// the camera, facing it at a cosine above `min_cos` (interpolated shading normal) and with an
// unoccluded segment to the camera centre.
absl::StatusOr<std::vector<uint8_t>> SeenSamples(const Mesh& mesh,
                                                 const std::vector<SurfaceSample>& samples,
                                                 const std::vector<View>& views, int min_views,
                                                 double min_cos) {
  SVBRDF_ASSIGN_OR_RETURN(std::unique_ptr<RayScene> scene, RayScene::Create({&mesh}));
  const float epsilon = scene->OffsetEpsilon();
  std::vector<uint8_t> seen(samples.size(), 0);
  tbb::parallel_for(size_t{0}, samples.size(), [&](size_t i) {
    const SurfaceSample& at = samples[i];
    const Eigen::Vector3d normal = InterpolateNormal(mesh, mesh.normals, at);
    int count = 0;
    for (const View& view : views) {
      const Eigen::Vector3d center = view.CenterInWorld();
      const Eigen::Vector3d to_camera = center - at.point;
      if (normal.dot(to_camera.normalized()) <= min_cos) continue;
      const Eigen::Vector3d in_cam = view.cam_from_world * at.point;
      if (in_cam.z() <= 0) continue;
      const Eigen::Vector2d pixel = view.camera.ImageFromCam(in_cam);
      if (!(pixel.x() >= 0 && pixel.y() >= 0 && pixel.x() < view.camera.width &&
            pixel.y() < view.camera.height)) {
        continue;
      }
      const Ray ray =
          SegmentRay(at.point.cast<float>(), normal.cast<float>(), center.cast<float>(), epsilon);
      if (scene->Occluded(ray)) continue;
      if (++count >= min_views) break;
    }
    seen[i] = count >= min_views;
  });
  return seen;
}

// Albedo sum_b w_b rho_d,b at a surface sample.
Rgb AlbedoAt(const Mesh& mesh, const std::vector<std::vector<float>>& weights,
             const Materials& materials, const SurfaceSample& at) {
  Rgb a = Rgb::Zero();
  for (size_t b = 0; b < materials.bases.size(); ++b) {
    a += InterpolateValue(mesh, weights[b], at) * materials.bases[b].diffuse;
  }
  return a;
}

// Accumulates squared errors over pixels whose truth coverage is 1, pooled over views: of the
// linear radiance, and of display-referred images (radiance / white, clipped at 1, sRGB-encoded).
class PsnrAccumulator {
 public:
  // `scale_result` multiplies the result's radiance per channel before comparing; `white` is the
  // radiance shown as display white in this view (0: no display-referred figure).
  void Add(const RenderOutput& truth, const RenderOutput& result,
           const Rgb& scale_result = Rgb::Ones(), double white = 0) {
    const size_t n = truth.coverage.pixels.size();
    const auto display = [white](double v) {
      return LinearToSrgb(static_cast<float>(std::clamp(v / white, 0.0, 1.0)));
    };
    for (size_t i = 0; i < n; ++i) {
      if (truth.coverage.pixels[i] < 1.0f) continue;
      for (int c = 0; c < 3; ++c) {
        const double t = truth.radiance.pixels[i * 3 + c];
        const double r = result.radiance.pixels[i * 3 + c] * scale_result[c];
        sum_sq_ += (t - r) * (t - r);
        truth_values_.push_back(t);
        if (white > 0) {
          const double e = display(t) - display(r);
          sum_sq_display_ += e * e;
          ++display_values_;
        }
      }
    }
  }
  size_t NumValues() const { return truth_values_.size(); }
  // 10 log10(peak^2 / MSE), peak = 99th percentile of the truth values; capped at cap_db.
  std::optional<double> Psnr(double cap_db) {
    if (truth_values_.empty()) return std::nullopt;
    const double mse = sum_sq_ / truth_values_.size();
    const double peak = Quantile(&truth_values_, 0.99);
    if (!(peak > 0)) return std::nullopt;
    if (mse <= 0) return cap_db;
    return std::min(cap_db, 10.0 * std::log10(peak * peak / mse));
  }
  // 10 log10(1 / MSE) of the display-referred values (peak 1).
  std::optional<double> DisplayPsnr(double cap_db) const {
    if (display_values_ == 0) return std::nullopt;
    const double mse = sum_sq_display_ / display_values_;
    if (mse <= 0) return cap_db;
    return std::min(cap_db, -10.0 * std::log10(mse));
  }

 private:
  double sum_sq_ = 0;
  std::vector<double> truth_values_;
  double sum_sq_display_ = 0;
  size_t display_values_ = 0;
};

// Minimum-cost one-to-one assignment of the smaller side into the larger: returns, for each row
// (rows <= cols), its column. Brute force over injective maps for up to 8 per side (8! = 40320
// maps), greedy by increasing cost beyond (with `greedy` set).
std::vector<int> MinCostAssignment(const std::vector<std::vector<double>>& cost, bool* greedy) {
  const int rows = static_cast<int>(cost.size());
  const int cols = rows ? static_cast<int>(cost[0].size()) : 0;
  std::vector<int> best(rows, -1), current(rows, -1);
  std::vector<bool> used(cols, false);
  *greedy = cols > 8;
  if (*greedy) {
    std::vector<std::tuple<double, int, int>> all;
    for (int r = 0; r < rows; ++r) {
      for (int c = 0; c < cols; ++c) all.emplace_back(cost[r][c], r, c);
    }
    std::sort(all.begin(), all.end());
    for (const auto& [v, r, c] : all) {
      if (best[r] < 0 && !used[c]) {
        best[r] = c;
        used[c] = true;
      }
    }
    return best;
  }
  double best_cost = std::numeric_limits<double>::infinity();
  std::function<void(int, double)> search = [&](int r, double sum) {
    if (sum >= best_cost) return;
    if (r == rows) {
      best_cost = sum;
      best = current;
      return;
    }
    for (int c = 0; c < cols; ++c) {
      if (used[c]) continue;
      used[c] = true;
      current[r] = c;
      search(r + 1, sum + cost[r][c]);
      used[c] = false;
    }
  };
  search(0, 0.0);
  return best;
}

// The flash of the result in the truth's frame after the similarity: the flash is rigid with the
// camera, so its offset scales by s; its intensity scales by s^2 so that, with distances s times
// longer, the inverse-square law gives the same irradiance the result was fitted with.
Flash AlignFlash(const Flash& flash, double scale) {
  Flash out = flash;
  out.position_in_cam *= scale;
  out.intensity *= scale * scale;
  return out;
}

// The bases matched one to one (by albedo and lobe difference) and their tables compared, R's
// scaled per channel by `scale` (its albedo's): lobe_err_rel on a uniform theta_h grid, and
// lobe_err_energy, the share of the light the truth's lobe reflects that R's puts elsewhere.
void CompareLobes(const Materials& mt, const Materials& mr, const Rgb& scale,
                  const EvalOptions& options, EvalReport* report) {
  const double theta_max = options.lobe_theta_max_deg / kDegPerRad;
  const auto table = [&](const BasisBrdf& basis, const LobeModel& model, const Rgb& s, int grid) {
    std::vector<Rgb> out(grid);
    for (int j = 0; j < grid; ++j) {
      out[j] = s * LookupSpecular(basis, model, theta_max * j / (grid - 1));
    }
    return out;
  };
  const size_t bt = mt.bases.size(), br = mr.bases.size();
  const int grid = options.lobe_grid;
  std::vector<std::vector<Rgb>> tables_t(bt), tables_r(br), fine_t(bt), fine_r(br);
  for (size_t b = 0; b < bt; ++b) {
    tables_t[b] = table(mt.bases[b], mt.model, Rgb::Ones(), grid);
    fine_t[b] = table(mt.bases[b], mt.model, Rgb::Ones(), kLobeEnergyGrid);
  }
  for (size_t b = 0; b < br; ++b) {
    tables_r[b] = table(mr.bases[b], mr.model, scale, grid);
    fine_r[b] = table(mr.bases[b], mr.model, scale, kLobeEnergyGrid);
  }
  // ||T_R - T_T|| / ||T_T||; a truth lobe that is all zero counts 0 if R's is too, else 1.
  const auto lobe_err = [&](size_t t, size_t r) {
    double diff = 0, norm = 0, norm_r = 0;
    for (int j = 0; j < grid; ++j) {
      diff += (tables_r[r][j] - tables_t[t][j]).square().sum();
      norm += tables_t[t][j].square().sum();
      norm_r += tables_r[r][j].square().sum();
    }
    if (norm > 0) return std::sqrt(diff / norm);
    return norm_r > 0 ? 1.0 : 0.0;
  };
  // Under a light along the normal the lobe reflects T(theta_h) cos sin dtheta_h from each
  // theta_h: integral |T_R - T_T| cos sin / integral T_T cos sin, summed over the channels. A
  // sharp peak a degree too narrow costs little here, a misplaced or missing lobe all of it.
  const auto lobe_energy_err = [&](size_t t, size_t r) {
    double diff = 0, norm = 0, norm_r = 0;
    for (int j = 0; j < kLobeEnergyGrid; ++j) {
      const double theta = theta_max * j / (kLobeEnergyGrid - 1);
      const double w = std::cos(theta) * std::sin(theta);
      diff += w * (fine_r[r][j] - fine_t[t][j]).abs().sum();
      norm += w * fine_t[t][j].sum();
      norm_r += w * fine_r[r][j].sum();
    }
    if (norm > 0) return diff / norm;
    return norm_r > 0 ? 1.0 : 0.0;
  };
  const auto albedo_err = [&](size_t t, size_t r) {
    const Rgb& dt = mt.bases[t].diffuse;
    return (scale * mr.bases[r].diffuse - dt).matrix().norm() / std::max(dt.matrix().norm(), 1e-6);
  };
  if (bt > 0 && br > 0) {
    // Cost: relative albedo difference + relative lobe difference, rows = the smaller side.
    const bool truth_rows = bt <= br;
    const size_t rows = truth_rows ? bt : br, cols = truth_rows ? br : bt;
    std::vector<std::vector<double>> cost(rows, std::vector<double>(cols));
    for (size_t i = 0; i < rows; ++i) {
      for (size_t j = 0; j < cols; ++j) {
        const size_t t = truth_rows ? i : j, r = truth_rows ? j : i;
        cost[i][j] = albedo_err(t, r) + lobe_err(t, r);
      }
    }
    bool greedy = false;
    const std::vector<int> assign = MinCostAssignment(cost, &greedy);
    if (greedy) {
      report->warnings.push_back(
          "more than 8 bases: matched greedily by increasing cost, not optimally");
    }
    report->basis_match.assign(bt, -1);
    double sum = 0, sum_energy = 0;
    for (size_t i = 0; i < rows; ++i) {
      const size_t t = truth_rows ? i : assign[i], r = truth_rows ? assign[i] : i;
      report->basis_match[t] = static_cast<int>(r);
      report->lobe_err_per_basis.push_back(lobe_err(t, r));
      report->lobe_err_energy_per_basis.push_back(lobe_energy_err(t, r));
      sum += lobe_err(t, r);
      sum_energy += lobe_energy_err(t, r);
    }
    report->lobe_err_rel = sum / rows;
    report->lobe_err_energy = sum_energy / rows;
  }
  if (bt != br) {
    report->warnings.push_back(absl::StrCat("truth has ", bt, " bases and the result ", br,
                                            "; the lobe errors average the ", std::min(bt, br),
                                            " matched pairs"));
  }
}

json OptionalJson(const std::optional<double>& v) { return v ? json(*v) : json(nullptr); }

// What the surface figures compare: both meshes in the truth's frame, the truth's cameras (what
// they saw counts), the truth's box diagonal, and both models' materials (null: none).
struct SurfaceInputs {
  const Mesh& truth_mesh;
  const Mesh& result_mesh;  // aligned
  const std::vector<View>& truth_views;
  double diagonal;
  const Materials* truth_materials;
  const Materials* result_materials;
};

// Geometry (symmetric distances, shading normals) and materials (albedo, lobes) at area-uniform
// samples of both meshes.
absl::Status CompareSurfaces(const SurfaceInputs& in, const EvalOptions& options,
                             EvalReport* report) {
  const ClosestPointOptions cp{options.closest_point_candidates,
                               options.closest_point_max_candidates};
  SVBRDF_ASSIGN_OR_RETURN(auto on_truth, MeshClosestPoint::Create(in.truth_mesh, cp));
  SVBRDF_ASSIGN_OR_RETURN(auto on_result, MeshClosestPoint::Create(in.result_mesh, cp));
  const std::vector<SurfaceSample> truth_samples =
      SampleSurfaceUniform(in.truth_mesh, options.samples, options.seed);
  const std::vector<SurfaceSample> result_samples =
      SampleSurfaceUniform(in.result_mesh, options.samples, options.seed + 1);
  const size_t nt = truth_samples.size(), nr = result_samples.size();
  std::vector<MeshClosestPoint::Result> truth_to_result(nt), result_to_truth(nr);
  tbb::parallel_for(size_t{0}, nt, [&](size_t i) {
    truth_to_result[i] = on_result->Query(truth_samples[i].point);
  });
  tbb::parallel_for(size_t{0}, nr, [&](size_t i) {
    result_to_truth[i] = on_truth->Query(result_samples[i].point);
  });
  std::vector<double> distances;
  distances.reserve(nt + nr);
  // Materials and shading normals only count where the truth's photos saw the surface.
  SVBRDF_ASSIGN_OR_RETURN(const std::vector<uint8_t> seen,
                          SeenSamples(in.truth_mesh, truth_samples, in.truth_views,
                                      options.min_seen_views, options.min_seen_cos));
  const size_t num_seen = std::count(seen.begin(), seen.end(), uint8_t{1});
  report->seen_fraction = static_cast<double>(num_seen) / std::max<size_t>(1, nt);
  if (num_seen == 0) {
    report->warnings.push_back(
        "no truth sample is seen by enough truth cameras: material and normal figures use "
        "every sample");
  }
  const auto counts = [&](size_t i) { return num_seen == 0 || seen[i]; };
  std::vector<double> angles_deg, angles_deg_all;
  angles_deg.reserve(nt);
  for (size_t i = 0; i < nt; ++i) {
    distances.push_back(truth_to_result[i].distance);
    const Eigen::Vector3d n_t =
        InterpolateNormal(in.truth_mesh, in.truth_mesh.normals, truth_samples[i]);
    const Eigen::Vector3d n_r =
        InterpolateNormal(in.result_mesh, in.result_mesh.normals, truth_to_result[i].sample);
    // atan2 keeps precision for tiny angles (acos of a dot near 1 does not).
    const double angle = std::atan2(n_t.cross(n_r).norm(), n_t.dot(n_r)) * kDegPerRad;
    angles_deg_all.push_back(angle);
    if (counts(i)) angles_deg.push_back(angle);
    report->closest_point_uncertified += !truth_to_result[i].certified;
  }
  std::vector<double> truth_seen_distances, result_distances;
  for (size_t i = 0; i < nt; ++i) {
    if (counts(i)) truth_seen_distances.push_back(truth_to_result[i].distance);
  }
  for (size_t i = 0; i < nr; ++i) {
    distances.push_back(result_to_truth[i].distance);
    result_distances.push_back(result_to_truth[i].distance);
    report->closest_point_uncertified += !result_to_truth[i].certified;
  }
  report->geo_mean_dist_rel = Mean(distances) / in.diagonal;
  report->geo_p95_dist_rel = Quantile(&distances, 0.95) / in.diagonal;
  report->geo_p95_truth_to_result_seen = Quantile(&truth_seen_distances, 0.95) / in.diagonal;
  report->geo_p95_result_to_truth = Quantile(&result_distances, 0.95) / in.diagonal;
  report->normal_err_deg_mean = Mean(angles_deg);
  report->normal_err_deg_median = Quantile(&angles_deg, 0.5);
  report->normal_err_deg_mean_all = Mean(angles_deg_all);
  if (report->closest_point_uncertified > 0) {
    report->warnings.push_back(
        absl::StrCat(report->closest_point_uncertified,
                     " closest-point queries could not be certified exact (raise "
                     "closest_point_max_candidates); their distances may be slightly too large"));
  }

  if (in.truth_materials && in.result_materials) {
    const Materials& mt = *in.truth_materials;
    const Materials& mr = *in.result_materials;
    const auto wt = MeshWeights(in.truth_mesh, static_cast<int>(mt.bases.size()));
    const auto wr = MeshWeights(in.result_mesh, static_cast<int>(mr.bases.size()));
    std::vector<Rgb> albedo_t(nt), albedo_r(nt);
    Rgb sum_rt = Rgb::Zero(), sum_rr = Rgb::Zero();
    double sum_sq = 0;
    for (size_t i = 0; i < nt; ++i) {
      albedo_t[i] = AlbedoAt(in.truth_mesh, wt, mt, truth_samples[i]);
      albedo_r[i] = AlbedoAt(in.result_mesh, wr, mr, truth_to_result[i].sample);
      if (!counts(i)) continue;
      sum_rt += albedo_r[i] * albedo_t[i];
      sum_rr += albedo_r[i] * albedo_r[i];
      sum_sq += (albedo_r[i] - albedo_t[i]).square().sum();
    }
    Rgb scale = Rgb::Ones();
    for (int c = 0; c < 3; ++c) {
      if (sum_rr[c] > 0) {
        scale[c] = sum_rt[c] / sum_rr[c];
      } else {
        report->warnings.push_back(
            absl::StrCat("result albedo is 0 in channel ", c, "; its scale is left at 1"));
      }
    }
    double sum_sq_scaled = 0, sum_sq_scaled_all = 0;
    for (size_t i = 0; i < nt; ++i) {
      const double e = (scale * albedo_r[i] - albedo_t[i]).square().sum();
      sum_sq_scaled_all += e;
      if (counts(i)) sum_sq_scaled += e;
    }
    const size_t n_counted = num_seen == 0 ? nt : num_seen;
    report->albedo_rmse = std::sqrt(sum_sq / (3.0 * n_counted));
    report->albedo_rmse_scaled = std::sqrt(sum_sq_scaled / (3.0 * n_counted));
    report->albedo_rmse_scaled_all = std::sqrt(sum_sq_scaled_all / (3.0 * nt));
    report->albedo_scale = scale;

    CompareLobes(mt, mr, scale, options, report);
  }
  return absl::OkStatus();
}

// What the relighting figures are computed from: both models, their meshes in the truth's frame,
// the truth's cameras and the alignment's scale, the scene's centre and R's split.
struct RelightInputs {
  const NativeModel& truth;
  const NativeModel& result;
  const Mesh& truth_mesh;
  const Mesh& result_mesh;  // aligned
  const std::vector<View>& truth_views;
  const std::map<std::string, const View*>& truth_by_name;
  double scale;  // of truth_from_result
  Eigen::Vector3d box_center;
  const Split* split;
};

// The views rendered: R's held-out photos among T's cameras, else all of T's (before the cap).
std::vector<const View*> CandidateViews(const RelightInputs& in, EvalReport* report) {
  std::vector<const View*> candidates;
  report->heldout_source = "all truth cameras";
  if (in.split && !in.split->test.empty()) {
    std::vector<std::string> missing;
    for (const std::string& name : in.split->test) {
      const auto it = in.truth_by_name.find(name);
      if (it == in.truth_by_name.end()) {
        missing.push_back(name);
      } else {
        candidates.push_back(it->second);
      }
    }
    std::sort(candidates.begin(), candidates.end(),
              [](const View* a, const View* b) { return a->name < b->name; });
    candidates.erase(std::unique(candidates.begin(), candidates.end()), candidates.end());
    if (!missing.empty()) {
      report->warnings.push_back(absl::StrCat("split.json test photos not in the truth cameras: ",
                                              absl::StrJoin(missing, ", ")));
    }
    if (candidates.empty()) {
      report->warnings.push_back("no split.json test photo is a truth camera; used all of them");
    } else {
      report->heldout_source = "split.json test";
    }
  } else if (in.split) {
    report->warnings.push_back("split.json lists no test photos; rendered all truth cameras");
  }
  if (candidates.empty()) {
    for (const View& v : in.truth_views) candidates.push_back(&v);
  }
  return candidates;
}

// Renders T and the aligned R from T's held-out cameras: flash, a light off the camera and a
// sky; the PSNRs in linear radiance and display-referred.
absl::Status Relight(const RelightInputs& in, const EvalOptions& options, EvalReport* report) {
  std::optional<Flash> flash_t = in.truth.flash, flash_r;
  if (in.result.flash) flash_r = AlignFlash(*in.result.flash, in.scale);
  if (!flash_t) {
    flash_t = in.result.flash ? *in.result.flash : Flash{};
    report->warnings.push_back(
        in.result.flash
            ? "truth has no flash.json; rendered it with the result's flash"
            : "neither model has flash.json; rendered both with a unit flash at the lens");
  }
  if (!flash_r) {
    flash_r = flash_t;
    report->warnings.push_back("result has no flash.json; rendered it with the truth's flash");
  }
  auto renderer_t = Renderer::Create(in.truth_mesh, *in.truth.materials);
  if (!renderer_t.ok()) return Annotate(renderer_t.status(), "truth model");
  auto renderer_r = Renderer::Create(in.result_mesh, *in.result.materials);
  if (!renderer_r.ok()) return Annotate(renderer_r.status(), "result model");

  // Views: R's held-out photos among T's cameras, else all of T's, evenly capped.
  const std::vector<const View*> candidates = CandidateViews(in, report);
  std::vector<const View*> views;
  for (int i : EvenlySpread(static_cast<int>(candidates.size()), options.max_views)) {
    views.push_back(candidates[i]);
  }
  RenderOptions render_options;
  render_options.supersampling = options.supersampling;
  render_options.env_samples = options.env_samples;
  render_options.seed = options.seed;

  PsnrAccumulator flash_psnr, novel_psnr;
  for (const View* v : views) {
    report->heldout_views.push_back(v->name);
    const Rigid3d& pose = v->cam_from_world;
    // Display white: the view exposed as the simulator and a camera's auto exposure do, a white
    // Lambertian facing the camera at distance d under the flash (radiance kappa / (pi d^2))
    // at display_grey.
    const Rigid3d world_from_cam = pose.Inverse();
    const double d = (world_from_cam.translation - in.box_center).norm();
    const double white =
        Luminance(flash_t->intensity) / (std::numbers::pi * d * d * options.display_grey);
    flash_psnr.Add(
        (*renderer_t)
            ->RenderPointLight(v->camera, pose, FlashLight(*flash_t, pose), render_options),
        (*renderer_r)
            ->RenderPointLight(v->camera, pose, FlashLight(*flash_r, pose), render_options),
        Rgb::Ones(), white);
    // Novel light: camera centre + (0.3 d, -0.3 d, 0) in the camera frame (right and up).
    PointLight light_t, light_r;
    light_t.position_in_world = world_from_cam * Eigen::Vector3d(0.3 * d, -0.3 * d, 0);
    light_r.position_in_world = light_t.position_in_world;
    light_t.intensity = flash_t->intensity;
    light_r.intensity = flash_r->intensity;
    novel_psnr.Add((*renderer_t)->RenderPointLight(v->camera, pose, light_t, render_options),
                   (*renderer_r)->RenderPointLight(v->camera, pose, light_r, render_options),
                   Rgb::Ones(), white);
  }
  report->heldout_psnr_db = flash_psnr.Psnr(options.psnr_cap_db);
  report->novel_light_psnr_db = novel_psnr.Psnr(options.psnr_cap_db);
  report->heldout_psnr_display_db = flash_psnr.DisplayPsnr(options.psnr_cap_db);
  report->novel_light_psnr_display_db = novel_psnr.DisplayPsnr(options.psnr_cap_db);
  report->novel_light =
      "isotropic point light at the camera centre + (0.3 d, -0.3 d, 0) in the camera frame "
      "(right and up), d = distance from the camera to the truth bbox centre; intensity = each "
      "model's flash intensity (the result's after alignment)";
  if (!report->heldout_psnr_db) {
    report->warnings.push_back(
        "no rendered pixel is fully covered by the truth object in the "
        "chosen views; flash PSNRs are null");
  }

  if (options.env_views > 0) {
    SVBRDF_ASSIGN_OR_RETURN(const EnvironmentMap sky, EnvironmentMap::Create(MakeProceduralSky(
                                                          options.env_width, options.env_height)));
    report->environment = kProceduralSkyDescription;
    // R's albedo is relative to its flash: it was fitted so that I_R f_R = I_T f_T, so its
    // renders under a light that is not its flash carry a factor I_T / I_R too many.
    Rgb env_scale = Rgb::Ones();
    for (int c = 0; c < 3; ++c) {
      if (flash_t->intensity[c] > 0) env_scale[c] = flash_r->intensity[c] / flash_t->intensity[c];
    }
    PsnrAccumulator env_psnr;
    for (int i : EvenlySpread(static_cast<int>(views.size()), options.env_views)) {
      const View* v = views[i];
      report->env_views.push_back(v->name);
      const Camera camera = DownscaledCamera(v->camera, options.env_downscale);
      env_psnr.Add((*renderer_t)->RenderEnvironment(camera, v->cam_from_world, sky, render_options),
                   (*renderer_r)->RenderEnvironment(camera, v->cam_from_world, sky, render_options),
                   env_scale);
    }
    report->env_psnr_db = env_psnr.Psnr(options.psnr_cap_db);
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status EvalOptions::Check() const {
  const auto bad = [](const std::string& field, const std::string& need, double got) {
    return absl::InvalidArgumentError(
        absl::StrCat("EvalOptions.", field, " must be ", need, ", got ", got));
  };
  if (samples < 100) return bad("samples", ">= 100", samples);
  if (min_seen_views < 1) return bad("min_seen_views", ">= 1", min_seen_views);
  if (!(min_seen_cos >= 0 && min_seen_cos < 1))
    return bad("min_seen_cos", "in [0, 1)", min_seen_cos);
  if (max_views < 1) return bad("max_views", ">= 1", max_views);
  if (env_views < 0) return bad("env_views", ">= 0", env_views);
  if (supersampling < 1 || supersampling > 8)
    return bad("supersampling", "in [1, 8]", supersampling);
  if (env_samples < 1) return bad("env_samples", ">= 1", env_samples);
  if (env_downscale < 1) return bad("env_downscale", ">= 1", env_downscale);
  if (env_width < 2) return bad("env_width", ">= 2", env_width);
  if (env_height < 1) return bad("env_height", ">= 1", env_height);
  if (!(lobe_theta_max_deg > 0 && lobe_theta_max_deg <= 90)) {
    return bad("lobe_theta_max_deg", "in (0, 90]", lobe_theta_max_deg);
  }
  if (lobe_grid < 2) return bad("lobe_grid", ">= 2", lobe_grid);
  if (closest_point_candidates < 1) {
    return bad("closest_point_candidates", ">= 1", closest_point_candidates);
  }
  if (closest_point_max_candidates < closest_point_candidates) {
    return bad("closest_point_max_candidates", ">= closest_point_candidates",
               closest_point_max_candidates);
  }
  if (!(psnr_cap_db > 0)) return bad("psnr_cap_db", "> 0", psnr_cap_db);
  if (!(display_grey > 0 && display_grey <= 1))
    return bad("display_grey", "in (0, 1]", display_grey);
  if (min_matched_images < 3) return bad("min_matched_images", ">= 3", min_matched_images);
  return absl::OkStatus();
}

absl::StatusOr<EvalReport> Evaluate(const NativeModel& truth, const NativeModel& result,
                                    const Split* split, const EvalOptions& options) {
  SVBRDF_RETURN_IF_ERROR(options.Check());
  if (!truth.cameras) {
    return absl::FailedPreconditionError(
        "truth model has no cameras (sparse/ with cameras.txt and images.txt); the evaluator "
        "aligns by camera centres, so give the ground truth its COLMAP model");
  }
  if (!result.cameras) {
    return absl::FailedPreconditionError(
        "result model has no cameras (sparse/ with cameras.txt and images.txt); the evaluator "
        "aligns by camera centres, so evaluate a directory that holds the SfM output");
  }
  EvalReport report;
  report.samples = options.samples;
  SVBRDF_ASSIGN_OR_RETURN(const std::vector<View> truth_views, ViewsOf(*truth.cameras, "truth"));
  SVBRDF_ASSIGN_OR_RETURN(std::vector<View> result_views, ViewsOf(*result.cameras, "result"));

  // ---- Alignment: similarity truth_from_result on the cameras matched by name: their centres,
  // then what they see of the object (below).
  std::map<std::string, const View*> truth_by_name;
  for (const View& v : truth_views) truth_by_name[v.name] = &v;
  std::vector<Eigen::Vector3d> centers_result, centers_truth;
  std::vector<std::pair<const View*, const View*>> matched;  // (result, truth)
  for (const View& v : result_views) {
    const auto it = truth_by_name.find(v.name);
    if (it == truth_by_name.end()) continue;
    centers_result.push_back(v.CenterInWorld());
    centers_truth.push_back(it->second->CenterInWorld());
    matched.emplace_back(&v, it->second);
  }
  report.matched_images = static_cast<int>(centers_result.size());
  if (report.matched_images < options.min_matched_images) {
    const auto names = [](const std::vector<View>& views) {
      std::vector<std::string> out;
      for (size_t i = 0; i < views.size() && i < 3; ++i) out.push_back(views[i].name);
      return absl::StrCat(absl::StrJoin(out, ", "), views.size() > 3 ? ", ..." : "");
    };
    return absl::FailedPreconditionError(absl::StrCat(
        "only ", report.matched_images, " image(s) have the same name in both models (need >= ",
        options.min_matched_images, " to align them): truth has ", truth_views.size(), " (",
        names(truth_views), "), result has ", result_views.size(), " (", names(result_views),
        "); check that the result was reconstructed from the truth's photos under their names"));
  }
  auto sim_or = EstimateSimilarity(centers_result, centers_truth);
  if (!sim_or.ok()) return Annotate(sim_or.status(), "aligning result cameras onto truth");
  // SfM pins down what each camera sees of the object far better than where the camera stands
  // (a camera a little off sideways is also turned, keeping the object at the same pixels), so
  // the centres alone leave the object shifted and turned by their errors' imbalance, which costs
  // the result held-out PSNR (figures: docs/ACCURACY.md). So the similarity is estimated again on
  // what the cameras see: five points per camera in its frame at its truth distance d to the
  // scene's centre, on the optical axis and d/4 off it along x and y, taken to the world by each
  // model's camera (R's at the centres' first estimate of the scale). Scene size and centre: T's
  // mesh bounding box, else T's camera centres'.
  Aabb box;
  if (truth.mesh && truth.mesh->NumVertices() > 0) {
    box = BoundingBox(*truth.mesh);
  } else {
    for (const View& v : truth_views) {
      box.min = box.min.cwiseMin(v.CenterInWorld());
      box.max = box.max.cwiseMax(v.CenterInWorld());
    }
  }
  const Eigen::Vector3d box_center = 0.5 * (box.min + box.max);
  std::vector<Eigen::Vector3d> points_result, points_truth;
  for (const auto& [r, t] : matched) {
    const double d = (t->CenterInWorld() - box_center).norm(), a = d / 4;
    for (const Eigen::Vector3d& q :
         {Eigen::Vector3d(0, 0, d), Eigen::Vector3d(a, 0, d), Eigen::Vector3d(-a, 0, d),
          Eigen::Vector3d(0, a, d), Eigen::Vector3d(0, -a, d)}) {
      points_result.push_back(r->cam_from_world.Inverse() * (q / sim_or->scale));
      points_truth.push_back(t->cam_from_world.Inverse() * q);
    }
  }
  sim_or = EstimateSimilarity(points_result, points_truth);
  if (!sim_or.ok()) return Annotate(sim_or.status(), "aligning result cameras onto truth");
  const Similarity3d truth_from_result = *sim_or;
  report.aligned_scale = truth_from_result.scale;

  std::optional<Mesh> result_mesh;
  if (result.mesh) {
    result_mesh = truth_from_result.Apply(*result.mesh);
    if (result_mesh->normals.empty()) {
      result_mesh->normals = ComputeVertexNormals(*result_mesh);
      report.warnings.push_back("result mesh.ply has no normals; used area-weighted face normals");
    }
  }
  std::optional<Mesh> truth_mesh = truth.mesh;
  if (truth_mesh && truth_mesh->normals.empty()) {
    truth_mesh->normals = ComputeVertexNormals(*truth_mesh);
    report.warnings.push_back("truth mesh.ply has no normals; used area-weighted face normals");
  }
  for (const auto& [mesh, which] : {std::pair{&truth_mesh, "truth"}, {&result_mesh, "result"}}) {
    if (!*mesh) continue;
    SVBRDF_RETURN_IF_ERROR(Annotate((*mesh)->Validate(), absl::StrCat(which, " mesh.ply")));
    if ((*mesh)->NumTriangles() == 0 || !(SurfaceArea(**mesh) > 0)) {
      return absl::InvalidArgumentError(absl::StrCat(
          which,
          " mesh.ply has no triangles with area; write a surface mesh, or remove the file "
          "to evaluate cameras only"));
    }
  }

  if (!truth_mesh) {
    report.warnings.push_back(
        "truth has no mesh.ply; distances are relative to the bounding box "
        "of its camera centres");
  }
  const double diagonal = box.Diagonal().norm();
  if (!(diagonal > 0)) {
    return absl::InvalidArgumentError(
        "truth bounding box has zero size (one point?); cannot make errors relative to it");
  }
  {
    double sum = 0;
    for (size_t i = 0; i < centers_result.size(); ++i) {
      sum += (truth_from_result * centers_result[i] - centers_truth[i]).norm();
    }
    report.camera_center_err_rel = sum / centers_result.size() / diagonal;
  }

  // ---- Geometry: symmetric distances, normals, albedo at T's samples.
  const bool have_geometry = truth_mesh && result_mesh;
  const bool have_materials = have_geometry && truth.materials && result.materials;
  if (truth.materials) report.bases_truth = static_cast<int>(truth.materials->bases.size());
  if (result.materials) report.bases_result = static_cast<int>(result.materials->bases.size());
  if (!truth_mesh) report.warnings.push_back("truth has no mesh.ply: geometry figures are null");
  if (!result_mesh) report.warnings.push_back("result has no mesh.ply: geometry figures are null");
  for (const auto& [model, which] : {std::pair{&truth, "truth"}, {&result, "result"}}) {
    if (!model->materials) {
      report.warnings.push_back(
          absl::StrCat(which, " has no materials.json: material and relighting figures are null"));
    }
  }
  if (have_geometry) {
    SVBRDF_RETURN_IF_ERROR(CompareSurfaces({*truth_mesh, *result_mesh, truth_views, diagonal,
                                            have_materials ? &*truth.materials : nullptr,
                                            have_materials ? &*result.materials : nullptr},
                                           options, &report));
  }

  // ---- Relighting.
  if (!have_materials) return report;
  SVBRDF_RETURN_IF_ERROR(Relight({truth, result, *truth_mesh, *result_mesh, truth_views,
                                  truth_by_name, truth_from_result.scale, box_center, split},
                                 options, &report));
  return report;
}

absl::StatusOr<Split> ReadSplitJson(const std::string& path) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat(path, ": cannot open file"));
  const json j = json::parse(in, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) {
    return absl::InvalidArgumentError(absl::StrCat(
        path, ": not a JSON object; expected {\"train\": [names...], \"test\": [names...]}"));
  }
  Split split;
  for (const auto& [key, out] : {std::pair{"train", &split.train}, {"test", &split.test}}) {
    if (!j.contains(key)) continue;
    if (!j[key].is_array()) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": \"", key, "\" must be an array of image names"));
    }
    for (size_t i = 0; i < j[key].size(); ++i) {
      if (!j[key][i].is_string()) {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": \"", key, "\"[", i, "] must be a string (an image name)"));
      }
      out->push_back(j[key][i].get<std::string>());
    }
  }
  return split;
}

absl::StatusOr<EvalReport> EvaluateDirectories(const std::string& truth_dir,
                                               const std::string& result_dir,
                                               const EvalOptions& options) {
  for (const auto& [dir, which, flag] :
       {std::tuple{truth_dir, "truth", "--truth"}, {result_dir, "result", "--result"}}) {
    if (!fs::is_directory(dir)) {
      return absl::NotFoundError(absl::StrCat(
          which, " directory ", dir, (fs::exists(dir) ? " is not a directory" : " does not exist"),
          "; pass ", flag,
          " a native model directory (mesh.ply, materials.json, sparse/, "
          "flash.json)"));
    }
    if (!fs::is_directory(fs::path(dir) / "sparse")) {
      return absl::NotFoundError(absl::StrCat(
          (fs::path(dir) / "sparse").string(), ": missing; the ", which,
          " model needs its cameras as a COLMAP text model (cameras.txt, images.txt) so that the "
          "two can be aligned"));
    }
  }
  auto truth = ReadNativeModel(truth_dir);
  if (!truth.ok()) return Annotate(truth.status(), "truth");
  auto result = ReadNativeModel(result_dir);
  if (!result.ok()) return Annotate(result.status(), "result");
  std::optional<Split> split;
  const fs::path split_path = fs::path(result_dir) / "split.json";
  if (fs::exists(split_path)) {
    SVBRDF_ASSIGN_OR_RETURN(split, ReadSplitJson(split_path.string()));
  }
  return Evaluate(*truth, *result, split ? &*split : nullptr, options);
}

std::string ReportToJson(const EvalReport& r) {
  json j;
  j["aligned_scale"] = r.aligned_scale;
  j["matched_images"] = r.matched_images;
  j["samples"] = r.samples;
  j["camera_center_err_rel"] = r.camera_center_err_rel;
  j["geo_mean_dist_rel"] = OptionalJson(r.geo_mean_dist_rel);
  j["geo_p95_dist_rel"] = OptionalJson(r.geo_p95_dist_rel);
  j["geo_p95_truth_to_result_seen"] = OptionalJson(r.geo_p95_truth_to_result_seen);
  j["geo_p95_result_to_truth"] = OptionalJson(r.geo_p95_result_to_truth);
  j["normal_err_deg_mean"] = OptionalJson(r.normal_err_deg_mean);
  j["normal_err_deg_median"] = OptionalJson(r.normal_err_deg_median);
  j["closest_point_uncertified"] = r.closest_point_uncertified;
  j["albedo_rmse"] = OptionalJson(r.albedo_rmse);
  j["albedo_rmse_scaled"] = OptionalJson(r.albedo_rmse_scaled);
  j["albedo_rmse_scaled_all"] = OptionalJson(r.albedo_rmse_scaled_all);
  j["normal_err_deg_mean_all"] = OptionalJson(r.normal_err_deg_mean_all);
  j["seen_fraction"] = OptionalJson(r.seen_fraction);
  j["albedo_scale"] =
      r.albedo_scale
          ? json::array({(*r.albedo_scale)[0], (*r.albedo_scale)[1], (*r.albedo_scale)[2]})
          : json(nullptr);
  j["bases_truth"] = r.bases_truth;
  j["bases_result"] = r.bases_result ? json(*r.bases_result) : json(nullptr);
  j["lobe_err_rel"] = OptionalJson(r.lobe_err_rel);
  j["lobe_err_per_basis"] = r.lobe_err_per_basis;
  j["lobe_err_energy"] = OptionalJson(r.lobe_err_energy);
  j["lobe_err_energy_per_basis"] = r.lobe_err_energy_per_basis;
  j["basis_match"] = r.basis_match;
  j["heldout_psnr_db"] = OptionalJson(r.heldout_psnr_db);
  j["heldout_views"] = r.heldout_views;
  j["heldout_source"] = r.heldout_source;
  j["novel_light_psnr_db"] = OptionalJson(r.novel_light_psnr_db);
  j["heldout_psnr_display_db"] = OptionalJson(r.heldout_psnr_display_db);
  j["novel_light_psnr_display_db"] = OptionalJson(r.novel_light_psnr_display_db);
  j["novel_light"] = r.novel_light;
  j["env_psnr_db"] = OptionalJson(r.env_psnr_db);
  j["env_views"] = r.env_views;
  j["environment"] = r.environment;
  j["warnings"] = r.warnings;
  return j.dump(2) + "\n";
}

std::string ReportToTable(const EvalReport& r) {
  const auto g = [](const std::optional<double>& v, int precision) -> std::string {
    return v ? absl::StrFormat("%.*g", precision, *v) : std::string("n/a");
  };
  std::string out;
  const auto row = [&](const std::string& name, const std::string& value,
                       const std::string& note = "") {
    absl::StrAppend(&out, absl::StrFormat("  %-24s %-14s %s\n", name, value, note));
  };
  absl::StrAppend(&out, "Alignment\n");
  row("matched_images", absl::StrCat(r.matched_images));
  row("aligned_scale", g(r.aligned_scale, 6), "s of truth_from_result");
  row("camera_center_err_rel", g(r.camera_center_err_rel, 4), "/ truth bbox diagonal");
  absl::StrAppend(&out, "Geometry (", r.samples, " samples per mesh)\n");
  row("geo_mean_dist_rel", g(r.geo_mean_dist_rel, 4), "symmetric, / bbox diagonal");
  row("geo_p95_dist_rel", g(r.geo_p95_dist_rel, 4));
  row("geo_p95_truth_to_result_seen", g(r.geo_p95_truth_to_result_seen, 4),
      "truth samples the photos saw");
  row("geo_p95_result_to_truth", g(r.geo_p95_result_to_truth, 4), "extra surface shows here");
  row("normal_err_deg_mean", g(r.normal_err_deg_mean, 4), "degrees");
  row("normal_err_deg_median", g(r.normal_err_deg_median, 4), "degrees");
  row("normal_err_deg_mean_all", g(r.normal_err_deg_mean_all, 4), "degrees, unseen parts too");
  row("seen_fraction", g(r.seen_fraction, 4), "of the truth surface, by the truth cameras");
  absl::StrAppend(&out, "Materials\n");
  row("albedo_rmse", g(r.albedo_rmse, 4), "linear");
  row("albedo_rmse_scaled", g(r.albedo_rmse_scaled, 4),
      r.albedo_scale ? absl::StrFormat("after RGB scale (%.4g, %.4g, %.4g)", (*r.albedo_scale)[0],
                                       (*r.albedo_scale)[1], (*r.albedo_scale)[2])
                     : "");
  row("albedo_rmse_scaled_all", g(r.albedo_rmse_scaled_all, 4), "unseen parts too");
  row("bases truth / result",
      absl::StrCat(r.bases_truth, " / ", r.bases_result ? absl::StrCat(*r.bases_result) : "n/a"));
  row("lobe_err_rel", g(r.lobe_err_rel, 4), "theta_h in the compared range");
  row("lobe_err_energy", g(r.lobe_err_energy, 4), "share of the lobe's reflected light misplaced");
  absl::StrAppend(&out, "Relighting (PSNR, dB)\n");
  const auto views = [](size_t n, const std::string& what) {
    return n ? absl::StrCat(n, n == 1 ? " view, " : " views, ", what) : std::string();
  };
  row("heldout_psnr_db", g(r.heldout_psnr_db, 4), views(r.heldout_views.size(), r.heldout_source));
  row("novel_light_psnr_db", g(r.novel_light_psnr_db, 4),
      views(r.heldout_views.size(), "light off the camera"));
  row("env_psnr_db", g(r.env_psnr_db, 4), views(r.env_views.size(), "procedural sky"));
  row("heldout_psnr_display_db", g(r.heldout_psnr_display_db, 4),
      "display-referred: clipped at white, sRGB");
  row("novel_light_psnr_display_db", g(r.novel_light_psnr_display_db, 4), "display-referred");
  for (const std::string& w : r.warnings) absl::StrAppend(&out, "warning: ", w, "\n");
  return out;
}

}  // namespace svbrdf::common

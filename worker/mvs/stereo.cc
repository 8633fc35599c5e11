#include "worker/mvs/stereo.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <unordered_map>

#include "absl/strings/str_cat.h"
#include "common/status/status_macros.h"

namespace svbrdf::worker {
namespace {

// Pinhole focal lengths and principal point of a COLMAP camera (distortion is handled apart).
void PinholeParams(const common::Camera& camera, double* fx, double* fy, double* cx, double* cy) {
  const std::vector<double>& p = camera.params;
  if (camera.model == common::CameraModel::kSimpleRadial) {
    *fx = *fy = p[0];
    *cx = p[1];
    *cy = p[2];
  } else {  // PINHOLE and OPENCV start with fx, fy, cx, cy
    *fx = p[0];
    *fy = p[1];
    *cx = p[2];
    *cy = p[3];
  }
}

// Small fast generator (splitmix64) for the per-row random streams.
struct Rng {
  uint64_t state;
  explicit Rng(uint64_t seed) : state(seed) {}
  uint64_t Next() {
    uint64_t z = (state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  double Uniform() { return (Next() >> 11) * (1.0 / 9007199254740992.0); }  // [0, 1)
  double Symmetric() { return 2.0 * Uniform() - 1.0; }                      // [-1, 1)
  Eigen::Vector3d UnitVector() {
    const double z = Symmetric();
    const double phi = 2 * std::numbers::pi * Uniform();
    const double r = std::sqrt(std::max(0.0, 1 - z * z));
    return {r * std::cos(phi), r * std::sin(phi), z};
  }
};

uint64_t MixSeed(uint64_t a, uint64_t b, uint64_t c, uint64_t d) {
  Rng rng(a * 0x100000001B3ull ^ (b + 0x9E37) * 0xC2B2AE3D27D4EB4Full ^ (c + 7) * 0x165667B1ull ^
          (d + 13) * 0x27D4EB2Full);
  rng.Next();
  return rng.Next();
}

// Per-reference precomputation of the plane-sweep cost against each source.
class CostEvaluator {
 public:
  CostEvaluator(const StereoView& ref, const std::vector<const StereoView*>& sources,
                const PatchMatchParams& params)
      : ref_(ref), sources_(sources), params_(params) {
    cos_min_angle_ = std::cos(params.min_triangulation_angle_deg * std::numbers::pi / 180.0);
    for (const StereoView* s : sources) {
      Rel rel;
      rel.R = s->R * ref.R.transpose();
      rel.t = s->t - rel.R * ref.t;
      rel.center_in_ref = -rel.R.transpose() * rel.t;
      rel.KsR = s->K * rel.R * ref.K_inv;
      rel.Kst = s->K * rel.t;
      rels_.push_back(rel);
    }
    side_ = 2 * params.patch_radius_px / params.patch_step_px + 1;
  }

  // Mean of the best num_best per-source costs of plane (depth, normal) at pixel (x, y).
  float Cost(int x, int y, double depth, const Eigen::Vector3d& normal) const {
    const Eigen::Vector3d ray = ref_.K_inv * Eigen::Vector3d(x + 0.5, y + 0.5, 1.0);
    const Eigen::Vector3d point = depth * ray;
    const double dist = normal.dot(point);
    if (!(dist < 0)) return 2.0f;  // plane must face the camera
    // Reference window values (gathered once, compared against every source); a window without
    // texture matches anything, so it gets the worst cost.
    float ref_values[31 * 31];
    const int side = side_;
    const int n = side * side;
    const int r = params_.patch_radius_px, st = params_.patch_step_px;
    float sa = 0, saa = 0;
    for (int j = 0, k = 0; j < side; ++j) {
      const int yy = std::clamp(y - r + j * st, 0, ref_.height - 1);
      for (int i = 0; i < side; ++i, ++k) {
        const int xx = std::clamp(x - r + i * st, 0, ref_.width - 1);
        ref_values[k] = ref_.Grey(xx, yy);
        sa += ref_values[k];
        saa += ref_values[k] * ref_values[k];
      }
    }
    const float mean_a = sa / n;
    const float var_a = saa / n - mean_a * mean_a;
    if (var_a < 1e-6f) return 2.0f;
    float costs[64];
    int num_costs = 0;
    const Eigen::Vector3d to_ref = -point;
    const double to_ref_norm = to_ref.norm();
    for (size_t s = 0; s < rels_.size() && num_costs < 64; ++s) {
      const Rel& rel = rels_[s];
      const Eigen::Vector3d to_src = rel.center_in_ref - point;
      const double cos_angle = to_ref.dot(to_src) / (to_ref_norm * to_src.norm());
      if (cos_angle > cos_min_angle_) {
        costs[num_costs++] = 2.0f;
        continue;
      }
      // H = K_s (R + t n^T / dist) K_r^-1, stepped incrementally over the window.
      const Eigen::Matrix3f H =
          (rel.KsR + rel.Kst * (normal.transpose() * ref_.K_inv) / dist).cast<float>();
      const Eigen::Vector3f q0 = H * Eigen::Vector3f(x + 0.5f - r, y + 0.5f - r, 1.0f);
      const Eigen::Vector3f dqx = H.col(0) * static_cast<float>(st);
      const Eigen::Vector3f dqy = H.col(1) * static_cast<float>(st);
      const StereoView& src = *sources_[s];
      const float max_x = src.width - 1.0f, max_y = src.height - 1.0f;
      float sb = 0, sbb = 0, sab = 0;
      bool valid = true;
      for (int j = 0, k = 0; j < side && valid; ++j) {
        float qx = q0.x() + j * dqy.x(), qy = q0.y() + j * dqy.y(), qz = q0.z() + j * dqy.z();
        for (int i = 0; i < side; ++i, ++k) {
          if (qz <= 0) {
            valid = false;
            break;
          }
          const float inv = 1.0f / qz;
          const float fx = qx * inv - 0.5f, fy = qy * inv - 0.5f;
          if (!(fx >= 0 && fy >= 0 && fx < max_x && fy < max_y)) {
            valid = false;
            break;
          }
          const int x0 = static_cast<int>(fx), y0 = static_cast<int>(fy);
          const float ax = fx - x0, ay = fy - y0;
          const float* row0 = src.grey.data() + static_cast<size_t>(y0) * src.width + x0;
          const float* row1 = row0 + src.width;
          const float b = (1 - ay) * ((1 - ax) * row0[0] + ax * row0[1]) +
                          ay * ((1 - ax) * row1[0] + ax * row1[1]);
          sb += b;
          sbb += b * b;
          sab += ref_values[k] * b;
          qx += dqx.x();
          qy += dqx.y();
          qz += dqx.z();
        }
      }
      if (!valid) {
        costs[num_costs++] = 2.0f;
        continue;
      }
      const float mean_b = sb / n;
      const float var_b = sbb / n - mean_b * mean_b;
      if (var_b < 1e-6f) {
        costs[num_costs++] = 2.0f;
        continue;
      }
      const float ncc = (sab / n - mean_a * mean_b) / std::sqrt(var_a * var_b);
      costs[num_costs++] = 1.0f - std::clamp(ncc, -1.0f, 1.0f);
    }
    if (num_costs == 0) return 2.0f;
    const int k = std::min(params_.num_best, num_costs);
    std::partial_sort(costs, costs + k, costs + num_costs);
    float sum = 0;
    for (int i = 0; i < k; ++i) sum += costs[i];
    return sum / k;
  }

  const StereoView& ref() const { return ref_; }

 private:
  struct Rel {
    Eigen::Matrix3d R;
    Eigen::Vector3d t;
    Eigen::Vector3d center_in_ref;
    Eigen::Matrix3d KsR;
    Eigen::Vector3d Kst;
  };
  const StereoView& ref_;
  const std::vector<const StereoView*>& sources_;
  const PatchMatchParams& params_;
  std::vector<Rel> rels_;
  int side_ = 1;  // window samples per axis
  double cos_min_angle_ = 1;
};

// A random unit normal facing the camera along `ray` (within ~70 degrees of -ray).
Eigen::Vector3d RandomNormal(Rng& rng, const Eigen::Vector3d& ray) {
  const Eigen::Vector3d back = -ray.normalized();
  for (int i = 0; i < 8; ++i) {
    Eigen::Vector3d n = (back + 0.9 * rng.UnitVector()).normalized();
    if (n.dot(back) > 0.34) return n;
  }
  return back;
}

Eigen::Vector3d PerturbNormal(Rng& rng, const Eigen::Vector3d& normal, const Eigen::Vector3d& ray,
                              double max_angle_rad) {
  const Eigen::Vector3d back = -ray.normalized();
  for (int i = 0; i < 4; ++i) {
    Eigen::Vector3d n = (normal + std::tan(max_angle_rad) * rng.UnitVector()).normalized();
    if (n.dot(back) > 0.1) return n;
  }
  return normal;
}

}  // namespace

Eigen::Vector3d StereoView::WorldFromPixel(double u, double v, double depth) const {
  const Eigen::Vector3d point_in_cam = depth * (K_inv * Eigen::Vector3d(u, v, 1.0));
  return R.transpose() * (point_in_cam - t);
}

double NccAccumulator::Ncc(double min_variance) const {
  if (n < 2) return -1;
  const double var_a = saa / n - (sa / n) * (sa / n);
  const double var_b = sbb / n - (sb / n) * (sb / n);
  if (var_a < min_variance || var_b < min_variance) return -1;
  const double cov = sab / n - (sa / n) * (sb / n);
  return std::clamp(cov / std::sqrt(var_a * var_b), -1.0, 1.0);
}

absl::StatusOr<StereoView> PrepareStereoView(const common::Camera& camera,
                                             const common::Image& image,
                                             const common::FloatImage& linear_rgb,
                                             int max_image_size_px, float black_level,
                                             int mask_erode_px) {
  if (linear_rgb.width != camera.width || linear_rgb.height != camera.height ||
      linear_rgb.channels < 3) {
    return absl::InvalidArgumentError(
        absl::StrCat("photo ", image.name, " is ", linear_rgb.width, "x", linear_rgb.height,
                     " but its COLMAP camera says ", camera.width, "x", camera.height,
                     ": pass the photos exactly as COLMAP saw them (no rotation or resizing)"));
  }
  const double scale =
      std::min(1.0, static_cast<double>(max_image_size_px) / std::max(camera.width, camera.height));
  StereoView view;
  view.name = image.name;
  view.width = std::max(1, static_cast<int>(std::lround(camera.width * scale)));
  view.height = std::max(1, static_cast<int>(std::lround(camera.height * scale)));
  const double sx = static_cast<double>(view.width) / camera.width;
  const double sy = static_cast<double>(view.height) / camera.height;
  double fx, fy, cx, cy;
  PinholeParams(camera, &fx, &fy, &cx, &cy);
  view.K << fx * sx, 0, cx * sx, 0, fy * sy, cy * sy, 0, 0, 1;
  view.K_inv = view.K.inverse();
  view.R = image.cam_from_world.rotation.toRotationMatrix();
  view.t = image.cam_from_world.translation;

  const common::FloatImage shrunk = common::Resize(linear_rgb, view.width, view.height);
  const size_t num_pixels = static_cast<size_t>(view.width) * view.height;
  view.grey.assign(num_pixels, 0.0f);
  view.mask.assign(num_pixels, 0);
  view.rgb.assign(num_pixels, {0, 0, 0});
  const bool distorted = camera.model != common::CameraModel::kPinhole;
  tbb::parallel_for(0, view.height, [&](int y) {
    for (int x = 0; x < view.width; ++x) {
      double u = x + 0.5, v = y + 0.5;
      if (distorted) {
        const Eigen::Vector3d ray = view.K_inv * Eigen::Vector3d(u, v, 1.0);
        const Eigen::Vector2d pixel = camera.ImageFromCam(ray);
        u = pixel.x() * sx;
        v = pixel.y() * sy;
      }
      float rgb[3];
      if (!common::SampleBilinear(shrunk, u, v, rgb)) continue;
      const size_t i = static_cast<size_t>(y) * view.width + x;
      const float lum = common::Luminance(rgb);
      view.grey[i] = std::clamp(common::LinearToSrgb(lum), 0.0f, 1.0f);
      view.mask[i] = view.grey[i] >= black_level ? 1 : 0;
      for (int c = 0; c < 3; ++c) {
        view.rgb[i][c] = static_cast<uint8_t>(
            std::lround(255.0f * std::clamp(common::LinearToSrgb(rgb[c]), 0.0f, 1.0f)));
      }
    }
  });
  for (int e = 0; e < mask_erode_px; ++e) {
    std::vector<uint8_t> eroded = view.mask;
    for (int y = 0; y < view.height; ++y) {
      for (int x = 0; x < view.width; ++x) {
        const size_t i = static_cast<size_t>(y) * view.width + x;
        if (!view.mask[i]) continue;
        if (x == 0 || y == 0 || x == view.width - 1 || y == view.height - 1 || !view.mask[i - 1] ||
            !view.mask[i + 1] || !view.mask[i - view.width] || !view.mask[i + view.width]) {
          eroded[i] = 0;
        }
      }
    }
    view.mask.swap(eroded);
  }
  return view;
}

float PlaneCost(const StereoView& ref, const std::vector<const StereoView*>& sources,
                const PatchMatchParams& params, int x, int y, const PlaneHypothesis& plane) {
  const CostEvaluator evaluator(ref, sources, params);
  return evaluator.Cost(x, y, plane.depth, plane.normal_in_cam);
}

absl::StatusOr<DepthMap> RunPatchMatch(const StereoView& ref,
                                       const std::vector<const StereoView*>& sources,
                                       const PatchMatchParams& params,
                                       const common::CancelToken* cancel) {
  if (!(params.min_depth > 0) || !(params.max_depth > params.min_depth)) {
    return absl::InvalidArgumentError(absl::StrCat("PatchMatch depth range [", params.min_depth,
                                                   ", ", params.max_depth, "] of ", ref.name,
                                                   " is empty or not positive"));
  }
  if (params.patch_radius_px < 1 || params.patch_step_px < 1 ||
      (2 * params.patch_radius_px / params.patch_step_px + 1) > 31) {
    return absl::InvalidArgumentError(
        "PatchMatch window: need radius >= 1, step >= 1 and at most "
        "31 samples per side");
  }
  const CostEvaluator evaluator(ref, sources, params);
  DepthMap map;
  map.width = ref.width;
  map.height = ref.height;
  const size_t num_pixels = static_cast<size_t>(ref.width) * ref.height;
  map.depth.assign(num_pixels, 0.0f);
  map.normal.assign(num_pixels, Eigen::Vector3f::Zero());
  map.cost.assign(num_pixels, 2.0f);
  const double inv_min = 1.0 / params.max_depth, inv_max = 1.0 / params.min_depth;
  auto ray_at = [&](int x, int y) -> Eigen::Vector3d {
    return ref.K_inv * Eigen::Vector3d(x + 0.5, y + 0.5, 1.0);
  };

  // Random initialisation (uniform in inverse depth).
  tbb::parallel_for(0, ref.height, [&](int y) {
    Rng rng(MixSeed(params.seed, 0, 2, y));
    for (int x = 0; x < ref.width; ++x) {
      if (!ref.Foreground(x, y)) continue;
      const size_t i = map.Index(x, y);
      const double depth = 1.0 / (inv_min + rng.Uniform() * (inv_max - inv_min));
      const Eigen::Vector3d normal = RandomNormal(rng, ray_at(x, y));
      map.depth[i] = static_cast<float>(depth);
      map.normal[i] = normal.cast<float>();
      map.cost[i] = evaluator.Cost(x, y, depth, normal);
    }
  });

  static constexpr int kDirs[4][2] = {{-1, 0}, {1, 0}, {0, -1}, {0, 1}};
  for (int iteration = 0; iteration < params.iterations; ++iteration) {
    for (int colour = 0; colour < 2; ++colour) {
      if (cancel != nullptr) SVBRDF_RETURN_IF_ERROR(cancel->Check("PatchMatch of " + ref.name));
      tbb::parallel_for(0, ref.height, [&](int y) {
        Rng rng(MixSeed(params.seed, iteration + 1, colour, y));
        for (int x = (y + colour) % 2; x < ref.width; x += 2) {
          if (!ref.Foreground(x, y)) continue;
          const size_t i = map.Index(x, y);
          const Eigen::Vector3d ray = ray_at(x, y);
          double best_depth = map.depth[i];
          Eigen::Vector3d best_normal = map.normal[i].cast<double>();
          float best_cost = map.cost[i];
          auto consider = [&](double depth, const Eigen::Vector3d& normal) {
            if (!(depth >= params.min_depth && depth <= params.max_depth)) return;
            const float cost = evaluator.Cost(x, y, depth, normal);
            if (cost < best_cost) {
              best_cost = cost;
              best_depth = depth;
              best_normal = normal;
            }
          };
          // Propagation: per direction, the best-cost pixel of the other colour within 11 px,
          // its plane intersected with this pixel's ray.
          for (const auto& dir : kDirs) {
            int best_q = -1;
            float best_q_cost = 2.0f;
            for (int step = 1; step <= 11; step += 2) {
              const int qx = x + dir[0] * step, qy = y + dir[1] * step;
              if (qx < 0 || qy < 0 || qx >= ref.width || qy >= ref.height) break;
              const size_t q = map.Index(qx, qy);
              if (map.depth[q] > 0 && map.cost[q] < best_q_cost) {
                best_q_cost = map.cost[q];
                best_q = static_cast<int>(q);
              }
            }
            if (best_q < 0) continue;
            const int qx = best_q % ref.width, qy = best_q / ref.width;
            const Eigen::Vector3d normal = map.normal[best_q].cast<double>();
            const double dist = normal.dot(map.depth[best_q] * ray_at(qx, qy));
            const double denom = normal.dot(ray);
            if (denom >= -1e-9) continue;
            consider(dist / denom, normal);
          }
          // Refinement: one random hypothesis, then perturbations of shrinking size.
          consider(1.0 / (inv_min + rng.Uniform() * (inv_max - inv_min)), RandomNormal(rng, ray));
          double depth_scale = 0.25 * (inv_max - inv_min) * std::pow(0.5, iteration);
          double angle = 0.5 * std::pow(0.6, iteration);  // radians
          for (int step = 0; step < params.refinement_steps; ++step) {
            const double inv = 1.0 / best_depth + depth_scale * rng.Symmetric();
            if (inv > 0) {
              const double depth = 1.0 / inv;
              if (step == 0) {
                consider(depth, best_normal);
                consider(best_depth, PerturbNormal(rng, best_normal, ray, angle));
              }
              consider(depth, PerturbNormal(rng, best_normal, ray, angle));
            }
            depth_scale *= 0.5;
            angle *= 0.5;
          }
          map.depth[i] = static_cast<float>(best_depth);
          map.normal[i] = best_normal.cast<float>();
          map.cost[i] = best_cost;
        }
      });
    }
  }
  return map;
}

std::vector<FusedPoint> FuseDepthMaps(const std::vector<StereoView>& views,
                                      const std::vector<DepthMap>& depth_maps,
                                      const std::vector<std::vector<int>>& neighbours,
                                      const FusionParams& params) {
  const double cos_normal = std::cos(params.max_normal_angle_deg * std::numbers::pi / 180.0);
  struct Candidate {
    Eigen::Vector3d position;
    Eigen::Vector3d normal;
    std::array<uint8_t, 3> rgb;
    float footprint;  // depth / focal: pixel size at the point
  };
  std::vector<std::vector<Candidate>> per_view(views.size());
  tbb::parallel_for(size_t{0}, views.size(), [&](size_t i) {
    const StereoView& view = views[i];
    const DepthMap& map = depth_maps[i];
    const double focal = 0.5 * (view.K(0, 0) + view.K(1, 1));
    for (int y = 0; y < map.height; ++y) {
      for (int x = 0; x < map.width; ++x) {
        const size_t p = map.Index(x, y);
        const double depth = map.depth[p];
        if (!(depth > 0) || map.cost[p] > params.max_cost) continue;
        const Eigen::Vector3d point = view.WorldFromPixel(x + 0.5, y + 0.5, depth);
        const Eigen::Vector3d normal = view.R.transpose() * map.normal[p].cast<double>();
        Eigen::Vector3d sum_position = point, sum_normal = normal;
        int agree = 0;
        for (int j : neighbours[i]) {
          const StereoView& other = views[j];
          const DepthMap& other_map = depth_maps[j];
          const Eigen::Vector3d in_other = other.R * point + other.t;
          if (in_other.z() <= 0) continue;
          const Eigen::Vector3d h = other.K * in_other;
          const double u = h.x() / h.z(), v = h.y() / h.z();
          if (!(u >= 0 && v >= 0 && u < other.width && v < other.height)) continue;
          const int ox = static_cast<int>(u), oy = static_cast<int>(v);
          const size_t q = other_map.Index(ox, oy);
          const double other_depth = other_map.depth[q];
          if (!(other_depth > 0) || other_map.cost[q] > params.max_cost) continue;
          const Eigen::Vector3d back = other.WorldFromPixel(ox + 0.5, oy + 0.5, other_depth);
          const Eigen::Vector3d back_in_view = view.R * back + view.t;
          if (back_in_view.z() <= 0) continue;
          if (std::abs(back_in_view.z() - depth) > params.max_relative_depth * depth) continue;
          const Eigen::Vector3d hb = view.K * back_in_view;
          const double du = hb.x() / hb.z() - (x + 0.5), dv = hb.y() / hb.z() - (y + 0.5);
          if (du * du + dv * dv > params.max_reprojection_px * params.max_reprojection_px) continue;
          const Eigen::Vector3d other_normal =
              other.R.transpose() * other_map.normal[q].cast<double>();
          if (other_normal.dot(normal) < cos_normal) continue;
          sum_position += back;
          sum_normal += other_normal;
          ++agree;
        }
        if (agree < params.min_consistent_views) continue;
        per_view[i].push_back({sum_position / (agree + 1), sum_normal.normalized(), view.rgb[p],
                               static_cast<float>(depth / focal)});
      }
    }
  });

  size_t total = 0;
  for (const auto& v : per_view) total += v.size();
  if (total == 0) return {};
  double voxel = params.voxel_size;
  if (!(voxel > 0)) {
    std::vector<float> footprints;
    footprints.reserve(total);
    for (const auto& v : per_view)
      for (const Candidate& c : v) footprints.push_back(c.footprint);
    std::nth_element(footprints.begin(), footprints.begin() + footprints.size() / 2,
                     footprints.end());
    voxel = footprints[footprints.size() / 2];
  }
  struct Cell {
    Eigen::Vector3d position = Eigen::Vector3d::Zero();
    Eigen::Vector3d normal = Eigen::Vector3d::Zero();
    Eigen::Vector3d rgb = Eigen::Vector3d::Zero();
    int count = 0;
  };
  std::unordered_map<uint64_t, Cell> cells;
  cells.reserve(total / 4 + 16);
  std::vector<uint64_t> order;  // first-seen order, for a deterministic output
  for (const auto& v : per_view) {
    for (const Candidate& c : v) {
      const Eigen::Vector3d g = (c.position / voxel).array().floor();
      const uint64_t key = (static_cast<uint64_t>(static_cast<int64_t>(g.x()) & 0x1FFFFF) << 42) |
                           (static_cast<uint64_t>(static_cast<int64_t>(g.y()) & 0x1FFFFF) << 21) |
                           (static_cast<uint64_t>(static_cast<int64_t>(g.z()) & 0x1FFFFF));
      auto [it, inserted] = cells.try_emplace(key);
      if (inserted) order.push_back(key);
      Cell& cell = it->second;
      cell.position += c.position;
      cell.normal += c.normal;
      cell.rgb += Eigen::Vector3d(c.rgb[0], c.rgb[1], c.rgb[2]);
      ++cell.count;
    }
  }
  std::vector<FusedPoint> points;
  points.reserve(order.size());
  for (uint64_t key : order) {
    const Cell& cell = cells[key];
    if (cell.normal.norm() < 1e-9) continue;
    FusedPoint point;
    point.position = (cell.position / cell.count).cast<float>();
    point.normal = cell.normal.normalized().cast<float>();
    for (int c = 0; c < 3; ++c) {
      point.rgb[c] =
          static_cast<uint8_t>(std::clamp(std::lround(cell.rgb[c] / cell.count), 0L, 255L));
    }
    points.push_back(point);
  }
  return points;
}

absl::Status WriteFusedPly(const std::string& path, const std::vector<FusedPoint>& points) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary);
    if (!out) {
      return absl::PermissionDeniedError(
          absl::StrCat("cannot create ", tmp, ": check that the workspace folder is writable"));
    }
    out << "ply\nformat binary_little_endian 1.0\nelement vertex " << points.size()
        << "\nproperty float x\nproperty float y\nproperty float z\nproperty float nx\nproperty "
           "float ny\nproperty float nz\nproperty uchar red\nproperty uchar green\nproperty uchar "
           "blue\nend_header\n";
    for (const FusedPoint& p : points) {
      float v[6] = {p.position.x(), p.position.y(), p.position.z(),
                    p.normal.x(),   p.normal.y(),   p.normal.z()};
      out.write(reinterpret_cast<const char*>(v), sizeof(v));  // x86/ARM: little-endian hosts
      out.write(reinterpret_cast<const char*>(p.rgb.data()), 3);
    }
    out.flush();
    if (!out) return absl::DataLossError(absl::StrCat("writing ", tmp, " failed (disk full?)"));
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec)
    return absl::PermissionDeniedError(absl::StrCat("cannot rename ", tmp, ": ", ec.message()));
  return absl::OkStatus();
}

}  // namespace svbrdf::worker

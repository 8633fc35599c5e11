#include "common/raytrace/raytrace.h"

#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cassert>
#include <cmath>
#include <string>
#include <utility>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/logging/logging.h"
#include "common/raytrace/embree_ray.h"

namespace svbrdf::common {
namespace {

// Rays per rtcIntersect1M/rtcOccluded1M call. Big enough that Embree can form full packets
// from a stream and that the per-call overhead vanishes; small enough that the staging buffer
// (256 * 80 bytes) stays in L1/L2 and lives on the stack.
constexpr size_t kStreamChunk = 256;
// Rays per TBB task: a few chunks, so that ~1M rays give hundreds of tasks to balance.
constexpr size_t kTaskGrain = 4 * kStreamChunk;

// Text of the Embree errors raised on this thread since the last TakeEmbreeErrors(). Embree
// calls the error callback on the thread whose API call failed, so this is per query/build.
thread_local std::string tls_embree_errors;

const char* EmbreeErrorName(RTCError code) {
  switch (code) {
    case RTC_ERROR_NONE:
      return "none";
    case RTC_ERROR_UNKNOWN:
      return "unknown";
    case RTC_ERROR_INVALID_ARGUMENT:
      return "invalid argument";
    case RTC_ERROR_INVALID_OPERATION:
      return "invalid operation";
    case RTC_ERROR_OUT_OF_MEMORY:
      return "out of memory";
    case RTC_ERROR_UNSUPPORTED_CPU:
      return "unsupported CPU";
    case RTC_ERROR_CANCELLED:
      return "cancelled";
  }
  return "unrecognised";
}

void EmbreeErrorCallback(void* /*user*/, RTCError code, const char* message) {
  const std::string text =
      absl::StrCat("Embree error (", EmbreeErrorName(code), "): ", message ? message : "");
  GetLogger("raytrace")->error("{}", text);
  if (!tls_embree_errors.empty()) tls_embree_errors += "; ";
  tls_embree_errors += text;
}

// Returns OK, or the Embree error(s) recorded on this thread while doing `what`.
absl::Status TakeEmbreeErrors(RTCDevice device, const std::string& what) {
  const RTCError code = rtcGetDeviceError(device);  // also clears the per-thread code
  if (code == RTC_ERROR_NONE && tls_embree_errors.empty()) return absl::OkStatus();
  std::string message = absl::StrCat(
      what, ": ",
      tls_embree_errors.empty() ? std::string("Embree error (") + EmbreeErrorName(code) + ")"
                                : tls_embree_errors);
  tls_embree_errors.clear();
  if (code == RTC_ERROR_OUT_OF_MEMORY) {
    return absl::ResourceExhaustedError(
        absl::StrCat(message, "; the scene is too large for the available memory"));
  }
  return absl::InternalError(message);
}

// Like TakeEmbreeErrors, for a call that already failed (returned null): never OK.
absl::Status EmbreeFailure(RTCDevice device, const std::string& what) {
  absl::Status status = TakeEmbreeErrors(device, what);
  if (status.ok()) {
    status = absl::InternalError(absl::StrCat(what, ": Embree failed without reporting an error"));
  }
  return status;
}

// One Embree device for the whole process, created on first use and deliberately never released
// (scenes may outlive any static destructor order we could pick). Thread-safe (magic static).
absl::StatusOr<RTCDevice> SharedDevice() {
  static const absl::StatusOr<RTCDevice>* const device = [] {
    RTCDevice created = rtcNewDevice(nullptr);
    if (created == nullptr) {
      const RTCError code = rtcGetDeviceError(nullptr);
      const std::string message =
          absl::StrCat("cannot create the Embree device (", EmbreeErrorName(code),
                       "); check that the CPU supports at least SSE2 and that libembree3 is "
                       "installed correctly");
      GetLogger("raytrace")->error("{}", message);
      return new absl::StatusOr<RTCDevice>(absl::InternalError(message));
    }
    rtcSetDeviceErrorFunction(created, &EmbreeErrorCallback, nullptr);
    return new absl::StatusOr<RTCDevice>(created);
  }();
  return *device;
}

RTCBuildQuality ToEmbree(SceneOptions::BuildQuality quality) {
  switch (quality) {
    case SceneOptions::BuildQuality::kLow:
      return RTC_BUILD_QUALITY_LOW;
    case SceneOptions::BuildQuality::kMedium:
      return RTC_BUILD_QUALITY_MEDIUM;
    case SceneOptions::BuildQuality::kHigh:
      return RTC_BUILD_QUALITY_HIGH;
  }
  return RTC_BUILD_QUALITY_MEDIUM;
}

bool IsValid(const Ray& ray) {
  // Written so that NaN fails every comparison and so rejects the ray.
  return ray.origin.allFinite() && ray.direction.allFinite() && ray.direction.squaredNorm() > 0.f &&
         ray.t_near >= 0.f && ray.t_near <= ray.t_far;
}

Hit ToHit(const RTCRayHit& rayhit) {
  Hit hit;
  if (rayhit.hit.geomID == RTC_INVALID_GEOMETRY_ID) return hit;
  hit.hit = true;
  hit.t = rayhit.ray.tfar;
  hit.mesh_id = static_cast<int>(rayhit.hit.geomID);
  hit.triangle = static_cast<int>(rayhit.hit.primID);
  hit.u = rayhit.hit.u;
  hit.v = rayhit.hit.v;
  // Embree's Ng for triangles is cross(p1 - p0, p2 - p0), unnormalised (checked by the tests).
  const Eigen::Vector3f ng(rayhit.hit.Ng_x, rayhit.hit.Ng_y, rayhit.hit.Ng_z);
  const float norm = ng.norm();
  if (norm > 0.f) hit.geometric_normal = ng / norm;
  return hit;
}

// Embree marks an occluded ray by setting tfar to -inf.
bool IsOccludedResult(const RTCRay& ray) {
  return ray.tfar == -std::numeric_limits<float>::infinity();
}

void InitContext(RayCoherence coherence, RTCIntersectContext* context) {
  rtcInitIntersectContext(context);
  context->flags = coherence == RayCoherence::kCoherent ? RTC_INTERSECT_CONTEXT_FLAG_COHERENT
                                                        : RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
}

}  // namespace

struct RayScene::Impl {
  RTCScene scene = nullptr;
  ~Impl() {
    if (scene != nullptr) rtcReleaseScene(scene);
  }
};

RayScene::RayScene(std::unique_ptr<Impl> impl, const RayBounds& bounds, int64_t num_triangles)
    : impl_(std::move(impl)), bounds_(bounds), num_triangles_(num_triangles) {}

RayScene::~RayScene() = default;

absl::StatusOr<std::unique_ptr<RayScene>> RayScene::Create(const std::vector<const Mesh*>& meshes,
                                                           const SceneOptions& options) {
  // Validate everything before touching Embree, so bad input never reaches it.
  if (meshes.empty()) {
    return absl::InvalidArgumentError(
        "RayScene::Create: no meshes given; pass at least one mesh with triangles");
  }
  if (meshes.size() > static_cast<size_t>(std::numeric_limits<int>::max())) {
    return absl::InvalidArgumentError("RayScene::Create: too many meshes");
  }
  int64_t num_triangles = 0;
  constexpr double kFloatMax = std::numeric_limits<float>::max();
  for (size_t m = 0; m < meshes.size(); ++m) {
    const Mesh* mesh = meshes[m];
    if (mesh == nullptr) {
      return absl::InvalidArgumentError(
          absl::StrCat("RayScene::Create: mesh ", m, " is null; pass a valid pointer"));
    }
    // Embree indexes vertices and triangles with 32-bit unsigned ints; we also hand out int.
    if (mesh->positions.size() > static_cast<size_t>(std::numeric_limits<int>::max()) ||
        mesh->triangles.size() > static_cast<size_t>(std::numeric_limits<int>::max())) {
      return absl::InvalidArgumentError(absl::StrCat(
          "RayScene::Create: mesh ", m, " has more than 2^31 vertices or triangles; split it"));
    }
    for (size_t i = 0; i < mesh->positions.size(); ++i) {
      const Eigen::Vector3d& p = mesh->positions[i];
      if (!p.allFinite() || p.cwiseAbs().maxCoeff() > kFloatMax) {
        return absl::InvalidArgumentError(absl::StrFormat(
            "RayScene::Create: mesh %d: vertex %d position (%g, %g, %g) is not finite in float; "
            "fix or drop the vertex",
            m, i, p.x(), p.y(), p.z()));
      }
    }
    const int num_vertices = static_cast<int>(mesh->positions.size());
    for (size_t t = 0; t < mesh->triangles.size(); ++t) {
      const Eigen::Vector3i& tri = mesh->triangles[t];
      for (int k = 0; k < 3; ++k) {
        if (tri[k] < 0 || tri[k] >= num_vertices) {
          return absl::InvalidArgumentError(absl::StrFormat(
              "RayScene::Create: mesh %d: triangle %d has vertex index %d, out of range for %d "
              "vertices; fix the mesh's triangle indices",
              m, t, tri[k], num_vertices));
        }
      }
    }
    num_triangles += static_cast<int64_t>(mesh->triangles.size());
  }
  if (num_triangles == 0) {
    return absl::InvalidArgumentError(absl::StrCat(
        "RayScene::Create: the ", meshes.size(), " mesh(es) have no triangles; nothing to trace"));
  }

  absl::StatusOr<RTCDevice> shared_device = SharedDevice();
  if (!shared_device.ok()) return shared_device.status();
  RTCDevice device = *shared_device;
  tls_embree_errors.clear();
  rtcGetDeviceError(device);  // Drop any stale per-thread error code.

  auto impl = std::make_unique<Impl>();
  impl->scene = rtcNewScene(device);
  if (impl->scene == nullptr) return EmbreeFailure(device, "RayScene::Create: rtcNewScene");
  rtcSetSceneBuildQuality(impl->scene, ToEmbree(options.build_quality));
  rtcSetSceneFlags(impl->scene, options.robust ? RTC_SCENE_FLAG_ROBUST : RTC_SCENE_FLAG_NONE);

  for (size_t m = 0; m < meshes.size(); ++m) {
    const Mesh& mesh = *meshes[m];
    if (mesh.triangles.empty()) continue;  // never hit; its id stays reserved
    RTCGeometry geometry = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    if (geometry == nullptr) {
      return EmbreeFailure(device, absl::StrCat("RayScene::Create: mesh ", m, ": rtcNewGeometry"));
    }
    rtcSetGeometryBuildQuality(geometry, ToEmbree(options.build_quality));
    // Embree owns these buffers (and pads the vertex buffer as its SIMD loads require).
    auto* vertices = static_cast<float*>(
        rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                3 * sizeof(float), mesh.positions.size()));
    auto* indices = static_cast<uint32_t*>(
        rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                3 * sizeof(uint32_t), mesh.triangles.size()));
    if (vertices == nullptr || indices == nullptr) {
      rtcReleaseGeometry(geometry);
      return EmbreeFailure(device,
                           absl::StrCat("RayScene::Create: mesh ", m, ": allocating buffers"));
    }
    for (size_t i = 0; i < mesh.positions.size(); ++i) {
      for (int k = 0; k < 3; ++k) vertices[3 * i + k] = static_cast<float>(mesh.positions[i][k]);
    }
    for (size_t t = 0; t < mesh.triangles.size(); ++t) {
      for (int k = 0; k < 3; ++k) indices[3 * t + k] = static_cast<uint32_t>(mesh.triangles[t][k]);
    }
    rtcCommitGeometry(geometry);
    rtcAttachGeometryByID(impl->scene, geometry, static_cast<unsigned>(m));
    rtcReleaseGeometry(geometry);  // the scene holds the reference now
    if (absl::Status status =
            TakeEmbreeErrors(device, absl::StrCat("RayScene::Create: mesh ", m, ": geometry"));
        !status.ok()) {
      return status;
    }
  }
  rtcCommitScene(impl->scene);
  if (absl::Status status = TakeEmbreeErrors(device, "RayScene::Create: building the BVH");
      !status.ok()) {
    return status;
  }

  RTCBounds embree_bounds;
  rtcGetSceneBounds(impl->scene, &embree_bounds);
  RayBounds bounds;
  bounds.min = Eigen::Vector3f(embree_bounds.lower_x, embree_bounds.lower_y, embree_bounds.lower_z);
  bounds.max = Eigen::Vector3f(embree_bounds.upper_x, embree_bounds.upper_y, embree_bounds.upper_z);
  return std::unique_ptr<RayScene>(new RayScene(std::move(impl), bounds, num_triangles));
}

float RayScene::OffsetEpsilon() const {
  const float largest_coordinate =
      std::max(bounds_.min.cwiseAbs().maxCoeff(), bounds_.max.cwiseAbs().maxCoeff());
  const float scale = std::max(largest_coordinate, bounds_.Diagonal().norm());
  // A scene that is a single point at the origin still gets a non-zero offset.
  return kRayOffsetRelativeEpsilon * std::max(scale, std::numeric_limits<float>::min());
}

Hit RayScene::Intersect(const Ray& ray) const {
  if (!IsValid(ray)) return Hit{};
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRayHit rayhit;
  ToEmbreeRayHit(ray, &rayhit);
  rtcIntersect1(impl_->scene, &context, &rayhit);
  return ToHit(rayhit);
}

bool RayScene::Occluded(const Ray& ray) const {
  if (!IsValid(ray)) return false;
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRay embree_ray;
  ToEmbreeRay(ray, &embree_ray);
  rtcOccluded1(impl_->scene, &context, &embree_ray);
  return IsOccludedResult(embree_ray);
}

void RayScene::IntersectBatch(std::span<const Ray> rays, std::span<Hit> hits,
                              RayCoherence coherence) const {
  assert(rays.size() == hits.size());
  const size_t n = std::min(rays.size(), hits.size());
  RTCScene scene = impl_->scene;
  tbb::parallel_for(
      tbb::blocked_range<size_t>(0, n, kTaskGrain), [&](const tbb::blocked_range<size_t>& range) {
        RTCIntersectContext context;
        InitContext(coherence, &context);
        RTCRayHit staged[kStreamChunk];
        uint32_t slot[kStreamChunk];  // staged[k] is the ray at begin + slot[k]
        for (size_t begin = range.begin(); begin < range.end(); begin += kStreamChunk) {
          const size_t end = std::min(begin + kStreamChunk, range.end());
          unsigned count = 0;
          for (size_t i = begin; i < end; ++i) {
            if (!IsValid(rays[i])) {
              hits[i] = Hit{};
              continue;
            }
            ToEmbreeRayHit(rays[i], &staged[count]);
            slot[count++] = static_cast<uint32_t>(i - begin);
          }
          if (count == 0) continue;
          rtcIntersect1M(scene, &context, staged, count, sizeof(RTCRayHit));
          for (unsigned k = 0; k < count; ++k) {
            hits[begin + slot[k]] = ToHit(staged[k]);
          }
        }
      });
}

void RayScene::OccludedBatch(std::span<const Ray> rays, std::span<uint8_t> occluded,
                             RayCoherence coherence) const {
  assert(rays.size() == occluded.size());
  const size_t n = std::min(rays.size(), occluded.size());
  RTCScene scene = impl_->scene;
  tbb::parallel_for(
      tbb::blocked_range<size_t>(0, n, kTaskGrain), [&](const tbb::blocked_range<size_t>& range) {
        RTCIntersectContext context;
        InitContext(coherence, &context);
        RTCRay staged[kStreamChunk];
        uint32_t slot[kStreamChunk];
        for (size_t begin = range.begin(); begin < range.end(); begin += kStreamChunk) {
          const size_t end = std::min(begin + kStreamChunk, range.end());
          unsigned count = 0;
          for (size_t i = begin; i < end; ++i) {
            if (!IsValid(rays[i])) {
              occluded[i] = 0;
              continue;
            }
            ToEmbreeRay(rays[i], &staged[count]);
            slot[count++] = static_cast<uint32_t>(i - begin);
          }
          if (count == 0) continue;
          rtcOccluded1M(scene, &context, staged, count, sizeof(RTCRay));
          for (unsigned k = 0; k < count; ++k) {
            occluded[begin + slot[k]] = IsOccludedResult(staged[k]) ? 1 : 0;
          }
        }
      });
}

Ray OffsetRay(const Eigen::Vector3f& origin, const Eigen::Vector3f& normal,
              const Eigen::Vector3f& direction, float t_far, float epsilon) {
  const float normal_length = normal.norm();
  Ray ray;
  ray.direction = direction;
  ray.t_near = 0.f;
  ray.t_far = t_far;
  ray.origin = origin;
  if (normal_length > 0.f) {
    const float side = normal.dot(direction) >= 0.f ? 1.f : -1.f;
    ray.origin += (side * epsilon / normal_length) * normal;
  }
  return ray;
}

Ray SegmentRay(const Eigen::Vector3f& from, const Eigen::Vector3f& from_normal,
               const Eigen::Vector3f& to, float epsilon) {
  Ray ray = OffsetRay(from, from_normal, to - from, 1.f, epsilon);
  ray.direction = to - ray.origin;
  const float length = ray.direction.norm();
  // Stop epsilon short of `to`; length == 0 gives -inf, i.e. an invalid (never occluded) ray.
  ray.t_far = length > 0.f ? 1.f - epsilon / length : -std::numeric_limits<float>::infinity();
  return ray;
}

Ray SegmentRay(const Eigen::Vector3f& from, const Eigen::Vector3f& from_normal,
               const Eigen::Vector3f& to, const Eigen::Vector3f& to_normal, float epsilon) {
  const Eigen::Vector3f start = OffsetRay(from, from_normal, to - from, 1.f, epsilon).origin;
  // The side of `to` is decided against the already offset start: when both points lie in one
  // plane (dot products ~0, sign decided by rounding) both ends then go to the same side instead
  // of the segment crossing the plane.
  const Eigen::Vector3f end = OffsetRay(to, to_normal, start - to, 1.f, epsilon).origin;
  Ray ray;
  ray.origin = start;
  ray.direction = end - start;
  ray.t_near = 0.f;
  ray.t_far = 1.f;
  return ray;
}

}  // namespace svbrdf::common

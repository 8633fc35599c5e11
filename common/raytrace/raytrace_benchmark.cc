// Throughput of svbrdf_raytrace against Embree's own APIs on the same mesh and rays.
//
// Scene: a UV sphere of ~204k triangles with a perturbed (bumpy) radius, 1 m across.
// Rays:  (a) primary rays of a 1024x768 pinhole camera, in 4x4-pixel tile order;
//        (b) occlusion rays between random pairs of surface points (both ends offset).
// Variants: our IntersectBatch/OccludedBatch; Embree's stream API (rtcIntersect1M/rtcOccluded1M)
// over the whole array split across TBB tasks; Embree's packet API (rtcIntersect16/rtcOccluded16
// with valid masks) across TBB tasks; and our single-ray Intersect/Occluded in a TBB loop.
// Every variant traces the same rays with the same context flags (coherent for primary rays,
// incoherent for occlusion rays) against a BVH built with the same settings, and resets only
// what Embree overwrites (tfar, geomID) before each trace. Rates are rays per wall-clock second.
// The summary table at the end gives ours/Embree ratios; the acceptance goal is >= 0.7.
#include <benchmark/benchmark.h>
#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <limits>
#include <map>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "common/raytrace/embree_ray.h"
#include "common/raytrace/raytrace.h"
#include "common/raytrace/testing_meshes.h"

namespace svbrdf::common {
namespace {

constexpr int kWidth = 1024, kHeight = 768;
constexpr int kNumOcclusionRays = 1 << 19;
constexpr double kMinTimeS = 0.4;
constexpr int kInterleavedRounds =
    7;  // per benchmark; ~10 benchmarks keep the run well under 1 min
// Rays per TBB task for the Embree-direct variants (same as the library's task grain).
constexpr size_t kTaskGrain = 1024;

struct alignas(64) ValidMask16 {
  int lanes[16];
};

struct Fixture {
  Mesh mesh;
  std::unique_ptr<RayScene> scene;
  RTCDevice device = nullptr;
  RTCScene embree_scene = nullptr;

  std::vector<Ray> primary, occlusion;
  // Embree-format copies of the same rays.
  std::vector<RTCRayHit> primary_stream;
  std::vector<RTCRay> occlusion_stream;
  std::vector<float> primary_tfar, occlusion_tfar;  // what to reset tfar to before a trace
  std::vector<RTCRayHit16> primary_packets;
  std::vector<RTCRay16> occlusion_packets;
  std::vector<ValidMask16> primary_valid, occlusion_valid;

  // Outputs, allocated once.
  std::vector<Hit> hits;
  std::vector<uint8_t> occluded;
};

Fixture* fixture = nullptr;

double BumpyRadius(double theta, double phi) {
  return 0.5 * (1.0 + 0.04 * std::sin(7 * theta) * std::cos(5 * phi) +
                0.015 * std::sin(23 * theta + 1.0) * std::sin(17 * phi) +
                0.005 * std::sin(61 * theta) * std::cos(53 * phi + 0.3));
}

void ToEmbreePacket(const std::vector<Ray>& rays, size_t packet, RTCRay16* out,
                    ValidMask16* valid) {
  for (int k = 0; k < 16; ++k) {
    const size_t i = packet * 16 + k;
    const Ray ray = i < rays.size() ? rays[i] : Ray{};
    valid->lanes[k] = i < rays.size() ? -1 : 0;
    out->org_x[k] = ray.origin.x();
    out->org_y[k] = ray.origin.y();
    out->org_z[k] = ray.origin.z();
    out->tnear[k] = ray.t_near;
    out->dir_x[k] = ray.direction.x();
    out->dir_y[k] = ray.direction.y();
    out->dir_z[k] = ray.direction.z();
    out->time[k] = 0.f;
    out->tfar[k] = ray.t_far;
    out->mask[k] = 0xFFFFFFFFu;
    out->id[k] = static_cast<unsigned>(k);
    out->flags[k] = 0;
  }
}

void Fail(const char* what) {
  std::fprintf(stderr, "raytrace_benchmark: %s\n", what);
  std::exit(1);
}

void BuildFixture() {
  fixture = new Fixture;
  Fixture& f = *fixture;
  f.mesh = testing::MakeUvSphere(256, 400, Eigen::Vector3d::Zero(), &BumpyRadius);
  absl::StatusOr<std::unique_ptr<RayScene>> scene = RayScene::Create({&f.mesh});
  if (!scene.ok()) Fail(std::string(scene.status().message()).c_str());
  f.scene = std::move(*scene);

  // Embree's own scene over the same float vertices, same build settings as our default.
  f.device = rtcNewDevice(nullptr);
  if (f.device == nullptr) Fail("rtcNewDevice failed");
  f.embree_scene = rtcNewScene(f.device);
  rtcSetSceneBuildQuality(f.embree_scene, RTC_BUILD_QUALITY_MEDIUM);
  RTCGeometry geometry = rtcNewGeometry(f.device, RTC_GEOMETRY_TYPE_TRIANGLE);
  auto* vertices = static_cast<float*>(rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0,
                                                               RTC_FORMAT_FLOAT3, 3 * sizeof(float),
                                                               f.mesh.positions.size()));
  auto* indices = static_cast<uint32_t*>(
      rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                              3 * sizeof(uint32_t), f.mesh.triangles.size()));
  for (size_t i = 0; i < f.mesh.positions.size(); ++i) {
    for (int k = 0; k < 3; ++k) vertices[3 * i + k] = static_cast<float>(f.mesh.positions[i][k]);
  }
  for (size_t t = 0; t < f.mesh.triangles.size(); ++t) {
    for (int k = 0; k < 3; ++k) indices[3 * t + k] = static_cast<uint32_t>(f.mesh.triangles[t][k]);
  }
  rtcCommitGeometry(geometry);
  rtcAttachGeometry(f.embree_scene, geometry);
  rtcReleaseGeometry(geometry);
  rtcCommitScene(f.embree_scene);
  if (rtcGetDeviceError(f.device) != RTC_ERROR_NONE) Fail("building the Embree scene failed");

  // (a) Primary rays: camera 1.6 m from the centre on +z looking at it, 45 deg vertical field of
  // view, pixel centres, in 4x4 tiles (row-major tiles, row-major pixels within a tile).
  const Eigen::Vector3f eye(0.f, 0.f, 1.6f);
  const float focal_px = 0.5f * kHeight / std::tan(0.5f * 45.f * std::numbers::pi_v<float> / 180.f);
  f.primary.reserve(kWidth * kHeight);
  for (int ty = 0; ty < kHeight; ty += 4) {
    for (int tx = 0; tx < kWidth; tx += 4) {
      for (int y = ty; y < ty + 4; ++y) {
        for (int x = tx; x < tx + 4; ++x) {
          Ray ray;
          ray.origin = eye;
          ray.direction = Eigen::Vector3f((x + 0.5f - 0.5f * kWidth) / focal_px,
                                          -(y + 0.5f - 0.5f * kHeight) / focal_px, -1.f)
                              .normalized();
          f.primary.push_back(ray);
        }
      }
    }
  }

  // (b) Occlusion rays between random surface points.
  std::mt19937 rng(1234);
  std::uniform_int_distribution<int> pick(0, static_cast<int>(f.mesh.NumTriangles()) - 1);
  std::uniform_real_distribution<float> unit(0.f, 1.f);
  auto random_point = [&](Eigen::Vector3f* normal) {
    const Eigen::Vector3i tri = f.mesh.triangles[pick(rng)];
    const Eigen::Vector3f p0 = f.mesh.positions[tri[0]].cast<float>();
    const Eigen::Vector3f p1 = f.mesh.positions[tri[1]].cast<float>();
    const Eigen::Vector3f p2 = f.mesh.positions[tri[2]].cast<float>();
    float u = unit(rng), v = unit(rng);
    if (u + v > 1.f) u = 1.f - u, v = 1.f - v;
    *normal = (p1 - p0).cross(p2 - p0).normalized();
    return Eigen::Vector3f((1 - u - v) * p0 + u * p1 + v * p2);
  };
  const float eps = f.scene->OffsetEpsilon();
  f.occlusion.reserve(kNumOcclusionRays);
  for (int i = 0; i < kNumOcclusionRays; ++i) {
    Eigen::Vector3f n_a, n_b;
    const Eigen::Vector3f a = random_point(&n_a), b = random_point(&n_b);
    f.occlusion.push_back(SegmentRay(a, n_a, b, n_b, eps));
  }

  // Embree-format copies.
  f.primary_stream.resize(f.primary.size());
  f.primary_tfar.resize(f.primary.size());
  for (size_t i = 0; i < f.primary.size(); ++i) {
    ToEmbreeRayHit(f.primary[i], &f.primary_stream[i]);
    f.primary_tfar[i] = f.primary[i].t_far;
  }
  f.occlusion_stream.resize(f.occlusion.size());
  f.occlusion_tfar.resize(f.occlusion.size());
  for (size_t i = 0; i < f.occlusion.size(); ++i) {
    ToEmbreeRay(f.occlusion[i], &f.occlusion_stream[i]);
    f.occlusion_tfar[i] = f.occlusion[i].t_far;
  }
  f.primary_packets.resize((f.primary.size() + 15) / 16);
  f.primary_valid.resize(f.primary_packets.size());
  for (size_t p = 0; p < f.primary_packets.size(); ++p) {
    ToEmbreePacket(f.primary, p, &f.primary_packets[p].ray, &f.primary_valid[p]);
  }
  f.occlusion_packets.resize((f.occlusion.size() + 15) / 16);
  f.occlusion_valid.resize(f.occlusion_packets.size());
  for (size_t p = 0; p < f.occlusion_packets.size(); ++p) {
    ToEmbreePacket(f.occlusion, p, &f.occlusion_packets[p], &f.occlusion_valid[p]);
  }
  f.hits.resize(f.primary.size());
  f.occluded.resize(f.occlusion.size());
}

// --- The traced loops (each traces every ray of its set once). ---

void OursPrimary(RayCoherence coherence) {
  fixture->scene->IntersectBatch(fixture->primary, fixture->hits, coherence);
}

void OursOcclusion() { fixture->scene->OccludedBatch(fixture->occlusion, fixture->occluded); }

void OursSinglePrimary() {
  Fixture& f = *fixture;
  tbb::parallel_for(tbb::blocked_range<size_t>(0, f.primary.size(), kTaskGrain),
                    [&](const tbb::blocked_range<size_t>& r) {
                      for (size_t i = r.begin(); i < r.end(); ++i) {
                        f.hits[i] = f.scene->Intersect(f.primary[i]);
                      }
                    });
}

void OursSingleOcclusion() {
  Fixture& f = *fixture;
  tbb::parallel_for(tbb::blocked_range<size_t>(0, f.occlusion.size(), kTaskGrain),
                    [&](const tbb::blocked_range<size_t>& r) {
                      for (size_t i = r.begin(); i < r.end(); ++i) {
                        f.occluded[i] = f.scene->Occluded(f.occlusion[i]) ? 1 : 0;
                      }
                    });
}

void EmbreeStreamPrimary() {
  Fixture& f = *fixture;
  tbb::parallel_for(tbb::blocked_range<size_t>(0, f.primary_stream.size(), kTaskGrain),
                    [&](const tbb::blocked_range<size_t>& r) {
                      for (size_t i = r.begin(); i < r.end(); ++i) {
                        f.primary_stream[i].ray.tfar = f.primary_tfar[i];
                        f.primary_stream[i].hit.geomID = RTC_INVALID_GEOMETRY_ID;
                      }
                      RTCIntersectContext context;
                      rtcInitIntersectContext(&context);
                      context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
                      rtcIntersect1M(f.embree_scene, &context, &f.primary_stream[r.begin()],
                                     static_cast<unsigned>(r.size()), sizeof(RTCRayHit));
                    });
}

void EmbreeStreamOcclusion() {
  Fixture& f = *fixture;
  tbb::parallel_for(tbb::blocked_range<size_t>(0, f.occlusion_stream.size(), kTaskGrain),
                    [&](const tbb::blocked_range<size_t>& r) {
                      for (size_t i = r.begin(); i < r.end(); ++i) {
                        f.occlusion_stream[i].tfar = f.occlusion_tfar[i];
                      }
                      RTCIntersectContext context;
                      rtcInitIntersectContext(&context);
                      rtcOccluded1M(f.embree_scene, &context, &f.occlusion_stream[r.begin()],
                                    static_cast<unsigned>(r.size()), sizeof(RTCRay));
                    });
}

void EmbreePacketPrimary() {
  Fixture& f = *fixture;
  tbb::parallel_for(tbb::blocked_range<size_t>(0, f.primary_packets.size(), kTaskGrain / 16),
                    [&](const tbb::blocked_range<size_t>& r) {
                      RTCIntersectContext context;
                      rtcInitIntersectContext(&context);
                      context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
                      for (size_t p = r.begin(); p < r.end(); ++p) {
                        RTCRayHit16& packet = f.primary_packets[p];
                        for (int k = 0; k < 16; ++k) {
                          packet.ray.tfar[k] = std::numeric_limits<float>::infinity();
                          packet.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
                        }
                        rtcIntersect16(f.primary_valid[p].lanes, f.embree_scene, &context, &packet);
                      }
                    });
}

void EmbreePacketOcclusion() {
  Fixture& f = *fixture;
  tbb::parallel_for(tbb::blocked_range<size_t>(0, f.occlusion_packets.size(), kTaskGrain / 16),
                    [&](const tbb::blocked_range<size_t>& r) {
                      RTCIntersectContext context;
                      rtcInitIntersectContext(&context);
                      for (size_t p = r.begin(); p < r.end(); ++p) {
                        RTCRay16& packet = f.occlusion_packets[p];
                        for (int k = 0; k < 16; ++k) packet.tfar[k] = 1.f;  // SegmentRay's t_far
                        rtcOccluded16(f.occlusion_valid[p].lanes, f.embree_scene, &context,
                                      &packet);
                      }
                    });
}

// Runs `trace` once per benchmark iteration and reports rays per wall-clock second.
template <typename Fn>
void RegisterRays(const std::string& name, size_t rays_per_iteration, Fn trace) {
  benchmark::RegisterBenchmark(name.c_str(),
                               [rays_per_iteration, trace](benchmark::State& state) {
                                 for (auto _ : state) {
                                   trace();
                                   benchmark::ClobberMemory();
                                 }
                                 state.counters["rays_per_s"] =
                                     benchmark::Counter(static_cast<double>(rays_per_iteration) *
                                                            static_cast<double>(state.iterations()),
                                                        benchmark::Counter::kIsRate);
                               })
      ->UseRealTime()
      ->MinTime(kMinTimeS)
      ->Unit(benchmark::kMillisecond);
}

// Console output as usual, plus the rays/s of every run for the summary table.
class RecordingReporter : public benchmark::ConsoleReporter {
 public:
  RecordingReporter() : ConsoleReporter(isatty(fileno(stdout)) ? OO_ColorTabular : OO_Tabular) {}
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (const Run& run : runs) {
      if (run.run_type != Run::RT_Iteration) continue;
      auto it = run.counters.find("rays_per_s");
      if (it != run.counters.end()) rays_per_s[run.run_name.function_name] = it->second.value;
    }
  }
  std::map<std::string, double> rays_per_s;
};

// Best-of-`rounds` wall-clock seconds of each function, running them in turn (a b c a b c ...)
// so that background load on a shared machine hits all of them alike.
std::vector<double> InterleavedBestSeconds(const std::vector<std::function<void()>>& traces,
                                           int rounds) {
  std::vector<double> best(traces.size(), std::numeric_limits<double>::infinity());
  for (int r = 0; r < rounds; ++r) {
    for (size_t k = 0; k < traces.size(); ++k) {
      const auto start = std::chrono::steady_clock::now();
      traces[k]();
      const std::chrono::duration<double> elapsed = std::chrono::steady_clock::now() - start;
      best[k] = std::min(best[k], elapsed.count());
    }
  }
  return best;
}

// Checks, once, that the variants agree on what they compute (otherwise the timings compare
// different work). Returns the number of disagreeing rays.
void CrossCheck() {
  Fixture& f = *fixture;
  OursPrimary(RayCoherence::kCoherent);
  EmbreeStreamPrimary();
  EmbreePacketPrimary();
  size_t primary_hits = 0, stream_mismatch = 0, packet_mismatch = 0;
  for (size_t i = 0; i < f.primary.size(); ++i) {
    const bool ours = f.hits[i].hit;
    primary_hits += ours ? 1 : 0;
    stream_mismatch += ours != (f.primary_stream[i].hit.geomID != RTC_INVALID_GEOMETRY_ID);
    const RTCRayHit16& packet = f.primary_packets[i / 16];
    packet_mismatch += ours != (packet.hit.geomID[i % 16] != RTC_INVALID_GEOMETRY_ID);
  }
  std::printf("primary rays:   %zu, %.1f%% hit; disagreements: stream %zu, packet %zu\n",
              f.primary.size(), 100.0 * primary_hits / f.primary.size(), stream_mismatch,
              packet_mismatch);
  OursOcclusion();
  EmbreeStreamOcclusion();
  EmbreePacketOcclusion();
  const float minus_inf = -std::numeric_limits<float>::infinity();
  size_t occluded = 0;
  stream_mismatch = packet_mismatch = 0;
  for (size_t i = 0; i < f.occlusion.size(); ++i) {
    const bool ours = f.occluded[i] != 0;
    occluded += ours ? 1 : 0;
    stream_mismatch += ours != (f.occlusion_stream[i].tfar == minus_inf);
    packet_mismatch += ours != (f.occlusion_packets[i / 16].tfar[i % 16] == minus_inf);
  }
  std::printf("occlusion rays: %zu, %.1f%% occluded; disagreements: stream %zu, packet %zu\n",
              f.occlusion.size(), 100.0 * occluded / f.occlusion.size(), stream_mismatch,
              packet_mismatch);
}

}  // namespace
}  // namespace svbrdf::common

int main(int argc, char** argv) {
  using namespace svbrdf::common;  // NOLINT(build/namespaces): a main() of one file
  benchmark::Initialize(&argc, argv);
  BuildFixture();
  std::printf("scene: %lld triangles; TBB threads: %d; Embree %s\n",
              static_cast<long long>(fixture->scene->NumTriangles()),
              tbb::this_task_arena::max_concurrency(), RTC_VERSION_STRING);
  CrossCheck();

  const size_t num_primary = fixture->primary.size(), num_occlusion = fixture->occlusion.size();
  RegisterRays("primary/ours_IntersectBatch", num_primary,
               [] { OursPrimary(RayCoherence::kCoherent); });
  RegisterRays("primary/ours_IntersectBatch_incoherent_hint", num_primary,
               [] { OursPrimary(RayCoherence::kIncoherent); });
  RegisterRays("primary/embree_stream_rtcIntersect1M", num_primary, [] { EmbreeStreamPrimary(); });
  RegisterRays("primary/embree_packet_rtcIntersect16", num_primary, [] { EmbreePacketPrimary(); });
  RegisterRays("primary/ours_Intersect_single", num_primary, [] { OursSinglePrimary(); });
  RegisterRays("occlusion/ours_OccludedBatch", num_occlusion, [] { OursOcclusion(); });
  RegisterRays("occlusion/embree_stream_rtcOccluded1M", num_occlusion,
               [] { EmbreeStreamOcclusion(); });
  RegisterRays("occlusion/embree_packet_rtcOccluded16", num_occlusion,
               [] { EmbreePacketOcclusion(); });
  RegisterRays("occlusion/ours_Occluded_single", num_occlusion, [] { OursSingleOcclusion(); });

  RecordingReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  benchmark::Shutdown();

  auto rate = [&](const std::string& name) {
    auto it = reporter.rays_per_s.find(name);
    return it == reporter.rays_per_s.end() ? 0.0 : it->second;
  };
  std::printf("\nSummary, rays per second (wall clock, %d TBB threads)\n",
              tbb::this_task_arena::max_concurrency());
  std::printf(
      "  columns 'ours', 'stream', 'packet': best of %d interleaved rounds (ours, stream,\n"
      "  packet, ours, ...), so that load from other processes affects all alike;\n"
      "  'single' and 'gbench ours/stream': from the Google Benchmark runs above.\n",
      kInterleavedRounds);
  std::printf("  Acceptance goal: ours/stream >= 0.7 and ours/packet >= 0.7.\n");
  double load[3] = {0, 0, 0};
  if (getloadavg(load, 3) == 3) {
    std::printf("  Load average before the run: %.2f (other processes share these cores).\n",
                load[0]);
  }
  std::printf("%-10s %12s %12s %12s %12s %12s %12s %18s\n", "rays", "ours", "stream", "packet",
              "single", "ours/stream", "ours/packet", "gbench ours/stream");
  bool goal_met = true;
  for (const bool primary : {true, false}) {
    const double n = primary ? num_primary : num_occlusion;
    const std::vector<double> seconds =
        primary
            ? InterleavedBestSeconds({[] { OursPrimary(RayCoherence::kCoherent); },
                                      [] { EmbreeStreamPrimary(); }, [] { EmbreePacketPrimary(); }},
                                     kInterleavedRounds)
            : InterleavedBestSeconds({[] { OursOcclusion(); }, [] { EmbreeStreamOcclusion(); },
                                      [] { EmbreePacketOcclusion(); }},
                                     kInterleavedRounds);
    const double ours = n / seconds[0], stream = n / seconds[1], packet = n / seconds[2];
    const std::string k = primary ? "primary" : "occlusion";
    const double single = rate(k + (primary ? "/ours_Intersect_single" : "/ours_Occluded_single"));
    const double gb_ours = rate(k + (primary ? "/ours_IntersectBatch" : "/ours_OccludedBatch"));
    const double gb_stream =
        rate(k + (primary ? "/embree_stream_rtcIntersect1M" : "/embree_stream_rtcOccluded1M"));
    std::printf("%-10s %12.4g %12.4g %12.4g %12.4g %12.2f %12.2f %18.2f\n", k.c_str(), ours, stream,
                packet, single, ours / stream, ours / packet,
                gb_stream > 0 ? gb_ours / gb_stream : 0.0);
    goal_met = goal_met && ours / stream >= 0.7 && ours / packet >= 0.7;
  }
  std::printf("acceptance goal (ratios >= 0.7): %s\n", goal_met ? "met" : "NOT met");
  return 0;
}

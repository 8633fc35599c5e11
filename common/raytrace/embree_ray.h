// Conversion of a Ray to Embree's single-ray struct, for the code that calls Embree itself: the
// library's own raytrace.cc and raytrace_benchmark.cc (which times Embree's APIs on the same
// rays). It includes Embree, so the public raytrace.h does not include it.
#pragma once

#include <embree3/rtcore.h>

#include "common/raytrace/raytrace.h"

namespace svbrdf::common {

// Writes `ray` into `out` as Embree traces it: origin, direction, [tnear, tfar], time 0, every
// mask bit set (the scenes use no masks), id and flags 0.
inline void ToEmbreeRay(const Ray& ray, RTCRay* out) {
  out->org_x = ray.origin.x();
  out->org_y = ray.origin.y();
  out->org_z = ray.origin.z();
  out->tnear = ray.t_near;
  out->dir_x = ray.direction.x();
  out->dir_y = ray.direction.y();
  out->dir_z = ray.direction.z();
  out->time = 0.f;
  out->tfar = ray.t_far;
  out->mask = 0xFFFFFFFFu;
  out->id = 0;
  out->flags = 0;
}

// The same for a closest-hit query: the ray as above and the hit marked "none" (geomID, primID
// and instID[0] invalid), which Embree overwrites only when the ray hits.
inline void ToEmbreeRayHit(const Ray& ray, RTCRayHit* out) {
  ToEmbreeRay(ray, &out->ray);
  out->hit.geomID = RTC_INVALID_GEOMETRY_ID;
  out->hit.primID = RTC_INVALID_GEOMETRY_ID;
  out->hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
}

}  // namespace svbrdf::common

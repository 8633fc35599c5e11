// What a capture covers so far, from a quick sparse model of the photos uploaded into an open
// job (coverage_monitor.h builds it): how many photos register together, which directions around
// the object no photo looks from, how high the shots go, and the half-angles (theta_h) the
// flash highlights span, each with advice a photographer can act on while still shooting.
//
// Directions are measured around the object's centre (the point nearest to every camera's
// optical axis) and its up axis (the mean "up" of the upright photos): azimuth in degrees to the
// right of the first registered shot, as the photographer faced the object for it (0-360),
// elevation above the horizontal plane through the centre.
#pragma once

#include <string>
#include <vector>

#include "common/formats/colmap_model.h"

namespace svbrdf::server {

struct CoverageOptions {
  // A gap of more than this (degrees of azimuth) between neighbouring registered photos is a
  // direction nobody covered. 30 photos around an object are 12 degrees apart, and SIFT matching
  // stops working somewhere past 30 degrees.
  double max_gap_deg = 45;
  // No photo higher than this (elevation, degrees) asks for shots from above.
  double above_deg = 30;
  // A sparse point some photo sees within this (degrees) of square is one the flash highlights
  // (a co-located flash puts the highlight where the surface faces the camera). When fewer than
  // min_highlight_fraction of the points are, the advice asks for shots square to the surface.
  // A sphere seen from 30 shots on a ring at 5-40 degrees of elevation: 0.21 (a band).
  double highlight_deg = 15;
  double min_highlight_fraction = 0.1;
  // Sparse points whose normal is estimated from this many nearest neighbours.
  int normal_neighbours = 12;
};

// A direction no photo covers: azimuths from_deg to to_deg (to_deg > from_deg, may pass 360),
// between the registered photos `after` and `before` (names as uploaded).
struct AzimuthGap {
  double from_deg = 0, to_deg = 0;
  std::string after, before;
  // "the back", "the right side", "the left side" or "the front" (of the first shot's view),
  // from the gap's middle.
  std::string side;
};

struct CaptureCoverage {
  int photos = 0;      // accepted photos given
  int registered = 0;  // in the largest model
  std::vector<std::string> unregistered;
  std::vector<AzimuthGap> gaps;  // widest first
  double elevation_min_deg = 0, elevation_max_deg = 0;
  // Of every observation of a sparse point with an estimated normal (the flash at the camera, so
  // theta_h is the angle between the normal and the direction to the camera).
  int theta_h_observations = 0;  // 0 when the model has no points to estimate normals from
  double theta_h_p5_deg = 0, theta_h_median_deg = 0, theta_h_p95_deg = 0;
  double highlight_fraction = 0;    // observations with theta_h below highlight_deg
  std::vector<std::string> advice;  // empty when nothing is missing
  std::string note;                 // why there is no summary yet ("3 photos: ..."), else ""

  // {"photos", "registered", "unregistered", "gaps": [{"from_deg", "to_deg", "after", "before",
  // "side"}], "elevation_min_deg", "elevation_max_deg", "theta_h_observations", "theta_h_p5_deg",
  // "theta_h_median_deg", "theta_h_p95_deg", "highlight_fraction", "advice", "note"} (the
  // "coverage" event's payload).
  std::string ToJson() const;
  static CaptureCoverage FromJson(const std::string& json);  // lenient: missing fields stay 0
};

// The summary of `model` for the accepted photos `photo_names`, in upload order (the first one
// registered is azimuth 0). Image names in `model` must be the photos' names.
CaptureCoverage SummarizeCoverage(const common::SparseModel& model,
                                  const std::vector<std::string>& photo_names,
                                  const CoverageOptions& options = {});

}  // namespace svbrdf::server

// The capture simulator: fakes a handheld flash capture of a known object and writes the photos
// (JPEG with EXIF, as a phone writes them) and the ground truth as a native model directory.
#pragma once

#include <functional>
#include <string>

#include "absl/status/statusor.h"
#include "common/formats/native_model.h"
#include "tests/synth/scene.h"

namespace svbrdf::synth {

// The truth model (mesh with weights and normals, materials, cameras, flash) before rendering.
// Deterministic for a given scene (including its seed).
absl::StatusOr<common::NativeModel> BuildTruth(const SceneSpec& scene);

struct PhotoExposure {
  double exposure_time_s = 0;
  double f_number = 0;
  double iso = 0;
  // s_k = ExposureTime * ISO/100 / FNumber^2 (docs/FORMATS.md, "Radiometry").
  double Scale() const { return exposure_time_s * iso / 100.0 / (f_number * f_number); }
};

struct SynthSummary {
  int photos = 0;
  int vertices = 0;
  int triangles = 0;
  double render_seconds = 0;
  double saturated_fraction = 0;  // of object pixels with a channel clipped at 1
};

// Writes `out_dir`/photos/IMG_%04d.jpg, `out_dir`/truth/ and `out_dir`/scene.json. `progress`
// (may be empty) is called after each photo with (done, total).
absl::StatusOr<SynthSummary> Synthesize(const SceneSpec& scene, const std::string& out_dir,
                                        const std::function<void(int, int)>& progress = {});

}  // namespace svbrdf::synth

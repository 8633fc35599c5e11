// The export stage (docs/FORMATS.md, "Result directory"): turns a result native model into
//   OUT/model.glb   glTF 2.0 binary: UV atlas (atlas.h), baked base colour / metallic-roughness /
//                   tangent-space normal textures (bake.h), TANGENT attributes (gltf.h)
//   OUT/obj/        model.obj + model.mtl + the same three PNG textures (obj.h)
//   OUT/renders/    held-out photo | relit render | difference panels, an orbiting point light,
//                   a procedural sky (renders.h)
// Inputs are only what the pipeline has after the svbrdf stage: the native model, the photo
// folder and the split's test names. Pure C++ (no proto, no globals); the pipeline driver calls
// ExportModel after the svbrdf stage, `svbrdf-export` runs it on a model directory.
//
// Cost, measured on the 2 shared cores of the dev machine:
// - the simulator's tiny truth (20k triangles), atlas 512 px, 2 held-out photos at 160x120, 4
//   orbit frames, sky at 16 samples: 1.7 s for the whole svbrdf-export run;
// - a demo result of the pipeline (327k triangles, 4 bases, 4 held-out photos of 640x480),
//   defaults (atlas 1024 px, renders 480 px wide at S = 2, 8 orbit frames, sky at 64 samples):
//   atlas 2.2 s (249 charts, 52% of the atlas used), bake 0.3 s, writing glb/obj 1.9 s, renders
//   16.7 s; 22.7 s wall, 285 MB peak; model.glb 13 MB, obj/model.obj 37 MB.
#pragma once

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/formats/native_model.h"
#include "common/progress/progress.h"
#include "worker/export/atlas.h"
#include "worker/export/bake.h"
#include "worker/export/gltf.h"
#include "worker/export/renders.h"

namespace svbrdf::worker {

struct ExportOptions {
  AtlasOptions atlas;        // atlas size (1024 px) and gutters (2 px)
  BakeOptions bake;          // dilation rounds (2; ExportModel uses at least atlas.gutter_px)
  RenderSetOptions renders;  // render size, samples, orbit frames, sky
  // The native model's up, mapped onto glTF's +Y by the node transform: from its cameras (kPhotos;
  // +z when it has fewer than 3), or an axis of its frame. The sky and orbit renders still take
  // +z as up.
  UpAxis up_axis = UpAxis::kPhotos;
  bool write_glb = true;      // OUT/model.glb
  bool write_obj = true;      // OUT/obj/
  bool write_renders = true;  // OUT/renders/

  // OK, or InvalidArgument naming the bad field (e.g. "atlas.size_px must be ...").
  absl::Status Check() const;
};

// Where the held-out photos are: the photo folder and the test names of split.json. Both may be
// empty (then renders/ holds only the orbit and sky renders).
struct HeldOutPhotos {
  std::string photos_dir;
  std::vector<std::string> test;
};

// The "test" list of a split.json ({"train": [...], "test": [...]}); errors name the file.
absl::StatusOr<std::vector<std::string>> ReadSplitTest(const std::string& path);

struct ExportSummary {
  int charts = 0;
  int atlas_vertices = 0;  // vertices after seam duplication
  int triangles = 0;
  double atlas_used_fraction = 0;  // UV area / atlas area
  double texels_per_m = 0;
  double texture_filled_fraction = 0;
  std::vector<GgxFit> fits;        // per basis (roughness = sqrt(alpha))
  std::vector<std::string> files;  // relative to the output folder
  RenderSetSummary renders;
  std::vector<std::string> warnings;
  double atlas_seconds = 0, bake_seconds = 0, write_seconds = 0, render_seconds = 0;
};
// The summary as a JSON object (for report.json and the CLI).
std::string ExportSummaryJson(const ExportSummary& summary);

// Writes the outputs selected in `options` into `out_dir` (created; existing files replaced).
// `model` needs mesh (with weights w0..w{B-1} when B > 1, shading normals optional) and
// materials; cameras and flash are needed for the held-out renders only. Progress goes to stage
// "export" with "[i/n]" messages; cancellation is checked between steps and inside baking and
// rendering. Errors: InvalidArgument (bad options, a model without mesh or materials, weights
// that do not match the bases: fix the model), ResourceExhausted (charts that do not fit the
// atlas: raise atlas.size_px), Internal (I/O, naming the file), CANCELLED. Missing or unreadable
// test photos are warnings in the summary.
absl::StatusOr<ExportSummary> ExportModel(const ExportOptions& options,
                                          const common::NativeModel& model,
                                          const HeldOutPhotos& photos, const std::string& out_dir,
                                          const common::Progress& progress,
                                          const common::CancelToken& cancel);

}  // namespace svbrdf::worker

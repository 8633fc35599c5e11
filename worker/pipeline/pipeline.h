// The pipeline driver: ingest -> sfm -> mvs -> svbrdf -> export, as `svbrdf-worker run` and the
// worker agent run it.
//
// Output directory layout:
//   OUT/sfm/          COLMAP workspace: images/ (ingest's 8-bit upright copies, same names),
//                     database.db, sparse/ (mapper output), model/ (the kept model, text),
//                     image_lists/, *.log (one per COLMAP step)
//   OUT/mvs/          the mvs stage's workspace (depth maps, fused points, Poisson mesh)
//   OUT/init/         native model directory: sparse/ (cameras as COLMAP text) and, once there is
//                     a mesh (mvs or --mesh), mesh.ply; no materials yet
//   OUT/result/       the svbrdf stage's native model: mesh.ply (shading normals, weights w0..),
//                     materials.json, sparse/, flash.json, split.json ({"train": [...],
//                     "test": [...]}) and, from the export stage, model.glb, obj/, renders/
//   OUT/report.json   see report.h; written after every stage and on failure
// Earlier init/, sfm/images/ and report.json in OUT are removed when a run starts.
#pragma once

#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/progress/progress.h"
#include "worker/pipeline/options.h"
#include "worker/pipeline/report.h"

namespace svbrdf::worker {

// The pipeline's stages are kIngest .. kExport of the job's (common/progress).
using common::Stage;
// One of the pipeline's stages by name (for --stop-after); the error lists the names.
absl::StatusOr<Stage> PipelineStageFromName(const std::string& name);

struct PipelineInputs {
  std::string photos_dir;             // the photo folder (required)
  std::string out_dir;                // created if missing (required)
  std::string cameras_dir;            // optional: a COLMAP model to use instead of SfM (--cameras)
  std::string mesh_path;              // optional: a PLY mesh to use instead of MVS (--mesh)
  std::string flash_path;             // optional: flash.json calibration (--flash)
  Stage stop_after = Stage::kExport;  // last stage to run
};

// Runs the stages up to inputs.stop_after. Returns the first failing stage's status (annotated
// with the stage name: "sfm: only 4 of 40 photos could be matched: ..."), after writing the
// report with status "failed" (or "cancelled"). `report` (if not null) receives the report in
// either case.
absl::Status RunPipeline(const PipelineOptions& options, const PipelineInputs& inputs,
                         const common::Progress& progress, const common::CancelToken& cancel,
                         Report* report = nullptr);

}  // namespace svbrdf::worker

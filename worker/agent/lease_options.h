// What the worker agent decides without talking to the server (pure C++, no gRPC, unit-tested
// on its own): how a job's PipelineOptions (reconstruction.proto) become the pipeline's options,
// which pipeline failures are worth another attempt, and which files of a result directory are
// uploaded under which media type.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "worker/pipeline/options.h"
#include "worker/pipeline/pipeline.h"

namespace svbrdf::worker {

// svbrdf.v1.PipelineOptions as plain C++ (the agent copies the lease's fields into it).
struct JobSpec {
  std::string preset;          // "", "default", "fast" or "quality"
  int basis_count = 0;         // 0 = the pipeline chooses
  int max_iterations = 0;      // 0 = the preset's value
  double test_fraction = 0;    // 0 = the preset's value
  std::string overrides_json;  // "" or a JSON object, see ApplyJobSpec
  std::string flash_json;      // "" or flash.json's contents: the capture's flash calibration
};

// The pipeline's configuration for one job.
struct JobConfig {
  PipelineOptions options;
  Stage stop_after = PipelineInputs{}.stop_after;  // the pipeline's default: every stage
  // flash.json's contents to run with (as `svbrdf-worker run --flash`), "" for none: checked.
  std::string flash_json;
  // Lines for the job's log: the preset used, an early stop, settings that this build cannot
  // apply (e.g. basis_count without an svbrdf.num_bases option).
  std::vector<std::string> notes;
};

// Applies `spec` on top of `base` (the worker's own --config and flags), in this order:
//  1. the preset: "default" (or "") changes nothing; "fast" halves the image sizes SIFT and
//     PatchMatch work on (sfm.max_image_size_px 1600, sfm.max_num_features 4096,
//     mvs.max_image_size_px 320, mvs.poisson_depth 7); "quality" raises them
//     (mvs.max_image_size_px 800, mvs.poisson_depth 9);
//  2. overrides_json: the same JSON object as `svbrdf-worker run --config` ({"sfm": {...},
//     "mvs": {...}}) except the worker's own settings (IsWorkerOnlyOption), plus one agent
//     section {"pipeline": {"stop_after": "mvs"}} (a stage name as PipelineStageFromName takes
//     it; the proto has no field for it), which `run` takes as --stop-after;
//  3. basis_count, max_iterations, test_fraction (when not 0): the svbrdf stage's options
//     svbrdf.num_bases, svbrdf.max_iterations, svbrdf.test_fraction; a build whose pipeline
//     lacks them runs without and a note says so.
// Then the options' Check().
// Errors are InvalidArgument naming the field ("overrides_json: unknown option \"sfm.x\" ..."):
// bad input, the job fails without a retry. The server calls it at CreateJob on the default
// options, so that a job the worker would refuse is refused at once.
absl::StatusOr<JobConfig> ApplyJobSpec(const JobSpec& spec, const PipelineOptions& base);

// Options of the worker machine, not of a job: the operator's --config and flags set them, a
// job's overrides may not. A job naming the COLMAP executable would run any program on the
// worker; threads, time limits and the GPU are the box's to share. ("sfm.colmap_binary", ...)
bool IsWorkerOnlyOption(const std::string& key);

// Whether a failed transfer of the worker's own (fetching a photo, uploading an artifact: gRPC
// calls that already retried their transient faults) may succeed on another attempt: faults of
// the server, the network or the scratch disk (INTERNAL, RESOURCE_EXHAUSTED, UNAVAILABLE,
// UNKNOWN, DATA_LOSS, DEADLINE_EXCEEDED, ABORTED, PERMISSION_DENIED on the scratch dir) are;
// faults of the request (INVALID_ARGUMENT, FAILED_PRECONDITION, NOT_FOUND, OUT_OF_RANGE,
// UNIMPLEMENTED, ALREADY_EXISTS) are not. OK and CANCELLED are not failures: false.
// A failure of the pipeline itself is retryable only when it says so (common::IsRetryable).
bool IsTransientTransferFault(absl::StatusCode code);

// True when the file system holding `path` has less than `min_free_bytes` free: a pipeline that
// failed there may pass on a machine with room. False when it cannot be told.
bool DiskNearlyFull(const std::string& path, int64_t min_free_bytes);

// `text` with the worker's own paths taken out: "DIR/photos/a.jpg" becomes "photos/a.jpg" and
// "DIR" alone ".", for each DIR in `dirs` (longest first), so that a job's failure reason and log
// show the owner names inside the job, not the worker's file system.
std::string WithoutWorkerPaths(std::string text, std::vector<std::string> dirs);

// One file of a result directory to upload.
struct ResultFile {
  std::string name;        // relative "/"-separated path: "init/mesh.ply", "report.json"
  std::string path;        // absolute path on disk
  std::string media_type;  // see MediaTypeFor
  int64_t size_bytes = 0;
};

// The files under `out_dir` to upload as artifacts: every regular file except those below the
// top-level folders named in `skip_dirs` (the pipeline's working folders, e.g. "sfm", "mvs":
// COLMAP's database, image copies and depth maps are not results). Sorted by name, with
// "report.json" last so that a client that sees the report knows the rest is there. Symlinks and
// files with names the API refuses (common::CheckArtifactName) are skipped. NotFound when out_dir
// does not exist.
absl::StatusOr<std::vector<ResultFile>> ListResultFiles(const std::string& out_dir,
                                                        const std::vector<std::string>& skip_dirs);

// Media type from the extension (lower-cased): .json application/json, .glb model/gltf-binary,
// .gltf model/gltf+json, .obj model/obj, .mtl model/mtl, .ply application/x-ply, .png image/png,
// .jpg/.jpeg image/jpeg, .exr image/x-exr, .tif/.tiff image/tiff, .txt/.log text/plain,
// .csv text/csv, .html text/html, .db application/vnd.sqlite3; else application/octet-stream.
std::string MediaTypeFor(const std::string& name);

}  // namespace svbrdf::worker

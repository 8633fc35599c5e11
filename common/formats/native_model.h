// The native model directory (docs/FORMATS.md, "Native model"), the contract between the simulator,
// the pipeline, the exporter, the viewer and the evaluator:
//   mesh.ply        x y z, nx ny nz (shading normals), w0..w{B-1} (blending weights), faces
//   materials.json  {"format": "svbrdf.basis.v1", "model": {...}, "bases": [...]}
//   sparse/         cameras as a COLMAP text model
//   flash.json      flash position in the camera frame (m), RGB intensity, beam falloff
// A directory may hold only some of these (e.g. the pipeline's init/ has no materials yet);
// readers report which parts were present.
#pragma once

#include <optional>
#include <string>

#include "absl/status/statusor.h"
#include "common/brdf/brdf.h"
#include "common/formats/colmap_model.h"
#include "common/mesh/mesh.h"
#include "common/render/render.h"

namespace svbrdf::common {

inline constexpr char kMaterialsFormat[] = "svbrdf.basis.v1";

struct NativeModel {
  std::optional<Mesh> mesh;
  std::optional<Materials> materials;
  std::optional<SparseModel> cameras;
  std::optional<Flash> flash;
  // Optional per-basis names and the analytic lobe each came from (informative only).
  std::vector<std::string> basis_names;
};

// Reads whatever parts `dir` holds; fails when the directory does not exist, when a present file
// is malformed (naming the file and field), or when mesh weights and materials disagree in B.
absl::StatusOr<NativeModel> ReadNativeModel(const std::string& dir);
// Writes the parts that are set; creates `dir`.
absl::Status WriteNativeModel(const std::string& dir, const NativeModel& model);

// materials.json alone. Angles are degrees in the file and radians in Materials.
absl::StatusOr<Materials> ReadMaterialsJson(const std::string& path,
                                            std::vector<std::string>* basis_names = nullptr);
absl::Status WriteMaterialsJson(const std::string& path, const Materials& materials,
                                const std::vector<std::string>& basis_names = {});

absl::StatusOr<Flash> ReadFlashJson(const std::string& path);
// flash.json's contents given as text (a job's option); `where` names it in errors.
absl::StatusOr<Flash> ParseFlashJson(const std::string& text, const std::string& where);
absl::Status WriteFlashJson(const std::string& path, const Flash& flash);

// The blending weights of `mesh` as B vectors (w0..w{B-1}); B = 1 with all ones when absent.
std::vector<std::vector<float>> MeshWeights(const Mesh& mesh, int num_bases);

}  // namespace svbrdf::common

// Writes the export mesh and its baked textures as one binary glTF 2.0 file (.glb), without a
// glTF library: one mesh, one primitive (POSITION, NORMAL, TANGENT, TEXCOORD_0, uint32 indices),
// one metallic-roughness material whose three textures are PNG files embedded in the binary
// chunk, one node. Layout (glTF 2.0 spec, "GLB File Format Specification"): 12-byte header,
// a JSON chunk padded with spaces and a BIN chunk padded with zeros, each to 4 bytes; every
// buffer view starts on a 4-byte boundary.
//
// Frames: vertex data stay in the native model's frame (metres). glTF's +Y is up; the node's
// rotation maps the native model's up axis (ExportOptions-style `up_axis`) onto +Y, so a viewer
// shows the object upright while the coordinates in the file remain those of mesh.ply.
#pragma once

#include <Eigen/Core>
#include <string>

#include "absl/status/status.h"
#include "worker/export/bake.h"

namespace svbrdf::worker {

// Where the native model's up direction comes from: its cameras (common/camera/up_axis.h: an SfM
// model's frame fixes no up, the photos do), or an axis of its frame (the simulator's is +z).
enum class UpAxis { kPhotos, kZ, kY };

struct GlbOptions {
  // The native model's up direction (unit), which the node's rotation turns onto glTF's +Y.
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  std::string material_name = "svbrdf";
  std::string generator = "svbrdf-export";
};

// The three textures as PNG file contents (bytes), as written by the exporter.
struct TexturePngs {
  std::string base_color;
  std::string metallic_roughness;
  std::string normal;
};

// Writes `path` (atomically: a temporary file next to it, then renamed). Errors:
// InvalidArgument for an empty mesh, attribute arrays of different lengths, a vertex index out of
// range or an empty texture; Internal for I/O failures (naming the file).
absl::Status WriteGlb(const std::string& path, const ExportMesh& mesh, const TexturePngs& pngs,
                      const GlbOptions& options = {});

// Reads a file's bytes (for the PNGs above); NotFound / Internal naming the file.
absl::StatusOr<std::string> ReadFileBytes(const std::string& path);

}  // namespace svbrdf::worker

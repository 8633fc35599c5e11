// Wavefront OBJ + MTL export of the atlas mesh (OUT/result/obj/).
// model.obj holds one `v` (metres, native frame), `vt` and `vn` (the geometric normal, as in the
// glTF) per atlas vertex, in the same order, and faces `f a/a/a b/b/b c/c/c` (1-based, counter-
// clockwise seen from outside). OBJ's texture origin is the bottom-left corner, so vt = (u, 1-v)
// of the glTF UV. model.mtl names the textures written beside it: map_Kd (base colour, sRGB),
// map_Pr with -imfchan g (roughness in the G channel of the glTF metallic-roughness PNG, the PBR
// extension of the MTL format) and `norm` (the tangent-space normal map, glTF convention: few OBJ
// readers use it, the glTF is the reference).
#pragma once

#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "worker/export/bake.h"

namespace svbrdf::worker {

// File names of the textures, relative to the OBJ's folder.
struct ObjTextureNames {
  std::string base_color = "base_color.png";
  std::string metallic_roughness = "metallic_roughness.png";
  std::string normal = "normal.png";
};

// Writes `dir`/model.obj and `dir`/model.mtl (dir must exist; the textures are the caller's).
// Errors: InvalidArgument for an empty mesh or mismatched attributes; Internal on I/O errors.
absl::Status WriteObj(const std::string& dir, const ExportMesh& mesh,
                      const ObjTextureNames& textures = {});

// What an OBJ file holds, counted (for tests and checks): `v`, `vt`, `vn` lines and faces, and
// whether every face index is in range and the file names an mtllib.
struct ObjSummary {
  size_t positions = 0, texcoords = 0, normals = 0, faces = 0;
  bool indices_in_range = true;
  std::string mtllib;
};
absl::StatusOr<ObjSummary> ReadObjSummary(const std::string& path);

}  // namespace svbrdf::worker

// PLY reading and writing (binary little-endian and ASCII), with custom per-vertex float
// properties. Reads the property types PLY defines (char..double) and converts them; faces may use
// any list count/index types; polygons with more than 3 corners are fan-triangulated.
#pragma once

#include <string>

#include "absl/status/statusor.h"
#include "common/mesh/mesh.h"

namespace svbrdf::common {

enum class PlyFormat { kBinaryLittleEndian, kAscii };

// Reads `path`. Vertex x,y,z are required; nx,ny,nz become Mesh::normals; every other vertex
// property becomes a VertexProperty. Errors name the file and what is wrong (e.g. "mesh.ply:
// header declares 100 vertices but the file ends after 42").
absl::StatusOr<Mesh> ReadPly(const std::string& path);

// Writes `mesh` (positions as float, normals if present, then properties as float, faces as
// uchar count + int indices, property name `vertex_indices`).
absl::Status WritePly(const std::string& path, const Mesh& mesh,
                      PlyFormat format = PlyFormat::kBinaryLittleEndian);

}  // namespace svbrdf::common

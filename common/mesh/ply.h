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
//
// Details: formats ascii, binary_little_endian and binary_big_endian. Values of any type are
// converted to double (positions, normals) or float (properties) without scaling, so `uchar red`
// reads as 0..255. Normals are taken only when all of nx, ny, nz exist (else they are plain
// properties) and are not renormalised. List properties of the vertex element, face properties
// other than `vertex_indices` / `vertex_index`, and elements other than `vertex` and the first
// `face` are skipped. Polygons with fewer than 3 corners are dropped. A file without a face
// element gives a mesh without triangles (a point cloud). Units are whatever the file holds
// (metres for files this project writes). The whole file is read into memory.
// Errors: NotFound when the file cannot be opened; InvalidArgument for a file that is not PLY, a
// malformed header (unknown keyword, type or format, no end_header), missing x/y/z, truncated
// data, a non-numeric ASCII token, a face index outside 0..N-1, or non-finite positions/normals.
absl::StatusOr<Mesh> ReadPly(const std::string& path);

// As ReadPly, but vertices with a non-finite position or normal are dropped with the triangles
// that use them (DropNonFiniteVertices) instead of failing; *num_dropped (if given) gets how many.
absl::StatusOr<Mesh> ReadPlyDroppingNonFinite(const std::string& path, int* num_dropped);

// Writes `mesh` (positions as float, normals if present, then properties as float, faces as
// uchar count + int indices, property name `vertex_indices`).
//
// Details: standard PLY 1.0 ("property float x" ...), which COLMAP, MeshLab, Open3D and Blender
// read; COLMAP's point reader (poisson_mesher input) needs the binary format, since it reads every
// ASCII line after the header as a vertex. Doubles are rounded to float (about 7 significant
// digits: 0.1 mm at 1 km). ASCII writes the shortest text that reads back as the same float, so
// both formats round-trip exactly. The file is written beside `path` and renamed into place, so
// readers never see a half-written file; an existing file is replaced.
// Errors: InvalidArgument when mesh.Validate() fails or a property is named x, y, z, nx, ny, nz
// or contains whitespace; PermissionDenied when the file cannot be created or renamed (missing or
// read-only folder); DataLoss when writing fails (disk full).
absl::Status WritePly(const std::string& path, const Mesh& mesh,
                      PlyFormat format = PlyFormat::kBinaryLittleEndian);

}  // namespace svbrdf::common

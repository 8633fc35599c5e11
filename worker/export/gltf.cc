#include "worker/export/gltf.h"

#include <Eigen/Geometry>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "nlohmann/json.hpp"

namespace svbrdf::worker {
namespace {

using nlohmann::json;

constexpr int kFloat = 5126;
constexpr int kUnsignedInt = 5125;
constexpr int kArrayBuffer = 34962;
constexpr int kElementArrayBuffer = 34963;

void Pad4(std::string* bytes, char fill) {
  while (bytes->size() % 4 != 0) bytes->push_back(fill);
}

void AppendU32(std::string* out, uint32_t v) {
  char b[4];
  std::memcpy(b, &v, 4);  // little-endian hosts only (x86-64, arm64)
  out->append(b, 4);
}

// The binary chunk of a GLB with its buffer views and accessors.
struct GlbBinary {
  std::string bin;
  json buffer_views = json::array();
  json accessors = json::array();

  // Appends `bytes` bytes at a 4-byte boundary as a buffer view; returns the view's index.
  int AddView(const void* data, size_t bytes, int target) {
    Pad4(&bin, '\0');
    json view = {{"buffer", 0}, {"byteOffset", bin.size()}, {"byteLength", bytes}};
    if (target != 0) view["target"] = target;
    bin.append(static_cast<const char*>(data), bytes);
    buffer_views.push_back(view);
    return static_cast<int>(buffer_views.size()) - 1;
  }
  // Adds an accessor to buffer view `view`; returns the accessor's index.
  int AddAccessor(int view, int component, size_t count, const char* type) {
    accessors.push_back(
        {{"bufferView", view}, {"componentType", component}, {"count", count}, {"type", type}});
    return static_cast<int>(accessors.size()) - 1;
  }
};

// Accessor indices of the mesh's attributes and of its triangle indices.
struct MeshAccessors {
  int position, normal, tangent, uv, indices;
};

// Fails, naming what is wrong, unless the mesh and textures can be written as a GLB.
absl::Status CheckGlbInputs(const std::string& path, const ExportMesh& mesh,
                            const TexturePngs& pngs) {
  const size_t nv = mesh.positions.size();
  if (nv == 0 || mesh.triangles.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": the export mesh is empty"));
  }
  if (mesh.normals.size() != nv || mesh.tangents.size() != nv || mesh.uvs.size() != nv) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": positions, normals, tangents and uvs differ in length"));
  }
  for (const Eigen::Vector3i& t : mesh.triangles) {
    for (int k = 0; k < 3; ++k) {
      if (t[k] < 0 || static_cast<size_t>(t[k]) >= nv) {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": vertex index ", t[k], " out of range (", nv, " vertices)"));
      }
    }
  }
  if (pngs.base_color.empty() || pngs.metallic_roughness.empty() || pngs.normal.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": a texture is empty"));
  }
  return absl::OkStatus();
}

// Vertex attributes (float) and triangle indices (uint32) as buffer views with accessors.
MeshAccessors AddMeshBuffers(const ExportMesh& mesh, GlbBinary* binary) {
  const size_t nv = mesh.positions.size();
  std::vector<float> pos(nv * 3), nrm(nv * 3), tan(nv * 4), uv(nv * 2);
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(1e30f), hi = Eigen::Vector3f::Constant(-1e30f);
  for (size_t v = 0; v < nv; ++v) {
    const Eigen::Vector3f n = mesh.normals[v].normalized();
    Eigen::Vector3f t = mesh.tangents[v].head<3>().normalized();
    for (int k = 0; k < 3; ++k) {
      pos[3 * v + k] = mesh.positions[v][k];
      nrm[3 * v + k] = n[k];
      tan[4 * v + k] = t[k];
    }
    tan[4 * v + 3] = mesh.tangents[v].w() < 0 ? -1.f : 1.f;
    uv[2 * v] = mesh.uvs[v].x();
    uv[2 * v + 1] = mesh.uvs[v].y();
    lo = lo.cwiseMin(mesh.positions[v]);
    hi = hi.cwiseMax(mesh.positions[v]);
  }
  std::vector<uint32_t> indices;
  indices.reserve(mesh.triangles.size() * 3);
  for (const Eigen::Vector3i& t : mesh.triangles) {
    for (int k = 0; k < 3; ++k) indices.push_back(static_cast<uint32_t>(t[k]));
  }

  GlbBinary& b = *binary;
  MeshAccessors a;
  a.position =
      b.AddAccessor(b.AddView(pos.data(), pos.size() * 4, kArrayBuffer), kFloat, nv, "VEC3");
  b.accessors[a.position]["min"] = {lo.x(), lo.y(), lo.z()};
  b.accessors[a.position]["max"] = {hi.x(), hi.y(), hi.z()};
  a.normal = b.AddAccessor(b.AddView(nrm.data(), nrm.size() * 4, kArrayBuffer), kFloat, nv, "VEC3");
  a.tangent =
      b.AddAccessor(b.AddView(tan.data(), tan.size() * 4, kArrayBuffer), kFloat, nv, "VEC4");
  a.uv = b.AddAccessor(b.AddView(uv.data(), uv.size() * 4, kArrayBuffer), kFloat, nv, "VEC2");
  a.indices = b.AddAccessor(b.AddView(indices.data(), indices.size() * 4, kElementArrayBuffer),
                            kUnsignedInt, indices.size(), "SCALAR");
  return a;
}

// The glTF JSON: one node, one mesh with one primitive, one material with the three textures.
json GltfDocument(const GlbOptions& options, const GlbBinary& binary, const MeshAccessors& a,
                  const json& images, const json& textures) {
  json node = {{"mesh", 0}, {"name", "object"}};
  // The shortest rotation taking the model's up onto +Y (for +z: -90 degrees about +x).
  const Eigen::Quaterniond upright =
      Eigen::Quaterniond::FromTwoVectors(options.up.normalized(), Eigen::Vector3d::UnitY());
  if (upright.vec().norm() > 1e-12) {
    node["rotation"] = {upright.x(), upright.y(), upright.z(), upright.w()};
  }
  return {
      {"asset", {{"version", "2.0"}, {"generator", options.generator}}},
      {"scene", 0},
      {"scenes", {{{"nodes", {0}}}}},
      {"nodes", {node}},
      {"meshes",
       {{{"name", "object"},
         {"primitives",
          {{{"attributes",
             {{"POSITION", a.position},
              {"NORMAL", a.normal},
              {"TANGENT", a.tangent},
              {"TEXCOORD_0", a.uv}}},
            {"indices", a.indices},
            {"material", 0},
            {"mode", 4}}}}}}},
      {"materials",
       {{{"name", options.material_name},
         {"pbrMetallicRoughness",
          {{"baseColorTexture", {{"index", 0}}},
           {"metallicRoughnessTexture", {{"index", 1}}},
           {"metallicFactor", 1.0},
           {"roughnessFactor", 1.0}}},
         {"normalTexture", {{"index", 2}}}}}},
      {"samplers",
       {{{"magFilter", 9729}, {"minFilter", 9987}, {"wrapS", 33071}, {"wrapT", 33071}}}},
      {"textures", textures},
      {"images", images},
      {"accessors", binary.accessors},
      {"bufferViews", binary.buffer_views},
      {"buffers", {{{"byteLength", binary.bin.size()}}}},
  };
}

// Writes `bytes` to path.tmp, then renames it to `path` so that readers never see half a file.
absl::Status WriteFileAtomically(const std::string& path, const std::string& bytes) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return absl::InternalError(absl::StrCat(tmp, ": cannot open for writing"));
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    if (!out) return absl::InternalError(absl::StrCat(tmp, ": write failed (disk full?)"));
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) return absl::InternalError(absl::StrCat(path, ": cannot rename: ", ec.message()));
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<std::string> ReadFileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat(path, ": cannot open for reading"));
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) return absl::InternalError(absl::StrCat(path, ": read failed"));
  return ss.str();
}

absl::Status WriteGlb(const std::string& path, const ExportMesh& mesh, const TexturePngs& pngs,
                      const GlbOptions& options) {
  if (absl::Status s = CheckGlbInputs(path, mesh, pngs); !s.ok()) return s;

  GlbBinary binary;
  const MeshAccessors accessors = AddMeshBuffers(mesh, &binary);
  json images = json::array(), textures = json::array();
  for (const std::string* png : {&pngs.base_color, &pngs.metallic_roughness, &pngs.normal}) {
    const int view = binary.AddView(png->data(), png->size(), 0);
    images.push_back({{"bufferView", view}, {"mimeType", "image/png"}});
    textures.push_back({{"sampler", 0}, {"source", images.size() - 1}});
  }
  Pad4(&binary.bin, '\0');
  const std::string& bin = binary.bin;

  std::string json_chunk = GltfDocument(options, binary, accessors, images, textures).dump();
  Pad4(&json_chunk, ' ');

  std::string glb;
  const size_t total = 12 + 8 + json_chunk.size() + 8 + bin.size();
  if (total > 0xFFFFFFFFull) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": the model exceeds 4 GiB"));
  }
  glb.reserve(total);
  AppendU32(&glb, 0x46546C67u);  // "glTF"
  AppendU32(&glb, 2);
  AppendU32(&glb, static_cast<uint32_t>(total));
  AppendU32(&glb, static_cast<uint32_t>(json_chunk.size()));
  AppendU32(&glb, 0x4E4F534Au);  // "JSON"
  glb += json_chunk;
  AppendU32(&glb, static_cast<uint32_t>(bin.size()));
  AppendU32(&glb, 0x004E4942u);  // "BIN\0"
  glb += bin;
  return WriteFileAtomically(path, glb);
}

}  // namespace svbrdf::worker

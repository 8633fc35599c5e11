#include "worker/export/obj.h"

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"

namespace svbrdf::worker {

absl::Status WriteObj(const std::string& dir, const ExportMesh& mesh,
                      const ObjTextureNames& textures) {
  const size_t nv = mesh.positions.size();
  if (nv == 0 || mesh.triangles.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(dir, ": the export mesh is empty"));
  }
  if (mesh.normals.size() != nv || mesh.uvs.size() != nv) {
    return absl::InvalidArgumentError(absl::StrCat(dir, ": positions, normals and uvs differ"));
  }
  const std::filesystem::path root(dir);
  {
    std::ofstream mtl(root / "model.mtl");
    if (!mtl)
      return absl::InternalError(absl::StrCat((root / "model.mtl").string(), ": cannot write"));
    mtl << "# svbrdf-export: glTF metallic-roughness material as MTL (PBR extension)\n"
        << "newmtl svbrdf\n"
        << "Ka 0 0 0\nKd 1 1 1\nKs 0 0 0\nd 1\nillum 2\n"
        << "Pm 0\n"
        << "map_Kd " << textures.base_color << "\n"
        << "map_Pr -imfchan g " << textures.metallic_roughness << "\n"
        << "norm " << textures.normal << "\n";
    if (!mtl)
      return absl::InternalError(absl::StrCat((root / "model.mtl").string(), ": write failed"));
  }
  const std::string obj_path = (root / "model.obj").string();
  const std::string tmp = obj_path + ".tmp";
  {
    std::FILE* f = std::fopen(tmp.c_str(), "w");
    if (f == nullptr) return absl::InternalError(absl::StrCat(tmp, ": cannot open for writing"));
    std::fprintf(f, "# svbrdf-export: %zu vertices, %zu triangles\nmtllib model.mtl\n", nv,
                 mesh.triangles.size());
    for (const Eigen::Vector3f& p : mesh.positions) {
      std::fprintf(f, "v %.9g %.9g %.9g\n", p.x(), p.y(), p.z());
    }
    for (const Eigen::Vector2f& uv : mesh.uvs) {
      std::fprintf(f, "vt %.9g %.9g\n", uv.x(), 1.0f - uv.y());
    }
    for (const Eigen::Vector3f& n : mesh.normals) {
      std::fprintf(f, "vn %.7g %.7g %.7g\n", n.x(), n.y(), n.z());
    }
    std::fprintf(f, "usemtl svbrdf\n");
    for (const Eigen::Vector3i& t : mesh.triangles) {
      std::fprintf(f, "f %d/%d/%d %d/%d/%d %d/%d/%d\n", t[0] + 1, t[0] + 1, t[0] + 1, t[1] + 1,
                   t[1] + 1, t[1] + 1, t[2] + 1, t[2] + 1, t[2] + 1);
    }
    const bool ok = std::ferror(f) == 0;
    if (std::fclose(f) != 0 || !ok) {
      return absl::InternalError(absl::StrCat(tmp, ": write failed (disk full?)"));
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, obj_path, ec);
  if (ec) return absl::InternalError(absl::StrCat(obj_path, ": cannot rename: ", ec.message()));
  return absl::OkStatus();
}

absl::StatusOr<ObjSummary> ReadObjSummary(const std::string& path) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat(path, ": cannot open"));
  ObjSummary s;
  std::vector<std::array<long, 3>> corners;
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("v ", 0) == 0) {
      ++s.positions;
    } else if (line.rfind("vt ", 0) == 0) {
      ++s.texcoords;
    } else if (line.rfind("vn ", 0) == 0) {
      ++s.normals;
    } else if (line.rfind("mtllib ", 0) == 0) {
      s.mtllib = line.substr(7);
    } else if (line.rfind("f ", 0) == 0) {
      ++s.faces;
      for (absl::string_view corner : absl::StrSplit(line.substr(2), ' ', absl::SkipEmpty())) {
        std::array<long, 3> idx = {0, 0, 0};
        int k = 0;
        for (absl::string_view part : absl::StrSplit(corner, '/')) {
          if (k < 3 && !part.empty()) idx[k] = std::stol(std::string(part));
          ++k;
        }
        corners.push_back(idx);
      }
    }
  }
  for (const auto& c : corners) {
    if (c[0] < 1 || static_cast<size_t>(c[0]) > s.positions ||
        (c[1] != 0 && (c[1] < 1 || static_cast<size_t>(c[1]) > s.texcoords)) ||
        (c[2] != 0 && (c[2] < 1 || static_cast<size_t>(c[2]) > s.normals))) {
      s.indices_in_range = false;
    }
  }
  return s;
}

}  // namespace svbrdf::worker

#include "common/mesh/ply.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <bit>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <system_error>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/string_view.h"

namespace svbrdf::common {
namespace {

enum class ScalarType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

bool ParseScalarType(absl::string_view name, ScalarType* type) {
  static constexpr std::pair<absl::string_view, ScalarType> kNames[] = {
      {"char", ScalarType::kInt8},      {"int8", ScalarType::kInt8},
      {"uchar", ScalarType::kUint8},    {"uint8", ScalarType::kUint8},
      {"short", ScalarType::kInt16},    {"int16", ScalarType::kInt16},
      {"ushort", ScalarType::kUint16},  {"uint16", ScalarType::kUint16},
      {"int", ScalarType::kInt32},      {"int32", ScalarType::kInt32},
      {"uint", ScalarType::kUint32},    {"uint32", ScalarType::kUint32},
      {"float", ScalarType::kFloat32},  {"float32", ScalarType::kFloat32},
      {"double", ScalarType::kFloat64}, {"float64", ScalarType::kFloat64},
  };
  for (const auto& [text, value] : kNames) {
    if (name == text) {
      *type = value;
      return true;
    }
  }
  return false;
}

size_t SizeOf(ScalarType type) {
  switch (type) {
    case ScalarType::kInt8:
    case ScalarType::kUint8:
      return 1;
    case ScalarType::kInt16:
    case ScalarType::kUint16:
      return 2;
    case ScalarType::kInt32:
    case ScalarType::kUint32:
    case ScalarType::kFloat32:
      return 4;
    case ScalarType::kFloat64:
      return 8;
  }
  return 0;
}

bool IsInteger(ScalarType type) {
  return type != ScalarType::kFloat32 && type != ScalarType::kFloat64;
}

struct PlyProperty {
  std::string name;
  ScalarType type = ScalarType::kFloat32;  // value type (of the entries, for a list)
  bool is_list = false;
  ScalarType count_type = ScalarType::kUint8;  // lists only
};

struct PlyElement {
  std::string name;
  int64_t count = 0;
  std::vector<PlyProperty> properties;
  // Bytes per instance in binary files, or 0 when a list makes it variable.
  size_t FixedSize() const {
    size_t size = 0;
    for (const PlyProperty& property : properties) {
      if (property.is_list) return 0;
      size += SizeOf(property.type);
    }
    return size;
  }
};

enum class Encoding { kAscii, kBinaryLittleEndian, kBinaryBigEndian };

struct PlyHeader {
  Encoding encoding = Encoding::kAscii;
  std::vector<PlyElement> elements;
  size_t data_offset = 0;  // first byte after the end_header line
};

// What a count refers to in error messages: "vertices", "faces" or "'edge' elements".
std::string Plural(const std::string& element) {
  if (element == "vertex") return "vertices";
  if (element == "face") return "faces";
  return absl::StrCat("'", element, "' elements");
}

// Prefixes `status` with `path`, keeping its code. (common/status/status_macros.h's Annotate does
// not compile against Debian's absl, whose string_view is not absl::string_view.)
absl::Status WithPath(const std::string& path, const absl::Status& status) {
  return absl::Status(status.code(), absl::StrCat(path, ": ", status.message()));
}

absl::Status HeaderError(const std::string& path, int line, absl::string_view message) {
  return absl::InvalidArgumentError(absl::StrCat(path, ": PLY header line ", line, ": ", message));
}

absl::StatusOr<PlyHeader> ParseHeader(const std::string& path, absl::string_view data) {
  auto first_line_end = data.find('\n');
  absl::string_view first_line = data.substr(0, first_line_end);
  if (!first_line.empty() && first_line.back() == '\r') first_line.remove_suffix(1);
  if (first_line != "ply") {
    return absl::InvalidArgumentError(absl::StrCat(
        path, ": not a PLY file (it does not start with the line 'ply'); pass a .ply mesh"));
  }
  PlyHeader header;
  bool have_format = false;
  size_t offset = first_line_end + 1;
  int line_number = 1;
  while (true) {
    if (offset >= data.size()) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": PLY header has no 'end_header' line; the file is truncated"));
    }
    const size_t end = data.find('\n', offset);
    absl::string_view line = data.substr(
        offset, end == absl::string_view::npos ? absl::string_view::npos : end - offset);
    offset = end == absl::string_view::npos ? data.size() : end + 1;
    ++line_number;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    const std::vector<absl::string_view> words =
        absl::StrSplit(line, absl::ByAnyChar(" \t"), absl::SkipEmpty());
    if (words.empty()) continue;
    const absl::string_view keyword = words[0];
    if (keyword == "end_header") {
      if (end == absl::string_view::npos) {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": PLY header ends without a newline after 'end_header'"));
      }
      break;
    }
    if (keyword == "comment" || keyword == "obj_info") continue;
    if (keyword == "format") {
      if (words.size() < 2) return HeaderError(path, line_number, "'format' without a format");
      if (words[1] == "ascii") {
        header.encoding = Encoding::kAscii;
      } else if (words[1] == "binary_little_endian") {
        header.encoding = Encoding::kBinaryLittleEndian;
      } else if (words[1] == "binary_big_endian") {
        header.encoding = Encoding::kBinaryBigEndian;
      } else {
        return HeaderError(path, line_number,
                           absl::StrCat("unknown format '", words[1],
                                        "'; expected ascii, binary_little_endian or "
                                        "binary_big_endian"));
      }
      have_format = true;
      continue;
    }
    if (keyword == "element") {
      int64_t count = -1;
      if (words.size() != 3 ||
          std::from_chars(words[2].data(), words[2].data() + words[2].size(), count).ec !=
              std::errc() ||
          count < 0) {
        return HeaderError(path, line_number,
                           absl::StrCat("expected 'element <name> <count>', got '", line, "'"));
      }
      header.elements.push_back(PlyElement{std::string(words[1]), count, {}});
      continue;
    }
    if (keyword == "property") {
      if (header.elements.empty()) {
        return HeaderError(path, line_number, "'property' before any 'element'");
      }
      PlyProperty property;
      if (words.size() == 5 && words[1] == "list") {
        property.is_list = true;
        if (!ParseScalarType(words[2], &property.count_type) || !IsInteger(property.count_type)) {
          return HeaderError(path, line_number,
                             absl::StrCat("list count type '", words[2],
                                          "' is not an integer PLY type (e.g. uchar)"));
        }
        if (!ParseScalarType(words[3], &property.type)) {
          return HeaderError(path, line_number, absl::StrCat("unknown PLY type '", words[3], "'"));
        }
        property.name = std::string(words[4]);
      } else if (words.size() == 3) {
        if (!ParseScalarType(words[1], &property.type)) {
          return HeaderError(path, line_number,
                             absl::StrCat("unknown PLY type '", words[1],
                                          "'; expected char, uchar, short, ushort, int, uint, "
                                          "float or double"));
        }
        property.name = std::string(words[2]);
      } else {
        return HeaderError(path, line_number,
                           absl::StrCat("expected 'property <type> <name>' or 'property list "
                                        "<count type> <type> <name>', got '",
                                        line, "'"));
      }
      header.elements.back().properties.push_back(std::move(property));
      continue;
    }
    return HeaderError(path, line_number, absl::StrCat("unknown keyword '", keyword, "'"));
  }
  if (!have_format) {
    return absl::InvalidArgumentError(
        absl::StrCat(path,
                     ": PLY header has no 'format' line; add 'format ascii 1.0' or "
                     "'format binary_little_endian 1.0'"));
  }
  header.data_offset = offset;
  return header;
}

// Reads values from the body of a file, binary or ASCII. Every Read* returns false at the end of
// the data (or, in ASCII, on a token that is not a number, which `bad_token` then holds).
class BodyReader {
 public:
  BodyReader(absl::string_view body, Encoding encoding)
      : body_(body),
        ascii_(encoding == Encoding::kAscii),
        swap_((encoding == Encoding::kBinaryBigEndian) !=
              (std::endian::native == std::endian::big)) {}

  bool ascii() const { return ascii_; }
  size_t remaining() const { return body_.size() - position_; }
  absl::string_view bad_token() const { return bad_token_; }
  int line() const { return line_; }

  bool Read(ScalarType type, double* value) {
    if (!ascii_) return ReadBinary(type, value);
    if (!ReadAsciiNumber(value)) return false;
    // The text is the shortest form of a float; rounding it back gives the written float.
    if (type == ScalarType::kFloat32) *value = static_cast<float>(*value);
    return true;
  }

  bool Skip(size_t bytes) {
    if (remaining() < bytes) return false;
    position_ += bytes;
    return true;
  }

 private:
  bool ReadBinary(ScalarType type, double* value) {
    const size_t size = SizeOf(type);
    if (remaining() < size) return false;
    unsigned char bytes[8];
    std::memcpy(bytes, body_.data() + position_, size);
    position_ += size;
    if (swap_) std::reverse(bytes, bytes + size);
    switch (type) {
      case ScalarType::kInt8:
        *value = Decode<int8_t>(bytes);
        break;
      case ScalarType::kUint8:
        *value = Decode<uint8_t>(bytes);
        break;
      case ScalarType::kInt16:
        *value = Decode<int16_t>(bytes);
        break;
      case ScalarType::kUint16:
        *value = Decode<uint16_t>(bytes);
        break;
      case ScalarType::kInt32:
        *value = Decode<int32_t>(bytes);
        break;
      case ScalarType::kUint32:
        *value = Decode<uint32_t>(bytes);
        break;
      case ScalarType::kFloat32:
        *value = Decode<float>(bytes);
        break;
      case ScalarType::kFloat64:
        *value = Decode<double>(bytes);
        break;
    }
    return true;
  }

  template <typename T>
  static double Decode(const unsigned char* bytes) {
    T value;
    std::memcpy(&value, bytes, sizeof(T));
    return static_cast<double>(value);
  }

  bool ReadAsciiNumber(double* value) {
    while (position_ < body_.size() && std::isspace(static_cast<unsigned char>(body_[position_]))) {
      if (body_[position_] == '\n') ++line_;
      ++position_;
    }
    if (position_ >= body_.size()) return false;
    size_t end = position_;
    while (end < body_.size() && !std::isspace(static_cast<unsigned char>(body_[end]))) ++end;
    const char* first = body_.data() + position_;
    const char* last = body_.data() + end;
    if (*first == '+') ++first;  // from_chars rejects a leading '+'
    const auto result = std::from_chars(first, last, *value);
    if (result.ec != std::errc() || result.ptr != last) {
      bad_token_ = body_.substr(position_, end - position_);
      return false;
    }
    position_ = end;
    return true;
  }

  absl::string_view body_;
  size_t position_ = 0;
  bool ascii_;
  bool swap_;
  int line_ = 1;
  absl::string_view bad_token_;
};

}  // namespace

namespace {

// ReadPly without the final Validate(), so that callers can repair non-finite vertices first.
absl::StatusOr<Mesh> ReadPlyUnvalidated(const std::string& path) {
  std::ifstream file(path, std::ios::binary);
  if (!file) {
    const int error = errno;
    return absl::NotFoundError(absl::StrCat(path, ": cannot open the PLY file (",
                                            std::strerror(error), "); check the path"));
  }
  const std::string data((std::istreambuf_iterator<char>(file)), std::istreambuf_iterator<char>());
  if (file.bad()) {
    return absl::DataLossError(absl::StrCat(path, ": read error; check the disk and the file"));
  }
  absl::StatusOr<PlyHeader> parsed = ParseHeader(path, data);
  if (!parsed.ok()) return parsed.status();
  const PlyHeader header = *std::move(parsed);

  const PlyElement* vertex_element = nullptr;
  for (const PlyElement& element : header.elements) {
    if (element.name == "vertex" && vertex_element == nullptr) vertex_element = &element;
  }
  if (vertex_element == nullptr) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": PLY header declares no 'element vertex'; nothing to read"));
  }
  if (vertex_element->count > std::numeric_limits<int32_t>::max()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": ", vertex_element->count,
                                                   " vertices is more than this reader supports"));
  }
  const int64_t num_vertices = vertex_element->count;

  // Roles of the vertex properties: x, y, z, nx, ny, nz, or a custom property.
  enum Role { kX = 0, kY, kZ, kNx, kNy, kNz, kCustom, kIgnore };
  std::vector<int> roles;
  std::vector<int> custom_index;  // into mesh.vertex_properties, per vertex property
  bool has[6] = {false, false, false, false, false, false};
  static constexpr absl::string_view kRoleNames[6] = {"x", "y", "z", "nx", "ny", "nz"};
  for (const PlyProperty& property : vertex_element->properties) {
    int role = kCustom;
    for (int r = 0; r < 6; ++r) {
      if (property.name == kRoleNames[r]) role = r;
    }
    if (property.is_list) role = kIgnore;
    if (role < kCustom) {
      if (has[role]) {
        return absl::InvalidArgumentError(absl::StrCat(path, ": vertex property '", property.name,
                                                       "' is declared twice; keep one"));
      }
      has[role] = true;
    }
    roles.push_back(role);
  }
  for (int r = kX; r <= kZ; ++r) {
    if (!has[r]) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": the vertex element has no '", kRoleNames[r],
                       "' property; a mesh PLY needs x, y and z per vertex"));
    }
  }
  const bool has_normals = has[kNx] && has[kNy] && has[kNz];

  Mesh mesh;
  // Storage grows with the data actually read, so a header that lies about the counts cannot make
  // us allocate more than the file's size warrants.
  for (size_t p = 0; p < roles.size(); ++p) {
    int& role = roles[p];
    // An incomplete normal (say nx without nz) is kept as plain properties.
    if (role >= kNx && role <= kNz && !has_normals) role = kCustom;
    custom_index.push_back(-1);
    if (role == kCustom) {
      const std::string& name = vertex_element->properties[p].name;
      if (mesh.FindProperty(name) != nullptr) {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": vertex property '", name, "' is declared twice; keep one"));
      }
      custom_index.back() = static_cast<int>(mesh.vertex_properties.size());
      mesh.vertex_properties.push_back(VertexProperty{name, {}});
    }
  }

  BodyReader reader(absl::string_view(data).substr(header.data_offset), header.encoding);
  auto truncated = [&](const PlyElement& element, int64_t read) {
    if (!reader.bad_token().empty()) {
      return absl::InvalidArgumentError(absl::StrCat(
          path, ": data line ", reader.line(), ": '", reader.bad_token(), "' is not a number (in ",
          element.name, " ", read, "); fix or re-export the file"));
    }
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": header declares ", element.count, " ", Plural(element.name),
                     " but the file ends after ", read, "; the file is truncated, re-export it"));
  };

  bool have_faces = false;
  std::vector<double> polygon;
  for (const PlyElement& element : header.elements) {
    const bool is_vertex = &element == vertex_element;
    const bool is_face = element.name == "face" && !have_faces;
    int face_list = -1;
    if (is_face) {
      have_faces = true;
      for (size_t p = 0; p < element.properties.size(); ++p) {
        const PlyProperty& property = element.properties[p];
        if (property.is_list &&
            (property.name == "vertex_indices" || property.name == "vertex_index")) {
          face_list = static_cast<int>(p);
          if (!IsInteger(property.type)) {
            return absl::InvalidArgumentError(
                absl::StrCat(path, ": face property '", property.name,
                             "' has a floating-point index type; indices must be integers"));
          }
        }
      }
      if (face_list < 0 && element.count > 0) {
        return absl::InvalidArgumentError(absl::StrCat(
            path,
            ": the face element has no 'vertex_indices' list; declare it as 'property list "
            "uchar int vertex_indices'"));
      }
      mesh.triangles.reserve(
          std::min<size_t>(static_cast<size_t>(element.count), reader.remaining() / 4));
    }

    // An entry with no properties reads nothing: a huge count would loop without end.
    if (element.properties.empty() && element.count > 0) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": element '", element.name, "' declares ", element.count,
                       " entries but no properties; the file is corrupt"));
    }
    // Elements we do not use, with a fixed binary size, are skipped in one step.
    const size_t fixed_size = element.FixedSize();
    if (!reader.ascii() && !is_vertex && !is_face && fixed_size > 0) {
      const uint64_t available = reader.remaining() / fixed_size;
      if (available < static_cast<uint64_t>(element.count)) {
        return truncated(element, static_cast<int64_t>(available));
      }
      reader.Skip(fixed_size * static_cast<size_t>(element.count));
      continue;
    }

    if (is_vertex) {
      const size_t plausible =
          std::min<size_t>(static_cast<size_t>(element.count), reader.remaining() / 2);
      mesh.positions.reserve(plausible);
      if (has_normals) mesh.normals.reserve(plausible);
      for (VertexProperty& property : mesh.vertex_properties) property.values.reserve(plausible);
    }
    for (int64_t i = 0; i < element.count; ++i) {
      if (is_vertex) {
        mesh.positions.emplace_back(0.0, 0.0, 0.0);
        if (has_normals) mesh.normals.emplace_back(0.0, 0.0, 0.0);
        for (VertexProperty& property : mesh.vertex_properties) property.values.push_back(0.f);
      }
      for (size_t p = 0; p < element.properties.size(); ++p) {
        const PlyProperty& property = element.properties[p];
        if (property.is_list) {
          double count_value = 0.0;
          if (!reader.Read(property.count_type, &count_value)) return truncated(element, i);
          if (count_value < 0 || count_value != std::floor(count_value) || count_value > 1e6) {
            return absl::InvalidArgumentError(
                absl::StrCat(path, ": ", element.name, " ", i, " has a list of ", count_value,
                             " entries in '", property.name, "'; the file is corrupt"));
          }
          const int count = static_cast<int>(count_value);
          const bool keep = is_face && static_cast<int>(p) == face_list;
          if (keep) polygon.resize(count);
          if (!keep && !reader.ascii()) {
            if (!reader.Skip(static_cast<size_t>(count) * SizeOf(property.type))) {
              return truncated(element, i);
            }
            continue;
          }
          for (int k = 0; k < count; ++k) {
            double value = 0.0;
            if (!reader.Read(property.type, &value)) return truncated(element, i);
            if (keep) polygon[k] = value;
          }
          if (!keep) continue;
          for (int k = 0; k < count; ++k) {
            if (polygon[k] < 0 || polygon[k] >= static_cast<double>(num_vertices) ||
                polygon[k] != std::floor(polygon[k])) {
              return absl::InvalidArgumentError(absl::StrCat(
                  path, ": face ", i, " refers to vertex ", polygon[k], " but the file has ",
                  num_vertices, " vertices (valid indices are 0..", num_vertices - 1,
                  "); the file is corrupt, re-export it"));
            }
          }
          // Fan triangulation; polygons with fewer than 3 corners carry no surface.
          for (int k = 1; k + 1 < count; ++k) {
            mesh.triangles.emplace_back(static_cast<int>(polygon[0]), static_cast<int>(polygon[k]),
                                        static_cast<int>(polygon[k + 1]));
          }
          continue;
        }
        double value = 0.0;
        if (!reader.Read(property.type, &value)) return truncated(element, i);
        if (!is_vertex) continue;
        switch (roles[p]) {
          case kX:
          case kY:
          case kZ:
            mesh.positions[i][roles[p] - kX] = value;
            break;
          case kNx:
          case kNy:
          case kNz:
            mesh.normals[i][roles[p] - kNx] = value;
            break;
          case kCustom:
            mesh.vertex_properties[custom_index[p]].values[i] = static_cast<float>(value);
            break;
          default:
            break;
        }
      }
    }
  }
  return mesh;
}

}  // namespace

absl::StatusOr<Mesh> ReadPly(const std::string& path) {
  absl::StatusOr<Mesh> mesh = ReadPlyUnvalidated(path);
  if (!mesh.ok()) return mesh;
  if (absl::Status status = mesh->Validate(); !status.ok()) return WithPath(path, status);
  return mesh;
}

absl::StatusOr<Mesh> ReadPlyDroppingNonFinite(const std::string& path, int* num_dropped) {
  absl::StatusOr<Mesh> mesh = ReadPlyUnvalidated(path);
  if (!mesh.ok()) return mesh;
  const int dropped = DropNonFiniteVertices(&*mesh);
  if (num_dropped != nullptr) *num_dropped = dropped;
  if (absl::Status status = mesh->Validate(); !status.ok()) return WithPath(path, status);
  return mesh;
}

namespace {

void AppendFloatBinary(float value, std::string* out) {
  uint32_t bits = std::bit_cast<uint32_t>(value);
  if constexpr (std::endian::native == std::endian::big) bits = __builtin_bswap32(bits);
  char bytes[4];
  std::memcpy(bytes, &bits, 4);
  out->append(bytes, 4);
}

void AppendInt32Binary(int32_t value, std::string* out) {
  uint32_t bits = static_cast<uint32_t>(value);
  if constexpr (std::endian::native == std::endian::big) bits = __builtin_bswap32(bits);
  char bytes[4];
  std::memcpy(bytes, &bits, 4);
  out->append(bytes, 4);
}

// Shortest text that reads back as the same float.
void AppendFloatAscii(float value, std::string* out) {
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  out->append(buffer, result.ptr);
}

}  // namespace

absl::Status WritePly(const std::string& path, const Mesh& mesh, PlyFormat format) {
  if (absl::Status status = mesh.Validate(); !status.ok()) {
    return WithPath(absl::StrCat(path, ": cannot write mesh"), status);
  }
  for (const VertexProperty& property : mesh.vertex_properties) {
    for (absl::string_view reserved : {"x", "y", "z", "nx", "ny", "nz"}) {
      if (property.name == reserved) {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": vertex property name '", property.name,
                         "' is reserved for positions/normals; rename the property"));
      }
    }
    for (char c : property.name) {
      if (std::isspace(static_cast<unsigned char>(c)) ||
          !std::isprint(static_cast<unsigned char>(c))) {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": vertex property name '", property.name,
                         "' contains whitespace or control characters; PLY names are one word"));
      }
    }
  }
  const bool has_normals = !mesh.normals.empty();
  const bool ascii = format == PlyFormat::kAscii;

  std::string out;
  absl::StrAppend(&out, "ply\nformat ", ascii ? "ascii" : "binary_little_endian",
                  " 1.0\ncomment written by svbrdf (positions in metres)\nelement vertex ",
                  mesh.NumVertices(), "\nproperty float x\nproperty float y\nproperty float z\n");
  if (has_normals)
    absl::StrAppend(&out, "property float nx\nproperty float ny\nproperty float nz\n");
  for (const VertexProperty& property : mesh.vertex_properties) {
    absl::StrAppend(&out, "property float ", property.name, "\n");
  }
  absl::StrAppend(&out, "element face ", mesh.NumTriangles(),
                  "\nproperty list uchar int vertex_indices\nend_header\n");

  const size_t floats_per_vertex = 3 + (has_normals ? 3 : 0) + mesh.vertex_properties.size();
  out.reserve(out.size() + mesh.NumVertices() * floats_per_vertex * (ascii ? 12 : 4) +
              mesh.NumTriangles() * (ascii ? 24 : 13));
  std::vector<float> row(floats_per_vertex);
  for (size_t v = 0; v < mesh.NumVertices(); ++v) {
    size_t k = 0;
    for (int c = 0; c < 3; ++c) row[k++] = static_cast<float>(mesh.positions[v][c]);
    if (has_normals) {
      for (int c = 0; c < 3; ++c) row[k++] = static_cast<float>(mesh.normals[v][c]);
    }
    for (const VertexProperty& property : mesh.vertex_properties) row[k++] = property.values[v];
    if (ascii) {
      for (size_t i = 0; i < row.size(); ++i) {
        if (i > 0) out.push_back(' ');
        AppendFloatAscii(row[i], &out);
      }
      out.push_back('\n');
    } else {
      for (float value : row) AppendFloatBinary(value, &out);
    }
  }
  for (const Eigen::Vector3i& t : mesh.triangles) {
    if (ascii) {
      absl::StrAppend(&out, "3 ", t[0], " ", t[1], " ", t[2], "\n");
    } else {
      out.push_back(static_cast<char>(3));
      for (int c = 0; c < 3; ++c) AppendInt32Binary(t[c], &out);
    }
  }

  // Write beside the destination and rename, so that readers never see a half-written mesh.
  static std::atomic<int> counter{0};
  const std::string temporary =
      absl::StrCat(path, ".tmp.", static_cast<int64_t>(getpid()), ".", counter++);
  {
    std::ofstream file(temporary, std::ios::binary | std::ios::trunc);
    if (!file) {
      const int error = errno;
      return absl::PermissionDeniedError(absl::StrCat(path, ": cannot create the file (",
                                                      std::strerror(error),
                                                      "); check that the folder exists and is "
                                                      "writable"));
    }
    file.write(out.data(), static_cast<std::streamsize>(out.size()));
    file.close();
    if (!file) {
      std::error_code ignored;
      std::filesystem::remove(temporary, ignored);
      return absl::DataLossError(
          absl::StrCat(path, ": writing ", out.size(), " bytes failed; check the free disk space"));
    }
  }
  std::error_code error;
  std::filesystem::rename(temporary, path, error);
  if (error) {
    std::error_code ignored;
    std::filesystem::remove(temporary, ignored);
    return absl::PermissionDeniedError(
        absl::StrCat(path, ": cannot replace the file (", error.message(), ")"));
  }
  return absl::OkStatus();
}

}  // namespace svbrdf::common

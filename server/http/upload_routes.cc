// Photo uploads over tus 1.0 (https://tus.io/protocols/resumable-upload): core protocol,
// creation, checksum (sha256) and termination, so that tus-js-client and Uppy work as they are.
//
//   OPTIONS /v1/jobs/{id}/uploads         what the server supports
//   POST    /v1/jobs/{id}/uploads         Upload-Length, Upload-Metadata "filename <b64>,sha256
//                                         <b64 of the hex digest>" -> 201, Location
//   HEAD    /v1/jobs/{id}/uploads/{hex}   Upload-Offset: the committed bytes
//   PATCH   /v1/jobs/{id}/uploads/{hex}   bytes at Upload-Offset -> 204, the new Upload-Offset
//   DELETE  /v1/jobs/{id}/uploads/{hex}   the upload and its photo go (a retake)
//
// {hex} is the photo's name in hex. The whole photo's sha256 is declared at creation, as the
// gRPC upload declares it (the server verifies it after the last byte, ServiceCore); a PATCH's
// own Upload-Checksum is checked before any of its bytes are kept. Bytes that arrive before a
// connection drops are kept (without Upload-Checksum): the client resumes at HEAD's offset.
#include <httplib.h>

#include <optional>

#include "absl/strings/ascii.h"
#include "absl/strings/escaping.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_split.h"
#include "common/hash/sha256.h"
#include "common/status/status_macros.h"
#include "server/api/convert.h"
#include "server/http/http_handlers.h"

namespace svbrdf::server::http {
namespace {

constexpr char kTusVersion[] = "1.0.0";
constexpr char kUploads[] = R"(/v1/jobs/([^/:]+)/uploads)";
constexpr char kUpload[] = R"(/v1/jobs/([^/:]+)/uploads/([0-9a-fA-F]+))";
constexpr size_t kAppendBytes = 1 << 20;  // bytes gathered per BlobWriter::Append
// A PATCH with Upload-Checksum is held in memory until its digest is checked.
constexpr size_t kMaxChecksummedPatch = 64 << 20;
constexpr int kChecksumMismatch = 460;  // tus' checksum extension

// Sets Tus-Resumable on the reply (tus wants it on every reply but OPTIONS'); false, with 412 and
// the version this server speaks, when the request's is another.
bool TusVersionOk(const httplib::Request& request, httplib::Response& response) {
  response.set_header("Tus-Resumable", kTusVersion);
  const std::string version = request.get_header_value("Tus-Resumable");
  if (version == kTusVersion) return true;
  ReplyError(response, absl::FailedPreconditionError(absl::StrCat(
                           "Tus-Resumable: '", version,
                           "' is not supported: this server speaks tus ", kTusVersion)));
  response.status = 412;
  response.set_header("Tus-Version", kTusVersion);
  return false;
}

// Upload-Metadata: "key base64,key base64,key" (a key without a value is allowed).
absl::StatusOr<std::map<std::string, std::string>> ParseMetadata(const std::string& header) {
  std::map<std::string, std::string> metadata;
  for (absl::string_view pair : absl::StrSplit(header, ',', absl::SkipWhitespace())) {
    std::vector<absl::string_view> parts =
        absl::StrSplit(absl::StripAsciiWhitespace(pair), ' ', absl::SkipEmpty());
    std::string value;
    if (parts.empty() || parts.size() > 2 ||
        (parts.size() == 2 && !absl::Base64Unescape(parts[1], &value))) {
      return absl::InvalidArgumentError(
          absl::StrCat("Upload-Metadata entry '", pair, "' is not 'key base64-value'"));
    }
    metadata[std::string(parts[0])] = value;
  }
  return metadata;
}

// The photo's name from the {hex} of its URL.
absl::StatusOr<std::string> NameFromPath(const std::string& hex) {
  if (hex.size() % 2 != 0) return absl::NotFoundError("no such upload (the name is odd hex)");
  return absl::HexStringToBytes(hex);
}

void SetOffset(httplib::Response& response, int64_t offset) {
  response.set_header("Upload-Offset", absl::StrCat(offset));
  response.set_header("Cache-Control", "no-store");
}

// Upload-Checksum: "sha256 <base64 digest>"; nullopt without the header.
absl::StatusOr<std::optional<std::string>> DeclaredChecksum(const httplib::Request& request) {
  if (!request.has_header("Upload-Checksum")) return std::nullopt;
  const std::string header = request.get_header_value("Upload-Checksum");
  std::vector<std::string> parts = absl::StrSplit(header, ' ', absl::SkipEmpty());
  std::string digest;
  if (parts.size() != 2 || parts[0] != "sha256" || !absl::Base64Unescape(parts[1], &digest) ||
      digest.size() != 32) {
    return absl::InvalidArgumentError(absl::StrCat(
        "Upload-Checksum '", header, "' is not 'sha256 <base64 of the 32-byte digest>'"));
  }
  return digest;
}

void Create(ServiceCore& core, const httplib::Request& request, httplib::Response& response) {
  if (!TusVersionOk(request, response)) return;
  Handle(response, [&]() -> absl::Status {
    SVBRDF_ASSIGN_OR_RETURN(User caller, Caller(core, request));
    SVBRDF_ASSIGN_OR_RETURN(int64_t job_id, ParseId(request.matches[1].str(), "job id"));
    int64_t length = 0;
    if (!absl::SimpleAtoi(request.get_header_value("Upload-Length"), &length)) {
      return absl::InvalidArgumentError(
          "Upload-Length must give the photo's size in bytes (deferred lengths are not "
          "supported)");
    }
    SVBRDF_ASSIGN_OR_RETURN(auto metadata,
                            ParseMetadata(request.get_header_value("Upload-Metadata")));
    const std::string name = metadata["filename"];
    const std::string sha256 = absl::AsciiStrToLower(metadata["sha256"]);
    if (name.empty() || sha256.empty()) {
      return absl::InvalidArgumentError(
          "Upload-Metadata needs 'filename' (the photo's name) and 'sha256' (the hex digest of "
          "the whole file, which the server verifies after the last byte)");
    }
    SVBRDF_ASSIGN_OR_RETURN(PhotoUpload upload,
                            core.BeginPhotoUpload(caller, job_id, name, length, sha256, 0));
    response.status = 201;
    response.set_header(
        "Location", absl::StrCat("/v1/jobs/", job_id, "/uploads/", absl::BytesToHexString(name)));
    SetOffset(response, upload.deduplicated ? length : upload.photo.committed_bytes);
    return absl::OkStatus();
  });
}

void Head(ServiceCore& core, const httplib::Request& request, httplib::Response& response) {
  if (!TusVersionOk(request, response)) return;
  Handle(response, [&]() -> absl::Status {
    SVBRDF_ASSIGN_OR_RETURN(User caller, Caller(core, request));
    SVBRDF_ASSIGN_OR_RETURN(int64_t job_id, ParseId(request.matches[1].str(), "job id"));
    SVBRDF_ASSIGN_OR_RETURN(std::string name, NameFromPath(request.matches[2].str()));
    SVBRDF_ASSIGN_OR_RETURN(Photo photo, core.QueryUpload(caller, job_id, name));
    response.status = 200;
    SetOffset(response, photo.committed_bytes);
    response.set_header("Upload-Length", absl::StrCat(photo.size_bytes));
    return absl::OkStatus();
  });
}

// Appends the body to `upload`, gathered into kAppendBytes pieces. With a declared checksum
// nothing is appended until the whole body is in and matches. Returns the bytes appended.
absl::StatusOr<int64_t> AppendBody(const httplib::ContentReader& reader,
                                   const std::optional<std::string>& checksum, PhotoUpload& upload,
                                   bool* mismatch) {
  std::string pending;
  int64_t appended = 0;
  absl::Status failed;
  const auto flush = [&]() {
    if (pending.empty() || !failed.ok()) return;
    failed = upload.writer->Append(pending);
    if (failed.ok()) appended += static_cast<int64_t>(pending.size());
    pending.clear();
  };
  const int64_t room = upload.photo.size_bytes - upload.writer->committed_bytes();
  const bool complete = reader([&](const char* data, size_t size) {
    pending.append(data, size);
    if (static_cast<int64_t>(pending.size()) + appended > room) {
      failed = absl::InvalidArgumentError(absl::StrCat(
          "the PATCH goes past the photo's Upload-Length (", upload.photo.size_bytes, " bytes)"));
      return false;
    }
    if (checksum) {
      if (pending.size() > kMaxChecksummedPatch) {
        failed = absl::InvalidArgumentError(
            absl::StrCat("a PATCH with Upload-Checksum may hold at most ", kMaxChecksummedPatch,
                         " bytes; send smaller chunks (tus-js-client: chunkSize)"));
        return false;
      }
      return true;
    }
    if (pending.size() >= kAppendBytes) flush();
    return failed.ok();
  });
  SVBRDF_RETURN_IF_ERROR(failed);
  if (checksum) {
    if (!complete) return 0;  // a checksummed PATCH cut short keeps nothing
    common::Sha256 hasher;
    hasher.Update(pending);
    const common::Sha256::Digest digest = hasher.Final();
    if (std::string(digest.begin(), digest.end()) != *checksum) {
      *mismatch = true;
      return 0;
    }
  }
  flush();  // also what arrived before a dropped connection
  SVBRDF_RETURN_IF_ERROR(failed);
  return appended;
}

void Patch(const RouteContext& context, const httplib::Request& request,
           httplib::Response& response, const httplib::ContentReader& reader) {
  ServiceCore& core = context.core;
  bool read = false;  // the body went to the upload
  // Replies that refuse the bytes come after them (read and dropped): a client that is still
  // sending would otherwise see a reset connection instead of the reply (e.g. 409's offset).
  const auto drain = [&] {
    if (!read) reader([](const char*, size_t) { return true; });
  };
  if (!TusVersionOk(request, response)) return drain();
  Handle(response, [&]() -> absl::Status {
    SVBRDF_ASSIGN_OR_RETURN(User caller, Caller(core, request));
    SVBRDF_ASSIGN_OR_RETURN(int64_t job_id, ParseId(request.matches[1].str(), "job id"));
    SVBRDF_ASSIGN_OR_RETURN(std::string name, NameFromPath(request.matches[2].str()));
    if (request.get_header_value("Content-Type") != "application/offset+octet-stream") {
      response.status = 415;
      return absl::OkStatus();
    }
    int64_t offset = -1;
    if (!absl::SimpleAtoi(request.get_header_value("Upload-Offset"), &offset) || offset < 0) {
      return absl::InvalidArgumentError("Upload-Offset must give the offset of the bytes sent");
    }
    SVBRDF_ASSIGN_OR_RETURN(std::optional<std::string> checksum, DeclaredChecksum(request));
    SVBRDF_ASSIGN_OR_RETURN(Photo photo, core.QueryUpload(caller, job_id, name));
    if (photo.complete()) {  // stored already (also the owner's own identical bytes)
      response.status = 204;
      SetOffset(response, photo.size_bytes);
      return absl::OkStatus();
    }
    if (offset != photo.committed_bytes) {
      response.status = 409;
      SetOffset(response, photo.committed_bytes);
      return absl::OkStatus();
    }
    SVBRDF_ASSIGN_OR_RETURN(
        PhotoUpload upload,
        core.BeginPhotoUpload(caller, job_id, name, photo.size_bytes, photo.sha256, offset));
    bool mismatch = false;
    read = true;
    SVBRDF_ASSIGN_OR_RETURN(int64_t appended, AppendBody(reader, checksum, upload, &mismatch));
    context.counters.upload_bytes += appended;
    if (mismatch) {
      response.status = kChecksumMismatch;
      SetOffset(response, upload.writer->committed_bytes());
      return absl::OkStatus();
    }
    if (upload.writer->committed_bytes() == photo.size_bytes) {
      SVBRDF_RETURN_IF_ERROR(core.FinishPhotoUpload(upload).status());
    }
    response.status = 204;
    SetOffset(response, upload.writer ? upload.writer->committed_bytes() : photo.size_bytes);
    return absl::OkStatus();
  });
  drain();
}

}  // namespace

void AddUploadRoutes(httplib::Server& server, const RouteContext& context) {
  ServiceCore& core = context.core;
  server.Options(kUploads, [&core](const httplib::Request&, httplib::Response& response) {
    response.status = 204;
    response.set_header("Tus-Resumable", kTusVersion);
    response.set_header("Tus-Version", kTusVersion);
    response.set_header("Tus-Extension", "creation,checksum,termination");
    response.set_header("Tus-Checksum-Algorithm", "sha256");
    response.set_header("Tus-Max-Size", absl::StrCat(core.limits().max_photo_bytes));
  });
  server.Post(kUploads, [&core](const httplib::Request& request, httplib::Response& response) {
    Create(core, request, response);
  });
  // cpp-httplib answers HEAD from the GET route, without the body.
  server.Get(kUpload, [&core](const httplib::Request& request, httplib::Response& response) {
    Head(core, request, response);
  });
  // tus termination: the upload and its photo go (DeletePhoto).
  server.Delete(kUpload, [&core](const httplib::Request& request, httplib::Response& response) {
    if (!TusVersionOk(request, response)) return;
    Handle(response, [&]() -> absl::Status {
      SVBRDF_ASSIGN_OR_RETURN(User caller, Caller(core, request));
      SVBRDF_ASSIGN_OR_RETURN(int64_t job_id, ParseId(request.matches[1].str(), "job id"));
      SVBRDF_ASSIGN_OR_RETURN(std::string name, NameFromPath(request.matches[2].str()));
      SVBRDF_RETURN_IF_ERROR(core.DeletePhoto(caller, job_id, name));
      response.status = 204;
      return absl::OkStatus();
    });
  });
  server.Patch(kUpload, [&context](const httplib::Request& request, httplib::Response& response,
                                   const httplib::ContentReader& reader) {
    Patch(context, request, response, reader);
  });
}

}  // namespace svbrdf::server::http

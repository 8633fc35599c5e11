#include "server/blobs/disk_blob_store.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/hash/sha256.h"
#include "common/status/limit.h"
#include "common/status/status_macros.h"

namespace svbrdf::server {
namespace {

namespace fs = std::filesystem;

absl::Status ErrnoStatus(int err, absl::string_view what) {
  if (err == ENOSPC || err == EDQUOT) {
    return common::LimitExceeded(
        common::kLimitDisk,
        absl::StrCat(what, ": the server's disk is full; free space (or ask an admin) and resume"));
  }
  if (err == ENOENT) return absl::NotFoundError(absl::StrCat(what, ": ", std::strerror(err)));
  return absl::InternalError(absl::StrCat(what, ": ", std::strerror(err)));
}

absl::Status FsyncDir(const std::string& dir) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return ErrnoStatus(errno, absl::StrCat("open ", dir));
  const int rc = ::fsync(fd);
  const int err = errno;
  ::close(fd);
  if (rc != 0) return ErrnoStatus(err, absl::StrCat("fsync ", dir));
  return absl::OkStatus();
}

// Hashes the first `size` bytes of `fd` into `hasher`.
absl::Status HashPrefix(int fd, int64_t size, common::Sha256& hasher, const std::string& path) {
  std::vector<char> buffer(1 << 20);
  int64_t done = 0;
  while (done < size) {
    const ssize_t n =
        ::pread(fd, buffer.data(),
                static_cast<size_t>(std::min<int64_t>(buffer.size(), size - done)), done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return ErrnoStatus(n < 0 ? errno : EIO, absl::StrCat("read ", path));
    hasher.Update(buffer.data(), static_cast<size_t>(n));
    done += n;
  }
  return absl::OkStatus();
}

}  // namespace

class DiskBlobWriter : public BlobWriter {
 public:
  DiskBlobWriter(DiskBlobStore* store, std::string upload_id, int fd, int64_t size_bytes,
                 std::string sha256, int64_t committed, common::Sha256 hasher)
      : store_(store),
        upload_id_(std::move(upload_id)),
        path_(store->UploadPath(upload_id_)),
        fd_(fd),
        size_bytes_(size_bytes),
        sha256_(std::move(sha256)),
        committed_(committed),
        hasher_(hasher) {}

  ~DiskBlobWriter() override {
    if (fd_ >= 0) {
      (void)::fdatasync(fd_);  // keep what was committed across a machine crash, if possible
      ::close(fd_);
    }
    store_->Release(upload_id_);
  }

  int64_t committed_bytes() const override { return committed_; }

  absl::Status Append(std::string_view data) override {
    if (fd_ < 0) return absl::FailedPreconditionError("upload already finished or discarded");
    if (committed_ + static_cast<int64_t>(data.size()) > size_bytes_) {
      Discard();
      return absl::InvalidArgumentError(absl::StrCat("received more than the declared ",
                                                     size_bytes_,
                                                     " bytes; upload discarded, start again"));
    }
    size_t written = 0;
    while (written < data.size()) {
      const ssize_t n = ::pwrite(fd_, data.data() + written, data.size() - written,
                                 committed_ + static_cast<int64_t>(written));
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) {
        const int err = n < 0 ? errno : EIO;
        // Roll back to the last good offset so that a resume continues from consistent bytes.
        (void)::ftruncate(fd_, committed_);
        return ErrnoStatus(err, absl::StrCat("upload ", upload_id_, " at byte ", committed_));
      }
      written += static_cast<size_t>(n);
    }
    hasher_.Update(data);
    committed_ += static_cast<int64_t>(data.size());
    return absl::OkStatus();
  }

  absl::StatusOr<BlobInfo> Finish() override {
    if (fd_ < 0) return absl::FailedPreconditionError("upload already finished or discarded");
    if (committed_ != size_bytes_) {
      return absl::FailedPreconditionError(absl::StrCat("upload ", upload_id_, " has ", committed_,
                                                        " of ", size_bytes_,
                                                        " bytes; send the rest first"));
    }
    const std::string actual = hasher_.FinalHex();
    if (actual != sha256_) {
      Discard();
      return absl::InvalidArgumentError(
          absl::StrCat("sha256 mismatch: declared ", sha256_, ", received bytes hash to ", actual,
                       "; nothing was stored, upload the file again from offset 0"));
    }
    if (::fsync(fd_) != 0) return ErrnoStatus(errno, absl::StrCat("fsync ", path_));
    ::close(fd_);
    fd_ = -1;
    const std::string final_path = store_->BlobPath(sha256_);
    const std::string dir = fs::path(final_path).parent_path().string();
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (ec) return absl::InternalError(absl::StrCat("mkdir ", dir, ": ", ec.message()));
    struct stat st;
    if (::stat(final_path.c_str(), &st) == 0) {
      ::unlink(path_.c_str());  // deduplicated: someone stored the same bytes meanwhile
    } else {
      if (::rename(path_.c_str(), final_path.c_str()) != 0) {
        return ErrnoStatus(errno, absl::StrCat("rename ", path_, " to ", final_path));
      }
      SVBRDF_RETURN_IF_ERROR(FsyncDir(dir));
    }
    return BlobInfo{sha256_, size_bytes_};
  }

 private:
  void Discard() {
    ::close(fd_);
    fd_ = -1;
    ::unlink(path_.c_str());
  }

  DiskBlobStore* store_;
  std::string upload_id_;
  std::string path_;
  int fd_;
  int64_t size_bytes_;
  std::string sha256_;
  int64_t committed_;
  common::Sha256 hasher_;
};

absl::StatusOr<std::unique_ptr<DiskBlobStore>> DiskBlobStore::Open(const std::string& root) {
  std::error_code ec;
  for (const char* sub : {"sha256", "uploads"}) {
    fs::create_directories(fs::path(root) / sub, ec);
    if (ec) {
      return absl::InternalError(
          absl::StrCat("blob store: cannot create ", root, "/", sub, ": ", ec.message()));
    }
  }
  return std::unique_ptr<DiskBlobStore>(new DiskBlobStore(root));
}

std::optional<std::string> DiskBlobStore::LocalFile(const std::string& sha256) {
  if (!CheckSha256(sha256).ok()) return std::nullopt;
  std::error_code error;
  const std::string path = BlobPath(sha256);
  if (!fs::is_regular_file(path, error)) return std::nullopt;
  return path;
}

std::string DiskBlobStore::BlobPath(const std::string& sha256) const {
  return absl::StrCat(root_, "/sha256/", sha256.substr(0, 2), "/", sha256);
}

std::string DiskBlobStore::UploadPath(const std::string& upload_id) const {
  return absl::StrCat(root_, "/uploads/", upload_id, ".part");
}

absl::Status DiskBlobStore::Acquire(const std::string& upload_id) {
  std::lock_guard lock(mutex_);
  if (!open_uploads_.insert(upload_id).second) {
    return absl::AbortedError(
        absl::StrCat("upload ", upload_id, " is in progress on another stream; retry shortly"));
  }
  return absl::OkStatus();
}

void DiskBlobStore::Release(const std::string& upload_id) {
  std::lock_guard lock(mutex_);
  open_uploads_.erase(upload_id);
}

absl::StatusOr<BlobInfo> DiskBlobStore::Stat(const std::string& sha256) {
  SVBRDF_RETURN_IF_ERROR(CheckSha256(sha256));
  struct stat st;
  if (::stat(BlobPath(sha256).c_str(), &st) != 0) {
    return absl::NotFoundError(absl::StrCat("blob ", sha256, " not found"));
  }
  return BlobInfo{sha256, static_cast<int64_t>(st.st_size)};
}

absl::StatusOr<std::string> DiskBlobStore::Read(const std::string& sha256, int64_t offset,
                                                int64_t max_bytes) {
  SVBRDF_RETURN_IF_ERROR(CheckSha256(sha256));
  const std::string path = BlobPath(sha256);
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    if (errno == ENOENT) return absl::NotFoundError(absl::StrCat("blob ", sha256, " not found"));
    return ErrnoStatus(errno, absl::StrCat("open ", path));
  }
  struct stat st;
  ::fstat(fd, &st);
  if (offset < 0 || offset > st.st_size) {
    ::close(fd);
    return absl::OutOfRangeError(
        absl::StrCat("offset ", offset, " is beyond the blob's ", st.st_size, " bytes"));
  }
  std::string data(static_cast<size_t>(std::min<int64_t>(max_bytes, st.st_size - offset)), '\0');
  size_t done = 0;
  while (done < data.size()) {
    const ssize_t n =
        ::pread(fd, data.data() + done, data.size() - done, offset + static_cast<int64_t>(done));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int err = n < 0 ? errno : EIO;
      ::close(fd);
      return ErrnoStatus(err, absl::StrCat("read ", path));
    }
    done += static_cast<size_t>(n);
  }
  ::close(fd);
  return data;
}

absl::StatusOr<BlobInfo> DiskBlobStore::Put(std::string_view data) {
  const std::string sha = common::Sha256Hex(data);
  if (auto info = Stat(sha); info.ok()) return info;
  int64_t counter;
  {
    std::lock_guard lock(mutex_);
    counter = put_counter_++;
  }
  SVBRDF_ASSIGN_OR_RETURN(std::unique_ptr<BlobWriter> writer,
                          OpenUpload(absl::StrCat("put-", getpid(), "-", counter),
                                     static_cast<int64_t>(data.size()), sha, 0));
  SVBRDF_RETURN_IF_ERROR(writer->Append(data));
  return writer->Finish();
}

absl::Status DiskBlobStore::Remove(const std::string& sha256) {
  SVBRDF_RETURN_IF_ERROR(CheckSha256(sha256));
  if (::unlink(BlobPath(sha256).c_str()) != 0 && errno != ENOENT) {
    return ErrnoStatus(errno, absl::StrCat("remove blob ", sha256));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<BlobWriter>> DiskBlobStore::OpenUpload(const std::string& upload_id,
                                                                      int64_t size_bytes,
                                                                      const std::string& sha256,
                                                                      int64_t offset) {
  SVBRDF_RETURN_IF_ERROR(CheckUploadId(upload_id));
  SVBRDF_RETURN_IF_ERROR(CheckSha256(sha256));
  if (size_bytes < 0) return absl::InvalidArgumentError("size must be >= 0");
  SVBRDF_RETURN_IF_ERROR(Acquire(upload_id));
  const std::string path = UploadPath(upload_id);
  auto fail = [&](absl::Status status) {
    Release(upload_id);
    return status;
  };
  struct stat st;
  const int64_t committed = ::stat(path.c_str(), &st) == 0 ? static_cast<int64_t>(st.st_size) : 0;
  if (offset != 0 && offset != committed) {
    return fail(absl::FailedPreconditionError(absl::StrCat("upload ", upload_id, " has ", committed,
                                                           " bytes committed; resume from offset ",
                                                           committed, " (or 0 to restart)")));
  }
  const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0600);
  if (fd < 0) return fail(ErrnoStatus(errno, absl::StrCat("open ", path)));
  common::Sha256 hasher;
  if (offset == 0) {
    if (::ftruncate(fd, 0) != 0) {
      const int err = errno;
      ::close(fd);
      return fail(ErrnoStatus(err, absl::StrCat("truncate ", path)));
    }
  } else if (offset > size_bytes) {
    ::close(fd);
    return fail(absl::InvalidArgumentError(absl::StrCat(
        "upload ", upload_id, " has more bytes than the declared size; restart from offset 0")));
  } else {
    absl::Status hashed = HashPrefix(fd, offset, hasher, path);
    if (!hashed.ok()) {
      ::close(fd);
      return fail(hashed);
    }
  }
  return std::unique_ptr<BlobWriter>(
      new DiskBlobWriter(this, upload_id, fd, size_bytes, sha256, offset, hasher));
}

absl::StatusOr<int64_t> DiskBlobStore::QueryUpload(const std::string& upload_id) {
  SVBRDF_RETURN_IF_ERROR(CheckUploadId(upload_id));
  struct stat st;
  if (::stat(UploadPath(upload_id).c_str(), &st) != 0) {
    return absl::NotFoundError(absl::StrCat("no unfinished upload ", upload_id));
  }
  return static_cast<int64_t>(st.st_size);
}

absl::Status DiskBlobStore::RemoveUpload(const std::string& upload_id) {
  SVBRDF_RETURN_IF_ERROR(CheckUploadId(upload_id));
  if (::unlink(UploadPath(upload_id).c_str()) != 0 && errno != ENOENT) {
    return ErrnoStatus(errno, absl::StrCat("remove upload ", upload_id));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::vector<std::string>> DiskBlobStore::ListBlobs() {
  std::vector<std::string> hashes;
  std::error_code ec;
  for (fs::recursive_directory_iterator it(fs::path(root_) / "sha256", ec), end; it != end;
       it.increment(ec)) {
    if (ec) break;
    const std::string name = it->path().filename().string();
    if (it->is_regular_file(ec) && CheckSha256(name).ok()) hashes.push_back(name);
  }
  if (ec) return ErrnoStatus(ec.value(), absl::StrCat("list ", root_, "/sha256"));
  return hashes;
}

absl::StatusOr<std::vector<UploadInfo>> DiskBlobStore::ListUploads() {
  std::vector<UploadInfo> uploads;
  std::error_code ec;
  for (fs::directory_iterator it(fs::path(root_) / "uploads", ec), end; it != end;
       it.increment(ec)) {
    if (ec) break;
    const fs::path& path = it->path();
    if (path.extension() != ".part") continue;
    struct stat st;
    if (::stat(path.c_str(), &st) != 0) continue;  // finished or removed meanwhile
    UploadInfo info;
    info.upload_id = path.stem().string();
    info.committed_bytes = static_cast<int64_t>(st.st_size);
    info.modified_ms = int64_t{st.st_mtim.tv_sec} * 1000 + st.st_mtim.tv_nsec / 1'000'000;
    {
      std::lock_guard lock(mutex_);
      info.open = open_uploads_.count(info.upload_id) > 0;
    }
    uploads.push_back(std::move(info));
  }
  if (ec) return ErrnoStatus(ec.value(), absl::StrCat("list ", root_, "/uploads"));
  return uploads;
}

}  // namespace svbrdf::server

// One suite for both BlobStore implementations (typed tests), plus disk-only durability tests.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <filesystem>

#include "common/hash/sha256.h"
#include "server/blobs/disk_blob_store.h"
#include "server/blobs/memory_blob_store.h"
#include "server/testing/random_bytes.h"

namespace svbrdf::server {
namespace {

namespace fs = std::filesystem;

std::string TempRoot() {
  static std::atomic<int> counter{0};
  const fs::path dir =
      fs::path(testing::TempDir()) /
      ("blob_store_test_" + std::to_string(getpid()) + "_" + std::to_string(counter++));
  fs::remove_all(dir);
  return dir.string();
}

std::string Bytes(size_t n, int seed) { return server::test_support::RandomBytes(n, seed); }

struct MemoryFactory {
  static std::unique_ptr<BlobStore> Make() { return std::make_unique<MemoryBlobStore>(); }
};
struct DiskFactory {
  static std::unique_ptr<BlobStore> Make() { return DiskBlobStore::Open(TempRoot()).value(); }
};

template <typename Factory>
class BlobStoreTest : public testing::Test {
 protected:
  std::unique_ptr<BlobStore> store_ = Factory::Make();
};

using Factories = testing::Types<MemoryFactory, DiskFactory>;
TYPED_TEST_SUITE(BlobStoreTest, Factories);

TYPED_TEST(BlobStoreTest, ListsBlobsAndUnfinishedUploads) {
  auto& store = *this->store_;
  EXPECT_TRUE(store.ListBlobs().value().empty());
  EXPECT_TRUE(store.ListUploads().value().empty());
  const std::string a = store.Put(Bytes(100, 1)).value().sha256;
  const std::string b = store.Put(Bytes(200, 2)).value().sha256;
  std::vector<std::string> blobs = store.ListBlobs().value();
  std::sort(blobs.begin(), blobs.end());
  std::vector<std::string> expected = {a, b};
  std::sort(expected.begin(), expected.end());
  EXPECT_EQ(blobs, expected);
  EXPECT_TRUE(store.ListUploads().value().empty());  // a finished Put leaves no upload

  const std::string data = Bytes(50, 3);
  {
    auto writer = store.OpenUpload("j1-half", 50, common::Sha256Hex(data), 0).value();
    ASSERT_TRUE(writer->Append(data.substr(0, 20)).ok());
    const std::vector<UploadInfo> open = store.ListUploads().value();
    ASSERT_EQ(open.size(), 1u);
    EXPECT_TRUE(open[0].open);
  }
  const std::vector<UploadInfo> uploads = store.ListUploads().value();
  ASSERT_EQ(uploads.size(), 1u);
  EXPECT_EQ(uploads[0].upload_id, "j1-half");
  EXPECT_EQ(uploads[0].committed_bytes, 20);
  EXPECT_FALSE(uploads[0].open);
  EXPECT_GT(uploads[0].modified_ms, 1'600'000'000'000);  // a wall-clock time
}

TYPED_TEST(BlobStoreTest, PutStatReadRemove) {
  auto& store = *this->store_;
  const std::string data = Bytes(3000, 1);
  const BlobInfo info = store.Put(data).value();
  EXPECT_EQ(info.sha256, common::Sha256Hex(data));
  EXPECT_EQ(info.size_bytes, 3000);
  EXPECT_EQ(store.Stat(info.sha256).value().size_bytes, 3000);
  EXPECT_EQ(store.Read(info.sha256, 0, 1 << 20).value(), data);
  EXPECT_EQ(store.Read(info.sha256, 1000, 500).value(), data.substr(1000, 500));
  EXPECT_EQ(store.Read(info.sha256, 3000, 10).value(), "");
  EXPECT_EQ(store.Read(info.sha256, 3001, 10).status().code(), absl::StatusCode::kOutOfRange);
  // Deduplicated: the same bytes again are the same blob.
  EXPECT_EQ(store.Put(data).value().sha256, info.sha256);
  ASSERT_TRUE(store.Remove(info.sha256).ok());
  EXPECT_EQ(store.Stat(info.sha256).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(store.Read(info.sha256, 0, 1).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(store.Stat("not-a-hash").status().code(), absl::StatusCode::kInvalidArgument);
}

TYPED_TEST(BlobStoreTest, ChunkedUploadIsVerifiedAndStored) {
  auto& store = *this->store_;
  const std::string data = Bytes(200'000, 2);
  const std::string sha = common::Sha256Hex(data);
  auto writer = store.OpenUpload("job1-photo", data.size(), sha, 0).value();
  for (size_t off = 0; off < data.size(); off += 65536) {
    ASSERT_TRUE(writer->Append(std::string_view(data).substr(off, 65536)).ok());
  }
  EXPECT_EQ(writer->committed_bytes(), 200'000);
  EXPECT_EQ(store.Stat(sha).status().code(), absl::StatusCode::kNotFound);  // not before Finish
  ASSERT_EQ(writer->Finish().value().sha256, sha);
  writer.reset();
  EXPECT_EQ(store.Read(sha, 0, 1 << 20).value(), data);
  EXPECT_EQ(store.QueryUpload("job1-photo").status().code(), absl::StatusCode::kNotFound);
}

TYPED_TEST(BlobStoreTest, WrongHashIsInvalidArgumentAndStoresNothing) {
  auto& store = *this->store_;
  const std::string data = Bytes(100'000, 3);
  const std::string declared = common::Sha256Hex("something else");
  auto writer = store.OpenUpload("up", data.size(), declared, 0).value();
  ASSERT_TRUE(writer->Append(data).ok());
  const absl::Status finish = writer->Finish().status();
  EXPECT_EQ(finish.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(finish.message().find("sha256 mismatch"), std::string::npos) << finish;
  writer.reset();
  EXPECT_EQ(store.Stat(declared).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(store.Stat(common::Sha256Hex(data)).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(store.QueryUpload("up").status().code(), absl::StatusCode::kNotFound);
}

TYPED_TEST(BlobStoreTest, TooManyBytesDiscardTheUpload) {
  auto& store = *this->store_;
  auto writer = store.OpenUpload("up", 10, common::Sha256Hex("0123456789"), 0).value();
  ASSERT_TRUE(writer->Append("01234").ok());
  EXPECT_EQ(writer->Append("56789X").code(), absl::StatusCode::kInvalidArgument);
  writer.reset();
  EXPECT_EQ(store.QueryUpload("up").status().code(), absl::StatusCode::kNotFound);
}

TYPED_TEST(BlobStoreTest, BrokenUploadResumesFromTheCommittedOffset) {
  auto& store = *this->store_;
  const std::string data = Bytes(300'000, 4);
  const std::string sha = common::Sha256Hex(data);
  {
    auto writer = store.OpenUpload("resume", data.size(), sha, 0).value();
    ASSERT_TRUE(writer->Append(std::string_view(data).substr(0, 131072)).ok());
    // The stream breaks: the writer goes away without Finish.
  }
  EXPECT_EQ(store.QueryUpload("resume").value(), 131072);
  // Finish before the end is refused; a wrong offset too, naming the right one.
  {
    auto early = store.OpenUpload("resume", data.size(), sha, 131072).value();
    EXPECT_EQ(early->Finish().status().code(), absl::StatusCode::kFailedPrecondition);
  }
  const absl::Status wrong = store.OpenUpload("resume", data.size(), sha, 1000).status();
  EXPECT_EQ(wrong.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(wrong.message().find("131072"), std::string::npos) << wrong;

  auto writer = store.OpenUpload("resume", data.size(), sha, 131072).value();
  EXPECT_EQ(writer->committed_bytes(), 131072);
  // Only one stream per upload at a time.
  EXPECT_EQ(store.OpenUpload("resume", data.size(), sha, 0).status().code(),
            absl::StatusCode::kAborted);
  ASSERT_TRUE(writer->Append(std::string_view(data).substr(131072)).ok());
  ASSERT_TRUE(writer->Finish().ok());
  EXPECT_EQ(store.Read(sha, 0, 1 << 20).value(), data);
}

TYPED_TEST(BlobStoreTest, RestartFromZeroDiscardsEarlierBytes) {
  auto& store = *this->store_;
  const std::string data = Bytes(1000, 5);
  const std::string sha = common::Sha256Hex(data);
  {
    auto writer = store.OpenUpload("u", data.size(), sha, 0).value();
    ASSERT_TRUE(writer->Append("garbage").ok());
  }
  auto writer = store.OpenUpload("u", data.size(), sha, 0).value();
  ASSERT_TRUE(writer->Append(data).ok());
  EXPECT_TRUE(writer->Finish().ok());
  EXPECT_EQ(store.OpenUpload("../x", 1, sha, 0).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TYPED_TEST(BlobStoreTest, EmptyBlob) {
  auto& store = *this->store_;
  auto writer = store.OpenUpload("empty", 0, common::Sha256Hex(""), 0).value();
  EXPECT_EQ(writer->Finish().value().size_bytes, 0);
  EXPECT_EQ(store.Read(common::Sha256Hex(""), 0, 10).value(), "");
}

TEST(DiskBlobStoreTest, SurvivesReopenAndLaysOutByHash) {
  const std::string root = TempRoot();
  const std::string data = Bytes(70'000, 6);
  const std::string sha = common::Sha256Hex(data);
  const std::string done = Bytes(10, 7);
  {
    auto store = DiskBlobStore::Open(root).value();
    ASSERT_TRUE(store->Put(done).ok());
    auto writer = store->OpenUpload("half", data.size(), sha, 0).value();
    ASSERT_TRUE(writer->Append(std::string_view(data).substr(0, 65536)).ok());
  }
  auto store = DiskBlobStore::Open(root).value();
  EXPECT_TRUE(fs::exists(store->BlobPath(common::Sha256Hex(done))));
  EXPECT_EQ(store->BlobPath(sha), root + "/sha256/" + sha.substr(0, 2) + "/" + sha);
  EXPECT_EQ(store->QueryUpload("half").value(), 65536);
  auto writer = store->OpenUpload("half", data.size(), sha, 65536).value();
  ASSERT_TRUE(writer->Append(std::string_view(data).substr(65536)).ok());
  ASSERT_TRUE(writer->Finish().ok());
  EXPECT_EQ(store->Read(sha, 0, 1 << 20).value(), data);
  EXPECT_FALSE(fs::exists(store->UploadPath("half")));
}

}  // namespace
}  // namespace svbrdf::server

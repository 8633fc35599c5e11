#include "common/names/names.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace svbrdf::common {
namespace {

TEST(CheckPhotoNameTest, PlainFileNamesUpToTheLimit) {
  EXPECT_TRUE(CheckPhotoName("IMG_0001.jpg").ok());
  EXPECT_TRUE(CheckPhotoName("caf\xc3\xa9_1.jpg").ok());  // UTF-8 is fine
  EXPECT_NE(CheckPhotoName("IMG 0001.jpg").message().find("whitespace"), std::string::npos);
  EXPECT_TRUE(CheckPhotoName(std::string(kMaxPhotoNameBytes, 'a')).ok());
  const absl::Status too_long = CheckPhotoName(std::string(kMaxPhotoNameBytes + 1, 'a'));
  EXPECT_EQ(too_long.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(too_long.message().find("201 bytes"), std::string::npos) << too_long;
  // What the worker cannot store: 251-255 bytes used to pass and then fail on NAME.part.
  EXPECT_FALSE(CheckPhotoName(std::string(251, 'a')).ok());
  for (const std::string& bad :
       std::vector<std::string>{"", ".", "..", "a/b.jpg", "a\\b.jpg", std::string("a\0b", 3),
                                "line\nbreak.jpg", "del\x7f.jpg", "tab\t.jpg", "a b.jpg"}) {
    EXPECT_EQ(CheckPhotoName(bad).code(), absl::StatusCode::kInvalidArgument) << bad;
  }
}

TEST(CheckArtifactNameTest, RelativePathsOnly) {
  EXPECT_TRUE(CheckArtifactName("report.json").ok());
  EXPECT_TRUE(CheckArtifactName("result/renders/heldout_IMG_0001.png").ok());
  EXPECT_TRUE(CheckArtifactName(std::string(kMaxArtifactNameBytes, 'a')).ok());
  for (const std::string& bad :
       std::vector<std::string>{"", "/abs", "a//b", "a/", "./a", "a/../b", "..", "a\\b", "a\nb",
                                std::string(256, 'a')}) {
    EXPECT_EQ(CheckArtifactName(bad).code(), absl::StatusCode::kInvalidArgument) << bad;
  }
}

}  // namespace
}  // namespace svbrdf::common

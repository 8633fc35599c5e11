#include "common/hash/sha256.h"

#include <gtest/gtest.h>

#include <string>

namespace svbrdf::common {
namespace {

// Test vectors of FIPS 180-4 (NIST CSRC "SHA256.pdf" examples) and the NIST long message.
TEST(Sha256Test, EmptyString) {
  EXPECT_EQ(Sha256Hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
}

TEST(Sha256Test, Abc) {
  EXPECT_EQ(Sha256Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
}

TEST(Sha256Test, TwoBlockMessage) {
  EXPECT_EQ(Sha256Hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
}

TEST(Sha256Test, FourBlockMessage) {
  EXPECT_EQ(
      Sha256Hex("abcdefghbcdefghicdefghijdefghijkefghijklfghijklmghijklmnhijklmnoijklmnopjklmno"
                "pqklmnopqrlmnopqrsmnopqrstnopqrstu"),
      "cf5b16a778af8380036ce59e7b0492370b249b11e8f07a51afac45037afee9d1");
}

TEST(Sha256Test, OneMillionA) {
  Sha256 hasher;
  const std::string chunk(1000, 'a');
  for (int i = 0; i < 1000; ++i) hasher.Update(chunk);
  EXPECT_EQ(hasher.FinalHex(), "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

TEST(Sha256Test, IncrementalEqualsOneShotForEverySplit) {
  std::string data;
  for (int i = 0; i < 300; ++i) data.push_back(static_cast<char>(i * 7 + 3));
  const std::string expected = Sha256Hex(data);
  for (size_t split = 0; split <= data.size(); split += 13) {
    Sha256 hasher;
    hasher.Update(std::string_view(data).substr(0, split));
    hasher.Update(std::string_view(data).substr(split));
    EXPECT_EQ(hasher.FinalHex(), expected) << "split at " << split;
  }
}

// The SHA-NI path (when the CPU has it) and the portable path agree on messages of every
// length around the block boundaries and on a long one.
TEST(Sha256Test, ShaNiAndPortablePathsAgree) {
  if (!Sha256UsesShaNi()) GTEST_SKIP() << "this CPU has no SHA extensions";
  std::string data;
  for (int i = 0; i < 5000; ++i) data.push_back(static_cast<char>((i * 131) ^ (i >> 3)));
  for (size_t n : {0, 1, 55, 56, 63, 64, 65, 127, 128, 129, 1000, 5000}) {
    const std::string_view part = std::string_view(data).substr(0, n);
    const std::string fast = Sha256Hex(part);
    Sha256UseShaNiForTesting(false);
    const std::string portable = Sha256Hex(part);
    Sha256UseShaNiForTesting(true);
    EXPECT_EQ(fast, portable) << "length " << n;
  }
}

TEST(Sha256Test, IsSha256Hex) {
  EXPECT_TRUE(IsSha256Hex(Sha256Hex("x")));
  EXPECT_FALSE(IsSha256Hex("abc"));
  EXPECT_FALSE(IsSha256Hex(std::string(64, 'A')));
  EXPECT_FALSE(IsSha256Hex(std::string(64, 'g')));
}

}  // namespace
}  // namespace svbrdf::common

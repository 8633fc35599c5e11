#include "common/logging/logging.h"

#include <gtest/gtest.h>

#include <string>

namespace svbrdf::common {
namespace {

TEST(LogSafeTest, ControlCharactersCannotForgeALine) {
  EXPECT_EQ(LogSafe("cup"), "cup");
  EXPECT_EQ(LogSafe("caf\xc3\xa9 2"), "caf\xc3\xa9 2");  // UTF-8 and spaces stay
  // A job name that would end the line and start a forged one.
  EXPECT_EQ(LogSafe("x\n2026-12-18T00:00:00.000 info [server] job 1: deleted"),
            "x\\n2026-12-18T00:00:00.000 info [server] job 1: deleted");
  EXPECT_EQ(LogSafe("a\rb\tc\x7f"), "a\\rb\\x09c\\x7f");
  EXPECT_EQ(LogSafe(std::string("nul\0end", 7)), "nul\\x00end");
  // The escape character itself is escaped, so an escaped text reads back one way only.
  EXPECT_EQ(LogSafe("back\\n"), "back\\\\n");
}

}  // namespace
}  // namespace svbrdf::common

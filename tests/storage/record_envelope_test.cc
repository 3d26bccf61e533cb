#include "storage/record_envelope.h"

#include <string>
#include <string_view>

#include "gtest/gtest.h"
#include "storage/crc32c.h"

namespace topos::storage {
namespace {

TEST(Crc32cTest, MatchesTheStandardCheckValue) {
  EXPECT_EQ(Crc32c("123456789"), 0xE3069283u);
  EXPECT_EQ(Crc32c(""), 0u);
}

TEST(Crc32cTest, ExtendEqualsWholeString) {
  EXPECT_EQ(Crc32cExtend(Crc32c("hello "), "world"), Crc32c("hello world"));
}

TEST(Crc32cTest, EqualsThePortableTableAtEveryLengthAndAlignment) {
  std::string bytes(4096 + 16, '\0');
  uint32_t x = 12345;
  for (char& c : bytes) {
    x = x * 1103515245u + 12345u;
    c = static_cast<char>(x >> 24);
  }
  EXPECT_EQ(Crc32cExtendPortable(0, "123456789"), 0xE3069283u);
  for (size_t offset = 0; offset < 9; ++offset) {
    for (size_t length : {0, 1, 7, 8, 9, 15, 16, 17, 63, 64, 65, 1000, 4096}) {
      const std::string_view data(bytes.data() + offset, length);
      EXPECT_EQ(Crc32c(data), Crc32cExtendPortable(0, data)) << offset << " " << length;
      EXPECT_EQ(Crc32cExtend(0xDEADBEEFu, data), Crc32cExtendPortable(0xDEADBEEFu, data));
    }
  }
}

TEST(RecordEnvelopeTest, RoundTripsAnyPayload) {
  const std::string payload("a\0b\xff", 4);
  const std::string sealed = SealRecord(payload);
  absl::StatusOr<std::string_view> opened = OpenRecord(sealed, "thing");
  ASSERT_TRUE(opened.ok()) << opened.status();
  EXPECT_EQ(*opened, payload);
  ASSERT_TRUE(OpenRecord(SealRecord(""), "empty").ok());
}

TEST(RecordEnvelopeTest, TruncatedValueIsDataLoss) {
  const std::string sealed = SealRecord("some payload");
  for (size_t length = 0; length < sealed.size(); ++length) {
    absl::StatusOr<std::string_view> opened = OpenRecord(sealed.substr(0, length), "place 3");
    ASSERT_FALSE(opened.ok()) << "length " << length;
    EXPECT_EQ(opened.status().code(), absl::StatusCode::kDataLoss);
    EXPECT_NE(opened.status().message().find("place 3"), std::string::npos);
  }
}

TEST(RecordEnvelopeTest, EveryFlippedByteIsDataLoss) {
  const std::string sealed = SealRecord("some payload");
  for (size_t i = 0; i < sealed.size(); ++i) {
    std::string garbled = sealed;
    garbled[i] = static_cast<char>(garbled[i] ^ 0x5A);
    EXPECT_EQ(OpenRecord(garbled, "x").status().code(), absl::StatusCode::kDataLoss) << i;
  }
}

}  // namespace
}  // namespace topos::storage

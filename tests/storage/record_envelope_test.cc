#include "storage/record_envelope.h"

#include <string>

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

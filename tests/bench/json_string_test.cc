// The bench tools' JSON string escaper (bench/lib/json_string.h), checked
// against protobuf's JSON parser: what JsonString writes parses back to the
// same bytes.
#include "bench/lib/json_string.h"

#include <string>

#include "google/protobuf/struct.pb.h"
#include "google/protobuf/util/json_util.h"
#include "gtest/gtest.h"

namespace topos::bench {
namespace {

// The string value of {"s": JsonString(text)} as protobuf's parser reads it.
std::string RoundTrip(const std::string& text) {
  google::protobuf::Struct parsed;
  const std::string json = "{\"s\": " + JsonString(text) + "}";
  auto status = google::protobuf::util::JsonStringToMessage(json, &parsed);
  EXPECT_TRUE(status.ok()) << status.ToString() << " in " << json;
  return parsed.fields().count("s") ? parsed.fields().at("s").string_value() : "<missing>";
}

TEST(JsonStringTest, QuotesPlainTextUnchanged) {
  EXPECT_EQ(JsonString(""), "\"\"");
  EXPECT_EQ(JsonString("RESOURCE_EXHAUSTED"), "\"RESOURCE_EXHAUSTED\"");
}

TEST(JsonStringTest, EscapesQuotesAndBackslashes) {
  EXPECT_EQ(JsonString("say \"hi\""), "\"say \\\"hi\\\"\"");
  EXPECT_EQ(JsonString("C:\\maps"), "\"C:\\\\maps\"");
}

TEST(JsonStringTest, EscapesEveryControlCharacter) {
  EXPECT_EQ(JsonString("a\nb\tc"), "\"a\\u000ab\\u0009c\"");
  EXPECT_EQ(JsonString(std::string("\0", 1)), "\"\\u0000\"");
  for (int c = 0; c < 0x20; ++c) {
    const std::string text = "x" + std::string(1, static_cast<char>(c)) + "y";
    EXPECT_EQ(JsonString(text).size(), text.size() + 2 + 5) << c;  // \u00XX for one byte
    EXPECT_EQ(RoundTrip(text), text) << c;
  }
}

TEST(JsonStringTest, ParsesBackToTheSameBytes) {
  for (const std::string text :
       {"plain", "quote \" and backslash \\ and slash /", "line one\nline two\r\n",
        "place \xc3\xa9t\xc3\xa9 (UTF-8)", "}{\",:[]", "\\u0041 stays text"}) {
    EXPECT_EQ(RoundTrip(text), text) << text;
  }
}

}  // namespace
}  // namespace topos::bench

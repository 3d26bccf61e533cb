// topos-client view against a real server, the page loaded in a real
// headless browser (Debian's chromium): it loads without console or script
// errors and shows every place of the map (a card and a tree leaf each,
// every thumbnail decoded), the server's place tree and every decision; a descriptor
// robot's page with thumbnails from its own frames. Skips visibly without chromium.
#include <unistd.h>

#include <fstream>
#include <sstream>
#include <string>

#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/client/cli_fixture.h"

namespace topos::testing {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

constexpr char kChromium[] = "/usr/bin/chromium";

// Chromium's flags for a closed network (/work/.library/env/machines/cpp.md).
std::vector<std::string> Chromium(const std::filesystem::path& profile) {
  return {kChromium,
          "--headless",
          "--no-sandbox",
          "--disable-gpu",
          "--disable-quic",
          "--no-first-run",
          "--disable-background-networking",
          "--disable-component-update",
          "--disable-sync",
          "--user-data-dir=" + profile.string(),
          "--enable-logging=stderr",
          "--v=0"};
}

// The value of `attribute` on the #page-check element of a dumped DOM. Plain string
// search, not std::regex: GCC 12 reports maybe-uninitialized inside <regex> in the
// ASan+UBSan build (an error under -Werror).
std::string CheckAttribute(const std::string& dom, const std::string& attribute) {
  const size_t id = dom.find("id=\"page-check\"");
  if (id == std::string::npos) return "";
  const size_t open = dom.rfind("<p", id);
  const size_t close = dom.find('>', id);
  if (open == std::string::npos || close == std::string::npos) return "";
  const std::string tag = dom.substr(open, close - open);
  const std::string key = " " + attribute + "=\"";
  const size_t start = tag.find(key);
  if (start == std::string::npos) return "";
  const size_t value = start + key.size();
  const size_t end = tag.find('"', value);
  return end == std::string::npos ? "" : tag.substr(value, end - value);
}

int Count(const std::string& text, const std::string& what) {
  int n = 0;
  for (size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

TEST_F(CliTest, MapPageLoadsInABrowserAndShowsEveryPlace) {
  if (access(kChromium, X_OK) != 0) GTEST_SKIP() << "chromium is not installed";
  const auto folder = SyntheticFolder("cloudy", 48);
  const auto again = scratch_.path() / "again";
  std::filesystem::copy(folder, again);
  int decisions = 0;
  for (const auto& [robot, images] : {std::pair{"first", folder}, std::pair{"second", again}}) {
    CliResult walk =
        RunCli(With({"--json", "stream", "--map", "page", "--robot", robot, "--images", images}));
    ASSERT_EQ(walk.exit_code, 0) << walk.err;
    for (const auto& e : ParseEvents(walk.out)) {
      decisions += e.has_place_learned() || e.has_place_recognized();
    }
  }
  const int places = Count(RunCli(With({"places", "list", "page"})).out, "place ");
  ASSERT_GE(places, 2);

  const auto page = scratch_.path() / "map.html";
  CliResult view = RunCli(With({"view", "page", "--out", page.string()}));
  ASSERT_EQ(view.exit_code, 0) << view.err;
  EXPECT_THAT(view.out, HasSubstr(absl::StrCat(places, " places")));
  std::stringstream html;
  html << std::ifstream(page).rdbuf();
  EXPECT_THAT(html.str(), Not(HasSubstr("http://")));  // self-contained
  EXPECT_THAT(html.str(), Not(HasSubstr("https://")));

  std::vector<std::string> command = Chromium(scratch_.path() / "chrome");
  command.push_back("--dump-dom");
  command.push_back("file://" + page.string());
  CliResult browser = RunProgram(command);
  ASSERT_EQ(browser.exit_code, 0) << browser.err;
  const std::string& dom = browser.out;
  EXPECT_EQ(CheckAttribute(dom, "data-loaded"), "yes") << dom;
  EXPECT_EQ(CheckAttribute(dom, "data-errors"), "0");
  EXPECT_EQ(CheckAttribute(dom, "data-cards"), std::to_string(places));
  EXPECT_EQ(CheckAttribute(dom, "data-leaves"), std::to_string(places));
  // Every place was learned from image files: each card has the server's
  // thumbnail, and the browser decoded every one.
  EXPECT_EQ(CheckAttribute(dom, "data-thumbnails"), std::to_string(places));
  EXPECT_EQ(CheckAttribute(dom, "data-images"), CheckAttribute(dom, "data-thumbnails"));
  for (int id = 1; id <= places; ++id) {
    EXPECT_THAT(dom, HasSubstr(absl::StrCat("id=\"place-", id, "\""))) << id;
  }
  // The server's place tree (from the export) joins every place: n - 1
  // merges in one dendrogram.
  EXPECT_EQ(Count(dom, "<title>merge at "), places - 1);
  // One timeline mark per decision of the two walks.
  EXPECT_EQ(Count(dom, "<circle class=\"learned\"") + Count(dom, "<circle class=\"recognised\""),
            decisions);
  // Chromium reports page errors on stderr ("Uncaught ..." console lines).
  EXPECT_THAT(browser.err, Not(HasSubstr("Uncaught")));
  EXPECT_THAT(browser.err, Not(HasSubstr(":ERROR:CONSOLE")));
}

// A robot on a thin link sends descriptors: the server has no image of its
// places, so the page takes their thumbnails from the robot's own frames
// (--frames ROBOT=FOLDER), and the browser decodes every one.
TEST_F(CliTest, MapPageOfADescriptorRobotTakesThumbnailsFromItsFrames) {
  if (access(kChromium, X_OK) != 0) GTEST_SKIP() << "chromium is not installed";
  const auto folder = SyntheticFolder("cloudy", 48);
  CliResult walk = RunCli(With({"-q", "stream", "--map", "thin", "--robot", "thin-link",
                                "--descriptors", "--images", folder}));
  ASSERT_EQ(walk.exit_code, 0) << walk.err;
  const int places = Count(RunCli(With({"places", "list", "thin"})).out, "place ");
  ASSERT_GE(places, 2);

  const auto bare = scratch_.path() / "bare.html";
  ASSERT_EQ(RunCli(With({"view", "thin", "--out", bare.string()})).exit_code, 0);
  std::stringstream bare_html;
  bare_html << std::ifstream(bare).rdbuf();
  EXPECT_EQ(Count(bare_html.str(), "no thumbnail"), places);  // the server keeps none

  const auto page = scratch_.path() / "thin.html";
  CliResult view = RunCli(
      With({"view", "thin", "--out", page.string(), "--frames", "thin-link=" + folder.string()}));
  ASSERT_EQ(view.exit_code, 0) << view.err;
  std::vector<std::string> command = Chromium(scratch_.path() / "chrome-thin");
  command.push_back("--dump-dom");
  command.push_back("file://" + page.string());
  CliResult browser = RunProgram(command);
  ASSERT_EQ(browser.exit_code, 0) << browser.err;
  EXPECT_EQ(CheckAttribute(browser.out, "data-errors"), "0");
  EXPECT_EQ(CheckAttribute(browser.out, "data-thumbnails"), std::to_string(places));
  EXPECT_EQ(CheckAttribute(browser.out, "data-images"), std::to_string(places));

  EXPECT_NE(
      RunCli(With({"view", "thin", "--out", page.string(), "--frames", "no-equals"})).exit_code, 0);
  EXPECT_EQ(RunCli(With({"view", "thin", "--out", page.string(), "--frames",
                         "thin-link=" + (scratch_.path() / "absent").string()}))
                .exit_code,
            6);  // source unreadable
}

}  // namespace
}  // namespace topos::testing

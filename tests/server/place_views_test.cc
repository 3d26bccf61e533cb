// The page trim of ListPlaces (server/place_views.h): a page of full-view
// places stops before the byte budget, keeps one place whatever its size,
// and says when it dropped any (the service then sets next_page_token).
#include "server/place_views.h"

#include <string>
#include <vector>

#include "gtest/gtest.h"

namespace topos::server {
namespace {

// `count` places of about `bytes` serialized bytes each (a thumbnail).
std::vector<ListedPlace> Page(int count, int bytes) {
  std::vector<ListedPlace> page;
  for (int i = 1; i <= count; ++i) {
    ListedPlace listed;
    listed.id = static_cast<uint64_t>(i);
    listed.place.set_name("maps/m/places/" + std::to_string(i));
    listed.place.set_thumbnail_jpeg(std::string(static_cast<size_t>(bytes), 'j'));
    page.push_back(std::move(listed));
  }
  return page;
}

TEST(TrimToPageBytesTest, StopsBeforeTheBudgetAndKeepsOnePlace) {
  std::vector<ListedPlace> page = Page(10, 1000);
  const size_t one = page[0].place.ByteSizeLong();  // ~1020 bytes
  EXPECT_TRUE(TrimToPageBytes(&page, 3 * one + one / 2));
  ASSERT_EQ(page.size(), 3u);
  EXPECT_EQ(page.back().id, 3u);  // the prefix, in order

  page = Page(10, 1000);
  size_t total = 0;
  for (const ListedPlace& listed : page) total += listed.place.ByteSizeLong();
  EXPECT_FALSE(TrimToPageBytes(&page, total));  // exactly fits: nothing dropped
  EXPECT_EQ(page.size(), 10u);
  EXPECT_TRUE(TrimToPageBytes(&page, total - 1));
  EXPECT_EQ(page.size(), 9u);

  page = Page(3, 8192);
  EXPECT_TRUE(TrimToPageBytes(&page, 100));  // even one is too big: it is kept alone
  ASSERT_EQ(page.size(), 1u);
  EXPECT_EQ(page[0].id, 1u);

  page.clear();
  EXPECT_FALSE(TrimToPageBytes(&page, 100));
}

}  // namespace
}  // namespace topos::server

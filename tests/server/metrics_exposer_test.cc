// The Prometheus endpoint serves scrapes whatever idle clients do: TCP
// connections that send nothing, or half a request, must not take the
// exposer's threads from Prometheus (they once blocked every scrape for
// over a minute with two such connections).
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <string>
#include <vector>

#include "gtest/gtest.h"
#include "server/topos_server.h"
#include "tests/server/navigate_test_util.h"
#include "tests/server/prometheus_lint.h"
#include "tests/support/test_data.h"

namespace topos::testing {
namespace {

// A TCP connection to 127.0.0.1:`port` that sends `bytes` and then idles.
int IdleConnection(int port, const std::string& bytes) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(static_cast<uint16_t>(port));
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  EXPECT_EQ(connect(fd, reinterpret_cast<sockaddr*>(&address), sizeof(address)), 0);
  if (!bytes.empty()) {
    EXPECT_EQ(send(fd, bytes.data(), bytes.size(), 0), static_cast<ssize_t>(bytes.size()));
  }
  return fd;
}

TEST(MetricsExposerTest, IdleConnectionsDoNotBlockScrapes) {
  ScratchDir dir;
  server::ServerOptions options = LoopbackOptions((dir.path() / "db").string());
  options.metrics_listen = "127.0.0.1:0";
  auto server = server::ToposServer::Start(options);
  ASSERT_TRUE(server.ok()) << server.status();
  const int port = (*server)->metrics_port();
  ASSERT_GT(port, 0);

  // Silent connections, and ones stuck inside their request line: more
  // than the exposer has threads.
  std::vector<int> idle;
  for (int i = 0; i < 6; ++i) idle.push_back(IdleConnection(port, ""));
  for (int i = 0; i < 6; ++i) idle.push_back(IdleConnection(port, "GET /metr"));
  // HttpGet gives up after 10 s without a byte.
  for (int scrape = 0; scrape < 3; ++scrape) {
    std::string content_type;
    absl::StatusOr<std::string> body = HttpGet(port, "/metrics", &content_type);
    ASSERT_TRUE(body.ok()) << "scrape " << scrape << " with " << idle.size()
                           << " idle connections open: " << body.status();
    EXPECT_NE(body->find("topos_"), std::string::npos);
  }
  for (int fd : idle) close(fd);
}

}  // namespace
}  // namespace topos::testing

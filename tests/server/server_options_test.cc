#include "server/server_options.h"

#include "gtest/gtest.h"

namespace topos::server {
namespace {

TEST(ServerOptionsTest, TextFormatAndKeyValueConfigsAgree) {
  auto text = ParseServerConfig("listen: \"0.0.0.0:6000\"\nmax_streams: 12\n");
  ASSERT_TRUE(text.ok()) << text.status();
  auto lines = ParseServerConfig("# comment\nlisten = 0.0.0.0:6000\n\nmax_streams=12 # trailing\n");
  ASSERT_TRUE(lines.ok()) << lines.status();
  EXPECT_EQ(text->SerializeAsString(), lines->SerializeAsString());
  auto options = ToServerOptions(*lines);
  ASSERT_TRUE(options.ok());
  EXPECT_EQ(options->listen, "0.0.0.0:6000");
  EXPECT_EQ(options->limits.max_streams, 12);
  EXPECT_EQ(options->data_dir, "./var/topos") << "unset fields keep their defaults";
}

TEST(ServerOptionsTest, BadConfigsNameTheProblem) {
  auto unknown = ParseServerConfig("colour = blue\n");
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.status().message().find("colour"), std::string::npos);
  auto not_number = ParseServerConfig("max_streams = many\n");
  ASSERT_FALSE(not_number.ok());
  EXPECT_NE(not_number.status().message().find("line 1"), std::string::npos);
  topos::v1::ServerConfig negative;
  negative.set_max_streams(-1);
  EXPECT_EQ(ToServerOptions(negative).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(ServerOptionsTest, FlagsUseFieldNamesWithDashes) {
  auto flags = ParseServerFlags({"--listen", "127.0.0.1:0", "--data-dir=/tmp/x", "--config",
                                 "topos.conf", "--max-streams-per-robot", "3"});
  ASSERT_TRUE(flags.ok()) << flags.status();
  EXPECT_EQ(flags->config_file, "topos.conf");
  EXPECT_EQ(flags->config.listen(), "127.0.0.1:0");
  EXPECT_EQ(flags->config.data_dir(), "/tmp/x");
  EXPECT_EQ(flags->config.max_streams_per_robot(), 3);
  EXPECT_EQ(ParseServerFlags({"--bogus", "1"}).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ParseServerFlags({"--listen"}).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ParseServerFlags({"--help"}).status().code(), absl::StatusCode::kNotFound);
}

TEST(ServerOptionsTest, SecurityFlags) {
  auto flags = ParseServerFlags({"--tls-cert", "s.pem", "--allow-insecure", "--tls-key=s.key",
                                 "--tls-client-ca", "ca.pem", "--credentials-file", "c.txt"});
  ASSERT_TRUE(flags.ok()) << flags.status();
  EXPECT_TRUE(flags->config.allow_insecure());
  auto options = ToServerOptions(flags->config);
  ASSERT_TRUE(options.ok()) << options.status();
  EXPECT_EQ(options->tls.cert_file, "s.pem");
  EXPECT_EQ(options->tls.key_file, "s.key");
  EXPECT_EQ(options->tls.client_ca_file, "ca.pem");
  EXPECT_EQ(options->credentials_file, "c.txt");
  EXPECT_TRUE(options->allow_insecure);
  EXPECT_FALSE(ParseServerFlags({"--allow-insecure=false"})->config.allow_insecure());
  EXPECT_TRUE(ParseServerConfig("allow_insecure = yes\n")->allow_insecure());
  EXPECT_FALSE(ParseServerConfig("allow_insecure = maybe\n").ok());
  EXPECT_FALSE(ToServerOptions(*ParseServerConfig("tls_cert = a.pem\n")).ok());
  EXPECT_FALSE(ToServerOptions(*ParseServerConfig("tls_client_ca = ca.pem\n")).ok());
  EXPECT_FALSE(ToServerOptions(topos::v1::ServerConfig()).value().allow_insecure);
}

TEST(ServerOptionsTest, StreamDeadlineFlags) {
  const ServerOptions defaults = ToServerOptions(topos::v1::ServerConfig()).value();
  EXPECT_EQ(defaults.limits.open_session_timeout, absl::Seconds(10));
  EXPECT_EQ(defaults.limits.idle_session_timeout, absl::Seconds(120));
  EXPECT_EQ(defaults.limits.max_unopened_streams, 64);
  auto flags = ParseServerFlags({"--open-session-timeout-ms", "250", "--idle-session-timeout-ms",
                                 "1500", "--max-unopened-streams=3"});
  ASSERT_TRUE(flags.ok()) << flags.status();
  auto options = ToServerOptions(flags->config);
  ASSERT_TRUE(options.ok()) << options.status();
  EXPECT_EQ(options->limits.open_session_timeout, absl::Milliseconds(250));
  EXPECT_EQ(options->limits.idle_session_timeout, absl::Milliseconds(1500));
  EXPECT_EQ(options->limits.max_unopened_streams, 3);
  auto never = ToServerOptions(*ParseServerConfig("idle_session_timeout_ms = -1\n"));
  ASSERT_TRUE(never.ok()) << never.status();
  EXPECT_EQ(never->limits.idle_session_timeout, absl::InfiniteDuration());
  auto bad = ToServerOptions(*ParseServerConfig("idle_session_timeout_ms = -2\n"));
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("idle_session_timeout_ms"), std::string::npos);
  auto negative = ToServerOptions(*ParseServerConfig("open_session_timeout_ms = -5\n"));
  ASSERT_FALSE(negative.ok());
  EXPECT_NE(negative.status().message().find("open_session_timeout_ms"), std::string::npos);
}

TEST(ServerOptionsTest, ImportLimits) {
  const ServerOptions defaults = ToServerOptions(topos::v1::ServerConfig()).value();
  EXPECT_EQ(defaults.limits.max_archive_bytes, int64_t{1} << 30);
  EXPECT_EQ(defaults.limits.max_import_bytes_in_flight, int64_t{1} << 30);
  auto flags =
      ParseServerFlags({"--max-archive-bytes", "5000000", "--max-import-bytes-in-flight=7000000"});
  ASSERT_TRUE(flags.ok()) << flags.status();
  auto options = ToServerOptions(flags->config);
  ASSERT_TRUE(options.ok()) << options.status();
  EXPECT_EQ(options->limits.max_archive_bytes, 5000000);
  EXPECT_EQ(options->limits.max_import_bytes_in_flight, 7000000);
  EXPECT_EQ(defaults.stream_window_bytes, 256 << 10);
  EXPECT_EQ(defaults.grpc_memory_bytes, 0);
  auto adaptive = ToServerOptions(*ParseServerConfig("stream_window_bytes = -1\n"));
  ASSERT_TRUE(adaptive.ok()) << adaptive.status();
  EXPECT_EQ(adaptive->stream_window_bytes, 0);
  EXPECT_FALSE(ToServerOptions(*ParseServerConfig("stream_window_bytes = -2\n")).ok());
  auto negative = ToServerOptions(*ParseServerConfig("max_import_bytes_in_flight = -1\n"));
  ASSERT_FALSE(negative.ok());
  EXPECT_NE(negative.status().message().find("max_import_bytes_in_flight"), std::string::npos);
}

TEST(ServerOptionsTest, RocksDbTuning) {
  const ServerOptions defaults = ToServerOptions(topos::v1::ServerConfig()).value();
  EXPECT_EQ(defaults.rocksdb_write_buffer_bytes, 0);
  EXPECT_EQ(defaults.rocksdb_level0_compaction_trigger, 0);
  auto flags = ParseServerFlags(
      {"--rocksdb-write-buffer-bytes", "65536", "--rocksdb-level0-compaction-trigger=2"});
  ASSERT_TRUE(flags.ok()) << flags.status();
  auto options = ToServerOptions(flags->config);
  ASSERT_TRUE(options.ok()) << options.status();
  EXPECT_EQ(options->rocksdb_write_buffer_bytes, 65536);
  EXPECT_EQ(options->rocksdb_level0_compaction_trigger, 2);
  // Below RocksDB's floor, or negative: refused, naming the field.
  for (const char* config : {"rocksdb_write_buffer_bytes = 4096\n",
                             "rocksdb_write_buffer_bytes = -1\n",
                             "rocksdb_level0_compaction_trigger = -1\n"}) {
    auto refused = ToServerOptions(*ParseServerConfig(config));
    ASSERT_FALSE(refused.ok()) << config;
    EXPECT_EQ(refused.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_NE(refused.status().message().find(std::string(config).substr(0, 20)),
              std::string::npos)
        << refused.status();
  }
}

}  // namespace
}  // namespace topos::server

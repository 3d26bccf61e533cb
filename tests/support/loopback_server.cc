#include "tests/support/loopback_server.h"

#include "grpcpp/grpcpp.h"

namespace topos::testing {

server::ServerOptions LoopbackOptions(const std::string& data_dir) {
  server::ServerOptions options;
  options.listen = "127.0.0.1:0";
  options.data_dir = data_dir;
  options.worker_threads = 2;
  options.max_message_bytes = 1 << 20;
  options.drain_grace_ms = 500;
  options.limits.max_image_pixels = 4 << 20;
  options.limits.session.checkpoint_interval = 4;
  return options;
}

std::unique_ptr<topos::v1::Topos::Stub> Connect(int port) {
  grpc::ChannelArguments args;
  args.SetMaxSendMessageSize(8 << 20);
  auto channel = grpc::CreateCustomChannel("127.0.0.1:" + std::to_string(port),
                                           grpc::InsecureChannelCredentials(), args);
  return topos::v1::Topos::NewStub(channel);
}

void LoopbackServerTest::StartServer(const server::ServerOptions& options) {
  auto server = server::ToposServer::Start(options);
  ASSERT_TRUE(server.ok()) << server.status();
  server_ = *std::move(server);
  stub_ = Connect(server_->port());
}

}  // namespace topos::testing

// topos-health-probe: asks a server's gRPC health service (grpc.health.v1)
// whether it is SERVING. The container image's HEALTHCHECK and the exec
// probe for clusters without native gRPC probes (Kubernetes < 1.24).
//
//   topos-health-probe [--timeout-ms N] [--service NAME]
//                      [--tls-ca CA.pem [--tls-cert C.pem --tls-key K.pem]]
//                      [--token-file F] HOST:PORT
//
// Plaintext by default; with --tls-ca it talks TLS (and mutual TLS with a
// client certificate) through the client library's channel, as topos-client
// does (client/channel_security.h). Health needs no credentials on a secured
// server; a token (--token-file or $TOPOS_TOKEN) is sent when given, for
// proxies that want one. Use the server's certificate name as HOST.
//
// Exit codes: 0 SERVING; 1 the server answered, but not SERVING (draining,
// or an unknown service); 2 bad usage; 3 no answer within the deadline or
// another RPC error (a TLS handshake that fails included). One line on
// stdout says which.
//
// Arguments are parsed with CLI11; --help lists them.
#include <chrono>
#include <iostream>
#include <memory>
#include <string>

#include "CLI/CLI.hpp"
#include "client/channel_security.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "grpcpp/grpcpp.h"

int main(int argc, char** argv) {
  std::string target;
  std::string service;
  int timeout_ms = 2000;
  CLI::App app{
      "topos-health-probe: asks a server's gRPC health service (grpc.health.v1) whether it is "
      "SERVING. Exit 0: SERVING; 1: answered, not SERVING; 2: bad usage; 3: no answer."};
  app.name("topos-health-probe");
  app.add_option("target", target, "the server's HOST:PORT")->required();
  app.add_option("--timeout-ms", timeout_ms, "deadline of the check (default 2000)")
      ->check(CLI::PositiveNumber);
  app.add_option("--service", service, "the service to ask about (default: the whole server)");
  topos::client::ChannelSecurity security;
  app.add_option("--tls-ca", security.tls_ca,
                 "PEM CA that signed the server's certificate: talk TLS (default: plaintext)")
      ->envname("TOPOS_TLS_CA")
      ->check(CLI::ExistingFile);
  app.add_option("--tls-cert", security.tls_cert,
                 "PEM client certificate, for servers that ask for one (mutual TLS)")
      ->check(CLI::ExistingFile);
  app.add_option("--tls-key", security.tls_key, "PEM key of --tls-cert")->check(CLI::ExistingFile);
  app.add_option("--token-file", security.token_file,
                 "file whose first line is a bearer token to send (else $TOPOS_TOKEN)")
      ->check(CLI::ExistingFile);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    std::cout << app.help();
    return 0;
  } catch (const CLI::ParseError& e) {
    std::cerr << "topos-health-probe: " << e.what() << "\nRun with --help for the options.\n";
    return 2;
  }

  absl::StatusOr<std::shared_ptr<grpc::Channel>> channel =
      topos::client::CreateSecureChannel(target, security);
  if (!channel.ok()) {  // half a key pair, an unreadable file, a bad token
    std::cerr << "topos-health-probe: " << channel.status().message()
              << "\nRun with --help for the options.\n";
    return 2;
  }
  auto stub = grpc::health::v1::Health::NewStub(*channel);
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(timeout_ms));
  grpc::health::v1::HealthCheckRequest request;
  request.set_service(service);
  grpc::health::v1::HealthCheckResponse response;
  const grpc::Status status = stub->Check(&context, request, &response);
  if (!status.ok()) {
    std::cout << target << ": " << status.error_code() << " " << status.error_message() << "\n";
    return status.error_code() == grpc::StatusCode::NOT_FOUND ? 1 : 3;
  }
  std::cout << target << ": "
            << grpc::health::v1::HealthCheckResponse::ServingStatus_Name(response.status()) << "\n";
  return response.status() == grpc::health::v1::HealthCheckResponse::SERVING ? 0 : 1;
}

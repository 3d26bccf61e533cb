// topos-health-probe: asks a server's gRPC health service (grpc.health.v1)
// whether it is SERVING. The container image's HEALTHCHECK and the exec
// probe for clusters without native gRPC probes (Kubernetes < 1.24).
//
//   topos-health-probe [--timeout-ms N] [--service NAME] HOST:PORT
//
// Exit codes: 0 SERVING; 1 the server answered, but not SERVING (draining,
// or an unknown service); 2 bad usage; 3 no answer within the deadline or
// another RPC error. One line on stdout says which.
//
// Arguments are parsed with CLI11; --help lists them.
#include <chrono>
#include <iostream>
#include <string>

#include "CLI/CLI.hpp"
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
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    std::cout << app.help();
    return 0;
  } catch (const CLI::ParseError& e) {
    std::cerr << "topos-health-probe: " << e.what() << "\nRun with --help for the options.\n";
    return 2;
  }

  auto stub = grpc::health::v1::Health::NewStub(
      grpc::CreateChannel(target, grpc::InsecureChannelCredentials()));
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

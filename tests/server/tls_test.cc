// TLS and mutual TLS over real gRPC on loopback (server/server_tls.h with
// client/channel_security.h), with a CA and certificates made by openssl
// when the test runs: what is accepted, what is refused, and a certificate
// reload that leaves an open stream alone.
#include "server/server_tls.h"

#include <chrono>
#include <filesystem>
#include <memory>
#include <string>

#include "client/channel_security.h"
#include "gmock/gmock.h"
#include "grpcpp/grpcpp.h"
#include "grpcpp/health_check_service_interface.h"
#include "gtest/gtest.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "tests/support/test_data.h"
#include "topos/v1/topos_service.grpc.pb.h"
#include "tests/support/test_pki.h"

namespace topos::server {
namespace {

using grpc::health::v1::Health;
using grpc::health::v1::HealthCheckRequest;
using grpc::health::v1::HealthCheckResponse;
using ::testing::HasSubstr;
using topos::testing::CertificateRequest;
using topos::testing::IssuedCertificate;
using topos::testing::TestPki;

CertificateRequest ClientRequest(const std::string& subject, int days = 2) {
  CertificateRequest request;
  request.subject = subject;
  request.days = days;
  return request;
}

// A gRPC server whose only service is the default health service, behind
// ServerTls: the TLS layer is what is under test, not Topos's RPCs.
class HealthServer {
 public:
  explicit HealthServer(ServerTls* tls) {
    grpc::EnableDefaultHealthCheckService(true);
    grpc::ServerBuilder builder;
    builder.AddListeningPort("127.0.0.1:0", tls->credentials(), &port_);
    // gRPC needs one service of its own to poll for; every method of this
    // one is UNIMPLEMENTED.
    builder.RegisterService(&unimplemented_);
    server_ = builder.BuildAndStart();
  }
  ~HealthServer() { server_->Shutdown(std::chrono::system_clock::now()); }
  int port() const { return port_; }
  grpc::Server* server() { return server_.get(); }

 private:
  topos::v1::Topos::CallbackService unimplemented_;
  int port_ = 0;
  std::unique_ptr<grpc::Server> server_;
};

class TlsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    absl::StatusOr<TestPki> pki = TestPki::Create(scratch_.path());
    ASSERT_TRUE(pki.ok()) << pki.status();
    pki_ = std::make_unique<TestPki>(*std::move(pki));
    absl::StatusOr<TestPki> other = TestPki::Create(scratch_.path(), "Other CA");
    ASSERT_TRUE(other.ok()) << other.status();
    other_ca_ = std::make_unique<TestPki>(*std::move(other));
    server_cert_ = Issue(*pki_, "server", topos::testing::LocalhostServer());
  }

  IssuedCertificate Issue(const TestPki& pki, const std::string& name,
                          const CertificateRequest& request) {
    absl::StatusOr<IssuedCertificate> issued = pki.Issue(name, request);
    EXPECT_TRUE(issued.ok()) << issued.status();
    return issued.ok() ? *issued : IssuedCertificate{};
  }

  std::unique_ptr<ServerTls> Tls(const IssuedCertificate& cert, const std::string& client_ca) {
    absl::StatusOr<std::unique_ptr<ServerTls>> tls = ServerTls::Create(
        TlsFiles{cert.cert_file.string(), cert.key_file.string(), client_ca});
    EXPECT_TRUE(tls.ok()) << tls.status();
    return tls.ok() ? *std::move(tls) : nullptr;
  }

  // A health check through a fresh channel to `host`:port: its status.
  grpc::Status Check(int port, const client::ChannelSecurity& security,
                     const std::string& host = "localhost") {
    absl::StatusOr<std::shared_ptr<grpc::Channel>> channel =
        client::CreateSecureChannel(host + ":" + std::to_string(port), security);
    if (!channel.ok()) return grpc::Status(grpc::StatusCode::INTERNAL, "no channel");
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
    HealthCheckRequest request;
    HealthCheckResponse response;
    return Health::NewStub(*channel)->Check(&context, request, &response);
  }

  client::ChannelSecurity Trusting(const TestPki& pki) {
    client::ChannelSecurity security;
    security.tls_ca = pki.ca().cert_file.string();
    return security;
  }

  topos::testing::ScratchDir scratch_;
  std::unique_ptr<TestPki> pki_;
  std::unique_ptr<TestPki> other_ca_;
  IssuedCertificate server_cert_;
};

TEST_F(TlsTest, TlsWorksAndTheWrongCaOrPlaintextIsRefused) {
  std::unique_ptr<ServerTls> tls = Tls(server_cert_, "");
  ASSERT_NE(tls, nullptr);
  EXPECT_FALSE(tls->mutual());
  HealthServer server(tls.get());
  ASSERT_NE(server.port(), 0);

  EXPECT_TRUE(Check(server.port(), Trusting(*pki_)).ok());
  EXPECT_TRUE(Check(server.port(), Trusting(*pki_), "127.0.0.1").ok());  // IP SAN
  EXPECT_EQ(Check(server.port(), Trusting(*other_ca_)).error_code(),
            grpc::StatusCode::UNAVAILABLE);
  EXPECT_EQ(Check(server.port(), client::ChannelSecurity{}).error_code(),
            grpc::StatusCode::UNAVAILABLE);
}

TEST_F(TlsTest, WrongHostIsRefused) {
  CertificateRequest elsewhere;
  elsewhere.subject = "/CN=topos.example.net";
  elsewhere.alt_names = {"DNS:topos.example.net"};
  std::unique_ptr<ServerTls> tls = Tls(Issue(*pki_, "elsewhere", elsewhere), "");
  ASSERT_NE(tls, nullptr);
  HealthServer server(tls.get());
  EXPECT_EQ(Check(server.port(), Trusting(*pki_)).error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_EQ(Check(server.port(), Trusting(*pki_), "127.0.0.1").error_code(),
            grpc::StatusCode::UNAVAILABLE);
}

TEST_F(TlsTest, ExpiredServerCertificatesAreRefusedByServerAndClient) {
  CertificateRequest expired = topos::testing::LocalhostServer();
  expired.days = -1;
  const IssuedCertificate old = Issue(*pki_, "expired", expired);
  // topos-server will not start with it...
  absl::StatusOr<std::unique_ptr<ServerTls>> refused =
      ServerTls::Create(TlsFiles{old.cert_file.string(), old.key_file.string(), ""});
  ASSERT_FALSE(refused.ok());
  EXPECT_THAT(refused.status().message(), HasSubstr("expired"));
  // ...and a client refuses a server that serves one anyway.
  grpc::SslServerCredentialsOptions options;
  options.pem_key_cert_pairs.push_back({old.key_pem, old.cert_pem});
  grpc::ServerBuilder builder;
  int port = 0;
  builder.AddListeningPort("127.0.0.1:0", grpc::SslServerCredentials(options), &port);
  topos::v1::Topos::CallbackService unimplemented;
  builder.RegisterService(&unimplemented);
  grpc::EnableDefaultHealthCheckService(true);
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  ASSERT_NE(port, 0);
  EXPECT_EQ(Check(port, Trusting(*pki_)).error_code(), grpc::StatusCode::UNAVAILABLE);
  server->Shutdown(std::chrono::system_clock::now());
}

TEST_F(TlsTest, BadFilesAreRefusedWithoutQuotingThem) {
  const IssuedCertificate other = Issue(*pki_, "other", topos::testing::LocalhostServer());
  absl::StatusOr<std::unique_ptr<ServerTls>> mismatched = ServerTls::Create(
      TlsFiles{server_cert_.cert_file.string(), other.key_file.string(), ""});
  ASSERT_FALSE(mismatched.ok());
  EXPECT_EQ(mismatched.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(mismatched.status().message(), HasSubstr("is not the key of"));
  EXPECT_THAT(mismatched.status().message(), ::testing::Not(HasSubstr("PRIVATE KEY")));
  EXPECT_EQ(ServerTls::Create(TlsFiles{"/nonexistent.pem", server_cert_.key_file.string(), ""})
                .status()
                .code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(ServerTls::Create(TlsFiles{server_cert_.key_file.string(),
                                       server_cert_.key_file.string(), ""})
                .status()
                .code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ServerTls::Create(TlsFiles{server_cert_.cert_file.string(),
                                       server_cert_.key_file.string(),
                                       server_cert_.key_file.string()})
                .status()
                .code(),
            absl::StatusCode::kInvalidArgument);
}

TEST_F(TlsTest, MutualTlsNeedsAClientCertificateFromTheClientCa) {
  std::unique_ptr<ServerTls> tls = Tls(server_cert_, pki_->ca().cert_file.string());
  ASSERT_NE(tls, nullptr);
  EXPECT_TRUE(tls->mutual());
  HealthServer server(tls.get());

  // No client certificate.
  EXPECT_EQ(Check(server.port(), Trusting(*pki_)).error_code(), grpc::StatusCode::UNAVAILABLE);
  // A certificate from another CA.
  const IssuedCertificate stranger =
      Issue(*other_ca_, "stranger", ClientRequest("/CN=robot-7"));
  client::ChannelSecurity with_stranger = Trusting(*pki_);
  with_stranger.tls_cert = stranger.cert_file.string();
  with_stranger.tls_key = stranger.key_file.string();
  EXPECT_EQ(Check(server.port(), with_stranger).error_code(), grpc::StatusCode::UNAVAILABLE);
  // An expired certificate from the right CA.
  const IssuedCertificate expired =
      Issue(*pki_, "robot-expired", ClientRequest("/CN=robot-7", -1));
  client::ChannelSecurity with_expired = Trusting(*pki_);
  with_expired.tls_cert = expired.cert_file.string();
  with_expired.tls_key = expired.key_file.string();
  EXPECT_EQ(Check(server.port(), with_expired).error_code(), grpc::StatusCode::UNAVAILABLE);
  // The right one.
  const IssuedCertificate robot = Issue(*pki_, "robot", ClientRequest("/O=Fleet/CN=robot-7"));
  client::ChannelSecurity with_robot = Trusting(*pki_);
  with_robot.tls_cert = robot.cert_file.string();
  with_robot.tls_key = robot.key_file.string();
  EXPECT_TRUE(Check(server.port(), with_robot).ok());
  // Half a key pair is a usage error, not a silent plaintext fallback.
  with_robot.tls_key.clear();
  EXPECT_FALSE(client::ChannelCredentialsFor(with_robot).ok());
}

TEST_F(TlsTest, ReloadServesNewCertificatesAndLeavesOpenStreamsAlone) {
  const std::filesystem::path cert = scratch_.path() / "live.pem";
  const std::filesystem::path key = scratch_.path() / "live.key";
  std::filesystem::copy_file(server_cert_.cert_file, cert);
  std::filesystem::copy_file(server_cert_.key_file, key);
  absl::StatusOr<std::unique_ptr<ServerTls>> tls =
      ServerTls::Create(TlsFiles{cert.string(), key.string(), ""});
  ASSERT_TRUE(tls.ok()) << tls.status();
  HealthServer server(tls->get());
  ASSERT_TRUE(Check(server.port(), Trusting(*pki_)).ok());

  // A Watch stream opened under the first certificate.
  absl::StatusOr<std::shared_ptr<grpc::Channel>> channel = client::CreateSecureChannel(
      "localhost:" + std::to_string(server.port()), Trusting(*pki_));
  ASSERT_TRUE(channel.ok());
  auto stub = Health::NewStub(*channel);
  grpc::ClientContext watch_context;
  HealthCheckRequest request;
  auto watch = stub->Watch(&watch_context, request);
  HealthCheckResponse update;
  ASSERT_TRUE(watch->Read(&update));
  EXPECT_EQ(update.status(), HealthCheckResponse::SERVING);

  // A bad set is refused and changes nothing.
  std::filesystem::copy_file(server_cert_.cert_file, key,
                             std::filesystem::copy_options::overwrite_existing);
  EXPECT_FALSE((*tls)->Reload().ok());
  EXPECT_TRUE(Check(server.port(), Trusting(*pki_)).ok());

  // The other CA's certificate, reloaded: new connections need that CA.
  const IssuedCertificate next = Issue(*other_ca_, "next", topos::testing::LocalhostServer());
  std::filesystem::copy_file(next.cert_file, cert,
                             std::filesystem::copy_options::overwrite_existing);
  std::filesystem::copy_file(next.key_file, key, std::filesystem::copy_options::overwrite_existing);
  ASSERT_TRUE((*tls)->Reload().ok());
  EXPECT_TRUE(Check(server.port(), Trusting(*other_ca_)).ok());
  EXPECT_EQ(Check(server.port(), Trusting(*pki_)).error_code(), grpc::StatusCode::UNAVAILABLE);
  EXPECT_EQ((*tls)->generations_served(), 2);

  // The stream opened before the reload still delivers.
  server.server()->GetHealthCheckService()->SetServingStatus(false);
  ASSERT_TRUE(watch->Read(&update));
  EXPECT_EQ(update.status(), HealthCheckResponse::NOT_SERVING);
  watch_context.TryCancel();
  watch->Finish();
}

}  // namespace
}  // namespace topos::server

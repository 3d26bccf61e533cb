// Authentication and authorisation decisions (server/access_control.h), the
// credentials reload with its stream re-checks, and where the server may
// listen (server/exposure.h). The same decisions over real TLS, RPC by RPC,
// are in rpc_access_test.cc.
#include "server/access_control.h"

#include <fstream>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "server/exposure.h"
#include "tests/support/test_data.h"

namespace topos::server {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

std::string Principal(const std::string& name, const NewToken& token, const std::string& grants) {
  return absl::StrCat("principal { name: \"", name, "\" token { id: \"", token.hash.id(),
                      "\" salt: \"", token.hash.salt(), "\" sha256: \"", token.hash.sha256(),
                      "\" } ", grants, " }\n");
}

class AccessControlTest : public ::testing::Test {
 protected:
  void SetUp() override {
    reader_ = *MakeToken("reader");
    robot_ = *MakeToken("robot");
    path_ = (scratch_.path() / "credentials.textproto").string();
    Write(Principal("reader", reader_, "grant { maps: \"*\" role: ROLE_READ }") +
          Principal("robot-7", robot_, "grant { maps: \"warehouse-*\" role: ROLE_NAVIGATE }") +
          "principal { name: \"cam\" certificate_subject: \"CN=cam,O=Fleet\" "
          "grant { maps: \"lab\" role: ROLE_ADMIN } }\n");
    absl::StatusOr<std::unique_ptr<AccessControl>> access = AccessControl::Create(path_);
    ASSERT_TRUE(access.ok()) << access.status();
    access_ = *std::move(access);
  }

  void Write(const std::string& text) { std::ofstream(path_, std::ios::trunc) << text; }

  static CallerCredentials Token(const std::string& token) {
    CallerCredentials c;
    c.token = token;
    return c;
  }

  absl::Status Decide(const CallerCredentials& credentials, const std::string& map, Role role) {
    absl::StatusOr<Caller> caller = access_->Authenticate(credentials);
    if (!caller.ok()) return caller.status();
    return AccessControl::Authorize(*caller, map, role);
  }

  topos::testing::ScratchDir scratch_;
  std::string path_;
  NewToken reader_, robot_;
  std::unique_ptr<AccessControl> access_;
};

TEST_F(AccessControlTest, CallersAreWhoTheirTokenOrCertificateSays) {
  EXPECT_FALSE(access_->open());
  EXPECT_EQ(access_->Authenticate(Token(robot_.token))->name, "robot-7");
  CallerCredentials cert;
  cert.certificate_subject = "CN=cam,O=Fleet";
  EXPECT_EQ(access_->Authenticate(cert)->name, "cam");

  // Nothing, a wrong token, a malformed header: UNAUTHENTICATED, in the same
  // words, and the words never echo the token.
  const std::string wrong = robot_.token.substr(0, robot_.token.size() - 1) + "x";
  CallerCredentials malformed;
  malformed.malformed = true;
  CallerCredentials wrong_token_known_cert = Token(wrong);
  wrong_token_known_cert.certificate_subject = "CN=cam,O=Fleet";
  CallerCredentials unknown_cert;
  unknown_cert.certificate_subject = "CN=someone";
  std::string message;
  for (const CallerCredentials& c :
       {CallerCredentials{}, Token(wrong), malformed, wrong_token_known_cert, unknown_cert}) {
    absl::StatusOr<Caller> caller = access_->Authenticate(c);
    ASSERT_FALSE(caller.ok());
    EXPECT_EQ(caller.status().code(), absl::StatusCode::kUnauthenticated);
    EXPECT_THAT(caller.status().message(), Not(HasSubstr(wrong.substr(3))));
    if (message.empty()) message = std::string(caller.status().message());
    EXPECT_EQ(caller.status().message(), message);
  }
}

TEST_F(AccessControlTest, PermissionDeniedNamesTheMapAndRoleOnly) {
  EXPECT_TRUE(Decide(Token(reader_.token), "anything", Role::ROLE_READ).ok());
  EXPECT_TRUE(Decide(Token(robot_.token), "warehouse-3", Role::ROLE_NAVIGATE).ok());
  absl::Status denied = Decide(Token(robot_.token), "lab", Role::ROLE_READ);
  EXPECT_EQ(denied.code(), absl::StatusCode::kPermissionDenied);
  EXPECT_EQ(denied.message(), "'robot-7' needs role 'read' on maps/lab");
  denied = Decide(Token(reader_.token), "warehouse-3", Role::ROLE_NAVIGATE);
  EXPECT_EQ(denied.message(), "'reader' needs role 'navigate' on maps/warehouse-3");
  EXPECT_EQ(Decide(Token(robot_.token), "warehouse-3", Role::ROLE_ADMIN).code(),
            absl::StatusCode::kPermissionDenied);
}

TEST_F(AccessControlTest, WithoutAFileEveryoneIsAnAnonymousAdmin) {
  absl::StatusOr<std::unique_ptr<AccessControl>> open = AccessControl::Create("");
  ASSERT_TRUE(open.ok());
  EXPECT_TRUE((*open)->open());
  absl::StatusOr<Caller> caller = (*open)->Authenticate(CallerCredentials{});
  ASSERT_TRUE(caller.ok());
  EXPECT_EQ(caller->name, "anonymous");
  EXPECT_TRUE(AccessControl::Authorize(*caller, "any", Role::ROLE_ADMIN).ok());
  EXPECT_TRUE((*open)->Reload().ok());
  EXPECT_EQ(AccessControl::Create("/nonexistent").status().code(), absl::StatusCode::kNotFound);
}

TEST_F(AccessControlTest, ReloadRevokesStreamsThatLostAccessAndOnlyThose) {
  std::vector<std::string> revoked;
  auto on = [&revoked](std::string who) {
    return [&revoked, who](absl::Status s) { revoked.push_back(absl::StrCat(who, ": ", s.ToString())); };
  };
  auto robot_stream = access_->Register(Token(robot_.token), "warehouse-1", Role::ROLE_NAVIGATE,
                                        on("robot"));
  ASSERT_TRUE(robot_stream.ok()) << robot_stream.status();
  auto reader_stream =
      access_->Register(Token(reader_.token), "warehouse-1", Role::ROLE_READ, on("reader"));
  ASSERT_TRUE(reader_stream.ok()) << reader_stream.status();
  {
    auto gone = access_->Register(Token(reader_.token), "x", Role::ROLE_READ, on("gone"));
    ASSERT_TRUE(gone.ok());
    EXPECT_EQ(access_->registrations(), 3);
  }
  EXPECT_EQ(access_->registrations(), 2);
  // A stream that may not open is not registered.
  EXPECT_EQ(access_->Register(Token(reader_.token), "warehouse-1", Role::ROLE_NAVIGATE, on("no"))
                .status()
                .code(),
            absl::StatusCode::kPermissionDenied);
  EXPECT_EQ(access_->Register(CallerCredentials{}, "warehouse-1", Role::ROLE_READ, on("no"))
                .status()
                .code(),
            absl::StatusCode::kUnauthenticated);
  EXPECT_EQ(access_->registrations(), 2);

  // A broken file is refused and changes nothing.
  Write("principal { oops");
  EXPECT_EQ(access_->Reload().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(revoked.empty());
  EXPECT_TRUE(Decide(Token(robot_.token), "warehouse-1", Role::ROLE_NAVIGATE).ok());

  // robot-7 drops to read: its Navigate stream ends; the reader's stays.
  Write(Principal("reader", reader_, "grant { maps: \"*\" role: ROLE_READ }") +
        Principal("robot-7", robot_, "grant { maps: \"warehouse-*\" role: ROLE_READ }"));
  ASSERT_TRUE(access_->Reload().ok());
  ASSERT_EQ(revoked.size(), 1u);
  EXPECT_THAT(revoked[0], HasSubstr("robot: PERMISSION_DENIED: access withdrawn"));
  EXPECT_THAT(revoked[0], HasSubstr("needs role 'navigate' on maps/warehouse-1"));

  // The reader's token is removed: UNAUTHENTICATED; robot is told only once.
  Write(Principal("robot-7", robot_, "grant { maps: \"warehouse-*\" role: ROLE_READ }"));
  ASSERT_TRUE(access_->Reload().ok());
  ASSERT_EQ(revoked.size(), 2u);
  EXPECT_THAT(revoked[1], HasSubstr("reader: UNAUTHENTICATED"));
  EXPECT_EQ(Decide(Token(reader_.token), "warehouse-1", Role::ROLE_READ).code(),
            absl::StatusCode::kUnauthenticated);
}

TEST(ExposureTest, LoopbackAddresses) {
  for (const char* a : {"127.0.0.1:50051", "127.8.9.1:1", "localhost:0", "[::1]:50051",
                        "unix:/run/topos.sock", "ipv4:127.0.0.1:5", "[::ffff:127.0.0.1]:1"}) {
    EXPECT_TRUE(IsLoopbackAddress(a)) << a;
  }
  for (const char* a : {"0.0.0.0:50051", "[::]:50051", ":50051", "10.0.0.5:50051",
                        "topos.example.net:443", "128.0.0.1:1", "localhost.evil.net:1"}) {
    EXPECT_FALSE(IsLoopbackAddress(a)) << a;
  }
}

TEST(ExposureTest, NetworkAddressesNeedTlsAndCredentialsOrAllowInsecure) {
  const SecuritySettings none;
  EXPECT_TRUE(CheckExposure("127.0.0.1:0", none).ok());
  EXPECT_THAT((*CheckExposure("127.0.0.1:0", none))[0], HasSubstr("access is open"));

  absl::StatusOr<std::vector<std::string>> refused = CheckExposure("0.0.0.0:50051", none);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(refused.status().message(), HasSubstr("--allow-insecure"));

  SecuritySettings tls_only{.tls = true};
  EXPECT_THAT(CheckExposure("0.0.0.0:50051", tls_only).status().message(),
              HasSubstr("refusing open access"));
  SecuritySettings tls_and_file{.tls = true, .credentials_file = true};
  ASSERT_TRUE(CheckExposure("0.0.0.0:50051", tls_and_file).ok());
  EXPECT_TRUE(CheckExposure("0.0.0.0:50051", tls_and_file)->empty());
  SecuritySettings mtls{.tls = true, .mutual_tls = true};
  ASSERT_TRUE(CheckExposure("0.0.0.0:50051", mtls).ok());
  EXPECT_THAT((*CheckExposure("0.0.0.0:50051", mtls))[0], HasSubstr("every client"));

  SecuritySettings insecure{.allow_insecure = true};
  absl::StatusOr<std::vector<std::string>> allowed = CheckExposure("0.0.0.0:50051", insecure);
  ASSERT_TRUE(allowed.ok());
  ASSERT_EQ(allowed->size(), 2u);
  EXPECT_THAT((*allowed)[0], HasSubstr("plaintext"));
  EXPECT_THAT((*allowed)[0], HasSubstr("--allow-insecure"));
}

}  // namespace
}  // namespace topos::server

// Who may do what, end to end: a real topos-server with TLS and a
// credentials file, real gRPC clients (client/channel_security.h), every RPC
// called by {no credentials, a wrong token, a reader, a navigator, an admin}
// and the status code each gets; ListMaps lists only readable maps; an
// unreadable map that exists looks exactly like one that does not; a
// credentials reload ends the streams of callers who lost access; an mTLS
// client certificate is a principal too.
#include <array>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_replace.h"
#include "client/channel_security.h"
#include "gmock/gmock.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "server/credentials.h"
#include "server/topos_server.h"
#include "tests/server/navigate_test_util.h"
#include "tests/support/test_data.h"
#include "tests/support/test_pki.h"

namespace topos::testing {
namespace {

using grpc::StatusCode;
using ::testing::HasSubstr;
using topos::v1::Topos;

constexpr StatusCode kOk = StatusCode::OK;
constexpr StatusCode kUnauth = StatusCode::UNAUTHENTICATED;
constexpr StatusCode kDenied = StatusCode::PERMISSION_DENIED;
// A live WatchMap never ends by itself: the matrix gives it a short
// deadline, so "allowed" shows as DEADLINE_EXCEEDED (a refused watch ends at
// once with its code).
constexpr StatusCode kLive = StatusCode::DEADLINE_EXCEEDED;

enum Who { kNobody, kWrongToken, kReader, kNavigator, kAdmin, kWhoCount };
constexpr std::array<const char*, kWhoCount> kWhoNames = {"nobody", "wrong-token", "reader",
                                                           "navigator", "admin"};

std::string PrincipalText(const std::string& name, const server::NewToken& token,
                          const std::string& grants) {
  return absl::StrCat("principal { name: \"", name, "\" token { id: \"", token.hash.id(),
                      "\" salt: \"", token.hash.salt(), "\" sha256: \"", token.hash.sha256(),
                      "\" } ", grants, " }\n");
}

class AccessMatrixTest : public ::testing::Test {
 protected:
  void SetUp() override {
    absl::StatusOr<TestPki> pki = TestPki::Create(dir_.path());
    ASSERT_TRUE(pki.ok()) << pki.status();
    pki_ = std::make_unique<TestPki>(*std::move(pki));
    absl::StatusOr<IssuedCertificate> server_cert = pki_->Issue("server", LocalhostServer());
    ASSERT_TRUE(server_cert.ok()) << server_cert.status();
    server_cert_ = *server_cert;
    reader_ = *server::MakeToken("reader");
    navigator_ = *server::MakeToken("navigator");
    admin_ = *server::MakeToken("admin");
    credentials_file_ = (dir_.path() / "credentials.textproto").string();
    WriteCredentials(PrincipalText("reader", reader_, R"(grant { maps: "site-*" role: ROLE_READ })") +
                     PrincipalText("navigator", navigator_,
                                   R"(grant { maps: "site-*" role: ROLE_NAVIGATE })") +
                     PrincipalText("admin", admin_, R"(grant { maps: "*" role: ROLE_ADMIN })") +
                     R"(principal { name: "cam" certificate_subject: "CN=cam,O=Fleet" )"
                     R"(grant { maps: "site-*" role: ROLE_NAVIGATE } })");
  }

  void StartServer(bool mutual_tls = false) {
    server::ServerOptions options = LoopbackOptions((dir_.path() / "db").string());
    options.tls.cert_file = server_cert_.cert_file.string();
    options.tls.key_file = server_cert_.key_file.string();
    if (mutual_tls) options.tls.client_ca_file = pki_->ca().cert_file.string();
    options.credentials_file = credentials_file_;
    auto server = server::ToposServer::Start(options);
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = *std::move(server);
  }

  void WriteCredentials(const std::string& text) {
    std::ofstream(credentials_file_, std::ios::trunc) << text;
  }

  std::unique_ptr<Topos::Stub> StubFor(client::ChannelSecurity security) {
    security.tls_ca = pki_->ca().cert_file.string();
    grpc::ChannelArguments args;
    args.SetMaxSendMessageSize(8 << 20);
    auto channel = client::CreateSecureChannel(absl::StrCat("127.0.0.1:", server_->port()),
                                               security, args);
    EXPECT_TRUE(channel.ok()) << channel.status();
    return channel.ok() ? Topos::NewStub(*channel) : nullptr;
  }

  std::unique_ptr<Topos::Stub> StubAs(Who who) {
    client::ChannelSecurity security;
    switch (who) {
      case kNobody:
        break;
      case kWrongToken:
        // The reader's token id with another secret.
        security.token = absl::StrCat(reader_.hash.id(), ".", navigator_.token.substr(
                                                                    navigator_.token.find('.') + 1));
        break;
      case kReader:
        security.token = reader_.token;
        break;
      case kNavigator:
        security.token = navigator_.token;
        break;
      case kAdmin:
      case kWhoCount:
        security.token = admin_.token;
        break;
    }
    return StubFor(security);
  }

  // What an admin's ExportMap of `map` streams, as ImportMap requests.
  std::vector<topos::v1::ImportMapRequest> ArchiveOf(const std::string& map) {
    auto admin = StubAs(kAdmin);
    grpc::ClientContext context;
    topos::v1::ExportMapRequest request;
    request.set_name(absl::StrCat("maps/", map));
    auto reader = admin->ExportMap(&context, request);
    std::vector<topos::v1::ImportMapRequest> out(1);
    topos::v1::MapArchiveChunk chunk;
    while (reader->Read(&chunk)) *out.emplace_back().mutable_chunk() = chunk;
    EXPECT_TRUE(reader->Finish().ok());
    return out;
  }

  ScratchDir dir_;
  std::unique_ptr<TestPki> pki_;
  IssuedCertificate server_cert_;
  server::NewToken reader_, navigator_, admin_;
  std::string credentials_file_;
  std::unique_ptr<server::ToposServer> server_;
};

// ---- One call of each RPC, returning its status -----------------------------

grpc::Status GetMap(Topos::Stub* stub, const std::string& map) {
  grpc::ClientContext context;
  topos::v1::GetMapRequest request;
  request.set_name(absl::StrCat("maps/", map));
  topos::v1::Map response;
  return stub->GetMap(&context, request, &response);
}

grpc::Status CreateMap(Topos::Stub* stub, const std::string& map) {
  grpc::ClientContext context;
  topos::v1::CreateMapRequest request;
  request.set_map_id(map);
  topos::v1::Map response;
  return stub->CreateMap(&context, request, &response);
}

grpc::Status DeleteMap(Topos::Stub* stub, const std::string& map) {
  grpc::ClientContext context;
  topos::v1::DeleteMapRequest request;
  request.set_name(absl::StrCat("maps/", map));
  topos::v1::DeleteMapResponse response;
  return stub->DeleteMap(&context, request, &response);
}

grpc::Status SetMapState(Topos::Stub* stub, const std::string& map) {
  grpc::ClientContext context;
  topos::v1::SetMapStateRequest request;
  request.set_name(absl::StrCat("maps/", map));
  request.set_state(topos::v1::MAP_STATE_ACTIVE);
  topos::v1::Map response;
  return stub->SetMapState(&context, request, &response);
}

grpc::Status ListMaps(Topos::Stub* stub, std::vector<std::string>* names = nullptr,
                      int page_size = 0) {
  std::string token;
  do {
    grpc::ClientContext context;
    topos::v1::ListMapsRequest request;
    request.set_page_size(page_size);
    request.set_page_token(token);
    topos::v1::ListMapsResponse response;
    grpc::Status status = stub->ListMaps(&context, request, &response);
    if (!status.ok()) return status;
    for (const auto& map : response.maps()) {
      if (names != nullptr) names->push_back(map.name());
    }
    token = response.next_page_token();
  } while (!token.empty());
  return grpc::Status::OK;
}

grpc::Status ListPlaces(Topos::Stub* stub, const std::string& map) {
  grpc::ClientContext context;
  topos::v1::ListPlacesRequest request;
  request.set_parent(absl::StrCat("maps/", map));
  topos::v1::ListPlacesResponse response;
  return stub->ListPlaces(&context, request, &response);
}

grpc::Status GetPlace(Topos::Stub* stub, const std::string& map) {
  grpc::ClientContext context;
  topos::v1::GetPlaceRequest request;
  request.set_name(absl::StrCat("maps/", map, "/places/1"));
  topos::v1::Place response;
  return stub->GetPlace(&context, request, &response);
}

grpc::Status Recognize(Topos::Stub* stub, const std::string& map, uint64_t fingerprint) {
  grpc::ClientContext context;
  topos::v1::RecognizeRequest request;
  request.set_map(absl::StrCat("maps/", map));
  for (const auto& frame : SyntheticRun({1}, 4, 0, fingerprint)) *request.add_frames() = frame;
  topos::v1::RecognizeResponse response;
  return stub->Recognize(&context, request, &response);
}

grpc::Status Navigate(Topos::Stub* stub, const std::string& map, const std::string& robot) {
  return RunSession(stub, OpenFor(absl::StrCat("maps/", map), robot), {}).status;
}

grpc::Status WatchMap(Topos::Stub* stub, const std::string& map) {
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(1500));
  topos::v1::WatchMapRequest request;
  request.set_map(absl::StrCat("maps/", map));
  auto reader = stub->WatchMap(&context, request);
  topos::v1::NavigateEvent event;
  while (reader->Read(&event)) {
  }
  return reader->Finish();
}

grpc::Status ExportMap(Topos::Stub* stub, const std::string& map) {
  grpc::ClientContext context;
  topos::v1::ExportMapRequest request;
  request.set_name(absl::StrCat("maps/", map));
  auto reader = stub->ExportMap(&context, request);
  topos::v1::MapArchiveChunk chunk;
  int chunks = 0;
  while (reader->Read(&chunk)) ++chunks;
  grpc::Status status = reader->Finish();
  if (status.ok() && chunks < 2) return grpc::Status(StatusCode::INTERNAL, "archive too short");
  return status;
}

grpc::Status ImportMap(Topos::Stub* stub, const std::string& map,
                       std::vector<topos::v1::ImportMapRequest> archive) {
  grpc::ClientContext context;
  topos::v1::Map response;
  auto writer = stub->ImportMap(&context, &response);
  archive[0].mutable_target()->set_map_id(map);
  for (const auto& request : archive) {
    if (!writer->Write(request)) break;
  }
  writer->WritesDone();
  return writer->Finish();
}

// ---- The matrix -------------------------------------------------------------

TEST_F(AccessMatrixTest, EveryRpcByEveryKindOfCallerOverTls) {
  StartServer();
  auto admin = StubAs(kAdmin);
  const topos::v1::Map site = CreateTestMap(admin.get(), "site-a");
  const uint64_t fingerprint = site.descriptor_fingerprint();
  for (int who = 0; who < kWhoCount; ++who) {
    ASSERT_TRUE(CreateMap(admin.get(), absl::StrCat("site-del-", who)).ok());
  }
  const std::vector<topos::v1::ImportMapRequest> archive = ArchiveOf("site-a");

  struct Row {
    const char* rpc;
    std::function<grpc::Status(Topos::Stub*, int who)> call;
    std::array<StatusCode, kWhoCount> expected;  // nobody, wrong token, reader, navigator, admin
  };
  const std::vector<Row> rows = {
      {"CreateMap", [](Topos::Stub* s, int who) { return CreateMap(s, absl::StrCat("site-new-", who)); },
       {kUnauth, kUnauth, kDenied, kDenied, kOk}},
      {"GetMap", [](Topos::Stub* s, int) { return GetMap(s, "site-a"); },
       {kUnauth, kUnauth, kOk, kOk, kOk}},
      {"ListMaps", [](Topos::Stub* s, int) { return ListMaps(s); },
       {kUnauth, kUnauth, kOk, kOk, kOk}},
      {"DeleteMap", [](Topos::Stub* s, int who) { return DeleteMap(s, absl::StrCat("site-del-", who)); },
       {kUnauth, kUnauth, kDenied, kDenied, kOk}},
      // Setting the state it has: allowed callers change nothing.
      {"SetMapState", [](Topos::Stub* s, int) { return SetMapState(s, "site-a"); },
       {kUnauth, kUnauth, kDenied, kDenied, kOk}},
      {"Navigate",
       [](Topos::Stub* s, int who) { return Navigate(s, "site-a", absl::StrCat("robot-", who)); },
       {kUnauth, kUnauth, kDenied, kOk, kOk}},
      {"Recognize", [fingerprint](Topos::Stub* s, int) { return Recognize(s, "site-a", fingerprint); },
       {kUnauth, kUnauth, kOk, kOk, kOk}},
      {"ListPlaces", [](Topos::Stub* s, int) { return ListPlaces(s, "site-a"); },
       {kUnauth, kUnauth, kOk, kOk, kOk}},
      // Allowed callers reach the map, which has no place 1.
      {"GetPlace", [](Topos::Stub* s, int) { return GetPlace(s, "site-a"); },
       {kUnauth, kUnauth, StatusCode::NOT_FOUND, StatusCode::NOT_FOUND, StatusCode::NOT_FOUND}},
      {"WatchMap", [](Topos::Stub* s, int) { return WatchMap(s, "site-a"); },
       {kUnauth, kUnauth, kLive, kLive, kLive}},
      {"ExportMap", [](Topos::Stub* s, int) { return ExportMap(s, "site-a"); },
       {kUnauth, kUnauth, kOk, kOk, kOk}},
      {"ImportMap",
       [&archive](Topos::Stub* s, int who) {
         return ImportMap(s, absl::StrCat("site-imp-", who), archive);
       },
       {kUnauth, kUnauth, kDenied, kDenied, kOk}},
  };
  for (int who = 0; who < kWhoCount; ++who) {
    auto stub = StubAs(static_cast<Who>(who));
    for (const Row& row : rows) {
      const grpc::Status status = row.call(stub.get(), who);
      EXPECT_EQ(status.error_code(), row.expected[who])
          << row.rpc << " by " << kWhoNames[who] << ": " << status.error_message();
      if (status.error_code() == kDenied) {
        // Names the role needed and the map, and nothing about the token.
        EXPECT_THAT(status.error_message(), HasSubstr("needs role")) << row.rpc;
        EXPECT_THAT(status.error_message(), HasSubstr("on maps/site-")) << row.rpc;
      }
      for (const auto* token : {&reader_.token, &navigator_.token, &admin_.token}) {
        EXPECT_THAT(status.error_message(), ::testing::Not(HasSubstr(token->substr(
                                                token->find('.') + 1))));
      }
    }
  }
  // What the admin did happened; what the others were refused did not.
  EXPECT_TRUE(GetMap(admin.get(), absl::StrCat("site-new-", kAdmin)).ok());
  EXPECT_TRUE(GetMap(admin.get(), absl::StrCat("site-imp-", kAdmin)).ok());
  EXPECT_EQ(GetMap(admin.get(), absl::StrCat("site-del-", kAdmin)).error_code(),
            StatusCode::NOT_FOUND);
  for (int who : {kNobody, kWrongToken, kReader, kNavigator}) {
    EXPECT_EQ(GetMap(admin.get(), absl::StrCat("site-new-", who)).error_code(),
              StatusCode::NOT_FOUND);
    EXPECT_EQ(GetMap(admin.get(), absl::StrCat("site-imp-", who)).error_code(),
              StatusCode::NOT_FOUND);
    EXPECT_TRUE(GetMap(admin.get(), absl::StrCat("site-del-", who)).ok());
  }
}

TEST_F(AccessMatrixTest, UnreadableMapsAreInvisible) {
  StartServer();
  auto admin = StubAs(kAdmin);
  for (const char* id : {"alpha", "site-a", "lab", "site-b", "site-c", "zeta"}) {
    CreateTestMap(admin.get(), id);
  }
  // ListMaps lists only what the caller may read, page by page, and the
  // page tokens never name an unreadable map.
  auto reader = StubAs(kReader);
  for (int page_size : {0, 1, 2}) {
    std::vector<std::string> names;
    ASSERT_TRUE(ListMaps(reader.get(), &names, page_size).ok());
    EXPECT_THAT(names, ::testing::ElementsAre("maps/site-a", "maps/site-b", "maps/site-c"))
        << "page_size " << page_size;
  }
  {
    grpc::ClientContext context;
    topos::v1::ListMapsRequest request;
    request.set_page_size(1);
    request.set_page_token("m:alpha");  // an unreadable map's name as a token
    topos::v1::ListMapsResponse response;
    ASSERT_TRUE(reader->ListMaps(&context, request, &response).ok());
    ASSERT_EQ(response.maps_size(), 1);
    EXPECT_EQ(response.maps(0).name(), "maps/site-a");
    EXPECT_EQ(response.next_page_token(), "m:site-a");
  }
  std::vector<std::string> all;
  ASSERT_TRUE(ListMaps(admin.get(), &all, 4).ok());
  EXPECT_EQ(all.size(), 6u);

  // "lab" exists, "ghost" does not: a reader cannot tell them apart.
  const uint64_t fingerprint = CreateTestMap(admin.get(), "site-z").descriptor_fingerprint();
  auto navigator = StubAs(kNavigator);
  const std::vector<std::pair<const char*, std::function<grpc::Status(const std::string&)>>> calls =
      {{"GetMap", [&](const std::string& m) { return GetMap(reader.get(), m); }},
       {"ListPlaces", [&](const std::string& m) { return ListPlaces(reader.get(), m); }},
       {"GetPlace", [&](const std::string& m) { return GetPlace(reader.get(), m); }},
       {"Recognize", [&](const std::string& m) { return Recognize(reader.get(), m, fingerprint); }},
       {"WatchMap", [&](const std::string& m) { return WatchMap(reader.get(), m); }},
       {"ExportMap", [&](const std::string& m) { return ExportMap(reader.get(), m); }},
       {"DeleteMap", [&](const std::string& m) { return DeleteMap(reader.get(), m); }},
       {"CreateMap", [&](const std::string& m) { return CreateMap(navigator.get(), m); }},
       {"Navigate", [&](const std::string& m) { return Navigate(navigator.get(), m, "r1"); }}};
  for (const auto& [rpc, call] : calls) {
    const grpc::Status existing = call("lab");
    const grpc::Status missing = call("ghost");
    EXPECT_EQ(existing.error_code(), kDenied) << rpc;
    EXPECT_EQ(missing.error_code(), kDenied) << rpc;
    EXPECT_EQ(existing.error_message(),
              absl::StrReplaceAll(missing.error_message(), {{"ghost", "lab"}}))
        << rpc;
  }
}

// ---- Reload -----------------------------------------------------------------

TEST_F(AccessMatrixTest, ReloadEndsTheStreamsOfCallersWhoLostAccess) {
  StartServer();
  auto admin = StubAs(kAdmin);
  CreateTestMap(admin.get(), "site-a");

  // The navigator's robot streams; the reader and the admin watch.
  auto navigator = StubAs(kNavigator);
  grpc::ClientContext navigate_context;
  navigate_context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
  auto robot = navigator->Navigate(&navigate_context);
  topos::v1::NavigateRequest open;
  *open.mutable_open() = OpenFor("maps/site-a", "robot-1");
  ASSERT_TRUE(robot->Write(open));
  topos::v1::NavigateEvent event;
  ASSERT_TRUE(robot->Read(&event));
  ASSERT_TRUE(event.has_session_opened()) << event.DebugString();

  auto start_watch = [](Topos::Stub* stub, grpc::ClientContext* context) {
    context->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    topos::v1::WatchMapRequest request;
    request.set_map("maps/site-a");
    auto reader = stub->WatchMap(context, request);
    reader->WaitForInitialMetadata();  // registered
    return reader;
  };
  auto reader_stub = StubAs(kReader);
  grpc::ClientContext reader_context, admin_context;
  auto reader_watch = start_watch(reader_stub.get(), &reader_context);
  auto admin_watch = start_watch(admin.get(), &admin_context);

  // A broken file is refused; nothing ends.
  WriteCredentials("principal { oops");
  EXPECT_FALSE(server_->Reload().ok());

  // The navigator drops to read, the reader is removed, the admin stays.
  WriteCredentials(
      PrincipalText("navigator", navigator_, R"(grant { maps: "site-*" role: ROLE_READ })") +
      PrincipalText("admin", admin_, R"(grant { maps: "*" role: ROLE_ADMIN })"));
  ASSERT_TRUE(server_->Reload().ok());

  while (robot->Read(&event)) {
  }
  const grpc::Status robot_status = robot->Finish();
  EXPECT_EQ(robot_status.error_code(), kDenied) << robot_status.error_message();
  EXPECT_THAT(robot_status.error_message(), HasSubstr("access withdrawn"));
  EXPECT_THAT(robot_status.error_message(), HasSubstr("'navigate' on maps/site-a"));

  while (reader_watch->Read(&event)) {
  }
  EXPECT_EQ(reader_watch->Finish().error_code(), kUnauth);

  // The admin's watch is still live: it sees the navigator's session, now
  // refused at open, not at all; it ends only when cancelled.
  EXPECT_EQ(Navigate(navigator.get(), "site-a", "robot-2").error_code(), kDenied);
  EXPECT_EQ(GetMap(navigator.get(), "site-a").error_code(), kOk);
  EXPECT_EQ(GetMap(reader_stub.get(), "site-a").error_code(), kUnauth);
  admin_context.TryCancel();
  while (admin_watch->Read(&event)) {
  }
  EXPECT_EQ(admin_watch->Finish().error_code(), StatusCode::CANCELLED);
}

// ---- Mutual TLS -------------------------------------------------------------

TEST_F(AccessMatrixTest, ClientCertificateSubjectIsAPrincipal) {
  StartServer(/*mutual_tls=*/true);
  CertificateRequest cam_request;
  cam_request.subject = "/O=Fleet/CN=cam";
  CertificateRequest stranger_request;
  stranger_request.subject = "/O=Fleet/CN=stranger";
  absl::StatusOr<IssuedCertificate> cam = pki_->Issue("cam", cam_request);
  absl::StatusOr<IssuedCertificate> stranger = pki_->Issue("stranger", stranger_request);
  ASSERT_TRUE(cam.ok() && stranger.ok());

  client::ChannelSecurity as_admin;
  as_admin.tls_cert = stranger->cert_file.string();
  as_admin.tls_key = stranger->key_file.string();
  as_admin.token = admin_.token;  // a token wins over the certificate
  auto admin = StubFor(as_admin);
  CreateTestMap(admin.get(), "site-a");
  CreateTestMap(admin.get(), "lab");

  client::ChannelSecurity as_cam;
  as_cam.tls_cert = cam->cert_file.string();
  as_cam.tls_key = cam->key_file.string();
  auto camera = StubFor(as_cam);
  EXPECT_EQ(GetMap(camera.get(), "site-a").error_code(), kOk);
  EXPECT_EQ(Navigate(camera.get(), "site-a", "cam-1").error_code(), kOk);
  EXPECT_EQ(DeleteMap(camera.get(), "site-a").error_code(), kDenied);
  EXPECT_EQ(GetMap(camera.get(), "lab").error_code(), kDenied);

  client::ChannelSecurity as_stranger;
  as_stranger.tls_cert = stranger->cert_file.string();
  as_stranger.tls_key = stranger->key_file.string();
  EXPECT_EQ(GetMap(StubFor(as_stranger).get(), "site-a").error_code(), kUnauth);
}

}  // namespace
}  // namespace topos::testing

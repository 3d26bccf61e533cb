// The credentials file: parsing and its checks, token lookup, roles per map
// pattern (server/credentials.h).
#include "server/credentials.h"

#include <string>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_replace.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace topos::server {
namespace {

using ::testing::HasSubstr;

std::string Entry(const topos::v1::TokenHash& hash) {
  return absl::StrCat("token { id: \"", hash.id(), "\" salt: \"", hash.salt(), "\" sha256: \"",
                      hash.sha256(), "\" }");
}

TEST(CredentialsTest, Sha256IsTheStandardDigestOfSaltThenSecret) {
  // FIPS 180-2 test vector "abc", split between salt and secret.
  EXPECT_EQ(absl::BytesToHexString(Sha256("a", "bc")),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(Sha256("ab", "c"), Sha256("a", "bc"));
}

TEST(CredentialsTest, TokensFindTheirPrincipalAndNothingElseDoes) {
  absl::StatusOr<NewToken> robot = MakeToken("r7");
  absl::StatusOr<NewToken> ops = MakeToken("ops-1");
  ASSERT_TRUE(robot.ok() && ops.ok());
  EXPECT_THAT(robot->token, ::testing::StartsWith("r7."));
  EXPECT_EQ(robot->token.size(), 3u + 43u);  // 32 bytes, base64url without padding
  EXPECT_EQ(robot->hash.salt().size(), 32u);
  const std::string text = absl::StrCat(
      "principal { name: \"robot-7\" ", Entry(robot->hash),
      " grant { maps: \"warehouse-*\" role: ROLE_NAVIGATE } }\n"
      "principal { name: \"ops\" ",
      Entry(ops->hash), " grant { maps: \"*\" role: ROLE_ADMIN } }\n");
  absl::StatusOr<std::shared_ptr<const Credentials>> credentials = Credentials::Parse(text);
  ASSERT_TRUE(credentials.ok()) << credentials.status();
  EXPECT_EQ((*credentials)->principal_count(), 2);

  const Principal* found = (*credentials)->FindByToken(robot->token);
  ASSERT_NE(found, nullptr);
  EXPECT_EQ(found->name, "robot-7");
  ASSERT_NE((*credentials)->FindByToken(ops->token), nullptr);
  EXPECT_EQ((*credentials)->FindByToken(ops->token)->name, "ops");

  // A wrong secret, another token's secret under this id, an unknown id and
  // malformed tokens all find nobody.
  std::string wrong = robot->token;
  wrong.back() = wrong.back() == 'A' ? 'B' : 'A';
  const std::string ops_secret = ops->token.substr(ops->token.find('.') + 1);
  for (const std::string& bad :
       {wrong, "r7." + ops_secret, "r8" + robot->token.substr(2), std::string(""),
        std::string("."), std::string("r7."), robot->token.substr(3), robot->token + "x",
        absl::StrReplaceAll(robot->token, {{".", ""}})}) {
    EXPECT_EQ((*credentials)->FindByToken(bad), nullptr) << bad;
  }
}

TEST(CredentialsTest, CertificateSubjectsFindTheirPrincipal) {
  absl::StatusOr<std::shared_ptr<const Credentials>> credentials = Credentials::Parse(
      "principal { name: \"cam\" certificate_subject: \"CN=robot-9,O=Fleet\" "
      "grant { maps: \"m\" role: ROLE_READ } }");
  ASSERT_TRUE(credentials.ok()) << credentials.status();
  ASSERT_NE((*credentials)->FindByCertificateSubject("CN=robot-9,O=Fleet"), nullptr);
  EXPECT_EQ((*credentials)->FindByCertificateSubject("CN=robot-9"), nullptr);
  EXPECT_EQ((*credentials)->FindByCertificateSubject(""), nullptr);
}

TEST(CredentialsTest, RolesIncludeTheLowerOnesOnMatchingMapsOnly) {
  Principal p{"p",
              {Grant{"warehouse-*", Role::ROLE_NAVIGATE}, Grant{"lab", Role::ROLE_ADMIN},
               Grant{"site-?", Role::ROLE_READ}}};
  EXPECT_TRUE(Allows(p, "warehouse-2", Role::ROLE_READ));
  EXPECT_TRUE(Allows(p, "warehouse-2", Role::ROLE_NAVIGATE));
  EXPECT_FALSE(Allows(p, "warehouse-2", Role::ROLE_ADMIN));
  EXPECT_FALSE(Allows(p, "warehouse", Role::ROLE_READ));
  EXPECT_TRUE(Allows(p, "lab", Role::ROLE_ADMIN));
  EXPECT_TRUE(Allows(p, "lab", Role::ROLE_READ));
  EXPECT_FALSE(Allows(p, "lab2", Role::ROLE_READ));
  EXPECT_TRUE(Allows(p, "site-a", Role::ROLE_READ));
  EXPECT_FALSE(Allows(p, "site-a", Role::ROLE_NAVIGATE));
  EXPECT_FALSE(Allows(p, "site-ab", Role::ROLE_READ));
  EXPECT_TRUE(HoldsAnywhere(p, Role::ROLE_ADMIN));
  EXPECT_FALSE(HoldsAnywhere(Principal{"q", {Grant{"*", Role::ROLE_READ}}}, Role::ROLE_NAVIGATE));
  EXPECT_FALSE(Allows(Principal{"none", {}}, "lab", Role::ROLE_READ));
  EXPECT_EQ(RoleName(Role::ROLE_NAVIGATE), "navigate");
}

TEST(CredentialsTest, BadFilesAreRefusedNamingWhatIsWrong) {
  const std::string salt(32, 'a');
  const std::string digest(64, 'b');
  auto token = [&](const std::string& id, const std::string& s, const std::string& d) {
    return absl::StrCat("token { id: \"", id, "\" salt: \"", s, "\" sha256: \"", d, "\" }");
  };
  const std::string ok_token = token("t1", salt, digest);
  const std::string grant = " grant { maps: \"*\" role: ROLE_READ }";
  struct Case {
    std::string text;
    std::string message;
  };
  for (const Case& c : std::vector<Case>{
           {"principal { name: \"a\" " + ok_token + " }\nprincipal { nme: \"b\" }", "line 2"},
           {"principal { " + ok_token + " }", "name must be"},
           {"principal { name: \"a b\" " + ok_token + " }", "name must be"},
           {"principal { name: \"a\" " + ok_token + " } principal { name: \"a\" " +
                token("t2", salt, digest) + " }",
            "(a): name is used twice"},
           {"principal { name: \"a\" }", "needs a token or a certificate_subject"},
           {"principal { name: \"a\" " + token("t.1", salt, digest) + " }", "token 1: id"},
           {"principal { name: \"a\" " + token("t1", "abc", digest) + " }", "salt"},
           {"principal { name: \"a\" " + token("t1", "aa", digest) + " }", "salt"},
           {"principal { name: \"a\" " + token("t1", salt, "zz" + digest.substr(2)) + " }",
            "sha256"},
           {"principal { name: \"a\" " + token("t1", salt, digest + "00") + " }", "sha256"},
           {"principal { name: \"a\" " + ok_token + " } principal { name: \"b\" " + ok_token +
                " }",
            "principal 2 (b): token 1: id 't1' is used twice"},
           {"principal { name: \"a\" " + ok_token + " grant { maps: \"*\" } }",
            "grant 1: role is unspecified"},
           {"principal { name: \"a\" " + ok_token + " grant { role: ROLE_READ } }",
            "grant 1: maps is empty"},
           {"principal { name: \"a\" certificate_subject: \"CN=x\" } principal { name: \"b\" "
            "certificate_subject: \"CN=x\" }",
            "'CN=x' is used twice"},
       }) {
    absl::StatusOr<std::shared_ptr<const Credentials>> parsed = Credentials::Parse(c.text);
    ASSERT_FALSE(parsed.ok()) << c.text;
    EXPECT_EQ(parsed.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(parsed.status().message(), HasSubstr(c.message)) << c.text;
    // Nothing of a token hash is echoed back beyond what the line names.
    EXPECT_THAT(parsed.status().message(), ::testing::Not(HasSubstr(digest))) << c.text;
  }
  EXPECT_TRUE(Credentials::Parse("principal { name: \"a\" " + ok_token + grant + " }").ok());
  EXPECT_TRUE(Credentials::Parse("").ok());  // nobody may do anything
  EXPECT_EQ(Credentials::Load("/nonexistent/credentials").status().code(),
            absl::StatusCode::kNotFound);
}

TEST(CredentialsTest, MakeTokenRefusesBadIdsAndNeverRepeats) {
  EXPECT_FALSE(MakeToken("").ok());
  EXPECT_FALSE(MakeToken("a.b").ok());
  EXPECT_FALSE(MakeToken(std::string(65, 'a')).ok());
  absl::StatusOr<NewToken> a = MakeToken("x");
  absl::StatusOr<NewToken> b = MakeToken("x");
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_NE(a->token, b->token);
  EXPECT_NE(a->hash.salt(), b->hash.salt());
}

}  // namespace
}  // namespace topos::server

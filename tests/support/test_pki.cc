#include "tests/support/test_pki.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>

#include <fstream>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"

extern char** environ;

namespace topos::testing {
namespace {

// Runs `openssl args...` (no shell), its output to `log`. The error names the
// command and carries openssl's output.
absl::Status RunOpenssl(const std::vector<std::string>& args, const std::filesystem::path& log) {
  std::vector<std::string> argv_storage = {"openssl"};
  argv_storage.insert(argv_storage.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : argv_storage) argv.push_back(a.data());
  argv.push_back(nullptr);

  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
  posix_spawn_file_actions_adddup2(&actions, 1, 2);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  pid_t pid = 0;
  const int spawned = posix_spawnp(&pid, "openssl", &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (spawned != 0) {
    return absl::FailedPreconditionError("cannot run openssl (Debian package openssl)");
  }
  int status = 0;
  if (waitpid(pid, &status, 0) != pid || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    return absl::FailedPreconditionError(absl::StrCat(
        "openssl ", absl::StrJoin(args, " "), " failed: ", ReadFileOrEmpty(log)));
  }
  return absl::OkStatus();
}

absl::StatusOr<IssuedCertificate> Loaded(std::filesystem::path cert, std::filesystem::path key) {
  IssuedCertificate issued{cert, key, ReadFileOrEmpty(cert), ReadFileOrEmpty(key)};
  if (issued.cert_pem.empty() || issued.key_pem.empty()) {
    return absl::FailedPreconditionError(absl::StrCat("openssl wrote no ", cert.string()));
  }
  return issued;
}

}  // namespace

std::string ReadFileOrEmpty(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

CertificateRequest LocalhostServer() {
  return CertificateRequest{.subject = "/CN=localhost",
                            .alt_names = {"DNS:localhost", "IP:127.0.0.1"}};
}

absl::StatusOr<TestPki> TestPki::Create(const std::filesystem::path& dir,
                                        const std::string& ca_name) {
  const std::filesystem::path cert = dir / (ca_name + ".ca.pem");
  const std::filesystem::path key = dir / (ca_name + ".ca.key");
  absl::Status made = RunOpenssl({"req", "-x509", "-newkey", "ec", "-pkeyopt",
                                  "ec_paramgen_curve:P-256", "-nodes", "-keyout", key.string(),
                                  "-out", cert.string(), "-days", "2", "-subj",
                                  absl::StrCat("/CN=", ca_name)},
                                 dir / (ca_name + ".ca.log"));
  if (!made.ok()) return made;
  absl::StatusOr<IssuedCertificate> ca = Loaded(cert, key);
  if (!ca.ok()) return ca.status();
  return TestPki(dir, *std::move(ca));
}

absl::StatusOr<IssuedCertificate> TestPki::Issue(const std::string& name,
                                                 const CertificateRequest& request) const {
  const std::filesystem::path key = dir_ / (name + ".key");
  const std::filesystem::path csr = dir_ / (name + ".csr");
  const std::filesystem::path cert = dir_ / (name + ".pem");
  const std::filesystem::path ext = dir_ / (name + ".ext");
  const std::filesystem::path log = dir_ / (name + ".log");
  absl::Status made = RunOpenssl({"req", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:P-256",
                                  "-nodes", "-keyout", key.string(), "-out", csr.string(), "-subj",
                                  request.subject},
                                 log);
  if (!made.ok()) return made;
  {
    std::ofstream extensions(ext);
    extensions << "basicConstraints=CA:FALSE\n";
    if (!request.alt_names.empty()) {
      extensions << "subjectAltName=" << absl::StrJoin(request.alt_names, ",") << "\n";
    }
  }
  made = RunOpenssl({"x509", "-req", "-in", csr.string(), "-CA", ca_.cert_file.string(), "-CAkey",
                     ca_.key_file.string(), "-set_serial",
                     std::to_string(std::hash<std::string>()(name) & 0x7fffffff), "-out",
                     cert.string(), "-days", std::to_string(request.days), "-extfile",
                     ext.string()},
                    log);
  if (!made.ok()) return made;
  return Loaded(cert, key);
}

std::string PrincipalText(const std::string& name, const server::NewToken& token,
                          const std::string& grants) {
  return absl::StrCat("principal { name: \"", name, "\" token { id: \"", token.hash.id(),
                      "\" salt: \"", token.hash.salt(), "\" sha256: \"", token.hash.sha256(),
                      "\" } ", grants, " }\n");
}

}  // namespace topos::testing

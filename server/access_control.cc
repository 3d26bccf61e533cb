#include "server/access_control.h"

#include <utility>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/match.h"
#include "base/status_macros.h"
#include "grpc/grpc_security_constants.h"

namespace topos::server {
namespace {

constexpr char kOpenName[] = "anonymous";

std::string_view View(grpc::string_ref ref) { return std::string_view(ref.data(), ref.size()); }

absl::Status Unauthenticated() {
  // The same words for a missing, malformed, unknown or wrong credential.
  return absl::UnauthenticatedError(
      "no valid credentials: send \"authorization: Bearer <token>\" or a client certificate "
      "named in the server's credentials file");
}

}  // namespace

CallerCredentials CredentialsOf(const grpc::ServerContextBase& context) {
  CallerCredentials out;
  const auto& metadata = context.client_metadata();
  const auto [begin, end] = metadata.equal_range("authorization");
  int count = 0;
  for (auto it = begin; it != end; ++it) {
    ++count;
    const std::string_view value = View(it->second);
    constexpr std::string_view kScheme = "bearer ";
    if (value.size() > kScheme.size() &&
        absl::EqualsIgnoreCase(absl::string_view(value.data(), kScheme.size()),
                               absl::string_view(kScheme.data(), kScheme.size()))) {
      out.token = std::string(value.substr(kScheme.size()));
    } else {
      out.malformed = true;
    }
  }
  if (count > 1) {
    out.malformed = true;
    out.token.clear();
  }
  const std::shared_ptr<const grpc::AuthContext> auth = context.auth_context();
  // Only a peer whose certificate the TLS layer verified has a subject.
  if (auth != nullptr && auth->IsPeerAuthenticated()) {
    const std::vector<grpc::string_ref> subjects =
        auth->FindPropertyValues(GRPC_X509_SUBJECT_PROPERTY_NAME);
    if (!subjects.empty()) out.certificate_subject = std::string(View(subjects.front()));
  }
  return out;
}

absl::StatusOr<std::unique_ptr<AccessControl>> AccessControl::Create(
    std::string credentials_file) {
  std::unique_ptr<AccessControl> access(new AccessControl(std::move(credentials_file)));
  if (!access->open()) {
    absl::StatusOr<std::shared_ptr<const Credentials>> loaded =
        Credentials::Load(access->credentials_file_);
    if (!loaded.ok()) return loaded.status();
    absl::MutexLock lock(&access->mutex_);
    access->credentials_ = *std::move(loaded);
  }
  return access;
}

std::shared_ptr<const Credentials> AccessControl::snapshot() const {
  absl::MutexLock lock(&mutex_);
  return credentials_;
}

absl::StatusOr<Caller> AccessControl::Authenticate(const CallerCredentials& credentials) const {
  if (open()) return Caller{kOpenName, nullptr, nullptr};
  if (credentials.malformed) return Unauthenticated();
  std::shared_ptr<const Credentials> current = snapshot();
  const Principal* principal = nullptr;
  if (!credentials.token.empty()) {
    principal = current->FindByToken(credentials.token);
  } else if (!credentials.certificate_subject.empty()) {
    principal = current->FindByCertificateSubject(credentials.certificate_subject);
  }
  if (principal == nullptr) return Unauthenticated();
  return Caller{principal->name, std::move(current), principal};
}

absl::Status AccessControl::Authorize(const Caller& caller, std::string_view map_id, Role role) {
  if (caller.principal == nullptr) return absl::OkStatus();  // open access
  if (Allows(*caller.principal, map_id, role)) return absl::OkStatus();
  // Names the map as the caller gave it and the role; says nothing of
  // whether the map exists or what the caller may do elsewhere.
  const std::string_view role_name = RoleName(role);
  return absl::PermissionDeniedError(
      absl::StrCat("'", caller.name, "' needs role '",
                   absl::string_view(role_name.data(), role_name.size()), "' on maps/",
                   absl::string_view(map_id.data(), map_id.size())));
}

absl::Status AccessControl::Decide(const CallerCredentials& credentials,
                                   std::string_view map_id, Role role) const {
  absl::StatusOr<Caller> caller = Authenticate(credentials);
  if (!caller.ok()) return caller.status();
  return Authorize(*caller, map_id, role);
}

absl::Status AccessControl::Check(const grpc::ServerContextBase& context,
                                  std::string_view map_id, Role role) const {
  return Decide(CredentialsOf(context), map_id, role);
}

absl::Status AccessControl::Reload() {
  if (open()) return absl::OkStatus();
  absl::StatusOr<std::shared_ptr<const Credentials>> loaded = Credentials::Load(credentials_file_);
  if (!loaded.ok()) return loaded.status();
  {
    absl::MutexLock lock(&mutex_);
    credentials_ = *std::move(loaded);
  }
  absl::MutexLock lock(&standings_mutex_);
  for (auto& [id, standing] : standings_) {
    if (standing.fired) continue;
    const absl::Status still = Decide(standing.credentials, standing.map_id, standing.role);
    if (still.ok()) continue;
    standing.fired = true;
    standing.revoked(absl::Status(
        still.code(), absl::StrCat("access withdrawn by a credentials reload: ", still.message())));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<AccessControl::Registration>> AccessControl::Register(
    CallerCredentials credentials, std::string map_id, Role role,
    std::function<void(absl::Status)> revoked) {
  absl::MutexLock lock(&standings_mutex_);
  TOPOS_RETURN_IF_ERROR(Decide(credentials, map_id, role));
  const uint64_t id = next_id_++;
  standings_.emplace(id, Standing{std::move(credentials), std::move(map_id), role,
                                  std::move(revoked)});
  return std::unique_ptr<Registration>(new Registration(this, id));
}

void AccessControl::Unregister(uint64_t id) {
  absl::MutexLock lock(&standings_mutex_);
  standings_.erase(id);
}

int AccessControl::registrations() const {
  absl::MutexLock lock(&standings_mutex_);
  return static_cast<int>(standings_.size());
}

AccessControl::Registration::~Registration() { owner_->Unregister(id_); }

}  // namespace topos::server

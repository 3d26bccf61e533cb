// AccessControl: who is calling and whether they may — the one place every
// RPC of the service asks (topos_service.cc calls Check at the top of each
// handler; the streams also register for re-checks).
//
// Who: a bearer token ("authorization: Bearer <id>.<secret>" metadata) if
// the call carries one, else the mTLS client certificate's subject; looked up
// in the --credentials-file (server/credentials.h). A call with a token that
// does not verify is UNAUTHENTICATED even if its certificate is known.
//
// Without a credentials file, access is open: every caller is "anonymous"
// with admin on every map (what a loopback server and `make demo` use;
// server/exposure.h decides where that is allowed).
//
// What: Check(context, map, role) is OK, UNAUTHENTICATED (missing or
// unknown credentials) or PERMISSION_DENIED naming the map and the role
// needed. It is asked before the map is looked up, so a caller who may not
// read a map learns nothing of whether it exists.
//
// Reload() (SIGHUP) swaps in a re-read file; then every registered stream
// (WatchMap, Navigate) is checked again with the credentials it opened with,
// and one that lost its access is told through its callback (a revoked
// robot's stream ends).
//
// Tokens are never logged, never put in a status message or a metric label.
//
// Thread-safe.
#ifndef TOPOS_SERVER_ACCESS_CONTROL_H_
#define TOPOS_SERVER_ACCESS_CONTROL_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "grpcpp/server_context.h"
#include "server/credentials.h"

namespace topos::server {

// How a caller proved who they are, as read off one call.
struct CallerCredentials {
  // The bearer token, or empty. Held only as long as the call (the call's
  // own metadata holds it as long); never printed.
  std::string token;
  // The verified mTLS client certificate's subject, or empty.
  std::string certificate_subject;
  // "authorization" metadata was present but not "Bearer <token>", or
  // given twice.
  bool malformed = false;
};

// The credentials of the call behind `context`.
CallerCredentials CredentialsOf(const grpc::ServerContextBase& context);

// The authenticated caller of one call.
struct Caller {
  // The principal's name ("anonymous" when access is open).
  std::string name;
  // The file's snapshot `principal` points into.
  std::shared_ptr<const Credentials> credentials;
  // nullptr when access is open (all allowed).
  const Principal* principal = nullptr;
};

class AccessControl {
 public:
  // Open access when `credentials_file` is empty; else loads it (errors as
  // Credentials::Load).
  static absl::StatusOr<std::unique_ptr<AccessControl>> Create(std::string credentials_file);

  AccessControl(const AccessControl&) = delete;
  AccessControl& operator=(const AccessControl&) = delete;

  bool open() const { return credentials_file_.empty(); }

  // The caller with `credentials`, or UNAUTHENTICATED.
  absl::StatusOr<Caller> Authenticate(const CallerCredentials& credentials) const;

  // OK when `caller` holds `role` on `map_id`, else PERMISSION_DENIED.
  static absl::Status Authorize(const Caller& caller, std::string_view map_id, Role role);

  // Authenticate(credentials) then Authorize, with the file now in force.
  absl::Status Decide(const CallerCredentials& credentials, std::string_view map_id,
                      Role role) const;

  // Decide(CredentialsOf(context), ...).
  absl::Status Check(const grpc::ServerContextBase& context, std::string_view map_id,
                     Role role) const;

  // Re-reads the credentials file (no-op when open). On success every
  // registered stream is re-checked; on error the old file stays in force.
  absl::Status Reload();

  // A stream's standing permission. Register checks `credentials` for
  // `role` on `map_id` (as Check does) and, when allowed, registers them in
  // the same critical section as Reload's re-check, so no reload can slip
  // between the check and the registration. While the registration lives,
  // each successful Reload re-checks them and calls `revoked` (once, with
  // UNAUTHENTICATED or PERMISSION_DENIED) when they fail. `revoked` runs on
  // the reloading thread, under a lock that the registration's destructor
  // also takes: it must not destroy the registration itself (end the
  // stream, and drop the registration later, e.g. in OnDone).
  class Registration {
   public:
    ~Registration();
    Registration(const Registration&) = delete;
    Registration& operator=(const Registration&) = delete;

   private:
    friend class AccessControl;
    Registration(AccessControl* owner, uint64_t id) : owner_(owner), id_(id) {}
    AccessControl* const owner_;
    const uint64_t id_;
  };
  absl::StatusOr<std::unique_ptr<Registration>> Register(
      CallerCredentials credentials, std::string map_id, Role role,
      std::function<void(absl::Status)> revoked);

  // Streams registered now (for tests).
  int registrations() const;

 private:
  struct Standing {
    CallerCredentials credentials;
    std::string map_id;
    Role role;
    std::function<void(absl::Status)> revoked;
    bool fired = false;
  };

  explicit AccessControl(std::string credentials_file) : credentials_file_(std::move(credentials_file)) {}
  std::shared_ptr<const Credentials> snapshot() const;
  void Unregister(uint64_t id);

  const std::string credentials_file_;
  // Held while revocation callbacks run and while a registration is
  // dropped, so no callback runs after its registration is gone.
  mutable absl::Mutex standings_mutex_;
  mutable absl::Mutex mutex_ ABSL_ACQUIRED_AFTER(standings_mutex_);
  std::shared_ptr<const Credentials> credentials_ ABSL_GUARDED_BY(mutex_);
  absl::flat_hash_map<uint64_t, Standing> standings_ ABSL_GUARDED_BY(standings_mutex_);
  uint64_t next_id_ ABSL_GUARDED_BY(standings_mutex_) = 1;
};

}  // namespace topos::server

#endif  // TOPOS_SERVER_ACCESS_CONTROL_H_

// What every topos-client subcommand shares: the global flags, the client
// they make, and the exit codes that tell a script what went wrong.
//
// Exit codes (also in `topos-client --help` and the README):
//   0  done                      7  credentials refused
//   1  internal / unexpected     8  the server rejected a value (bad argument)
//   2  usage (bad flags)         9  not possible now (map in use, mismatch)
//   3  server unreachable       10  a server limit was hit
//   4  map or place not found   11  the server is not serving (health)
//   5  map already exists      130  interrupted (Ctrl-C)
//   6  source or file unreadable (camera, folder, video, archive)
//
// Thread-safety: plain functions; Fail writes one line to stderr.
#ifndef TOPOS_CLIENT_CLI_CLI_COMMON_H_
#define TOPOS_CLIENT_CLI_CLI_COMMON_H_

#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "client/navigation_client.h"
#include "google/protobuf/message.h"

namespace topos::client::cli {

enum ExitCode : int {
  kExitOk = 0,
  kExitInternal = 1,
  kExitUsage = 2,
  kExitUnreachable = 3,
  kExitNotFound = 4,
  kExitAlreadyExists = 5,
  kExitSourceUnreadable = 6,
  kExitCredentials = 7,
  kExitRejected = 8,
  kExitPrecondition = 9,
  kExitLimit = 10,
  kExitNotServing = 11,
  kExitInterrupted = 130,
};

// The table above, for --help.
extern const char kExitCodeHelp[];

// The exit code for a status from the server or the client library.
int ExitCodeFor(const absl::Status& status);

// Flags every subcommand takes.
struct GlobalOptions {
  // Server addresses, in order of preference (--server a,b or repeated).
  std::vector<std::string> servers = {"127.0.0.1:50051"};
  double timeout_seconds = 10;         // per unary call
  double connect_timeout_seconds = 3;  // per address
  bool json = false;                   // one JSON object per line
  bool verbose = false;                // frame lines too
  bool quiet = false;                  // no progress bar, no summary
  // --tls-ca, --tls-cert, --tls-key, --token-file (and $TOPOS_TOKEN).
  ChannelSecurity security;
  // Whether progress may be drawn (stderr is a terminal, not quiet/json).
  bool progress() const;
};

// A client for the global options. Usage errors become kExitUsage.
absl::StatusOr<std::unique_ptr<NavigationClient>> MakeClient(const GlobalOptions& global);

// Prints "topos-client: <what>: <message>" (plus a hint for unreachable
// servers) to stderr and returns the exit code for `status`.
int Fail(const std::string& what, const absl::Status& status);
// The same for an error of the user's own making (kExitUsage).
int UsageError(const std::string& message);

// A message in the protobuf JSON mapping on one line (field names in
// lowerCamelCase, 64-bit integers as strings, enums by name).
std::string ToJsonLine(const google::protobuf::Message& message);

// "lab" for "lab" or "maps/lab"; the place id for "3" or
// "maps/lab/places/3".
std::string MapIdArg(const std::string& arg);
std::string PlaceIdArg(const std::string& arg);

// Set by SIGINT/SIGTERM (InstallInterruptHandler); long commands poll it.
bool Interrupted();
void InstallInterruptHandler();

}  // namespace topos::client::cli

#endif  // TOPOS_CLIENT_CLI_CLI_COMMON_H_

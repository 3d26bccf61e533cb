#include "client/cli/cli_common.h"

#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <iostream>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "google/protobuf/util/json_util.h"

namespace topos::client::cli {
namespace {

std::atomic<bool> interrupted{false};

void OnSignal(int) { interrupted.store(true); }

std::string StripPrefix(const std::string& arg, const std::string& prefix) {
  return absl::StartsWith(arg, prefix) ? arg.substr(prefix.size()) : arg;
}

}  // namespace

const char kExitCodeHelp[] =
    "Exit codes: 0 done, 1 internal error, 2 usage, 3 server unreachable,\n"
    "4 map or place not found, 5 map already exists, 6 source or file unreadable,\n"
    "7 credentials refused, 8 value rejected by the server, 9 not possible now\n"
    "(map in use, descriptor mismatch), 10 server limit hit, 11 server not serving,\n"
    "130 interrupted.";

int ExitCodeFor(const absl::Status& status) {
  switch (status.code()) {
    case absl::StatusCode::kOk:
      return kExitOk;
    case absl::StatusCode::kUnavailable:
    case absl::StatusCode::kDeadlineExceeded:
      return kExitUnreachable;
    case absl::StatusCode::kNotFound:
      return kExitNotFound;
    case absl::StatusCode::kAlreadyExists:
      return kExitAlreadyExists;
    case absl::StatusCode::kUnauthenticated:
    case absl::StatusCode::kPermissionDenied:
      return kExitCredentials;
    case absl::StatusCode::kInvalidArgument:
    case absl::StatusCode::kOutOfRange:
      return kExitRejected;
    case absl::StatusCode::kFailedPrecondition:
    case absl::StatusCode::kAborted:
      return kExitPrecondition;
    case absl::StatusCode::kResourceExhausted:
      return kExitLimit;
    case absl::StatusCode::kCancelled:
      return Interrupted() ? kExitInterrupted : kExitUnreachable;
    default:
      return kExitInternal;
  }
}

bool GlobalOptions::progress() const { return !quiet && !json && isatty(STDERR_FILENO) == 1; }

absl::StatusOr<std::unique_ptr<NavigationClient>> MakeClient(const GlobalOptions& global) {
  ClientOptions options;
  options.rpc_timeout =
      std::chrono::milliseconds(static_cast<int64_t>(global.timeout_seconds * 1000));
  options.connect_timeout =
      std::chrono::milliseconds(static_cast<int64_t>(global.connect_timeout_seconds * 1000));
  options.security = global.security;
  return NavigationClient::Create(global.servers, options);
}

int Fail(const std::string& what, const absl::Status& status) {
  std::cerr << "topos-client: " << what << ": " << status.message();
  if (ExitCodeFor(status) == kExitUnreachable && !Interrupted()) {
    std::cerr << " (is topos-server running there? --server or TOPOS_SERVER sets the address)";
  }
  std::cerr << std::endl;
  return ExitCodeFor(status);
}

int UsageError(const std::string& message) {
  std::cerr << "topos-client: " << message << "\nRun with --help for more information."
            << std::endl;
  return kExitUsage;
}

std::string ToJsonLine(const google::protobuf::Message& message) {
  std::string json;
  google::protobuf::util::JsonPrintOptions options;
  options.add_whitespace = false;
  options.always_print_primitive_fields = false;
  if (!google::protobuf::util::MessageToJsonString(message, &json, options).ok()) {
    return "{}";  // only for messages protobuf cannot map (none of ours)
  }
  return json;
}

std::string MapIdArg(const std::string& arg) { return StripPrefix(arg, "maps/"); }

std::string PlaceIdArg(const std::string& arg) {
  const size_t slash = arg.rfind("/places/");
  return slash == std::string::npos ? arg : arg.substr(slash + 8);
}

bool Interrupted() { return interrupted.load(); }

void InstallInterruptHandler() {
  struct sigaction action = {};
  action.sa_handler = OnSignal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
}

}  // namespace topos::client::cli

// ReactorActions: the one way the server's callback reactors (Navigate,
// WatchMap, ExportMap, ImportMap) decide under their mutex.
//
// A reaction (OnReadDone, OnWriteDone, OnCancel, or a worker task) takes
// the reactor's mutex, updates the reactor's state through methods named
// `...Locked(ReactorActions*)`, which record the gRPC operations that
// follow, releases the mutex and only then calls the reactor's Run(actions),
// which starts them in the order read, write, work, timer, cancel, Finish.
//
// Why after the mutex: Finish may run OnDone, which deletes the reactor, on
// another thread at once, so Finish must be the last thing a reaction does
// and must not be called with a lock that lives in the reactor; Start*
// calls follow the same rule so no reaction holds the reactor's mutex while
// gRPC takes its own stream lock. Why Locked methods decide Finish: each
// reactor has exactly one FinishLocked, the single place that knows when
// nothing can touch the reactor any more, so Finish is called exactly once.
#ifndef TOPOS_SERVER_REACTOR_ACTIONS_H_
#define TOPOS_SERVER_REACTOR_ACTIONS_H_

#include <optional>

#include "absl/time/time.h"
#include "grpcpp/support/status.h"

namespace topos::server {

struct ReactorActions {
  bool start_read = false;
  bool start_write = false;
  // Submit the reactor's worker task to the WorkerPool.
  bool start_work = false;
  // (Re)arm the reactor's timer to fire at this time, or cancel it (for a
  // reactor with deadlines: Navigate's open and idle limits).
  std::optional<absl::Time> arm_timer;
  bool cancel_timer = false;
  // Cancel the call (ServerContext::TryCancel): a write the client never
  // reads then fails, so the reactor can finish.
  bool cancel_call = false;
  // Finish the call with this status (last).
  std::optional<grpc::Status> finish;
};

}  // namespace topos::server

#endif  // TOPOS_SERVER_REACTOR_ACTIONS_H_

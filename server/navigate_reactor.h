// NavigateReactor: the server side of one Navigate stream.
//
// Follows the callback-API rules (route_guide_callback_server): the reactor
// owns the stream's state, keeps exactly one read and one write in flight,
// never blocks (sessions, decoding, cognition and RocksDB run as one task at
// a time per stream on the WorkerPool), and deletes itself in OnDone.
//
// Flow control: frames wait in a queue of ServiceLimits::stream_queue_depth;
// when it is full the reactor stops issuing StartRead (counted in
// topos_backpressure_events_total), so HTTP/2 flow control pushes back on
// the robot. Processing pauses while max_pending_events events wait to be
// written, so a robot that stops reading also stops the reads.
//
// Endings: the client half-closes -> the last place closes, state stored,
// OK. Cancel or disconnect -> state stored for a resume, CANCELLED. A
// session-level error (unknown map, bad first message, storage failure) ends
// the stream with its status; per-frame problems are FrameError events.
//
// A cancel is not a half-close. Both reach the reactor as a failed read,
// and gRPC does not promise that IsCancelled() is already true when the
// read of a cancelled call fails. So before the robot's open place closes
// as at the end of a run, the session is stored keeping it and an
// Acknowledgement is written: a write on a call that was cancelled (reset,
// TCP gone) fails, so only once that write and every event before it went
// out, and no reset followed within a short grace (Node's HTTP/2 stack,
// grpc-js call.cancel(), ends the stream and then resets it), does the
// place close (kConfirmingHalfClose). A cancel always leaves the open place
// in the stored session for the resume.
//
// Deadlines (ServiceLimits): the first message must arrive within
// open_session_timeout, and a stream that reads no request and writes no
// event for idle_session_timeout ends, both with DEADLINE_EXCEEDED and the
// session (if any) stored for a resume. Until its first message a stream
// also holds one of max_unopened_streams slots of its caller (of its
// connection under open access, where every caller is "anonymous"), so
// streams that never send a header cannot take every stream slot, nor keep
// other callers' robots from opening theirs. One grpc::Alarm
// at a time serves both deadlines (timer_busy_ says which thread may touch
// it).
//
// Thread-safety: gRPC's reactions and the worker task synchronise on
// mutex_ and decide as server/reactor_actions.h says; the session itself is
// touched only by the worker task.
//
// Access: the caller authenticates when the stream opens (UNAUTHENTICATED
// before anything is read) and needs navigate on the map of `open`
// (PERMISSION_DENIED before the map is looked up); a credentials reload
// that withdraws it ends the stream with that status, state stored.
#ifndef TOPOS_SERVER_NAVIGATE_REACTOR_H_
#define TOPOS_SERVER_NAVIGATE_REACTOR_H_

#include <deque>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/synchronization/mutex.h"
#include "grpcpp/alarm.h"
#include "grpcpp/grpcpp.h"
#include "server/frame_latency.h"
#include "server/reactor_actions.h"
#include "server/robot_session.h"
#include "server/rpc_timer.h"
#include "server/service_env.h"
#include "topos/v1/topos_service.grpc.pb.h"

namespace topos::server {

class NavigateReactor final
    : public grpc::ServerBidiReactor<topos::v1::NavigateRequest, topos::v1::NavigateEvent> {
 public:
  // Starts reading (or finishes at once when draining or over the limit).
  NavigateReactor(ServiceEnv* env, grpc::CallbackServerContext* context);

  void OnReadDone(bool ok) override;
  void OnWriteDone(bool ok) override;
  void OnCancel() override;
  void OnDone() override;
  // The timer fired (`fired`) or was cancelled.
  void OnTimer(bool fired) ABSL_LOCKS_EXCLUDED(mutex_);

 private:
  // Where the stream is. It only moves forward (AdvanceLocked), in this
  // order; a new way for a stream to end (a deadline, an idle budget) is one
  // more caller of EndLocked, a new step one more value here.
  enum class Phase {
    kAwaitingOpen,         // reading; the first message must carry `open`
    kStreaming,            // reading requests into the inbox
    kInputDone,            // no more reads (the client half-closed, or a read
                           // failed): the queued requests are handled, then the
                           // session closes (with its open place only by way of
                           // kConfirmingHalfClose)
    kConfirmingHalfClose,  // the session is stored keeping its open place
                           // and acknowledged; once every event is written
                           // the client provably half-closed (a cancelled
                           // call's writes fail) and the place closes
    kEnding,               // end_status_ is set (cancel, bad first message, client
                           // gone, refused): queued requests are dropped and the
                           // session closes keeping its open place for a resume
    kClosed,               // the session is closed and stored, or was dropped by
                           // an error (its stored state is what a resume continues
                           // from): the events left are written, then Finish
    kFinished,             // Finish called; OnDone follows
  };

  // Starts what `actions` holds; Finish last (it may delete this).
  void Run(ReactorActions actions) ABSL_LOCKS_EXCLUDED(mutex_);
  void AdvanceLocked(Phase to) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);
  // Submits the worker task unless it is queued or running, or the session
  // is closed.
  void ScheduleLocked(ReactorActions* actions) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);
  // Starts the next write when none is in flight.
  void WriteLocked(ReactorActions* actions) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);
  // Finishes once the session is closed and stored (no task touches this
  // any more) and every event is written (or the client is gone).
  void FinishLocked(ReactorActions* actions) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);
  // Ends the stream with `status` (the first end status wins): no more
  // reads; the worker closes the session; then FinishLocked.
  void EndLocked(grpc::Status status, ReactorActions* actions)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);
  // Brings the timer in line with the phase: armed for the next deadline
  // while the stream can still expire, cancelled once it is ending. Only
  // one thread at a time calls into timer_ (timer_busy_); it calls this
  // again when done.
  void TimerLocked(ReactorActions* actions) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);
  // Arms or cancels timer_ as `actions` says, then decides again, until
  // nothing is left to do; returns what that decided to Finish with.
  std::optional<grpc::Status> RunTimer(ReactorActions actions) ABSL_LOCKS_EXCLUDED(mutex_);
  // Whose max_unopened_streams this stream counts against: its caller, or
  // under open access (everyone is "anonymous") its connection.
  std::string UnopenedKey(const Caller& caller) const;
  // The first message arrived or the stream ends: the unopened slot is free
  // again.
  void ReleaseUnopenedLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mutex_);
  // A credentials reload withdrew the caller's navigate access.
  void Revoke(const absl::Status& why) ABSL_LOCKS_EXCLUDED(mutex_);

  // The worker task: drains the queue, one request at a time.
  void Work() ABSL_LOCKS_EXCLUDED(mutex_);
  // The first message: validates it, claims the robot's stream slot, opens
  // (or resumes) the session.
  absl::Status OpenSession(const topos::v1::OpenSession& open,
                           std::vector<topos::v1::NavigateEvent>* events)
      ABSL_LOCKS_EXCLUDED(mutex_);
  // Handles one request on the worker; a non-OK status ends the stream.
  absl::Status Handle(const topos::v1::NavigateRequest& request,
                      std::vector<topos::v1::NavigateEvent>* events) ABSL_LOCKS_EXCLUDED(mutex_);

  ServiceEnv* const env_;
  grpc::CallbackServerContext* const context_;
  RpcTimer rpc_timer_{"Navigate"};
  // Set by the constructor before any reaction can run; read-only after.
  bool holds_stream_slot_ = false;
  absl::Time open_deadline_;
  // The current alarm. Only the thread that set timer_busy_ creates, sets
  // or cancels it (and OnDone destroys it), so it needs no lock of its own;
  // a fired alarm is replaced, never set again, since its callback may
  // still be returning.
  std::unique_ptr<grpc::Alarm> timer_;

  topos::v1::NavigateRequest read_buffer_;  // owned by the read in flight
  topos::v1::NavigateEvent write_buffer_;   // owned by the write in flight

  absl::Mutex mutex_;
  Phase phase_ ABSL_GUARDED_BY(mutex_) = Phase::kAwaitingOpen;
  // The status Finish reports; set on entering kEnding or kClosed.
  grpc::Status end_status_ ABSL_GUARDED_BY(mutex_);
  // The client is gone (cancelled, or a write failed): its events are
  // dropped and Finish does not wait for them.
  bool cancelled_ ABSL_GUARDED_BY(mutex_) = false;
  // The inbox was full after the last read: Work starts the next one.
  bool reads_paused_ ABSL_GUARDED_BY(mutex_) = false;
  bool worker_scheduled_ ABSL_GUARDED_BY(mutex_) = false;
  bool write_in_flight_ ABSL_GUARDED_BY(mutex_) = false;
  // A request was read or an event written (the idle clock).
  absl::Time last_progress_ ABSL_GUARDED_BY(mutex_);
  // timer_ is set and its callback has not run yet; for this time.
  bool timer_pending_ ABSL_GUARDED_BY(mutex_) = false;
  absl::Time timer_deadline_ ABSL_GUARDED_BY(mutex_);
  // The pending alarm was cancelled (its callback follows).
  bool timer_cancelled_ ABSL_GUARDED_BY(mutex_) = false;
  // A thread is setting or cancelling timer_ outside the mutex.
  bool timer_busy_ ABSL_GUARDED_BY(mutex_) = false;
  // gRPC stopped the timer (shutdown): it is not armed again.
  bool timer_stopped_ ABSL_GUARDED_BY(mutex_) = false;
  // The UnopenedKey whose slot this stream holds; "" = none.
  std::string unopened_slot_ ABSL_GUARDED_BY(mutex_);
  // The session was stored and acknowledged in kConfirmingHalfClose; once
  // that is written, the close waits until half_close_grace_end_ for a
  // reset that follows the half-close at once (half_close_confirmed_).
  bool half_close_probe_queued_ ABSL_GUARDED_BY(mutex_) = false;
  absl::Time half_close_grace_end_ ABSL_GUARDED_BY(mutex_) = absl::InfiniteFuture();
  bool half_close_confirmed_ ABSL_GUARDED_BY(mutex_) = false;
  std::deque<topos::v1::NavigateRequest> inbox_ ABSL_GUARDED_BY(mutex_);
  std::deque<topos::v1::NavigateEvent> outbox_ ABSL_GUARDED_BY(mutex_);
  FrameLatency frame_latency_ ABSL_GUARDED_BY(mutex_){env_->metrics};
  // The robot whose stream slot this stream holds; "" = none. Set by the
  // worker after the header is validated.
  std::string robot_slot_ ABSL_GUARDED_BY(mutex_);

  // Worker-only state (one task at a time).
  std::unique_ptr<RobotSession> session_;
  CallerCredentials credentials_;  // set by the constructor
  // Navigate access on the map, re-checked on credential reloads; set by
  // OpenSession. Last, so it is destroyed first: its destructor waits for a
  // revocation callback still running on the reloading thread.
  std::unique_ptr<AccessControl::Registration> standing_;
};

}  // namespace topos::server

#endif  // TOPOS_SERVER_NAVIGATE_REACTOR_H_

#include "server/navigate_reactor.h"

#include <algorithm>
#include <optional>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "base/field_status.h"
#include "base/status_macros.h"
#include "server/navigate_events.h"
#include "server/resource_names.h"
#include "server/routing_header.h"

namespace topos::server {
namespace {

// How long a proven half-close waits for a reset that follows it at once:
// Node's Http2Stream.close() (grpc-js call.cancel()) ends the stream, then
// sends RST_STREAM, so a cancel can look like a half-close for a moment.
constexpr absl::Duration kHalfCloseGrace = absl::Milliseconds(200);

}  // namespace

NavigateReactor::NavigateReactor(ServiceEnv* env, grpc::CallbackServerContext* context)
    : env_(env), context_(context) {
  env_->metrics->active_streams().Increment();
  ReactorActions actions;
  {
    absl::MutexLock lock(&mutex_);
    credentials_ = CredentialsOf(*context);
    absl::StatusOr<Caller> caller = env_->access->Authenticate(credentials_);
    if (env_->draining.load()) {
      EndLocked(grpc::Status(grpc::StatusCode::UNAVAILABLE, "the server is shutting down"),
                &actions);
    } else if (!caller.ok()) {
      EndLocked(ToGrpcStatus(caller.status()), &actions);
    } else if (!env_->slots.AcquireStream()) {
      EndLocked(grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                             absl::StrCat("the server has its maximum of ",
                                          env_->limits.max_streams, " streams open")),
                &actions);
    } else if (const std::string waiter = UnopenedKey(*caller);
               !env_->slots.AcquireUnopened(waiter)) {
      env_->slots.ReleaseStream();
      EndLocked(grpc::Status(
                    grpc::StatusCode::RESOURCE_EXHAUSTED,
                    absl::StrCat(waiter, " has its maximum of ", env_->limits.max_unopened_streams,
                                 " Navigate streams that have not sent `open` "
                                 "(max_unopened_streams)")),
                &actions);
    } else {
      holds_stream_slot_ = true;
      unopened_slot_ = UnopenedKey(*caller);
      const absl::Time now = absl::Now();
      open_deadline_ = now + env_->limits.open_session_timeout;
      last_progress_ = now;
      actions.start_read = true;
      TimerLocked(&actions);
    }
  }
  Run(std::move(actions));
}

void NavigateReactor::Run(ReactorActions actions) {
  if (actions.start_read) StartRead(&read_buffer_);
  if (actions.start_write) StartWrite(&write_buffer_);
  if (actions.start_work) env_->pool->Submit([this] { Work(); });
  if (actions.arm_timer.has_value() || actions.cancel_timer) {
    ReactorActions timer;
    timer.arm_timer = actions.arm_timer;
    timer.cancel_timer = actions.cancel_timer;
    std::optional<grpc::Status> finish = RunTimer(std::move(timer));
    // RunTimer's Finish excludes one here (timer_busy_ was set).
    if (finish.has_value()) actions.finish = std::move(finish);
  }
  if (actions.cancel_call) context_->TryCancel();
  // Last: Finish may run OnDone, which deletes this.
  if (actions.finish.has_value()) Finish(rpc_timer_.Record(*actions.finish));
}

std::optional<grpc::Status> NavigateReactor::RunTimer(ReactorActions actions) {
  while (actions.arm_timer.has_value() || actions.cancel_timer) {
    if (actions.arm_timer.has_value()) {
      // A new alarm each time: the previous one's callback may be the code
      // that is running now.
      timer_ = std::make_unique<grpc::Alarm>();
      timer_->Set(absl::ToChronoTime(*actions.arm_timer), [this](bool fired) { OnTimer(fired); });
    } else {
      timer_->Cancel();  // OnTimer(false) follows
    }
    ReactorActions next;
    {
      absl::MutexLock lock(&mutex_);
      timer_busy_ = false;
      FinishLocked(&next);  // decides the timer first
    }
    if (next.finish.has_value()) return next.finish;
    actions = std::move(next);
  }
  return std::nullopt;
}

void NavigateReactor::TimerLocked(ReactorActions* actions) {
  if (timer_busy_) return;
  if (phase_ < Phase::kEnding) {
    if (timer_stopped_) return;
    const absl::Time deadline =
        phase_ == Phase::kAwaitingOpen
            ? open_deadline_
            : std::min(half_close_grace_end_, last_progress_ + env_->limits.idle_session_timeout);
    if (timer_pending_) {
      // Armed for a later deadline (the open one, when the idle budget is
      // shorter): cancel; OnTimer arms again.
      if (deadline < timer_deadline_ && !timer_cancelled_) {
        timer_cancelled_ = true;
        timer_busy_ = true;
        actions->cancel_timer = true;
      }
      return;
    }
    if (deadline == absl::InfiniteFuture()) return;
    timer_pending_ = true;
    timer_busy_ = true;
    timer_deadline_ = deadline;
    actions->arm_timer = deadline;
  } else if (timer_pending_ && !timer_cancelled_) {
    timer_cancelled_ = true;
    timer_busy_ = true;
    actions->cancel_timer = true;
  }
}

void NavigateReactor::OnTimer(bool fired) {
  ReactorActions actions;
  {
    absl::MutexLock lock(&mutex_);
    // Not fired and not cancelled by us: gRPC is shutting its timers down.
    if (!fired && !timer_cancelled_) timer_stopped_ = true;
    timer_pending_ = false;
    timer_cancelled_ = false;
    const absl::Time now = absl::Now();
    if (!fired || phase_ >= Phase::kEnding) {
      // Cancelled, or the stream ends anyway.
    } else if (phase_ == Phase::kAwaitingOpen && now >= open_deadline_) {
      EndLocked(grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED,
                             absl::StrCat("open: no OpenSession within ",
                                          absl::FormatDuration(env_->limits.open_session_timeout),
                                          "; the first NavigateRequest must carry `open` "
                                          "(open_session_timeout_ms)")),
                &actions);
    } else if (phase_ == Phase::kConfirmingHalfClose && now >= half_close_grace_end_) {
      half_close_confirmed_ = true;  // no reset followed the written probe
      ScheduleLocked(&actions);
    } else if (phase_ > Phase::kAwaitingOpen && !worker_scheduled_ &&
               now - last_progress_ >= env_->limits.idle_session_timeout) {
      // (A stream whose requests are being handled is not idle.)
      EndLocked(grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED,
                             absl::StrCat("the stream was idle (no request read, no event "
                                          "written) for ",
                                          absl::FormatDuration(env_->limits.idle_session_timeout),
                                          " (idle_session_timeout_ms); the session is stored: "
                                          "resume it with its resume_token")),
                &actions);
      // A write pending all this time: the client does not read. Its events
      // are dropped and the call cancelled, or it would never finish.
      if (write_in_flight_) actions.cancel_call = true;
    } else if (worker_scheduled_) {
      last_progress_ = now;
    }
    FinishLocked(&actions);  // re-arms for the next deadline, if any
  }
  Run(std::move(actions));
}

std::string NavigateReactor::UnopenedKey(const Caller& caller) const {
  // Under open access every caller is "anonymous", robots included: the
  // connection is what tells a flood from the fleet.
  if (env_->access->open()) return absl::StrCat("connection ", context_->peer());
  return absl::StrCat("caller ", caller.name);
}

void NavigateReactor::ReleaseUnopenedLocked() {
  if (unopened_slot_.empty()) return;
  env_->slots.ReleaseUnopened(unopened_slot_);
  unopened_slot_.clear();
}

void NavigateReactor::AdvanceLocked(Phase to) {
  if (phase_ < to) phase_ = to;
}

void NavigateReactor::ScheduleLocked(ReactorActions* actions) {
  if (worker_scheduled_ || phase_ >= Phase::kClosed) return;
  worker_scheduled_ = true;
  actions->start_work = true;
}

void NavigateReactor::WriteLocked(ReactorActions* actions) {
  if (write_in_flight_ || phase_ == Phase::kFinished || outbox_.empty()) return;
  write_buffer_ = std::move(outbox_.front());
  outbox_.pop_front();
  write_in_flight_ = true;
  actions->start_write = true;
}

void NavigateReactor::FinishLocked(ReactorActions* actions) {
  TimerLocked(actions);
  // A timer set or cancelling, or its callback still to come, may touch
  // this.
  if (timer_pending_ || timer_busy_) return;
  // A worker task that is queued or running may still touch this (it is
  // also what moves kEnding to kClosed).
  if (phase_ < Phase::kEnding || phase_ == Phase::kFinished) return;
  if (worker_scheduled_ || write_in_flight_) return;
  if (!outbox_.empty() && !cancelled_) return;
  if (holds_stream_slot_ && phase_ != Phase::kClosed) return;
  phase_ = Phase::kFinished;
  actions->finish = end_status_;
}

void NavigateReactor::EndLocked(grpc::Status status, ReactorActions* actions) {
  ReleaseUnopenedLocked();  // before the client can see the status
  if (phase_ < Phase::kEnding) {
    end_status_ = std::move(status);
    phase_ = Phase::kEnding;
  }
  ScheduleLocked(actions);  // closes the session, if any
  FinishLocked(actions);
}

void NavigateReactor::OnReadDone(bool ok) {
  ReactorActions actions;
  {
    absl::MutexLock lock(&mutex_);
    ReleaseUnopenedLocked();  // its first message arrived, or never will
    if (ok) last_progress_ = absl::Now();
    if (!ok) {
      // The client half-closed, or the call ended (cancelled, connection
      // lost, server shutdown): a read fails either way. Only a half-close
      // may close the robot's open place as at the end of a run, and only
      // kConfirmingHalfClose tells the two apart; a call that ended keeps
      // the place for the resume.
      AdvanceLocked(Phase::kInputDone);
      if (context_->IsCancelled()) cancelled_ = true;
      ScheduleLocked(&actions);
      FinishLocked(&actions);
    } else if (phase_ >= Phase::kEnding) {
      // Ending already; drop what arrives.
    } else if (phase_ == Phase::kAwaitingOpen && !read_buffer_.has_open()) {
      EndLocked(grpc::Status(grpc::StatusCode::FAILED_PRECONDITION,
                             "the first NavigateRequest must carry `open`"),
                &actions);
    } else {
      // The robot's stream slot is claimed by the worker once the header is
      // validated (OpenSession), never here on unchecked input.
      AdvanceLocked(Phase::kStreaming);
      TimerLocked(&actions);  // the idle deadline may come before the open one
      frame_latency_.Read(read_buffer_);
      inbox_.push_back(std::move(read_buffer_));
      read_buffer_.Clear();
      env_->metrics->stream_queue_depth().Increment();
      ScheduleLocked(&actions);
      if (static_cast<int>(inbox_.size()) < env_->limits.stream_queue_depth) {
        actions.start_read = true;
      } else {
        reads_paused_ = true;
        env_->metrics->CountBackpressure();
      }
    }
  }
  Run(std::move(actions));
}

void NavigateReactor::OnWriteDone(bool ok) {
  ReactorActions actions;
  {
    absl::MutexLock lock(&mutex_);
    write_in_flight_ = false;
    if (ok) last_progress_ = absl::Now();
    if (!ok) {
      // The client is gone; treat as a cancel.
      cancelled_ = true;
      outbox_.clear();
      EndLocked(grpc::Status(grpc::StatusCode::CANCELLED, "the client went away"), &actions);
    } else {
      frame_latency_.Written(write_buffer_);
      WriteLocked(&actions);
      // Room in the outbox again: processing may go on.
      if (!inbox_.empty() || phase_ >= Phase::kInputDone) ScheduleLocked(&actions);
      FinishLocked(&actions);
    }
  }
  Run(std::move(actions));
}

void NavigateReactor::OnCancel() {
  ReactorActions actions;
  {
    absl::MutexLock lock(&mutex_);
    cancelled_ = true;
    env_->metrics->stream_queue_depth().Decrement(static_cast<double>(inbox_.size()));
    inbox_.clear();  // not processed; the robot resends them after resuming
    EndLocked(grpc::Status(grpc::StatusCode::CANCELLED, "the call was cancelled"), &actions);
  }
  Run(std::move(actions));
}

void NavigateReactor::Revoke(const absl::Status& why) {
  // On the reloading thread; Finish, if it comes to that, only schedules
  // OnDone, and standing_'s destructor there waits for this to return.
  ReactorActions actions;
  {
    absl::MutexLock lock(&mutex_);
    EndLocked(ToGrpcStatus(why), &actions);
  }
  Run(std::move(actions));
}

void NavigateReactor::OnDone() {
  {
    absl::MutexLock lock(&mutex_);
    env_->metrics->stream_queue_depth().Decrement(static_cast<double>(inbox_.size()));
    if (!robot_slot_.empty()) env_->slots.ReleaseRobot(robot_slot_);
    ReleaseUnopenedLocked();
  }
  if (holds_stream_slot_) env_->slots.ReleaseStream();
  rpc_timer_.Observe(env_->metrics);  // before the stream stops counting as active
  env_->metrics->active_streams().Decrement();
  delete this;
}

absl::Status NavigateReactor::OpenSession(const topos::v1::OpenSession& open,
                                          std::vector<topos::v1::NavigateEvent>* events) {
  // Validate first, claim the robot's slot after: a bad header must neither
  // take one of the robot's slots nor key a slot by an unchecked id.
  TOPOS_RETURN_IF_ERROR(ValidateOpenSession(open));
  TOPOS_ASSIGN_OR_RETURN(std::string map_id, ParseMapName(open.map(), "open.map"));
  TOPOS_RETURN_IF_ERROR(CheckRoutingHeader(*context_, map_id));
  // Before the map is looked up: nothing is said of whether it exists.
  TOPOS_ASSIGN_OR_RETURN(standing_,
                         env_->access->Register(credentials_, map_id, Role::ROLE_NAVIGATE,
                                                [this](absl::Status why) { Revoke(why); }));
  TOPOS_ASSIGN_OR_RETURN(std::shared_ptr<MapRuntime> runtime, env_->registry->Get(map_id));
  if (!env_->slots.AcquireRobot(open.robot_id())) {
    return absl::ResourceExhaustedError(absl::StrCat("robot ", open.robot_id(), " already has ",
                                                     env_->limits.max_streams_per_robot,
                                                     " Navigate streams open"));
  }
  {
    absl::MutexLock lock(&mutex_);
    robot_slot_ = open.robot_id();
  }
  // Acknowledge often enough for the client's window (navigate.proto,
  // OpenSession.acknowledgement_window): a window below the checkpoint
  // interval would otherwise stall the client for good.
  SessionOptions session_options = env_->limits.session;
  if (open.acknowledgement_window() > 0) {
    session_options.checkpoint_interval =
        std::min<int64_t>(session_options.checkpoint_interval,
                          std::max<int64_t>(1, open.acknowledgement_window() / 2));
  }
  absl::StatusOr<std::unique_ptr<RobotSession>> session =
      RobotSession::Open(std::move(runtime), open, session_options, env_->metrics);
  if (!session.ok()) {
    absl::MutexLock lock(&mutex_);
    env_->slots.ReleaseRobot(robot_slot_);
    robot_slot_.clear();
    return session.status();
  }
  session_ = *std::move(session);
  events->push_back(session_->OpenedEvent());
  // Decisions the client may have missed (at-least-once delivery).
  return session_->ReplayDecisions(open.last_decision_id(), events);
}

absl::Status NavigateReactor::Handle(const topos::v1::NavigateRequest& request,
                                     std::vector<topos::v1::NavigateEvent>* events) {
  if (request.has_open()) {
    if (session_ != nullptr) {
      events->push_back(FrameErrorEvent(
          0, InvalidField("open", "only the first message may open a session; ignored")));
      return absl::OkStatus();
    }
    return OpenSession(request.open(), events);
  }
  if (session_ == nullptr) {
    return absl::FailedPreconditionError("no session is open");  // unreachable: checked on read
  }
  if (!request.has_frame()) {
    events->push_back(
        FrameErrorEvent(0, InvalidField("request", "one of open or frame is required")));
    return absl::OkStatus();
  }
  return session_->ProcessFrame(request.frame(), env_->decoder, events);
}

void NavigateReactor::Work() {
  while (true) {
    // What to do next, decided under the lock.
    std::optional<topos::v1::NavigateRequest> request;
    // Store the session keeping its open place and acknowledge it: the
    // write that proves a half-close (kConfirmingHalfClose).
    bool probe = false;
    bool close = false;
    bool close_open_place = false;
    bool idle = false;
    ReactorActions actions;
    {
      absl::MutexLock lock(&mutex_);
      const bool outbox_full = static_cast<int>(outbox_.size()) >= env_->limits.max_pending_events;
      if (phase_ < Phase::kEnding && !inbox_.empty() && !outbox_full) {
        request = std::move(inbox_.front());
        inbox_.pop_front();
        env_->metrics->stream_queue_depth().Decrement();
        if (reads_paused_ && phase_ <= Phase::kStreaming &&
            static_cast<int>(inbox_.size()) < env_->limits.stream_queue_depth) {
          reads_paused_ = false;
          actions.start_read = true;
        }
      } else if (phase_ == Phase::kInputDone && inbox_.empty()) {
        // IsCancelled again: the cancel may have become known since the
        // failed read. Not cancelled is no proof, though: the probe is.
        if (!cancelled_ && !context_->IsCancelled() && session_ != nullptr &&
            session_->has_unfinished_run()) {
          probe = true;
          AdvanceLocked(Phase::kConfirmingHalfClose);
        } else {
          close = true;  // nothing to close, or the call is gone
        }
      } else if (phase_ == Phase::kConfirmingHalfClose && half_close_probe_queued_ &&
                 outbox_.empty() && !write_in_flight_ && half_close_confirmed_) {
        // Every event, the probe last, reached the transport, and no reset
        // followed within kHalfCloseGrace: the read failed on a half-close.
        close = true;
        close_open_place = !cancelled_ && !context_->IsCancelled();
      } else if (phase_ == Phase::kConfirmingHalfClose && half_close_probe_queued_ &&
                 outbox_.empty() && !write_in_flight_ &&
                 half_close_grace_end_ == absl::InfiniteFuture()) {
        // The probe is written; OnTimer confirms after the grace.
        half_close_grace_end_ = absl::Now() + kHalfCloseGrace;
        idle = true;
        worker_scheduled_ = false;
        FinishLocked(&actions);  // arms the timer for the grace
      } else if (phase_ == Phase::kEnding) {
        close = true;
      } else {
        // Idle, or paused on a full outbox (OnWriteDone reschedules).
        idle = true;
        worker_scheduled_ = false;
        FinishLocked(&actions);
      }
    }
    // A Finish only when idle: otherwise worker_scheduled_ is still set.
    Run(std::move(actions));
    if (idle) return;  // `this` may be gone

    std::vector<topos::v1::NavigateEvent> events;
    absl::Status status;
    if (request.has_value()) {
      status = Handle(*request, &events);
    } else if (probe) {
      status = session_->StoreAndAcknowledge(&events);
    } else if (close) {
      if (session_ != nullptr) status = session_->Close(close_open_place, &events);
      session_.reset();  // detaches from the map
    }

    ReactorActions after;
    {
      absl::MutexLock lock(&mutex_);
      if (!cancelled_) {
        for (auto& event : events) outbox_.push_back(std::move(event));
      }
      if (probe) half_close_probe_queued_ = true;
      if (!status.ok()) {
        // Drop the live session: the stored state is intact and is what a
        // resume continues from.
        session_.reset();
        env_->metrics->stream_queue_depth().Decrement(static_cast<double>(inbox_.size()));
        inbox_.clear();
      }
      if (close || !status.ok()) {
        if (phase_ < Phase::kEnding) end_status_ = ToGrpcStatus(status);
        phase_ = Phase::kClosed;
      }
      WriteLocked(&after);
      TimerLocked(&after);  // cancelled once the session is closed
    }
    // Never a Finish here: worker_scheduled_ is still set.
    Run(std::move(after));
  }
}

}  // namespace topos::server

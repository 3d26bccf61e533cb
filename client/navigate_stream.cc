#include "client/navigate_stream.h"

#include <algorithm>
#include <chrono>
#include <deque>
#include <thread>

#include "absl/base/thread_annotations.h"
#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "client/server_channels.h"
#include "grpcpp/grpcpp.h"
#include "topos/v1/topos_service.grpc.pb.h"

namespace topos::client {

using Clock = std::chrono::system_clock;

struct NavigateStream::State {
  ServerChannels* channels = nullptr;
  std::string map;
  std::string robot_id;
  EventCallback on_event;

  // The live stream. Replaced on reconnect, only by the sending thread, and
  // only after the reader thread of the old stream has been joined;
  // `context` is replaced under mu (Cancel reads it from other threads).
  ServerChannels::Endpoint* endpoint = nullptr;
  std::unique_ptr<grpc::ClientContext> context;
  std::unique_ptr<grpc::ClientReaderWriter<v1::NavigateRequest, v1::NavigateEvent>> stream;
  std::thread reader;

  mutable absl::Mutex mu;
  std::string resume_token ABSL_GUARDED_BY(mu);
  std::string session_name ABSL_GUARDED_BY(mu);
  std::string server ABSL_GUARDED_BY(mu);
  uint64_t last_acknowledged ABSL_GUARDED_BY(mu) = 0;
  // The highest decision_id delivered to on_event: a resume asks for the
  // decisions above it, and a repeat (at most this) is dropped.
  uint64_t last_decision_id ABSL_GUARDED_BY(mu) = 0;
  std::deque<v1::Frame> unacknowledged ABSL_GUARDED_BY(mu);
  bool opened ABSL_GUARDED_BY(mu) = false;        // this stream's SessionOpened arrived
  bool stream_ended ABSL_GUARDED_BY(mu) = false;  // the reader saw the end
  grpc::Status end_status ABSL_GUARDED_BY(mu);
  absl::Time last_event ABSL_GUARDED_BY(mu);  // when the server last said anything
  int reconnects ABSL_GUARDED_BY(mu) = 0;
  bool cancelled ABSL_GUARDED_BY(mu) = false;  // Cancel() was called

  int window() const { return channels->options().max_unacknowledged_frames; }
  absl::Duration stall_timeout() const {
    return absl::FromChrono(channels->options().stall_timeout);
  }

  void DropAcknowledged(uint64_t upto) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu) {
    while (!unacknowledged.empty() && unacknowledged.front().sequence_number() <= upto) {
      unacknowledged.pop_front();
    }
  }

  void ReadLoop() {
    v1::NavigateEvent event;
    while (stream->Read(&event)) {
      bool repeat = false;
      {
        absl::MutexLock lock(&mu);
        last_event = absl::Now();
        if (event.decision_id() != 0) {
          repeat = event.decision_id() <= last_decision_id;
          last_decision_id = std::max(last_decision_id, event.decision_id());
        }
        if (event.has_session_opened()) {
          const v1::SessionOpened& o = event.session_opened();
          resume_token = o.resume_token();
          session_name = o.session();
          last_acknowledged = std::max(last_acknowledged, o.last_processed_sequence_number());
          DropAcknowledged(last_acknowledged);
          opened = true;
        } else if (event.has_acknowledgement()) {
          last_acknowledged =
              std::max(last_acknowledged, event.acknowledgement().sequence_number());
          DropAcknowledged(last_acknowledged);
        }
      }
      if (on_event && !repeat) on_event(event);
    }
    grpc::Status status = stream->Finish();
    absl::MutexLock lock(&mu);
    stream_ended = true;
    end_status = status;
  }

  void JoinReader() {
    if (reader.joinable()) reader.join();
  }

  // Opens a stream on the first address that connects, waits for the
  // session to open (at most rpc_timeout: a server that accepts the
  // connection but never answers is given up), then re-sends what the
  // server has not processed.
  grpc::Status Connect(Clock::time_point give_up) {
    JoinReader();
    absl::StatusOr<ServerChannels::Endpoint*> connected = channels->Connect(give_up);
    if (!connected.ok()) {
      return grpc::Status(grpc::StatusCode::UNAVAILABLE, std::string(connected.status().message()));
    }
    endpoint = *connected;
    auto new_context = channels->NewContext(Clock::time_point::max(), map);
    v1::NavigateRequest open_request;
    {
      absl::MutexLock lock(&mu);
      if (cancelled) return grpc::Status(grpc::StatusCode::CANCELLED, "the session was cancelled");
      context = std::move(new_context);
      stream = endpoint->topos->Navigate(context.get());
      v1::OpenSession* open = open_request.mutable_open();
      open->set_map(map);
      open->set_robot_id(robot_id);
      open->set_resume_token(resume_token);
      open->set_last_acknowledged_sequence_number(last_acknowledged);
      open->set_acknowledgement_window(static_cast<uint32_t>(window()));
      open->set_last_decision_id(last_decision_id);
      opened = false;
      stream_ended = false;
      end_status = grpc::Status::OK;
      last_event = absl::Now();
      server = endpoint->target;
    }
    reader = std::thread([this] { ReadLoop(); });
    stream->Write(open_request);  // a failure shows as the stream's end
    std::deque<v1::Frame> resend;
    bool answered_in_time;
    bool session_opened;
    grpc::Status refused;
    {
      absl::MutexLock lock(&mu);
      auto answered = [this]() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu) { return opened || stream_ended; };
      answered_in_time = mu.AwaitWithTimeout(absl::Condition(&answered),
                                             absl::FromChrono(channels->options().rpc_timeout));
      session_opened = opened;
      refused = end_status;
      resend = unacknowledged;
    }
    if (!answered_in_time) {
      context->TryCancel();
      JoinReader();
      return grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED,
                          absl::StrCat("server ", endpoint->target, " did not open the session"));
    }
    if (!session_opened) {
      JoinReader();  // the stream has ended
      return refused.ok() ? grpc::Status(grpc::StatusCode::INTERNAL,
                                         "the stream ended before the session opened")
                          : refused;
    }
    for (const v1::Frame& frame : resend) {
      v1::NavigateRequest request;
      *request.mutable_frame() = frame;
      if (!stream->Write(request)) break;  // the reader reports the end
    }
    return grpc::Status::OK;
  }

  // Drops the stream and reconnects with back-off until the budget runs
  // out or the server refuses.
  absl::Status Reconnect() {
    if (context) context->TryCancel();
    JoinReader();
    const ClientOptions& options = channels->options();
    const auto give_up = Clock::now() + options.reconnect_budget;
    std::chrono::milliseconds backoff = options.initial_backoff;
    for (;;) {
      {
        absl::MutexLock lock(&mu);
        if (cancelled) return absl::CancelledError("the session was cancelled");
      }
      grpc::Status s = Connect(give_up);
      if (s.ok()) {
        absl::MutexLock lock(&mu);
        ++reconnects;
        return absl::OkStatus();
      }
      if (!IsRetryable(s.error_code())) return ToAbsl(s);
      if (endpoint != nullptr) channels->MarkFailed(endpoint);
      if (Clock::now() + backoff > give_up) {
        return absl::UnavailableError(
            absl::StrCat("reconnect budget exhausted: ", s.error_message()));
      }
      std::this_thread::sleep_for(backoff);
      backoff = std::min(backoff * 2, options.max_backoff);
    }
  }

  // Waits until `ready` or the stream ends; true when the server has said
  // nothing for stall_timeout while we wait (the stream is then dead).
  bool AwaitOrStall(const absl::Condition& ready) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu) {
    while (!mu.AwaitWithTimeout(ready, stall_timeout())) {
      if (absl::Now() - last_event >= stall_timeout()) return true;
    }
    return false;
  }
};

NavigateStream::NavigateStream(std::unique_ptr<State> state) : state_(std::move(state)) {}

NavigateStream::~NavigateStream() {
  Cancel();
  state_->JoinReader();
}

void NavigateStream::Cancel() {
  absl::MutexLock lock(&state_->mu);
  state_->cancelled = true;
  if (state_->context) state_->context->TryCancel();
}

absl::StatusOr<std::unique_ptr<NavigateStream>> NavigateStream::Open(ServerChannels* channels,
                                                                     const std::string& map,
                                                                     const std::string& robot_id,
                                                                     EventCallback on_event) {
  auto state = std::make_unique<State>();
  state->channels = channels;
  state->map = map;
  state->robot_id = robot_id;
  state->on_event = std::move(on_event);
  grpc::Status s = state->Connect(Clock::now() + channels->options().reconnect_budget);
  if (!s.ok()) return ToAbsl(s);
  return std::unique_ptr<NavigateStream>(new NavigateStream(std::move(state)));
}

absl::Status NavigateStream::Send(const v1::Frame& frame) {
  State& st = *state_;
  for (;;) {
    bool ended = false;
    bool stalled = false;
    {
      absl::MutexLock lock(&st.mu);
      auto room = [&st]() ABSL_EXCLUSIVE_LOCKS_REQUIRED(st.mu) {
        return st.stream_ended || static_cast<int>(st.unacknowledged.size()) < st.window();
      };
      stalled = st.AwaitOrStall(absl::Condition(&room));
      ended = st.stream_ended;
      if (ended && st.end_status.ok()) {
        return absl::FailedPreconditionError("the server closed the session");
      }
      if (ended && !IsRetryable(st.end_status.error_code())) return ToAbsl(st.end_status);
      if (!ended && !stalled) st.unacknowledged.push_back(frame);
    }
    if (ended || stalled) {
      absl::Status r = st.Reconnect();
      if (!r.ok()) return r;
      continue;
    }
    v1::NavigateRequest request;
    *request.mutable_frame() = frame;
    if (st.stream->Write(request)) return absl::OkStatus();
    // The frame is queued for re-sending; reconnect now (the reader sees the
    // broken stream and ends).
    return st.Reconnect();
  }
}

absl::Status NavigateStream::Finish() {
  State& st = *state_;
  // Each round half-closes the stream; one that breaks is resumed and
  // half-closed again, so the server closes the robot's last place.
  constexpr int kMaxRounds = 10;
  absl::Status last = absl::OkStatus();
  for (int round = 0; round < kMaxRounds; ++round) {
    st.stream->WritesDone();
    bool stalled;
    grpc::Status status;
    {
      absl::MutexLock lock(&st.mu);
      auto ended = [&st]() ABSL_EXCLUSIVE_LOCKS_REQUIRED(st.mu) { return st.stream_ended; };
      stalled = st.AwaitOrStall(absl::Condition(&ended));
      status = st.end_status;
    }
    if (!stalled) {
      st.JoinReader();
      if (status.ok() || !IsRetryable(status.error_code())) return ToAbsl(status);
      last = ToAbsl(status);
    }
    absl::Status r = st.Reconnect();
    if (!r.ok()) return r;
  }
  return absl::UnavailableError(absl::StrCat("the stream kept breaking: ", last.message()));
}

std::string NavigateStream::resume_token() const {
  absl::MutexLock lock(&state_->mu);
  return state_->resume_token;
}

std::string NavigateStream::session_name() const {
  absl::MutexLock lock(&state_->mu);
  return state_->session_name;
}

uint64_t NavigateStream::last_acknowledged() const {
  absl::MutexLock lock(&state_->mu);
  return state_->last_acknowledged;
}

int NavigateStream::reconnects() const {
  absl::MutexLock lock(&state_->mu);
  return state_->reconnects;
}

std::string NavigateStream::server() const {
  absl::MutexLock lock(&state_->mu);
  return state_->server;
}

}  // namespace topos::client

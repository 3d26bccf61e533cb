// NavigateStream: the client side of one robot's Navigate session, a
// stream that survives dropped connections.
//
// Send delivers frames in order; every NavigateEvent goes to a callback.
// Frames are kept until the server acknowledges them (at most
// ClientOptions::max_unacknowledged_frames; Send waits beyond that). When
// the stream breaks (server restart, Wi-Fi drop, a server that stops
// answering for stall_timeout) the session reconnects — to the next server
// address if the current one is unreachable — with its resume token and
// bounded exponential back-off, and re-sends the frames the server has not
// processed, so nothing is lost or counted twice. Decisions (PlaceLearned,
// PlaceRecognized) reach the callback exactly once across reconnects and
// server crashes: the resume asks the server for those after the last one
// delivered (OpenSession.last_decision_id), and a repeat is dropped. Send
// blocks while it waits: a camera thread should hand frames to a FrameFeed
// (client/frame_feed.h) instead.
//
// Thread-safety: Send and Finish are called by one thread; Cancel and the
// accessors from any. The event callback runs on an internal reader
// thread, one event at a time, in the server's order.
#ifndef TOPOS_CLIENT_NAVIGATE_STREAM_H_
#define TOPOS_CLIENT_NAVIGATE_STREAM_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "topos/v1/navigate.pb.h"

namespace topos::client {

class ServerChannels;

class NavigateStream {
 public:
  using EventCallback = std::function<void(const v1::NavigateEvent&)>;

  ~NavigateStream();

  // Sends one frame (its sequence_number must grow by at least 1 each
  // call). Blocks while the server applies back-pressure or the window is
  // full. Reconnects and re-sends transparently; fails only when the server
  // ends the session (its status) or the reconnect budget runs out
  // (UNAVAILABLE).
  absl::Status Send(const v1::Frame& frame);

  // Half-closes, waits until the server has processed and acknowledged
  // everything (reconnecting if needed), and returns the stream's status.
  absl::Status Finish();

  // Ends the stream at once from any thread (the server keeps the session
  // for a resume, as after a dropped link); a Send or Finish in progress,
  // and every later one, returns CANCELLED.
  void Cancel();

  // The server's resume token (empty before the session opened).
  std::string resume_token() const;
  // The session's name, `maps/{map}/sessions/{session}`.
  std::string session_name() const;
  // Highest sequence number the server acknowledged as durable.
  uint64_t last_acknowledged() const;
  // Number of times the session reconnected.
  int reconnects() const;
  // The address of the server the stream is on now.
  std::string server() const;

 private:
  friend class NavigationClient;
  struct State;
  // Opens the stream (first connection); the status of the server's answer.
  static absl::StatusOr<std::unique_ptr<NavigateStream>> Open(ServerChannels* channels,
                                                              const std::string& map,
                                                              const std::string& robot_id,
                                                              EventCallback on_event);
  explicit NavigateStream(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

}  // namespace topos::client

#endif  // TOPOS_CLIENT_NAVIGATE_STREAM_H_

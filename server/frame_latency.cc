#include "server/frame_latency.h"

namespace topos::server {

void FrameLatency::Read(const topos::v1::NavigateRequest& request) {
  if (!request.has_frame() || read_at_.size() >= kMaxPending) return;
  // A re-sent number restarts its clock: the robot waits from the resend.
  read_at_[request.frame().sequence_number()] = std::chrono::steady_clock::now();
}

void FrameLatency::Written(const topos::v1::NavigateEvent& event) {
  uint64_t sequence_number = 0;
  if (event.has_frame_result()) {
    sequence_number = event.frame_result().sequence_number();
  } else if (event.has_frame_error()) {
    sequence_number = event.frame_error().sequence_number();
  } else {
    return;
  }
  auto it = read_at_.find(sequence_number);
  if (it == read_at_.end()) return;
  metrics_->ObserveFrameEventLatency(
      std::chrono::duration<double>(std::chrono::steady_clock::now() - it->second).count());
  read_at_.erase(it);
}

}  // namespace topos::server

#include "server/service_env.h"

#include "grpcpp/support/status.h"

namespace topos::server {

bool StreamSlots::AcquireStream() {
  absl::MutexLock lock(&mutex_);
  if (streams_ >= limits_.max_streams) return false;
  ++streams_;
  return true;
}

void StreamSlots::ReleaseStream() {
  absl::MutexLock lock(&mutex_);
  --streams_;
}

bool StreamSlots::AcquireRobot(const std::string& robot_id) {
  absl::MutexLock lock(&mutex_);
  int& count = robots_[robot_id];
  if (count >= limits_.max_streams_per_robot) return false;
  ++count;
  return true;
}

void StreamSlots::ReleaseRobot(const std::string& robot_id) {
  absl::MutexLock lock(&mutex_);
  if (auto it = robots_.find(robot_id); it != robots_.end() && --it->second <= 0) {
    robots_.erase(it);
  }
}

grpc::Status ToGrpcStatus(const absl::Status& status) {
  if (status.ok()) return grpc::Status::OK;
  return grpc::Status(static_cast<grpc::StatusCode>(status.code()), std::string(status.message()));
}

const char* CodeName(int code) {
  static const char* const kNames[] = {"OK",
                                       "CANCELLED",
                                       "UNKNOWN",
                                       "INVALID_ARGUMENT",
                                       "DEADLINE_EXCEEDED",
                                       "NOT_FOUND",
                                       "ALREADY_EXISTS",
                                       "PERMISSION_DENIED",
                                       "RESOURCE_EXHAUSTED",
                                       "FAILED_PRECONDITION",
                                       "ABORTED",
                                       "OUT_OF_RANGE",
                                       "UNIMPLEMENTED",
                                       "INTERNAL",
                                       "UNAVAILABLE",
                                       "DATA_LOSS",
                                       "UNAUTHENTICATED"};
  return code >= 0 && code <= 16 ? kNames[code] : "UNKNOWN";
}

}  // namespace topos::server

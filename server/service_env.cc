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

bool StreamSlots::AcquireKeyed(std::map<std::string, int>* counts, const std::string& key,
                               int limit) {
  int& count = (*counts)[key];
  if (count >= limit) {
    if (count == 0) counts->erase(key);
    return false;
  }
  ++count;
  return true;
}

void StreamSlots::ReleaseKeyed(std::map<std::string, int>* counts, const std::string& key) {
  if (auto it = counts->find(key); it != counts->end() && --it->second <= 0) counts->erase(it);
}

bool StreamSlots::AcquireRobot(const std::string& robot_id) {
  absl::MutexLock lock(&mutex_);
  return AcquireKeyed(&robots_, robot_id, limits_.max_streams_per_robot);
}

void StreamSlots::ReleaseRobot(const std::string& robot_id) {
  absl::MutexLock lock(&mutex_);
  ReleaseKeyed(&robots_, robot_id);
}

bool StreamSlots::AcquireUnopened(const std::string& waiter) {
  absl::MutexLock lock(&mutex_);
  return AcquireKeyed(&unopened_, waiter, limits_.max_unopened_streams);
}

void StreamSlots::ReleaseUnopened(const std::string& waiter) {
  absl::MutexLock lock(&mutex_);
  ReleaseKeyed(&unopened_, waiter);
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

// RpcTimer: times one streaming RPC for topos_rpc_duration_seconds{method,
// code} — started with the reactor, given its final status at Finish, and
// observed in OnDone (unary RPCs are timed by ToposService::RunUnary).
//
// Thread-safe: Record may run on any thread, Observe after it (OnDone).
#ifndef TOPOS_SERVER_RPC_TIMER_H_
#define TOPOS_SERVER_RPC_TIMER_H_

#include <atomic>
#include <chrono>

#include "grpcpp/support/status.h"
#include "server/metrics.h"
#include "server/service_env.h"

namespace topos::server {

class RpcTimer {
 public:
  // `method`: the RPC's short name, a string literal ("Navigate").
  explicit RpcTimer(const char* method)
      : method_(method), start_(std::chrono::steady_clock::now()) {}

  // Notes the code the RPC finishes with; returns `status` for Finish().
  grpc::Status Record(grpc::Status status) {
    code_.store(static_cast<int>(status.error_code()));
    return status;
  }

  void Observe(ServerMetrics* metrics) const {
    metrics->ObserveRpc(
        method_, CodeName(code_.load()),
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count());
  }

 private:
  const char* const method_;
  const std::chrono::steady_clock::time_point start_;
  // CANCELLED until a status is recorded (a call that never finished).
  std::atomic<int> code_{static_cast<int>(grpc::StatusCode::CANCELLED)};
};

}  // namespace topos::server

#endif  // TOPOS_SERVER_RPC_TIMER_H_

// Health checks for tests: grpc.health.v1.Health/Check over a real channel,
// without compiling the health proto (the request for service "" is the
// empty message; the response is one enum field).
#ifndef TOPOS_TESTS_SUPPORT_HEALTH_CHECK_H_
#define TOPOS_TESTS_SUPPORT_HEALTH_CHECK_H_

#include <chrono>
#include <string>

namespace topos::testing {

// Health/Check for service "" on 127.0.0.1:`port`: "SERVING",
// "NOT_SERVING", "RPC <code>" when the call itself fails (the port is
// closed, the deadline passed), or "unexpected response".
std::string HealthStatus(int port,
                         std::chrono::milliseconds deadline = std::chrono::seconds(10));

}  // namespace topos::testing

#endif  // TOPOS_TESTS_SUPPORT_HEALTH_CHECK_H_

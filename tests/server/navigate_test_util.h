// Helpers for the loopback gRPC tests of the server: synthetic descriptor
// streams and a Navigate client (the server itself:
// tests/support/loopback_server.h).
#ifndef TOPOS_TESTS_SERVER_NAVIGATE_TEST_UTIL_H_
#define TOPOS_TESTS_SERVER_NAVIGATE_TEST_UTIL_H_

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "bench/lib/synthetic_descriptors.h"
#include "grpcpp/grpcpp.h"
#include "server/topos_server.h"
#include "tests/support/loopback_server.h"
#include "topos/v1/topos_service.grpc.pb.h"

namespace topos::testing {

// See bench/lib/synthetic_descriptors.h.
using ::topos::bench::SyntheticDescriptor;

// Frames: for each place id in `places`, `frames_per_place` frames of it
// followed by `transition` transition frames; sequence numbers from
// `first_sequence`.
std::vector<topos::v1::Frame> SyntheticRun(const std::vector<int>& places, int frames_per_place,
                                           int transition, uint64_t fingerprint,
                                           uint64_t first_sequence = 1);

struct SessionResult {
  std::vector<topos::v1::NavigateEvent> events;
  grpc::Status status;
  int Count(topos::v1::NavigateEvent::EventCase kind) const;
};

// Opens a session, sends `frames`, half-closes, reads every event.
SessionResult RunSession(topos::v1::Topos::Stub* stub, const topos::v1::OpenSession& open,
                         const std::vector<topos::v1::Frame>& frames);

// Sends raw requests (no automatic open), half-closes, reads every event.
SessionResult RunRequests(topos::v1::Topos::Stub* stub,
                          const std::vector<topos::v1::NavigateRequest>& requests);

topos::v1::OpenSession OpenFor(const std::string& map, const std::string& robot);

// Creates map `id` with `config`; fails the test (and returns an empty Map)
// on error.
topos::v1::Map CreateTestMap(topos::v1::Topos::Stub* stub, const std::string& id,
                             const topos::v1::MapConfig& config = {});

// RunSession, retried while it fails with ABORTED ("the session is attached
// to another stream": a previous stream of the session is still storing its
// state), until `timeout`. The retry is bounded by time, not by attempts, so
// a loaded machine (a slow fsync in the old stream's clean-up) does not turn
// into a failure; any other outcome is returned at once.
SessionResult RunSessionRetryingAborted(topos::v1::Topos::Stub* stub,
                                        const topos::v1::OpenSession& open,
                                        const std::vector<topos::v1::Frame>& frames,
                                        std::chrono::milliseconds timeout);

// Sum of a counter or gauge family's values in `server`'s registry; -1 when
// the family does not exist.
double MetricValue(server::ToposServer& server, const std::string& family);

}  // namespace topos::testing

#endif  // TOPOS_TESTS_SERVER_NAVIGATE_TEST_UTIL_H_

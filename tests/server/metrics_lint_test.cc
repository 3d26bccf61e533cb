// /metrics lint: a real server with its Prometheus endpoint on port 0, a few
// frames streamed and RPCs made, /metrics scraped over HTTP and checked
// against Prometheus's conventions (tests/server/prometheus_lint.h), and
// the families the server must export checked to exist. The checker itself
// is tested first on expositions that break each rule.
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_join.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "server/topos_server.h"
#include "tests/server/navigate_test_util.h"
#include "tests/server/prometheus_lint.h"
#include "tests/support/test_data.h"

namespace topos::testing {
namespace {

using topos::v1::NavigateEvent;

PrometheusLintOptions ToposLintOptions() {
  PrometheusLintOptions options;
  std::set<std::string> codes;
  for (const char* code : {"OK", "CANCELLED", "UNKNOWN", "INVALID_ARGUMENT", "DEADLINE_EXCEEDED",
                           "NOT_FOUND", "ALREADY_EXISTS", "PERMISSION_DENIED", "RESOURCE_EXHAUSTED",
                           "FAILED_PRECONDITION", "ABORTED", "OUT_OF_RANGE", "UNIMPLEMENTED",
                           "INTERNAL", "UNAVAILABLE", "DATA_LOSS", "UNAUTHENTICATED"}) {
    codes.insert(code);
  }
  options.allowed_labels = {
      {"status", {"first", "coherent", "incoherent", "uninformative", "duplicate", "error"}},
      {"stage", {"decode", "descriptor", "detect", "memory", "persist"}},
      {"result", {"recognized", "learned"}},
      {"method",
       {"CreateMap", "GetMap", "ListMaps", "DeleteMap", "Navigate", "Recognize", "ListPlaces",
        "GetPlace", "WatchMap", "ExportMap", "ImportMap", "SetMapState"}},
      {"code", codes},
      {"version", {}},  // one series: the build's version
  };
  return options;
}

std::string Problems(const std::string& text) {
  return absl::StrJoin(LintPrometheusText(text, ToposLintOptions()), "\n");
}

TEST(PrometheusLintTest, ACleanExpositionPasses) {
  const std::string text =
      "# HELP topos_things_total Things.\n"
      "# TYPE topos_things_total counter\n"
      "topos_things_total{status=\"error\"} 3\n"
      "# HELP topos_wait_seconds Waits.\n"
      "# TYPE topos_wait_seconds histogram\n"
      "topos_wait_seconds_bucket{stage=\"decode\",le=\"0.1\"} 1\n"
      "topos_wait_seconds_bucket{stage=\"decode\",le=\"+Inf\"} 2\n"
      "topos_wait_seconds_sum{stage=\"decode\"} 0.5\n"
      "topos_wait_seconds_count{stage=\"decode\"} 2\n"
      "# HELP exposer_request_latencies Library metric, exempt from naming.\n"
      "# TYPE exposer_request_latencies summary\n"
      "exposer_request_latencies_count 1\n"
      "exposer_request_latencies_sum 12\n";
  EXPECT_EQ(Problems(text), "");
}

TEST(PrometheusLintTest, EachBrokenRuleIsReported) {
  struct Case {
    const char* what;
    std::string text;
    const char* expected;  // a fragment of the problem reported
  };
  const std::vector<Case> cases = {
      {"no HELP", "# TYPE topos_a_total counter\ntopos_a_total 1\n", "no # HELP"},
      {"no TYPE", "# HELP topos_a_total A.\ntopos_a_total 1\n", "no # TYPE"},
      {"counter without _total", "# HELP topos_a A.\n# TYPE topos_a counter\ntopos_a 1\n",
       "not _total"},
      {"gauge with _total",
       "# HELP topos_a_total A.\n# TYPE topos_a_total gauge\ntopos_a_total 1\n", "only counters"},
      {"no project prefix", "# HELP frames_total A.\n# TYPE frames_total counter\nframes_total 1\n",
       "does not start with topos_"},
      {"robot id as a label",
       "# HELP topos_a_total A.\n# TYPE topos_a_total counter\ntopos_a_total{robot=\"r7\"} 1\n",
       "label robot is not a known bounded label"},
      {"unexpected label value",
       "# HELP topos_a_total A.\n# TYPE topos_a_total counter\ntopos_a_total{status=\"r7\"} 1\n",
       "unexpected value 'r7'"},
      {"histogram in milliseconds",
       "# HELP topos_t_milliseconds T.\n# TYPE topos_t_milliseconds histogram\n"
       "topos_t_milliseconds_bucket{le=\"+Inf\"} 1\ntopos_t_milliseconds_sum 1\n"
       "topos_t_milliseconds_count 1\n",
       "base units"},
      {"buckets not cumulative",
       "# HELP topos_t_seconds T.\n# TYPE topos_t_seconds histogram\n"
       "topos_t_seconds_bucket{le=\"0.1\"} 5\ntopos_t_seconds_bucket{le=\"+Inf\"} 4\n"
       "topos_t_seconds_sum 1\ntopos_t_seconds_count 4\n",
       "not cumulative"},
      {"no +Inf bucket",
       "# HELP topos_t_seconds T.\n# TYPE topos_t_seconds histogram\n"
       "topos_t_seconds_bucket{le=\"0.1\"} 1\ntopos_t_seconds_sum 1\ntopos_t_seconds_count 1\n",
       "+Inf"},
      {"no _count",
       "# HELP topos_t_seconds T.\n# TYPE topos_t_seconds histogram\n"
       "topos_t_seconds_bucket{le=\"+Inf\"} 1\ntopos_t_seconds_sum 1\n",
       "no _count"},
      {"a series twice", "# HELP topos_g G.\n# TYPE topos_g gauge\ntopos_g 1\ntopos_g 2\n",
       "appears twice"},
      {"invalid name", "# HELP topos-g G.\n# TYPE topos-g gauge\ntopos-g 1\n", "invalid name"},
      {"not the format", "topos_g{status=\"x 1\n", "line 1"},
  };
  for (const Case& c : cases) {
    const std::string problems = Problems(c.text);
    EXPECT_NE(problems.find(c.expected), std::string::npos)
        << c.what << ": expected a problem containing '" << c.expected << "', got:\n"
        << problems;
  }
}

TEST(MetricsEndpointTest, ScrapedMetricsFollowPrometheusConventions) {
  ScratchDir dir;
  server::ServerOptions options = LoopbackOptions((dir.path() / "db").string());
  options.metrics_listen = "127.0.0.1:0";
  auto started = server::ToposServer::Start(options);
  ASSERT_TRUE(started.ok()) << started.status();
  std::unique_ptr<server::ToposServer> server = *std::move(started);
  ASSERT_GT(server->metrics_port(), 0);
  auto stub = Connect(server->port());

  // Enough traffic for every family to have a series: learned places, a
  // recognised revisit (permissive threshold), a bad frame, a duplicate,
  // unary calls with an error, a second robot stream.
  // The coherency detector: the view-change one (the map default) marks no
  // frame incoherent, and every status should show up here.
  topos::v1::MapConfig config;
  config.mutable_memory()->set_recognition_threshold(0.3);
  // The revisit is robot-m's own place 0, which its SVMs do not vote for
  // (η < 0.01 on these synthetic frames): no floor on the robot's own places.
  config.mutable_memory()->set_min_own_place_svm_votes(0.0);
  config.mutable_detector()->set_segmentation(topos::v1::SEGMENTATION_COHERENCY);
  const topos::v1::Map map = CreateTestMap(stub.get(), "metrics", config);
  std::vector<topos::v1::Frame> frames =
      SyntheticRun({0, 1, 2, 0}, 20, 6, map.descriptor_fingerprint());
  frames.push_back(frames.front());  // a duplicate
  topos::v1::Frame empty;
  empty.set_sequence_number(frames.size() + 1000);
  frames.push_back(empty);  // a FrameError
  SessionResult run = RunSession(stub.get(), OpenFor(map.name(), "robot-m"), frames);
  ASSERT_TRUE(run.status.ok()) << run.status.error_message();
  EXPECT_GE(run.Count(NavigateEvent::kPlaceRecognized), 1);
  {
    grpc::ClientContext context;
    topos::v1::GetMapRequest request;
    request.set_name("maps/absent");
    topos::v1::Map ignored;
    EXPECT_EQ(stub->GetMap(&context, request, &ignored).error_code(), grpc::StatusCode::NOT_FOUND);
  }

  // A stream's duration is observed when the server is done with it, just
  // after the client has its status.
  for (int i = 0; i < 500 && MetricValue(*server, "topos_active_streams") != 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  std::string content_type;
  absl::StatusOr<std::string> body = HttpGet(server->metrics_port(), "/metrics", &content_type);
  ASSERT_TRUE(body.ok()) << body.status();
  // prometheus-cpp 1.0 says "text/plain; charset=utf-8" without the
  // format's version=0.0.4, which Prometheus reads as the text format too.
  EXPECT_NE(content_type.find("text/plain"), std::string::npos) << content_type;

  const std::vector<std::string> problems = LintPrometheusText(*body, ToposLintOptions());
  EXPECT_TRUE(problems.empty()) << absl::StrJoin(problems, "\n") << "\n--- scraped:\n" << *body;

  absl::StatusOr<std::map<std::string, PrometheusFamily>> families = ParsePrometheusText(*body);
  ASSERT_TRUE(families.ok()) << families.status();
  std::printf("scraped %zu metric families, %zu bytes\n", families->size(), body->size());
  // The families the server must export, their types, and the label each
  // is broken down by.
  struct Required {
    const char* name;
    const char* type;
    const char* label;  // "" = none
  };
  const Required required[] = {
      {"topos_frames_processed_total", "counter", "status"},
      {"topos_stage_duration_seconds", "histogram", "stage"},
      {"topos_places_learned_total", "counter", ""},
      {"topos_recognitions_total", "counter", "result"},
      {"topos_active_streams", "gauge", ""},
      {"topos_stream_queue_depth", "gauge", ""},
      {"topos_backpressure_events_total", "counter", ""},
      {"topos_rpc_duration_seconds", "histogram", "code"},
      {"topos_db_write_duration_seconds", "histogram", ""},
      {"topos_db_write_errors_total", "counter", ""},
      {"topos_db_write_bytes_total", "counter", ""},
      {"topos_build_info", "gauge", "version"},
  };
  for (const Required& r : required) {
    auto it = families->find(r.name);
    ASSERT_NE(it, families->end()) << r.name << " is missing";
    EXPECT_EQ(it->second.type, r.type) << r.name;
    ASSERT_FALSE(it->second.samples.empty()) << r.name << " has no series";
    if (*r.label != '\0') {
      EXPECT_EQ(it->second.samples.front().labels.count(r.label), 1u) << r.name;
    }
  }
  // The breakdowns carry what happened.
  std::set<std::string> statuses, methods, stages;
  for (const auto& s : families->at("topos_frames_processed_total").samples) {
    statuses.insert(s.labels.at("status"));
  }
  for (const auto& s : families->at("topos_rpc_duration_seconds").samples) {
    methods.insert(s.labels.at("method") + "/" + s.labels.at("code"));
  }
  for (const auto& s : families->at("topos_stage_duration_seconds").samples) {
    stages.insert(s.labels.at("stage"));
  }
  for (const char* status : {"coherent", "incoherent", "duplicate", "error"}) {
    EXPECT_EQ(statuses.count(status), 1u) << status;
  }
  for (const char* method : {"CreateMap/OK", "GetMap/NOT_FOUND", "Navigate/OK"}) {
    EXPECT_EQ(methods.count(method), 1u) << method;
  }
  for (const char* stage : {"detect", "memory", "persist"}) {
    EXPECT_EQ(stages.count(stage), 1u) << stage;
  }
  EXPECT_EQ(families->at("topos_build_info").samples.size(), 1u);
}

}  // namespace
}  // namespace topos::testing

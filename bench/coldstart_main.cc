// topos-coldstart: how long a restarted server takes to open a big map, and
// the memory it needs to do so.
//
//   topos-coldstart [--places 100000] [--dir DIR] [--repeat 3] [--rebuild]
//
// The map: the synthetic fleet map of bench/lib/synthetic_map.h (--places
// places of 4 frames) at the map defaults' place-view length (756), learned
// with BulkLearn under the map defaults and stored the way the server stores
// it: a map created by the server's MapRegistry, then one place record, one
// PlaceLearned event and the tree node records per place, and the memory
// header, written with the server's record functions (server/map_records.h).
// Thumbnails and sessions are not stored (opening a map reads neither).
// The map is built once into DIR (default: the temp directory's
// topos-coldstart-<places>) by a child process, so the figures below are
// this process's alone; --rebuild builds it again.
//
// Each repetition then opens it as a restarted server does: MapStore::Open
// of the directory, and the first use of the map (MapRegistry::Get, i.e.
// MapRuntime::Load: map record, pipeline, every place, node and event
// record, the memory rebuilt by PlaceMemory::Restorer), then one recognition
// (a robot's first query). Prints a Markdown row and a JSON line per
// repetition: seconds for each step, CPU seconds, and the process's peak RSS
// (VmHWM) and RSS with the map open. The page cache is whatever the host
// has (warm after the build: a restart, not a cold boot). Exit status 0, or
// 2 when the run could not be made. Arguments are parsed with CLI11.
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>

#include "CLI/CLI.hpp"
#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "base/status_macros.h"
#include "bench/lib/load_generator.h"
#include "bench/lib/synthetic_map.h"
#include "core/map_config.h"
#include "core/place_memory.h"
#include "server/map_records.h"
#include "server/map_registry.h"
#include "server/metrics.h"
#include "server/resource_names.h"
#include "storage/map_store.h"

namespace topos {
namespace {

constexpr char kMapId[] = "coldstart";
constexpr int kFramesPerPlace = 4;
constexpr char kCompleteMarker[] = "COMPLETE";
// Records per unsynced batch while building.
constexpr int kBatchRecords = 600;

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

double CpuSeconds() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  auto s = [](const timeval& t) { return static_cast<double>(t.tv_sec) + 1e-6 * t.tv_usec; };
  return s(usage.ru_utime) + s(usage.ru_stime);
}

absl::Status BuildMap(const std::string& dir, int places) {
  std::filesystem::remove_all(dir);
  TOPOS_ASSIGN_OR_RETURN(std::unique_ptr<storage::MapStore> store,
                         storage::MapStore::Open(dir, storage::MapStoreOptions{}));
  server::ServerMetrics metrics("coldstart");
  server::MapRegistry registry(store.get(), &metrics);
  topos::v1::Map request;
  request.set_display_name("cold start benchmark");
  TOPOS_ASSIGN_OR_RETURN(topos::v1::Map map, registry.Create(kMapId, request, ""));
  TOPOS_ASSIGN_OR_RETURN(MapPipeline pipeline, MapPipelineOf(map));
  const PlaceMemoryOptions& options = pipeline.options.memory;

  const auto start = std::chrono::steady_clock::now();
  const bench::SyntheticMap synthetic(places, options.descriptor_length);
  // The header as the server writes it: taken from the memory of the first
  // place (the scale freezes with it), then only the next id moves.
  TOPOS_ASSIGN_OR_RETURN(PlaceMemory first, PlaceMemory::Create(options));
  TOPOS_RETURN_IF_ERROR(first.Learn(synthetic.Frames(0, kFramesPerPlace, 1), "bench").status());
  topos::v1::MemoryState header = first.ToProto();
  header.clear_places();
  header.clear_nodes();
  header.set_next_place_id(static_cast<uint64_t>(places) + 1);
  TOPOS_ASSIGN_OR_RETURN(PlaceMemory memory,
                         bench::BuildSyntheticMemory(synthetic, options, kFramesPerPlace));
  std::fprintf(stderr, "topos-coldstart: learned %d places in %.1f s\n", places, Seconds(start));

  storage::MapWriteBatch batch;
  auto flush = [&](bool last) -> absl::Status {
    batch.map_id = kMapId;
    batch.sync = last;
    absl::Status s = store->Write(batch);
    batch = storage::MapWriteBatch();
    return s;
  };
  for (uint64_t id = 1; id <= static_cast<uint64_t>(places); ++id) {
    TOPOS_ASSIGN_OR_RETURN(topos::v1::LearnedPlaceRecord record, memory.PlaceRecord(id));
    batch.writes.push_back(server::records::PutPlace(id, record));
    topos::v1::NavigateEvent event;
    event.set_map(map.name());
    event.mutable_place_learned()->set_place(server::PlaceName(kMapId, id));
    batch.writes.push_back(server::records::PutEvent(id, event));
    if (static_cast<int>(batch.writes.size()) >= kBatchRecords) TOPOS_RETURN_IF_ERROR(flush(false));
  }
  for (int key = 0; key < memory.tree().internal_count(); ++key) {
    TOPOS_ASSIGN_OR_RETURN(topos::v1::TreeNodeRecord record, memory.NodeRecord(key));
    batch.writes.push_back(server::records::PutTreeNode(key, record));
    if (static_cast<int>(batch.writes.size()) >= kBatchRecords) TOPOS_RETURN_IF_ERROR(flush(false));
  }
  batch.writes.push_back(server::records::PutMemoryHeader(header));
  map.set_place_count(places);
  map.set_frame_count(static_cast<int64_t>(places) * kFramesPerPlace);
  batch.map = map;
  TOPOS_RETURN_IF_ERROR(flush(true));
  std::ofstream(std::filesystem::path(dir) / kCompleteMarker) << places << "\n";
  std::fprintf(stderr, "topos-coldstart: stored in %.1f s\n", Seconds(start));
  return absl::OkStatus();
}

// Builds the map in a child process, so this one's peak RSS is the open's.
absl::Status BuildMapInChild(const std::string& dir, int places) {
  const pid_t child = fork();
  if (child < 0) return absl::InternalError("fork failed");
  if (child == 0) {
    const absl::Status s = BuildMap(dir, places);
    if (!s.ok()) std::fprintf(stderr, "topos-coldstart: %s\n", s.ToString().c_str());
    _exit(s.ok() ? 0 : 2);
  }
  int status = 0;
  if (waitpid(child, &status, 0) != child || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    return absl::InternalError("building the map failed");
  }
  return absl::OkStatus();
}

struct OpenTimes {
  double store_s = 0.0, load_s = 0.0, recognise_s = 0.0, cpu_s = 0.0;
  int64_t place_count = 0;
  bool recognised = false;
  int64_t rss_kb = 0;
};

absl::StatusOr<OpenTimes> OpenMap(const std::string& dir, int places) {
  OpenTimes t;
  const double cpu = CpuSeconds();
  auto start = std::chrono::steady_clock::now();
  storage::MapStoreOptions store_options;
  store_options.create_if_missing = false;
  TOPOS_ASSIGN_OR_RETURN(std::unique_ptr<storage::MapStore> store,
                         storage::MapStore::Open(dir, store_options));
  t.store_s = Seconds(start);
  server::ServerMetrics metrics("coldstart");
  server::MapRegistry registry(store.get(), &metrics);
  start = std::chrono::steady_clock::now();
  TOPOS_ASSIGN_OR_RETURN(std::shared_ptr<server::MapRuntime> runtime, registry.Get(kMapId));
  t.load_s = Seconds(start);
  t.place_count = runtime->writer().map().place_count();
  const bench::SyntheticMap synthetic(places, runtime->options().memory.descriptor_length);
  const DetectedPlace query = synthetic.Frames(places / 2, 8, 777);
  start = std::chrono::steady_clock::now();
  TOPOS_ASSIGN_OR_RETURN(Recognition recognition, runtime->writer().Recognize(query));
  t.recognise_s = Seconds(start);
  t.recognised = recognition.recognized;
  t.cpu_s = CpuSeconds() - cpu;
  TOPOS_ASSIGN_OR_RETURN(bench::ProcessUsage usage, bench::ReadProcessUsage(getpid()));
  t.rss_kb = usage.rss_kb;
  return t;
}

}  // namespace
}  // namespace topos

int main(int argc, char** argv) {
  CLI::App app{"Cold start: open a map of many places from RocksDB as a restarted server does"};
  int places = 100000;
  int repeat = 3;
  bool rebuild = false;
  std::string dir;
  app.add_option("--places", places, "places in the map")->check(CLI::Range(2, 2000000));
  app.add_option("--dir", dir, "where the map is built once (default: temp dir)");
  app.add_option("--repeat", repeat, "opens to time")->check(CLI::Range(1, 100));
  app.add_flag("--rebuild", rebuild, "build the map again even if DIR holds it");
  CLI11_PARSE(app, argc, argv);
  if (dir.empty()) {
    dir = (std::filesystem::temp_directory_path() / absl::StrCat("topos-coldstart-", places))
              .string();
  }
  if (rebuild || !std::filesystem::exists(std::filesystem::path(dir) / "COMPLETE")) {
    if (absl::Status s = topos::BuildMapInChild(dir, places); !s.ok()) {
      std::fprintf(stderr, "topos-coldstart: %s\n", s.ToString().c_str());
      return 2;
    }
  }
  std::printf("| open | store open s | map load s | first recognition s | CPU s | RSS open MiB |\n");
  std::printf("|---|---|---|---|---|---|\n");
  for (int r = 0; r < repeat; ++r) {
    absl::StatusOr<topos::OpenTimes> t = topos::OpenMap(dir, places);
    if (!t.ok()) {
      std::fprintf(stderr, "topos-coldstart: %s\n", t.status().ToString().c_str());
      return 2;
    }
    if (t->place_count != places) {
      std::fprintf(stderr, "topos-coldstart: the map has %lld places, not %d\n",
                   static_cast<long long>(t->place_count), places);
      return 2;
    }
    std::printf("| %d | %.3f | %.3f | %.4f | %.2f | %.0f |\n", r + 1, t->store_s, t->load_s,
                t->recognise_s, t->cpu_s, t->rss_kb / 1024.0);
    std::printf(
        "{\"places\":%d,\"store_open_s\":%.4f,\"load_s\":%.4f,\"first_recognition_s\":%.5f,"
        "\"cpu_s\":%.3f,\"recognised\":%s,\"rss_open_kb\":%lld}\n",
        places, t->store_s, t->load_s, t->recognise_s, t->cpu_s, t->recognised ? "true" : "false",
        static_cast<long long>(t->rss_kb));
  }
  absl::StatusOr<topos::bench::ProcessUsage> usage = topos::bench::ReadProcessUsage(getpid());
  if (usage.ok()) {
    std::printf("peak RSS (VmHWM) over all opens: %.0f MiB\n", usage->peak_rss_kb / 1024.0);
  }
  return 0;
}

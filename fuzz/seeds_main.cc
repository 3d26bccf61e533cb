// topos-fuzz-seeds DIR: writes the seed corpora of the fuzz targets into
// DIR/<target>/ (what fuzz/corpus/ holds; re-run it when a format changes):
// small real inputs of each format, so the fuzzer starts from the structures
// it must break rather than from nothing.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "core/place_detector.h"
#include "core/bubble_descriptor.h"
#include "core/map_config.h"
#include "core/place_memory.h"
#include "fuzz/in_memory_map_store.h"
#include "server/map_registry.h"
#include "server/map_runtime.h"
#include "server/metrics.h"
#include "server/session_frames.h"
#include "opencv2/imgcodecs.hpp"
#include "storage/record_envelope.h"
#include "topos/v1/detector_state.pb.h"
#include "topos/v1/navigate.pb.h"

namespace {

namespace fs = std::filesystem;

void Write(const fs::path& dir, const std::string& target, const std::string& name,
           const std::string& bytes) {
  fs::create_directories(dir / target);
  std::ofstream(dir / target / name, std::ios::binary) << bytes;
}

std::vector<float> Values(int d, uint32_t seed, float offset) {
  std::vector<float> v(d);
  for (float& x : v) {
    seed = seed * 1664525u + 1013904223u;
    x = offset + 0.1f * static_cast<float>(seed >> 8) / static_cast<float>(1 << 24);
  }
  return v;
}

std::string Encode(const std::string& extension, const cv::Mat& image) {
  std::vector<uchar> bytes;
  cv::imencode(extension, image, bytes);
  return std::string(bytes.begin(), bytes.end());
}

void ImageSeeds(const fs::path& dir) {
  cv::Mat colour(12, 16, CV_8UC3);
  cv::randu(colour, 0, 255);
  cv::Mat grey(9, 7, CV_8UC1);
  cv::randu(grey, 0, 255);
  Write(dir, "image_decoder_fuzzer", "colour.jpg", Encode(".jpg", colour));
  Write(dir, "image_decoder_fuzzer", "grey.jpg", Encode(".jpg", grey));
  Write(dir, "image_decoder_fuzzer", "colour.png", Encode(".png", colour));
  Write(dir, "image_decoder_fuzzer", "grey.png", Encode(".png", grey));
  // Raw: width 4, height 2, BGR8 (format 1), 24 bytes.
  Write(dir, "image_decoder_fuzzer", "raw_bgr",
        std::string("\x04\x00\x02\x00\x01", 5) + std::string(24, '\x7f'));
}

void RecordSeeds(const fs::path& dir) {
  Write(dir, "record_envelope_fuzzer", "empty", topos::storage::SealRecord(""));
  Write(dir, "record_envelope_fuzzer", "text", topos::storage::SealRecord("place 1 of map m"));
}

void ConfigSeeds(const fs::path& dir) {
  Write(dir, "server_config_fuzzer", "text_format",
        "listen: \"0.0.0.0:50051\"\ndata_dir: \"/var/lib/topos\"\nworker_threads: 4\n"
        "max_streams: 64\n");
  Write(dir, "server_config_fuzzer", "key_value",
        "# comment\nlisten = 127.0.0.1:0\nmax_message_bytes = 1048576\n"
        "keepalive_time_ms = 20000\ndrain_grace_ms=100\n");
}

void CredentialsSeeds(const fs::path& dir) {
  Write(dir, "credentials_fuzzer", "two_principals",
        "principal {\n  name: \"robot-7\"\n  token { id: \"r7\" salt: "
        "\"00112233445566778899aabbccddeeff\" sha256: "
        "\"9f86d081884c7d659a2feaa0c55ad015a3bf4f1b2b0b822cd15d6c15b0f00a08\" }\n"
        "  grant { maps: \"warehouse-*\" role: ROLE_NAVIGATE }\n}\n"
        "principal {\n  name: \"ops\"\n  certificate_subject: \"CN=ops,O=Fleet\"\n"
        "  grant { maps: \"*\" role: ROLE_ADMIN }\n}\nr7.secret\n");
}

topos::DetectedPlace Place(int d, uint32_t seed, float offset) {
  topos::DetectedPlace place;
  for (int f = 0; f < 4; ++f) {
    place.frame_ids.push_back(seed * 10 + f);
    place.descriptors.push_back(Values(d, seed * 31 + f, offset));
  }
  place.mean.assign(d, 0.0f);
  for (const auto& v : place.descriptors) {
    for (int i = 0; i < d; ++i) place.mean[i] += v[i] / 4.0f;
  }
  place.subplaces.push_back(topos::Subplace{{0, 1, 2, 3}, place.mean});
  return place;
}

int MemorySeeds(const fs::path& dir) {
  topos::PlaceMemoryOptions options;
  options.descriptor_length = 16;
  options.projection_dimension = 4;
  options.max_training_vectors = 8;
  absl::StatusOr<topos::PlaceMemory> memory = topos::PlaceMemory::Create(options);
  if (!memory.ok()) return 1;
  std::string bytes;
  memory->ToProto().SerializeToString(&bytes);
  Write(dir, "memory_state_fuzzer", "empty", bytes);
  for (int p = 0; p < 4; ++p) {
    if (!memory->Learn(Place(16, p + 1, 0.2f * p), "seed").ok()) return 1;
    if (p == 0 || p == 3) {
      memory->ToProto().SerializeToString(&bytes);
      Write(dir, "memory_state_fuzzer", "places_" + std::to_string(p + 1), bytes);
    }
  }
  return 0;
}

int DetectorSeeds(const fs::path& dir) {
  const topos::PlaceDetectorOptions options;
  absl::StatusOr<topos::PlaceDetector> detector = topos::PlaceDetector::Create(options);
  if (!detector.ok()) return 1;
  std::string bytes;
  for (int f = 0; f < 6; ++f) {
    topos::FrameFeatures features;
    features.descriptor = Values(options.descriptor_length, 7 + (f > 3 ? 100 : 0), 0.3f);
    features.value_mean = 0.5f;
    features.value_variance = 0.05f;
    if (!detector->Push(f + 1, features).ok()) return 1;
    if (f == 2 || f == 5) {
      detector->ToProto().SerializeToString(&bytes);
      Write(dir, "detector_state_fuzzer", "frames_" + std::to_string(f + 1), bytes);
    }
  }
  return 0;
}

// Navigate requests: an open, an encoded image, a precomputed descriptor
// of the default pipeline (its fingerprint and length).
int RequestSeeds(const fs::path& dir) {
  absl::StatusOr<topos::PipelineOptions> options = topos::ResolveMapConfig(topos::v1::MapConfig());
  if (!options.ok()) return 1;
  absl::StatusOr<std::unique_ptr<topos::BubbleDescriptor>> extractor =
      topos::BubbleDescriptor::Create(options->descriptor);
  if (!extractor.ok()) return 1;
  std::string bytes;
  topos::v1::NavigateRequest open;
  open.mutable_open()->set_map("maps/seed");
  open.mutable_open()->set_robot_id("robot-1");
  open.SerializeToString(&bytes);
  Write(dir, "navigate_request_fuzzer", "open", bytes);
  cv::Mat colour(48, 64, CV_8UC3);
  cv::randu(colour, 0, 255);
  topos::v1::NavigateRequest image;
  image.mutable_frame()->set_sequence_number(1);
  image.mutable_frame()->mutable_encoded_image()->set_data(Encode(".jpg", colour));
  image.SerializeToString(&bytes);
  Write(dir, "navigate_request_fuzzer", "jpeg_frame", bytes);
  topos::v1::NavigateRequest descriptor;
  auto* d = descriptor.mutable_frame()->mutable_precomputed_descriptor();
  for (float v : Values((*extractor)->length(), 5, 0.3f)) {
    d->add_values(v);
  }
  d->set_config_fingerprint((*extractor)->fingerprint());
  d->set_value_mean(0.5f);
  d->set_value_variance(0.05f);
  descriptor.SerializeToString(&bytes);
  Write(dir, "navigate_request_fuzzer", "descriptor_frame", bytes);
  return 0;
}

// Archives as ExportMap makes them: a new map, and one that learned places
// and holds a robot's session (its record and frame records).
int ArchiveSeeds(const fs::path& dir) {
  topos::fuzzing::InMemoryMapStore store;
  topos::server::ServerMetrics metrics("seeds");
  topos::server::MapRegistry registry(&store, &metrics);
  if (!registry.Create("seed", topos::v1::Map(), "").ok()) return 1;
  absl::StatusOr<std::shared_ptr<topos::server::MapRuntime>> runtime = registry.Get("seed");
  if (!runtime.ok()) return 1;
  std::string bytes;
  absl::StatusOr<topos::v1::MapArchive> archive = (*runtime)->Export();
  if (!archive.ok()) return 1;
  archive->SerializeToString(&bytes);
  Write(dir, "map_archive_fuzzer", "new_map", bytes);

  const topos::PipelineOptions& options = (*runtime)->options();
  absl::StatusOr<topos::PlaceDetector> detector = topos::PlaceDetector::Create(options.detector);
  if (!detector.ok()) return 1;
  for (int f = 0; f < 4; ++f) {
    topos::FrameFeatures features;
    features.descriptor = Values(options.detector.descriptor_length, 11 + f, 0.3f);
    features.value_mean = 0.5f;
    features.value_variance = 0.05f;
    if (!detector->Push(f + 1, features).ok()) return 1;
  }
  topos::server::SessionFrames frames("s1");
  topos::server::SessionWrite session;
  topos::v1::PlaceDetectorState state = detector->ToProto();
  frames.Split(&state, &session.frame_writes);
  session.record.set_session_id("s1");
  session.record.set_robot_id("robot-1");
  session.record.set_resume_token("seed-token");
  session.record.set_last_processed_sequence_number(4);
  state.SerializeToString(session.record.mutable_detector_state());
  for (int p = 0; p < 3; ++p) {
    auto committed = (*runtime)->writer().ObserveAndCommit(
        Place(options.memory.descriptor_length, p + 1, 0.2f * p), "robot-1", session, 4);
    if (!committed.ok()) {
      std::fprintf(stderr, "seed place: %s\n", committed.status().ToString().c_str());
      return 1;
    }
  }
  archive = (*runtime)->Export();
  if (!archive.ok()) return 1;
  archive->SerializeToString(&bytes);
  Write(dir, "map_archive_fuzzer", "places_3_session_1", bytes);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: topos-fuzz-seeds DIR\n");
    return 2;
  }
  const fs::path dir = argv[1];
  ImageSeeds(dir);
  RecordSeeds(dir);
  ConfigSeeds(dir);
  CredentialsSeeds(dir);
  if (MemorySeeds(dir) != 0 || DetectorSeeds(dir) != 0 || ArchiveSeeds(dir) != 0 ||
      RequestSeeds(dir) != 0) {
    std::fprintf(stderr, "topos-fuzz-seeds: could not build the state seeds\n");
    return 1;
  }
  return 0;
}

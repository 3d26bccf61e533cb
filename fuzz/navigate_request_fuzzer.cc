// What a robot sends on Navigate (and, frame by frame, in Recognize): bytes
// parsed as topos.v1.NavigateRequest, then the server's checks in the order
// the server makes them — ValidateOpenSession and ParseMapName for `open`,
// DescribeFrame (image decode or descriptor checks, then the map's
// extractor) for `frame` — with the default map pipeline and the server's
// default image limit.
//
// Invariants: nothing crashes; a refused frame names a field under "frame".
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <string>

#include "core/bubble_descriptor.h"
#include "core/map_config.h"
#include "server/describe_frame.h"
#include "server/image_decoder.h"
#include "server/resource_names.h"
#include "server/robot_session.h"
#include "topos/v1/navigate.pb.h"

namespace {

void Check(bool condition) {
  if (!condition) std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::unique_ptr<topos::BubbleDescriptor> extractor = [] {
    return *topos::BubbleDescriptor::Create(
        topos::ResolveMapConfig(topos::v1::MapConfig())->descriptor);
  }();
  // A small limit keeps each input fast; the limit check is what is fuzzed.
  static const topos::server::ImageDecoder decoder(1 << 20);
  static const topos::server::DecodeOptions decode{extractor->options().working_width};
  topos::v1::NavigateRequest request;
  if (!request.ParseFromArray(data, static_cast<int>(size))) return 0;
  if (request.has_open()) {
    (void)topos::server::ValidateOpenSession(request.open());
    (void)topos::server::ParseMapName(request.open().map(), "open.map");
  }
  if (request.has_frame()) {
    absl::StatusOr<topos::FrameFeatures> features = topos::server::DescribeFrame(
        request.frame(), *extractor, decoder, decode, "frame", nullptr);
    if (!features.ok()) {
      Check(features.status().message().find("frame") != absl::string_view::npos);
    }
  }
  return 0;
}

#include "server/session_frames.h"

#include <map>
#include <utility>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace topos::server {
namespace {

using topos::v1::DetectorFrame;
using topos::v1::PlaceDetectorState;

std::string FrameKey(const std::string& session_id, uint64_t frame_id) {
  return absl::StrFormat("%s%016x", SessionFramePrefix(session_id), frame_id);
}

// Every DetectorFrame a detector state holds.
template <typename Visit>
void ForEachFrame(PlaceDetectorState* state, Visit visit) {
  for (DetectorFrame& frame : *state->mutable_place_frames()) visit(&frame);
  if (state->has_window()) {
    for (DetectorFrame& frame : *state->mutable_window()->mutable_frames()) visit(&frame);
  }
  for (DetectorFrame& frame : *state->mutable_reservoir()) visit(&frame);
  if (state->has_previous()) visit(state->mutable_previous());
}

}  // namespace

std::string SessionFramePrefix(const std::string& session_id) {
  return absl::StrCat(session_id, "/frame/");
}

SessionFrames::SessionFrames(std::string session_id) : session_id_(std::move(session_id)) {}

void SessionFrames::Split(PlaceDetectorState* state, std::vector<storage::RecordWrite>* writes) {
  pending_.clear();
  ForEachFrame(state, [&](DetectorFrame* frame) {
    const uint64_t id = frame->frame_id();
    // The same frame may appear twice (`previous` is also a place frame).
    if (stored_.count(id) == 0 && pending_.count(id) == 0) {
      writes->push_back(
          {topos::v1::RECORD_KIND_SESSION, FrameKey(session_id_, id), frame->SerializeAsString()});
    }
    pending_.insert(id);
    frame->clear_values();
  });
  for (uint64_t id : stored_) {
    if (pending_.count(id) == 0) {
      writes->push_back({topos::v1::RECORD_KIND_SESSION, FrameKey(session_id_, id), std::nullopt});
    }
  }
}

void SessionFrames::Commit() { stored_ = pending_; }

absl::Status SessionFrames::Join(const std::vector<storage::StoredRecord>& stored,
                                 PlaceDetectorState* state) {
  const std::string prefix = SessionFramePrefix(session_id_);
  std::map<uint64_t, DetectorFrame> frames;
  for (const storage::StoredRecord& record : stored) {
    uint64_t id = 0;
    DetectorFrame frame;
    if (record.key.rfind(prefix, 0) != 0 ||
        !absl::SimpleHexAtoi(record.key.substr(prefix.size()), &id) ||
        !frame.ParseFromString(record.value) || frame.frame_id() != id) {
      return absl::DataLossError(absl::StrCat("stored frame record '", record.key, "' of session ",
                                              session_id_, " is not a frame of that session"));
    }
    frames.emplace(id, std::move(frame));
  }
  absl::Status missing;
  ForEachFrame(state, [&](DetectorFrame* frame) {
    if (frame->values_size() > 0 || !missing.ok()) return;  // old layout: values inline
    auto it = frames.find(frame->frame_id());
    if (it == frames.end()) {
      missing = absl::DataLossError(
          absl::StrFormat("frame %016x of session %s's detector state is not stored",
                          frame->frame_id(), session_id_));
      return;
    }
    *frame->mutable_values() = it->second.values();
  });
  if (!missing.ok()) return missing;
  stored_.clear();
  for (const auto& [id, frame] : frames) stored_.insert(id);
  pending_ = stored_;
  return absl::OkStatus();
}

}  // namespace topos::server

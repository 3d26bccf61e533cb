// ThumbnailCandidates: the frames of a robot's open place that its
// thumbnail (core/place_thumbnail.h) may be made from, kept as the robot
// sent them so a place costs one decode + resize + encode, not one per frame.
//
// The detector only says which frames a place has once it closes, so the
// session offers every informative encoded frame and keeps an evenly spaced
// sample of them: every `stride`-th offer, at most kMaxCandidates; when full,
// every other one is dropped and the stride doubles. At most kMaxCandidates
// frames (their encoded bytes) are held per session between offers, copied
// only when kept (8 + 4 log2(n / 8) copies for a place of n frames). When
// the place closes, Choose picks the kept member whose descriptor is
// nearest the place's mean (its most typical view); DropThrough then
// forgets the place's frames and restarts the sample.
//
// Across a reconnect the candidates wait for the resume in the map's
// ParkedThumbnails (server/parked_thumbnails.h); the resumed session drops
// those above its stored position (DropAfter: the client sends them again).
// Not kept across a restart: a place open at a crash is shown by the frames
// that came after the resume (or has no thumbnail).
//
// Not thread-safe: one session's task at a time.
#ifndef TOPOS_SERVER_THUMBNAIL_CANDIDATES_H_
#define TOPOS_SERVER_THUMBNAIL_CANDIDATES_H_

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/detected_place.h"

namespace topos::server {

class ThumbnailCandidates {
 public:
  static constexpr int kMaxCandidates = 8;

  struct Candidate {
    uint64_t sequence_number = 0;
    std::string encoded;  // the JPEG or PNG as sent
  };

  // Frame `sequence_number` (increasing from call to call) with its bytes.
  void Offer(uint64_t sequence_number, const std::string& encoded);

  // The kept frame that best shows `place`: of the kept frames that are its
  // members, the one whose descriptor is nearest its mean; null when none is.
  const Candidate* Choose(const DetectedPlace& place) const;

  // Forgets the frames numbered up to `sequence_number` and restarts the
  // sample (the frames after it belong to the next place).
  void DropThrough(uint64_t sequence_number);

  // Forgets the kept frames numbered above `sequence_number` (a resumed
  // session's frames that were never stored, which the client resends).
  void DropAfter(uint64_t sequence_number);

  int size() const { return static_cast<int>(kept_.size()); }
  // The encoded bytes held.
  int64_t bytes() const;

 private:
  std::vector<Candidate> kept_;
  uint64_t offers_ = 0;  // since the sample restarted
  uint64_t stride_ = 1;
};

}  // namespace topos::server

#endif  // TOPOS_SERVER_THUMBNAIL_CANDIDATES_H_

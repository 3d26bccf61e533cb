// ParkedThumbnails: the thumbnail candidates (server/thumbnail_candidates.h)
// of sessions that left their stream with a place still open — a cancel, a
// lost connection — kept in memory for the session's resume, so a place
// that spans a reconnect still gets its thumbnail from all of its frames.
//
// A session parks its candidates before it detaches from its stream and a
// resume takes them after it attached (server/robot_session.cc), so a
// resume always finds what the stream before it parked. Memory is bounded
// per map: at most `max_bytes` of encoded frames, the oldest parked
// session's candidates dropped first (its place then gets a thumbnail from
// the frames after the resume, or none). A parked session holds what it held
// while attached (at most kMaxCandidates encoded frames); the bound is per
// map, so a server's total is at most 32 MiB times its open maps, and in
// practice the frames of the sessions that left with a place open. Not kept
// across a restart.
//
// Locking: one mutex, a leaf (nothing is called while it is held).
//
// Ownership: owned by the MapRuntime. Thread-safe.
#ifndef TOPOS_SERVER_PARKED_THUMBNAILS_H_
#define TOPOS_SERVER_PARKED_THUMBNAILS_H_

#include <cstdint>
#include <list>
#include <optional>
#include <string>
#include <utility>

#include "absl/base/thread_annotations.h"
#include "absl/synchronization/mutex.h"
#include "server/thumbnail_candidates.h"

namespace topos::server {

class ParkedThumbnails {
 public:
  static constexpr int64_t kDefaultMaxBytes = int64_t{32} << 20;

  explicit ParkedThumbnails(int64_t max_bytes = kDefaultMaxBytes) : max_bytes_(max_bytes) {}

  // Keeps `candidates` for session `session_id` (replacing what it parked
  // before); nothing when they are empty or alone exceed the bound.
  void Park(const std::string& session_id, ThumbnailCandidates candidates)
      ABSL_LOCKS_EXCLUDED(mutex_);

  // What `session_id` parked (and forgets it), or nullopt.
  std::optional<ThumbnailCandidates> Take(const std::string& session_id)
      ABSL_LOCKS_EXCLUDED(mutex_);

  int64_t bytes() const ABSL_LOCKS_EXCLUDED(mutex_);
  int sessions() const ABSL_LOCKS_EXCLUDED(mutex_);

 private:
  const int64_t max_bytes_;
  mutable absl::Mutex mutex_;
  // Oldest first.
  std::list<std::pair<std::string, ThumbnailCandidates>> parked_ ABSL_GUARDED_BY(mutex_);
  int64_t bytes_ ABSL_GUARDED_BY(mutex_) = 0;
};

}  // namespace topos::server

#endif  // TOPOS_SERVER_PARKED_THUMBNAILS_H_

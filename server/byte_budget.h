// ByteBudget: a server-wide allowance of bytes that calls hold while they
// buffer data in memory (today: ImportMap archives that have not been
// committed yet). A call reserves before it buffers and releases when it
// ends, so the bytes all such calls hold together never pass the limit:
// the call that would pass it is refused, the others go on.
//
// Why a budget and not a staging area on disk: an archive is one
// MapArchive message that must be parsed whole before any of it can be
// checked and stored, so streaming it to disk would only move the copy.
// The budget bounds what the copies of all imports in flight can add up to.
//
// Thread-safe.
#ifndef TOPOS_SERVER_BYTE_BUDGET_H_
#define TOPOS_SERVER_BYTE_BUDGET_H_

#include <cstdint>

#include "absl/base/thread_annotations.h"
#include "absl/synchronization/mutex.h"

namespace topos::server {

class ByteBudget {
 public:
  // `limit` bytes in total; 0 or less refuses every reservation of a byte.
  explicit ByteBudget(int64_t limit) : limit_(limit) {}
  ByteBudget(const ByteBudget&) = delete;
  ByteBudget& operator=(const ByteBudget&) = delete;

  // Adds `bytes` (>= 0) to the bytes held, unless that would pass the
  // limit; false then, and nothing is held.
  bool TryReserve(int64_t bytes) ABSL_LOCKS_EXCLUDED(mutex_);
  // Gives back `bytes` a TryReserve took.
  void Release(int64_t bytes) ABSL_LOCKS_EXCLUDED(mutex_);

  int64_t limit() const { return limit_; }
  int64_t held() const ABSL_LOCKS_EXCLUDED(mutex_);

 private:
  const int64_t limit_;
  mutable absl::Mutex mutex_;
  int64_t held_ ABSL_GUARDED_BY(mutex_) = 0;
};

}  // namespace topos::server

#endif  // TOPOS_SERVER_BYTE_BUDGET_H_

#include "server/byte_budget.h"

namespace topos::server {

bool ByteBudget::TryReserve(int64_t bytes) {
  absl::MutexLock lock(&mutex_);
  // Written so that no sum can overflow: held_ <= limit_ always.
  if (bytes < 0 || bytes > limit_ - held_) return false;
  held_ += bytes;
  return true;
}

void ByteBudget::Release(int64_t bytes) {
  absl::MutexLock lock(&mutex_);
  held_ -= bytes;
}

int64_t ByteBudget::held() const {
  absl::MutexLock lock(&mutex_);
  return held_;
}

}  // namespace topos::server

#include "server/parked_thumbnails.h"

namespace topos::server {

void ParkedThumbnails::Park(const std::string& session_id, ThumbnailCandidates candidates) {
  const int64_t size = candidates.bytes();
  absl::MutexLock lock(&mutex_);
  for (auto it = parked_.begin(); it != parked_.end(); ++it) {
    if (it->first != session_id) continue;
    bytes_ -= it->second.bytes();
    parked_.erase(it);
    break;
  }
  if (candidates.size() == 0 || size > max_bytes_) return;
  while (!parked_.empty() && bytes_ + size > max_bytes_) {
    bytes_ -= parked_.front().second.bytes();
    parked_.pop_front();
  }
  parked_.emplace_back(session_id, std::move(candidates));
  bytes_ += size;
}

std::optional<ThumbnailCandidates> ParkedThumbnails::Take(const std::string& session_id) {
  absl::MutexLock lock(&mutex_);
  for (auto it = parked_.begin(); it != parked_.end(); ++it) {
    if (it->first != session_id) continue;
    std::optional<ThumbnailCandidates> taken(std::move(it->second));
    bytes_ -= taken->bytes();
    parked_.erase(it);
    return taken;
  }
  return std::nullopt;
}

int64_t ParkedThumbnails::bytes() const {
  absl::MutexLock lock(&mutex_);
  return bytes_;
}

int ParkedThumbnails::sessions() const {
  absl::MutexLock lock(&mutex_);
  return static_cast<int>(parked_.size());
}

}  // namespace topos::server

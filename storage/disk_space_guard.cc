#include "storage/disk_space_guard.h"

#include <sys/statvfs.h>

#include "absl/strings/str_cat.h"

namespace topos::storage {

absl::Status DiskSpaceGuard::Check(double fraction) const {
  if (min_free_bytes_ == 0) return absl::OkStatus();
  struct statvfs fs;
  if (::statvfs(path_.c_str(), &fs) != 0) return absl::OkStatus();
  // f_bavail: blocks free to unprivileged users (the server should not eat
  // the root reserve either).
  const uint64_t free_bytes = static_cast<uint64_t>(fs.f_bavail) * fs.f_frsize;
  const auto needed = static_cast<uint64_t>(static_cast<double>(min_free_bytes_) * fraction);
  if (free_bytes >= needed) return absl::OkStatus();
  return absl::ResourceExhaustedError(absl::StrCat(
      "no space: ", free_bytes, " bytes free on the data directory's filesystem, below the ",
      needed, " bytes of min_free_disk_bytes; writes resume when space returns"));
}

}  // namespace topos::storage

#include "core/slink.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <numeric>
#include <utility>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace topos {
namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();

// Union-find over leaves, used to turn the pointer representation into a
// dendrogram.
int FindRoot(std::vector<int>& parent, int i) {
  while (parent[i] != i) {
    parent[i] = parent[parent[i]];
    i = parent[i];
  }
  return i;
}

}  // namespace

void SlinkHierarchy::Insert(std::span<const double> distances) {
  std::vector<double> m(distances.begin(), distances.end());
  std::vector<Rewired> unused;
  InsertInPlace(m, &unused);
}

void SlinkHierarchy::InsertInPlace(std::span<double> distances, std::vector<Rewired>* rewired) {
  const int n = size();
  if (static_cast<int>(distances.size()) != n) {
    std::fprintf(stderr, "SlinkHierarchy::Insert: %zu distances for %d points\n", distances.size(),
                 n);
    std::abort();
  }
  // m(i): the distance from the new point to the cluster represented by i,
  // as it propagates up the pointer chains (Sibson's M array).
  const std::span<double> m = distances;
  for (double d : m) {
    if (!(d >= 0) || !std::isfinite(d)) {
      std::fprintf(stderr, "SlinkHierarchy::Insert: distance %g is not finite and >= 0\n", d);
      std::abort();
    }
  }
  pointer_.push_back(n);
  height_.push_back(kInfinity);
  for (int i = 0; i < n; ++i) {
    const int p = pointer_[i];
    if (height_[i] >= m[i]) {
      // The new point joins i's cluster below i's current join height: i now
      // first joins the new point, and i's old partner inherits λ(i).
      if (p < n) m[p] = std::min(m[p], height_[i]);
      height_[i] = m[i];
      pointer_[i] = n;
      rewired->push_back({i, p});
    } else if (p < n) {
      m[p] = std::min(m[p], m[i]);
    }
  }
  double max_finite = 0.0;
  for (int i = 0; i < n; ++i) {
    // Already-rewired points have λ(π(i)) = +inf and are skipped.
    if (height_[i] >= height_[pointer_[i]]) {
      rewired->push_back({i, pointer_[i]});
      pointer_[i] = n;
    }
    max_finite = std::max(max_finite, height_[i]);
  }
  max_finite_height_ = max_finite;
}

std::vector<SlinkHierarchy::Merge> SlinkHierarchy::Dendrogram() const {
  const int n = size();
  std::vector<Merge> merges;
  if (n < 2) return merges;
  std::vector<int> order(n - 1);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [this](int a, int b) {
    if (height_[a] != height_[b]) return height_[a] < height_[b];
    return a < b;
  });
  std::vector<int> parent(n);
  std::iota(parent.begin(), parent.end(), 0);
  std::vector<int> cluster_of_root(n);  // cluster id of the set rooted at a leaf
  std::iota(cluster_of_root.begin(), cluster_of_root.end(), 0);
  std::vector<int> size_of_root(n, 1);
  merges.reserve(n - 1);
  for (int i : order) {
    const int a = FindRoot(parent, i);
    const int b = FindRoot(parent, pointer_[i]);
    const int merged_size = size_of_root[a] + size_of_root[b];
    merges.push_back({cluster_of_root[a], cluster_of_root[b], height_[i], merged_size});
    parent[a] = b;
    size_of_root[b] = merged_size;
    cluster_of_root[b] = n + static_cast<int>(merges.size()) - 1;
  }
  return merges;
}

std::vector<int> SlinkHierarchy::ClusterLabelsAtHeight(double h) const {
  const int n = size();
  std::vector<int> label(n);
  // π(i) > i, so walking down from the last point sees every pointer target
  // labelled before its sources.
  for (int i = n - 1; i >= 0; --i) {
    label[i] = (height_[i] > h) ? i : label[pointer_[i]];
  }
  return label;
}

absl::StatusOr<SlinkHierarchy> SlinkHierarchy::FromArrays(std::vector<int> pointer,
                                                          std::vector<double> height) {
  if (pointer.size() != height.size()) {
    return absl::InvalidArgumentError(absl::StrCat("SLINK arrays differ in size: pointer has ",
                                                   pointer.size(), " entries, height has ",
                                                   height.size()));
  }
  const int n = static_cast<int>(pointer.size());
  if (n > 0) {
    if (pointer[n - 1] != n - 1) {
      return absl::InvalidArgumentError(
          absl::StrCat("SLINK pointer[", n - 1, "] = ", pointer[n - 1], ", must be ", n - 1));
    }
    if (!(height[n - 1] == kInfinity)) {
      return absl::InvalidArgumentError(
          absl::StrCat("SLINK height[", n - 1, "] = ", height[n - 1], ", must be +inf"));
    }
  }
  for (int i = 0; i + 1 < n; ++i) {
    if (pointer[i] <= i || pointer[i] >= n) {
      return absl::InvalidArgumentError(absl::StrCat("SLINK pointer[", i, "] = ", pointer[i],
                                                     ", must be in (", i, ", ", n - 1, "]"));
    }
    if (!std::isfinite(height[i]) || height[i] < 0) {
      return absl::InvalidArgumentError(
          absl::StrCat("SLINK height[", i, "] = ", height[i], ", must be finite and >= 0"));
    }
  }
  for (int i = 0; i + 1 < n; ++i) {
    if (!(height[i] < height[pointer[i]])) {
      return absl::InvalidArgumentError(
          absl::StrCat("SLINK height[", i, "] = ", height[i], " is not below height[pointer[", i,
                       "] = ", pointer[i], "] = ", height[pointer[i]]));
    }
  }
  SlinkHierarchy hierarchy;
  for (int i = 0; i + 1 < n; ++i) {
    hierarchy.max_finite_height_ = std::max(hierarchy.max_finite_height_, height[i]);
  }
  hierarchy.pointer_ = std::move(pointer);
  hierarchy.height_ = std::move(height);
  return hierarchy;
}

}  // namespace topos

// SyntheticSite: a small deterministic indoor site and a camera walking
// through it, rendered Wolfenstein-style (one ray per image column against
// axis-aligned wall segments, floor and ceiling cast per pixel).
//
// Floor plan. Six rooms sit on a 3 x 2 grid and are joined in a ring by six
// corridors (2 m wide): room_0 -> room_1 -> room_2 -> room_3 -> room_4 ->
// room_5 -> room_0. Each room has its own seeded wall style (stripes,
// checkers, bricks, noise blobs, diagonals, panels), palette, floor tiling,
// posters, doors and windows; each wall segment gets its own texture, so
// views inside one room differ too.
//
// Route. The camera walks the ring once over `frames` frames at constant
// speed: through each room (entry door, a seeded point inside, exit door)
// and along each corridor, heading along the path with a small sway,
// optionally offset sideways from the centre line (lateral_offset_m).
//
// Labels. Every frame is labelled with the floor-plan cell the camera stands
// in: "room_<k>" inside room k, "corridor_<a>_<b>" inside the corridor that
// joins rooms a and b (corridors are places of their own, not transitions).
//
// Lighting (modelled on the thesis's cloudy / sunny / night sequences):
//   cloudy: soft ambient light, mild darkening with distance;
//   sunny:  a strong directional light falling through the windows as bright
//           slanted bands inside the rooms, over-exposed windows (clipped);
//   night:  dim ceiling lamps with distance falloff, warm colour cast, low
//           exposure, Gaussian sensor noise.
// SiteOptions::exposure overrides the condition's exposure (a camera with
// automatic exposure at night); 0, the default, keeps the frames above.
//
// Determinism: the site, route and every rendered frame (noise included)
// depend only on SiteOptions; equal options give byte-identical frames.
//
// Thread-safety: immutable after Create(); Render() is const and may be
// called from many threads at once.
#ifndef TOPOS_BENCH_LIB_SYNTHETIC_SITE_H_
#define TOPOS_BENCH_LIB_SYNTHETIC_SITE_H_

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "opencv2/core.hpp"

namespace topos::bench {

enum class LightingCondition { kCloudy, kSunny, kNight };

// "cloudy", "sunny", "night".
std::string_view LightingConditionName(LightingCondition condition);
absl::StatusOr<LightingCondition> ParseLightingCondition(std::string_view name);

struct SiteOptions {
  LightingCondition condition = LightingCondition::kCloudy;
  int frames = 200;
  int width = 640;
  int height = 480;
  // Focal length in pixels; 0 means width / 2 (a 90 degree horizontal field
  // of view).
  double focal_px = 0.0;
  double eye_height_m = 1.2;
  // The floor plan, textures and route (and the night noise) come from this.
  uint64_t seed = 1;
  // Frame i stands route_offset_m + i * route_length / frames along the
  // route: a revisit that does not step on the first traversal's spots.
  double route_offset_m = 0.0;
  // Every frame stands this far to the left (> 0) or right (< 0) of the
  // route's centre line, heading unchanged: a robot walking another line of
  // the same corridors (issue 9). Frame i keeps its place along the route,
  // so frame i of two walks with different offsets shows the same spot from
  // |a - b| metres apart. |lateral_offset_m| <= 0.7 keeps the camera 0.3 m
  // off the corridor walls (corridors and doors are 2 m wide).
  double lateral_offset_m = 0.0;
  // The camera's exposure, a gain on the rendered light: 0 means the
  // condition's own (cloudy 1, sunny 1.15, night 0.45: a fixed exposure set
  // for daylight, so the night is dark). A robot's camera with automatic
  // exposure raises it at night; the gain amplifies the night's sensor noise
  // with the signal (σ = 5 grey levels x exposure / 0.45). 0 or in (0, 10].
  double exposure = 0.0;

  // OK, or INVALID_ARGUMENT naming the offending field.
  absl::Status Validate() const;
};

// Where the camera is for one frame.
struct FrameLabel {
  int index = 0;
  std::string place_label;  // "room_<k>" or "corridor_<a>_<b>"
  double x_m = 0.0;
  double y_m = 0.0;
  double heading_rad = 0.0;  // 0 along +x, counter-clockwise positive
};

class SyntheticSite {
 public:
  static absl::StatusOr<SyntheticSite> Create(const SiteOptions& options);

  SyntheticSite(SyntheticSite&&) noexcept;
  SyntheticSite& operator=(SyntheticSite&&) noexcept;
  ~SyntheticSite();

  const SiteOptions& options() const { return options_; }
  int frame_count() const { return static_cast<int>(labels_.size()); }
  // Length of the closed route in metres (one loop).
  double route_length_m() const;
  const std::vector<FrameLabel>& labels() const { return labels_; }
  // Every place label of the floor plan, rooms first, in route order.
  const std::vector<std::string>& place_names() const { return place_names_; }

  // Renders frame `index` (0 <= index < frame_count()) as CV_8UC3 BGR of
  // options().width x options().height. INVALID_ARGUMENT for a bad index.
  absl::StatusOr<cv::Mat> Render(int index) const;

  // The place label of an arbitrary floor point ("" when outside the plan).
  std::string PlaceAt(double x_m, double y_m) const;

  struct Geometry;  // floor plan, textures, route; defined in the .cc

 private:
  SyntheticSite(SiteOptions options, std::unique_ptr<Geometry> geometry);

  SiteOptions options_;
  std::unique_ptr<Geometry> geometry_;
  std::vector<FrameLabel> labels_;
  std::vector<std::string> place_names_;
};

// Writes frame_00000.png ... and labels.csv (frame,index,place_label,x,y,
// heading) for every frame of `site` into `out_dir` (created if missing).
absl::Status WriteSiteSequence(const SyntheticSite& site, const std::string& out_dir);

}  // namespace topos::bench

#endif  // TOPOS_BENCH_LIB_SYNTHETIC_SITE_H_

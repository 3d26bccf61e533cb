#include "bench/lib/synthetic_site.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "opencv2/imgcodecs.hpp"

namespace topos::bench {
namespace {

constexpr int kRoomCount = 6;
constexpr double kGridSpacingM = 14.0;
constexpr double kWallHeightM = 2.6;
constexpr double kCorridorHalfWidthM = 1.0;
constexpr double kTexelsPerM = 48.0;
constexpr double kDoorApproachM = 0.7;  // straight run before and after each door
constexpr double kLookAheadM = 0.6;     // heading = direction of the path over +-this
// Corridors and doors are 2 m wide: 0.3 m of clearance at the widest offset.
constexpr double kMaxLateralOffsetM = kCorridorHalfWidthM - 0.3;
constexpr double kPi = std::numbers::pi;

// Ring order on the 3 x 2 grid: (column, row) of room k.
constexpr std::array<std::pair<int, int>, kRoomCount> kRoomGridCell = {
    {{0, 0}, {1, 0}, {2, 0}, {2, 1}, {1, 1}, {0, 1}}};

// SplitMix64: tiny, fast and fully specified, so frames are identical on
// every standard library (std::uniform_*_distribution are not).
class Rng {
 public:
  explicit Rng(uint64_t seed) : state_(seed) {}
  uint64_t Next() {
    uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  double Uniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  int Int(int n) { return static_cast<int>(Next() % static_cast<uint64_t>(n)); }
  // Approximately standard normal (Irwin-Hall of four uniforms): cheap
  // enough to draw once per pixel.
  double Normal() { return (Uniform() + Uniform() + Uniform() + Uniform() - 2.0) * 1.7320508; }

 private:
  uint64_t state_;
};

uint64_t MixSeed(uint64_t a, uint64_t b) {
  Rng rng(a ^ (b * 0xD1B54A32D192ED03ull));
  return rng.Next();
}

// BGR in [0, 1] from hue in degrees, saturation and value in [0, 1].
cv::Vec3f HsvToBgr(double hue_deg, double s, double v) {
  double h = std::fmod(hue_deg, 360.0);
  if (h < 0) h += 360.0;
  const double c = v * s;
  const double x = c * (1.0 - std::fabs(std::fmod(h / 60.0, 2.0) - 1.0));
  const double m = v - c;
  double r = 0, g = 0, b = 0;
  switch (static_cast<int>(h / 60.0)) {
    case 0:
      r = c, g = x;
      break;
    case 1:
      r = x, g = c;
      break;
    case 2:
      g = c, b = x;
      break;
    case 3:
      g = x, b = c;
      break;
    case 4:
      r = x, b = c;
      break;
    default:
      r = c, b = x;
      break;
  }
  return cv::Vec3f(static_cast<float>(b + m), static_cast<float>(g + m), static_cast<float>(r + m));
}

double Frac(double x) { return x - std::floor(x); }

struct Rect {
  double x0, y0, x1, y1;
  bool Contains(double x, double y) const { return x >= x0 && x <= x1 && y >= y0 && y <= y1; }
};

enum class WallPattern {
  kVerticalStripes,
  kHorizontalStripes,
  kCheckers,
  kBricks,
  kBlobs,
  kDiagonals
};
constexpr int kPatternCount = 6;

// How one cell (room or corridor) looks.
struct CellStyle {
  WallPattern pattern = WallPattern::kVerticalStripes;
  cv::Vec3f wall_a, wall_b;    // the two pattern colours
  double period_m = 0.5;       // pattern scale
  cv::Vec3f floor_a, floor_b;  // floor tiles
  double tile_m = 0.8;
  cv::Vec3f ceiling;
  double lamp_power = 1.0;  // night lamp brightness
  bool has_windows = true;  // rooms only: where the sun comes in
};

struct Cell {
  Rect rect;
  std::string label;
  CellStyle style;
  double lamp_x, lamp_y;
};

// An axis-aligned wall segment and its texture (texel (row, col) is height
// (rows - 1 - row) / kTexelsPerM above the floor, u = col / kTexelsPerM
// metres from (x0, y0)).
struct Wall {
  double x0, y0, x1, y1;
  bool vertical;       // x0 == x1
  cv::Mat texture;     // CV_32FC3 BGR albedo in [0, 1]
  cv::Mat window;      // CV_8UC1, 255 where the texel is a window pane
  float facing_light;  // soft orientation shading, 0.85..1
};

}  // namespace

struct SyntheticSite::Geometry {
  std::vector<Cell> cells;  // rooms 0..5 then corridors
  std::vector<Wall> walls;
  std::vector<cv::Point2d> route;       // closed polyline, route.front() == route.back()
  std::vector<double> route_arclength;  // cumulative, parallel to route

  int CellIndexAt(double x, double y) const {
    for (size_t i = 0; i < cells.size(); ++i) {
      if (cells[i].rect.Contains(x, y)) return static_cast<int>(i);
    }
    return -1;
  }

  cv::Point2d RoutePoint(double s) const {
    const double total = route_arclength.back();
    s = std::fmod(s, total);
    if (s < 0) s += total;
    const auto it = std::upper_bound(route_arclength.begin(), route_arclength.end(), s);
    const size_t i = std::clamp<size_t>(it - route_arclength.begin(), 1, route.size() - 1);
    const double seg = route_arclength[i] - route_arclength[i - 1];
    const double a = seg > 0 ? (s - route_arclength[i - 1]) / seg : 0.0;
    return route[i - 1] + (route[i] - route[i - 1]) * a;
  }
};

namespace {

CellStyle MakeRoomStyle(Rng& rng, int room, WallPattern pattern, double hue_offset) {
  CellStyle style;
  style.pattern = pattern;
  const double hue = hue_offset + room * (360.0 / kRoomCount) + rng.Uniform(-12, 12);
  style.wall_a = HsvToBgr(hue, rng.Uniform(0.45, 0.75), rng.Uniform(0.7, 0.9));
  style.wall_b = HsvToBgr(hue + rng.Uniform(25, 60), rng.Uniform(0.3, 0.7), rng.Uniform(0.35, 0.6));
  style.period_m = rng.Uniform(0.3, 0.8);
  style.floor_a =
      HsvToBgr(hue + 180 + rng.Uniform(-30, 30), rng.Uniform(0.2, 0.5), rng.Uniform(0.45, 0.65));
  style.floor_b = style.floor_a * static_cast<float>(rng.Uniform(0.55, 0.8));
  style.tile_m = rng.Uniform(0.5, 1.2);
  style.ceiling = HsvToBgr(hue, 0.08, rng.Uniform(0.8, 0.92));
  style.lamp_power = rng.Uniform(0.8, 1.2);
  style.has_windows = true;
  return style;
}

CellStyle MakeCorridorStyle(Rng& rng) {
  CellStyle style;
  style.pattern = WallPattern::kHorizontalStripes;  // a painted band at hip height
  const double hue = rng.Uniform(20, 60);           // beige family
  style.wall_a = HsvToBgr(hue, rng.Uniform(0.1, 0.25), rng.Uniform(0.75, 0.88));
  style.wall_b = HsvToBgr(rng.Uniform(0, 360), rng.Uniform(0.5, 0.8), rng.Uniform(0.4, 0.7));
  style.period_m = 0.0;  // unused: corridors draw one band
  style.floor_a = HsvToBgr(hue, 0.1, rng.Uniform(0.4, 0.55));
  style.floor_b = style.floor_a * 0.85f;
  style.tile_m = 0.6;
  style.ceiling = cv::Vec3f(0.85f, 0.85f, 0.85f);
  style.lamp_power = rng.Uniform(0.6, 0.9);
  style.has_windows = false;
  return style;
}

// Smooth value noise in [0, 1] on a lattice of `spacing` metres.
class ValueNoise {
 public:
  ValueNoise(Rng& rng, int cols, int rows) : cols_(cols), rows_(rows), values_(cols * rows) {
    for (double& v : values_) v = rng.Uniform();
  }
  double At(double u, double v) const {  // lattice units
    const int iu = std::clamp(static_cast<int>(u), 0, cols_ - 2);
    const int iv = std::clamp(static_cast<int>(v), 0, rows_ - 2);
    const double fu = std::clamp(u - iu, 0.0, 1.0), fv = std::clamp(v - iv, 0.0, 1.0);
    const double su = fu * fu * (3 - 2 * fu), sv = fv * fv * (3 - 2 * fv);
    auto val = [&](int a, int b) { return values_[b * cols_ + a]; };
    const double top = val(iu, iv) * (1 - su) + val(iu + 1, iv) * su;
    const double bottom = val(iu, iv + 1) * (1 - su) + val(iu + 1, iv + 1) * su;
    return top * (1 - sv) + bottom * sv;
  }

 private:
  int cols_, rows_;
  std::vector<double> values_;
};

// Weight of wall_b (0..1) of the cell's pattern at (u, v) metres.
double PatternWeight(const CellStyle& style, const ValueNoise& noise, double u, double v) {
  const double p = style.period_m;
  switch (style.pattern) {
    case WallPattern::kVerticalStripes:
      return Frac(u / p) < 0.5 ? 1.0 : 0.0;
    case WallPattern::kHorizontalStripes:
      if (p <= 0) return (v > 0.85 && v < 1.05) ? 1.0 : 0.0;  // corridor band
      return Frac(v / p) < 0.5 ? 1.0 : 0.0;
    case WallPattern::kCheckers:
      return (static_cast<int>(std::floor(u / p) + std::floor(v / p)) & 1) ? 1.0 : 0.0;
    case WallPattern::kBricks: {
      const double brick_h = 0.5 * p, brick_w = 1.2 * p;
      const int row = static_cast<int>(std::floor(v / brick_h));
      const double shifted = u / brick_w + ((row & 1) ? 0.5 : 0.0);
      const bool mortar = Frac(v / brick_h) < 0.12 || Frac(shifted) < 0.06;
      return mortar ? 1.0 : 0.0;
    }
    case WallPattern::kBlobs:
      return noise.At(u / p, v / p) > 0.55 ? 1.0 : 0.0;
    case WallPattern::kDiagonals:
      return Frac((u + v) / p) < 0.35 ? 1.0 : 0.0;
  }
  return 0.0;
}

void FillRect(cv::Mat& texture, double u0, double v0, double u1, double v1, cv::Vec3f colour) {
  const int rows = texture.rows;
  const int c0 = std::max(0, static_cast<int>(u0 * kTexelsPerM));
  const int c1 = std::min(texture.cols, static_cast<int>(u1 * kTexelsPerM));
  const int r0 = std::max(0, rows - static_cast<int>(v1 * kTexelsPerM));
  const int r1 = std::min(rows, rows - static_cast<int>(v0 * kTexelsPerM));
  for (int r = r0; r < r1; ++r) {
    for (int c = c0; c < c1; ++c) texture.at<cv::Vec3f>(r, c) = colour;
  }
}

// Paints one wall segment: the cell's pattern, a skirting board, grain, then
// posters, doors and windows placed at random along it.
void PaintWall(Rng& rng, const CellStyle& style, bool force_window, Wall& wall) {
  const double length = std::hypot(wall.x1 - wall.x0, wall.y1 - wall.y0);
  const int cols = std::max(2, static_cast<int>(std::ceil(length * kTexelsPerM)));
  const int rows = static_cast<int>(std::ceil(kWallHeightM * kTexelsPerM));
  wall.texture.create(rows, cols, CV_32FC3);
  wall.window = cv::Mat::zeros(rows, cols, CV_8UC1);
  const double p = style.period_m > 0 ? style.period_m : 1.0;
  ValueNoise noise(rng, static_cast<int>(length / p) + 3, static_cast<int>(kWallHeightM / p) + 3);
  for (int r = 0; r < rows; ++r) {
    const double v = (rows - 1 - r) / kTexelsPerM;
    for (int c = 0; c < cols; ++c) {
      const double u = c / kTexelsPerM;
      const float w = static_cast<float>(PatternWeight(style, noise, u, v));
      cv::Vec3f colour = style.wall_a * (1.0f - w) + style.wall_b * w;
      if (v < 0.12) colour = style.wall_b * 0.5f;  // skirting board
      colour *= static_cast<float>(1.0 + 0.04 * (rng.Uniform() - 0.5));
      wall.texture.at<cv::Vec3f>(r, c) = colour;
    }
  }
  // Posters: saturated rectangles with a frame and an inner motif, the
  // distinctive details that make views within one room differ.
  const int posters = static_cast<int>(length / 2.5) + rng.Int(2);
  for (int i = 0; i < posters; ++i) {
    const double w = rng.Uniform(0.4, 0.9), h = rng.Uniform(0.5, 0.9);
    if (length < w + 0.2) break;
    const double u0 = rng.Uniform(0.1, length - w - 0.1), v0 = rng.Uniform(0.9, 1.5);
    const cv::Vec3f frame_colour = HsvToBgr(rng.Uniform(0, 360), 0.3, rng.Uniform(0.1, 0.3));
    const cv::Vec3f paper =
        HsvToBgr(rng.Uniform(0, 360), rng.Uniform(0.5, 0.95), rng.Uniform(0.6, 1));
    const cv::Vec3f motif =
        HsvToBgr(rng.Uniform(0, 360), rng.Uniform(0.6, 1), rng.Uniform(0.2, 0.8));
    FillRect(wall.texture, u0, v0, u0 + w, v0 + h, frame_colour);
    FillRect(wall.texture, u0 + 0.04, v0 + 0.04, u0 + w - 0.04, v0 + h - 0.04, paper);
    const double mu = rng.Uniform(0.1, 0.5) * w, mv = rng.Uniform(0.1, 0.5) * h;
    FillRect(wall.texture, u0 + mu, v0 + mv, u0 + mu + 0.3 * w, v0 + mv + 0.3 * h, motif);
  }
  // A closed door (dark wood, light knob) now and then.
  if (length > 1.6 && rng.Uniform() < 0.35) {
    const double u0 = rng.Uniform(0.2, length - 1.1);
    FillRect(wall.texture, u0, 0.0, u0 + 0.9, 2.0, cv::Vec3f(0.12f, 0.22f, 0.35f));
    FillRect(wall.texture, u0 + 0.75, 0.95, u0 + 0.82, 1.02, cv::Vec3f(0.7f, 0.8f, 0.85f));
  }
  // Windows (rooms only): the sunny condition lets the sun in through them.
  if (style.has_windows && length > 1.8 && (force_window || rng.Uniform() < 0.4)) {
    const double w = std::min(1.4, length - 0.6);
    const double u0 = rng.Uniform(0.3, length - w - 0.3);
    FillRect(wall.texture, u0 - 0.06, 0.94, u0 + w + 0.06, 2.26, cv::Vec3f(0.9f, 0.9f, 0.9f));
    const int c0 = static_cast<int>(u0 * kTexelsPerM),
              c1 = static_cast<int>((u0 + w) * kTexelsPerM);
    const int r0 = rows - static_cast<int>(2.2 * kTexelsPerM),
              r1 = rows - static_cast<int>(1.0 * kTexelsPerM);
    for (int r = std::max(0, r0); r < std::min(rows, r1); ++r) {
      for (int c = std::max(0, c0); c < std::min(cols, c1); ++c)
        wall.window.at<uint8_t>(r, c) = 255;
    }
  }
}

// Walls of one side of a room, from (ax, ay) to (bx, by), with a door gap of
// the corridor's width centred on the side when `door`.
void AddSide(double ax, double ay, double bx, double by, bool door, std::vector<Wall>* walls) {
  const bool vertical = ax == bx;
  auto add = [&](double x0, double y0, double x1, double y1) {
    walls->push_back(Wall{x0, y0, x1, y1, vertical, {}, {}, vertical ? 1.0f : 0.85f});
  };
  if (!door) {
    add(ax, ay, bx, by);
    return;
  }
  const double mx = (ax + bx) / 2, my = (ay + by) / 2;
  if (vertical) {
    add(ax, ay, ax, my - kCorridorHalfWidthM);
    add(ax, my + kCorridorHalfWidthM, ax, by);
  } else {
    add(ax, ay, mx - kCorridorHalfWidthM, ay);
    add(mx + kCorridorHalfWidthM, ay, bx, ay);
  }
}

// Ray (px, py) + t (dx, dy) against an axis-aligned segment: the hit's t
// (> 0) and u (metres from the segment's start), or false.
bool IntersectWall(const Wall& w, double px, double py, double dx, double dy, double* t,
                   double* u) {
  if (w.vertical) {
    if (std::fabs(dx) < 1e-12) return false;
    const double th = (w.x0 - px) / dx;
    if (th <= 1e-6) return false;
    const double y = py + th * dy;
    if (y < w.y0 || y > w.y1) return false;
    *t = th;
    *u = y - w.y0;
  } else {
    if (std::fabs(dy) < 1e-12) return false;
    const double th = (w.y0 - py) / dy;
    if (th <= 1e-6) return false;
    const double x = px + th * dx;
    if (x < w.x0 || x > w.x1) return false;
    *t = th;
    *u = x - w.x0;
  }
  return true;
}

// Light reaching a point (rgb multipliers) for the condition; `distance_m`
// from the camera, (x, y, z) the world point, `cell` its cell or null.
struct Lighting {
  LightingCondition condition;
  const std::vector<Cell>* cells;

  cv::Vec3f At(double x, double y, double z, double distance_m, float facing,
               const Cell* cell) const {
    switch (condition) {
      case LightingCondition::kCloudy: {
        const float l =
            static_cast<float>(0.9 * facing * (0.78 + 0.22 * std::exp(-distance_m / 10)));
        return cv::Vec3f(l, l, l);
      }
      case LightingCondition::kSunny: {
        float l = static_cast<float>(0.45 * facing * (0.8 + 0.2 * std::exp(-distance_m / 10)));
        // Slanted bands of sunlight, as if cast through the windows' frames.
        // Sunlight falls on floors and walls, never on the ceiling.
        if (cell != nullptr && cell->style.has_windows && z < kWallHeightM - 0.01 &&
            Frac((0.7 * x + 0.45 * y + 0.55 * z) / 1.9) < 0.32) {
          l += 2.0f;
        }
        return cv::Vec3f(l * 0.95f, l, l * 1.05f);  // slightly warm sun
      }
      case LightingCondition::kNight: {
        double l = 0.03;
        for (const Cell& c : *cells) {
          const double dx = x - c.lamp_x, dy = y - c.lamp_y, dz = z - (kWallHeightM - 0.05);
          const double d2 = dx * dx + dy * dy + dz * dz;
          l += c.style.lamp_power * 1.3 / (1.0 + d2 / 3.0);
        }
        const float f = static_cast<float>(l * facing);
        return cv::Vec3f(f * 0.6f, f * 0.85f, f * 1.05f);  // sodium-ish cast (BGR)
      }
    }
    return cv::Vec3f(1, 1, 1);
  }

  cv::Vec3f Window() const {
    switch (condition) {
      case LightingCondition::kCloudy:
        return cv::Vec3f(0.86f, 0.84f, 0.82f);
      case LightingCondition::kSunny:
        return cv::Vec3f(1.6f, 1.55f, 1.5f);  // clipped
      case LightingCondition::kNight:
        return cv::Vec3f(0.12f, 0.06f, 0.04f);
    }
    return cv::Vec3f(1, 1, 1);
  }

  double Exposure() const {
    switch (condition) {
      case LightingCondition::kCloudy:
        return 1.0;
      case LightingCondition::kSunny:
        return 1.15;
      case LightingCondition::kNight:
        return 0.45;
    }
    return 1.0;
  }
};

cv::Vec3f FloorAlbedo(const Cell& cell, double x, double y) {
  const double t = cell.style.tile_m;
  const bool odd =
      (static_cast<int64_t>(std::floor(x / t)) + static_cast<int64_t>(std::floor(y / t))) & 1;
  return odd ? cell.style.floor_b : cell.style.floor_a;
}

// Ceiling albedo; lamp fixtures (0.6 m squares) are reported as emitters.
cv::Vec3f CeilingAlbedo(const Cell& cell, double x, double y, bool* is_lamp) {
  *is_lamp = std::fabs(x - cell.lamp_x) < 0.3 && std::fabs(y - cell.lamp_y) < 0.3;
  return cell.style.ceiling;
}

}  // namespace

std::string_view LightingConditionName(LightingCondition condition) {
  switch (condition) {
    case LightingCondition::kCloudy:
      return "cloudy";
    case LightingCondition::kSunny:
      return "sunny";
    case LightingCondition::kNight:
      return "night";
  }
  return "unknown";
}

absl::StatusOr<LightingCondition> ParseLightingCondition(std::string_view name) {
  for (LightingCondition c :
       {LightingCondition::kCloudy, LightingCondition::kSunny, LightingCondition::kNight}) {
    if (name == LightingConditionName(c)) return c;
  }
  return absl::InvalidArgumentError(
      absl::StrCat("condition must be cloudy, sunny or night, not '", std::string(name), "'"));
}

absl::Status SiteOptions::Validate() const {
  if (frames < 1 || frames > 1000000) {
    return absl::InvalidArgumentError(absl::StrCat("frames must be in [1, 1000000], got ", frames));
  }
  if (width < 8 || width > 8192) {
    return absl::InvalidArgumentError(absl::StrCat("width must be in [8, 8192], got ", width));
  }
  if (height < 8 || height > 8192) {
    return absl::InvalidArgumentError(absl::StrCat("height must be in [8, 8192], got ", height));
  }
  if (!(focal_px >= 0.0) || focal_px > 100000.0) {
    return absl::InvalidArgumentError(
        absl::StrCat("focal_px must be 0 (auto) or in (0, 100000], got ", focal_px));
  }
  if (!(eye_height_m > 0.05 && eye_height_m < kWallHeightM - 0.05)) {
    return absl::InvalidArgumentError(absl::StrCat("eye_height_m must be in (0.05, ",
                                                   kWallHeightM - 0.05, "), got ", eye_height_m));
  }
  if (!std::isfinite(route_offset_m)) {
    return absl::InvalidArgumentError("route_offset_m must be finite");
  }
  if (!(std::abs(lateral_offset_m) <= kMaxLateralOffsetM)) {
    return absl::InvalidArgumentError(absl::StrCat("lateral_offset_m must be in [-",
                                                   kMaxLateralOffsetM, ", ", kMaxLateralOffsetM,
                                                   "], got ", lateral_offset_m));
  }
  if (!(exposure == 0.0 || (exposure > 0.0 && exposure <= 10.0))) {
    return absl::InvalidArgumentError(
        absl::StrCat("exposure must be 0 (the condition's own) or in (0, 10], got ", exposure));
  }
  return absl::OkStatus();
}

SyntheticSite::SyntheticSite(SiteOptions options, std::unique_ptr<Geometry> geometry)
    : options_(options), geometry_(std::move(geometry)) {}
SyntheticSite::SyntheticSite(SyntheticSite&&) noexcept = default;
SyntheticSite& SyntheticSite::operator=(SyntheticSite&&) noexcept = default;
SyntheticSite::~SyntheticSite() = default;

absl::StatusOr<SyntheticSite> SyntheticSite::Create(const SiteOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  auto g = std::make_unique<Geometry>();
  Rng rng(MixSeed(options.seed, 0x5173));

  // Distinct wall patterns per room: a seeded permutation of the six kinds.
  std::array<int, kPatternCount> patterns = {0, 1, 2, 3, 4, 5};
  for (int i = kPatternCount - 1; i > 0; --i) std::swap(patterns[i], patterns[rng.Int(i + 1)]);
  const double hue_offset = rng.Uniform(0, 60);

  // Rooms.
  std::array<cv::Point2d, kRoomCount> centre;
  for (int k = 0; k < kRoomCount; ++k) {
    centre[k] = {kRoomGridCell[k].first * kGridSpacingM, kRoomGridCell[k].second * kGridSpacingM};
    const double hx = rng.Uniform(3.0, 4.5), hy = rng.Uniform(3.0, 4.5);
    Cell cell;
    cell.rect = {centre[k].x - hx, centre[k].y - hy, centre[k].x + hx, centre[k].y + hy};
    cell.label = absl::StrCat("room_", k);
    cell.style = MakeRoomStyle(rng, k, static_cast<WallPattern>(patterns[k]), hue_offset);
    cell.lamp_x = centre[k].x;
    cell.lamp_y = centre[k].y;
    g->cells.push_back(cell);
  }
  // Which sides of each room carry a door: 0 south, 1 east, 2 north, 3 west.
  auto side_towards = [&](int from, int to) {
    const int dc = kRoomGridCell[to].first - kRoomGridCell[from].first;
    const int dr = kRoomGridCell[to].second - kRoomGridCell[from].second;
    return dc > 0 ? 1 : dc < 0 ? 3 : dr > 0 ? 2 : 0;
  };
  std::array<std::array<bool, 4>, kRoomCount> door{};
  for (int k = 0; k < kRoomCount; ++k) {
    const int next = (k + 1) % kRoomCount, prev = (k + kRoomCount - 1) % kRoomCount;
    door[k][side_towards(k, next)] = true;
    door[k][side_towards(k, prev)] = true;
  }
  // Corridors: from one room's door to the next room's door.
  for (int k = 0; k < kRoomCount; ++k) {
    const int next = (k + 1) % kRoomCount;
    const Rect& a = g->cells[k].rect;
    const Rect& b = g->cells[next].rect;
    Cell cell;
    const bool a_first = centre[k].x + centre[k].y < centre[next].x + centre[next].y;
    const Rect& lo = a_first ? a : b;  // the room nearer the origin
    const Rect& hi = a_first ? b : a;
    if (kRoomGridCell[k].second == kRoomGridCell[next].second) {  // same row: along x
      const double cy = centre[k].y;
      cell.rect = {lo.x1, cy - kCorridorHalfWidthM, hi.x0, cy + kCorridorHalfWidthM};
    } else {  // same column: along y
      const double cx = centre[k].x;
      cell.rect = {cx - kCorridorHalfWidthM, lo.y1, cx + kCorridorHalfWidthM, hi.y0};
    }
    cell.label = absl::StrCat("corridor_", std::min(k, next), "_", std::max(k, next));
    cell.style = MakeCorridorStyle(rng);
    cell.lamp_x = (cell.rect.x0 + cell.rect.x1) / 2;
    cell.lamp_y = (cell.rect.y0 + cell.rect.y1) / 2;
    g->cells.push_back(cell);
  }

  // Walls, each painted in its cell's style.
  for (int k = 0; k < kRoomCount; ++k) {
    const Rect& r = g->cells[k].rect;
    const size_t first = g->walls.size();
    AddSide(r.x0, r.y0, r.x1, r.y0, door[k][0], &g->walls);
    AddSide(r.x1, r.y0, r.x1, r.y1, door[k][1], &g->walls);
    AddSide(r.x0, r.y1, r.x1, r.y1, door[k][2], &g->walls);
    AddSide(r.x0, r.y0, r.x0, r.y1, door[k][3], &g->walls);
    for (size_t i = first; i < g->walls.size(); ++i) {
      PaintWall(rng, g->cells[k].style, /*force_window=*/i == first, g->walls[i]);
    }
  }
  for (int k = kRoomCount; k < 2 * kRoomCount; ++k) {
    const Rect& r = g->cells[k].rect;
    const bool along_x = (r.x1 - r.x0) > (r.y1 - r.y0);
    const size_t first = g->walls.size();
    if (along_x) {
      AddSide(r.x0, r.y0, r.x1, r.y0, false, &g->walls);
      AddSide(r.x0, r.y1, r.x1, r.y1, false, &g->walls);
    } else {
      AddSide(r.x0, r.y0, r.x0, r.y1, false, &g->walls);
      AddSide(r.x1, r.y0, r.x1, r.y1, false, &g->walls);
    }
    for (size_t i = first; i < g->walls.size(); ++i) {
      PaintWall(rng, g->cells[k].style, false, g->walls[i]);
    }
  }

  // Route: for each room, a seeded point inside, then straight through the
  // exit door and along the corridor into the next room.
  auto door_point = [&](int room, int side) {
    const Rect& r = g->cells[room].rect;
    switch (side) {
      case 0:
        return cv::Point2d(centre[room].x, r.y0);
      case 1:
        return cv::Point2d(r.x1, centre[room].y);
      case 2:
        return cv::Point2d(centre[room].x, r.y1);
      default:
        return cv::Point2d(r.x0, centre[room].y);
    }
  };
  auto inward = [](int side) {
    switch (side) {
      case 0:
        return cv::Point2d(0, 1);
      case 1:
        return cv::Point2d(-1, 0);
      case 2:
        return cv::Point2d(0, -1);
      default:
        return cv::Point2d(1, 0);
    }
  };
  std::vector<cv::Point2d> inner(kRoomCount);
  for (int k = 0; k < kRoomCount; ++k) {
    inner[k] = centre[k] + cv::Point2d(rng.Uniform(-1.2, 1.2), rng.Uniform(-1.2, 1.2));
  }
  for (int k = 0; k < kRoomCount; ++k) {
    const int next = (k + 1) % kRoomCount;
    const int out_side = side_towards(k, next), in_side = side_towards(next, k);
    g->route.push_back(inner[k]);
    const cv::Point2d exit = door_point(k, out_side), entry = door_point(next, in_side);
    g->route.push_back(exit + inward(out_side) * kDoorApproachM);
    g->route.push_back(exit);
    g->route.push_back(entry);
    g->route.push_back(entry + inward(in_side) * kDoorApproachM);
  }
  g->route.push_back(inner[0]);
  g->route_arclength.push_back(0.0);
  for (size_t i = 1; i < g->route.size(); ++i) {
    g->route_arclength.push_back(g->route_arclength.back() +
                                 cv::norm(g->route[i] - g->route[i - 1]));
  }

  SyntheticSite site(options, std::move(g));
  const Geometry& geo = *site.geometry_;
  for (const Cell& c : geo.cells) {
    site.place_names_.push_back(c.label);
  }
  const double total = geo.route_arclength.back();
  for (int i = 0; i < options.frames; ++i) {
    const double s = options.route_offset_m + total * i / options.frames;
    const cv::Point2d base = geo.RoutePoint(s);
    const cv::Point2d ahead = geo.RoutePoint(s + kLookAheadM) - geo.RoutePoint(s - kLookAheadM);
    const double path_heading = std::atan2(ahead.y, ahead.x);
    // Walking sway: a small side-to-side offset and a slow look around.
    const double lateral = options.lateral_offset_m + 0.06 * std::sin(2 * kPi * s / 1.4);
    const double heading = path_heading + 0.06 * std::sin(2 * kPi * s / 3.7);
    FrameLabel label;
    label.index = i;
    label.x_m = base.x - std::sin(path_heading) * lateral;
    label.y_m = base.y + std::cos(path_heading) * lateral;
    label.heading_rad = heading;
    label.place_label = site.PlaceAt(label.x_m, label.y_m);
    if (label.place_label.empty()) label.place_label = site.PlaceAt(base.x, base.y);
    site.labels_.push_back(std::move(label));
  }
  return site;
}

double SyntheticSite::route_length_m() const { return geometry_->route_arclength.back(); }

std::string SyntheticSite::PlaceAt(double x_m, double y_m) const {
  const int i = geometry_->CellIndexAt(x_m, y_m);
  return i < 0 ? std::string() : geometry_->cells[i].label;
}

absl::StatusOr<cv::Mat> SyntheticSite::Render(int index) const {
  if (index < 0 || index >= frame_count()) {
    return absl::InvalidArgumentError(
        absl::StrCat("frame index must be in [0, ", frame_count(), "), got ", index));
  }
  const Geometry& g = *geometry_;
  const FrameLabel& pose = labels_[index];
  const int width = options_.width, height = options_.height;
  const double f = options_.focal_px > 0 ? options_.focal_px : width / 2.0;
  const double eye = options_.eye_height_m;
  const double cx = width / 2.0, cy = height / 2.0;
  const double fx = std::cos(pose.heading_rad), fy = std::sin(pose.heading_rad);
  const double rx = std::sin(pose.heading_rad), ry = -std::cos(pose.heading_rad);
  const Lighting lighting{options_.condition, &g.cells};
  const int camera_cell = g.CellIndexAt(pose.x_m, pose.y_m);

  // Per column: the ray (forward + s * right, so the hit parameter is the
  // perpendicular depth) and its nearest wall.
  struct ColumnHit {
    double dx, dy, depth, u;
    int wall;
  };
  std::vector<ColumnHit> columns(width);
  for (int c = 0; c < width; ++c) {
    const double s = (c + 0.5 - cx) / f;
    ColumnHit& hit = columns[c];
    hit.dx = fx + s * rx;
    hit.dy = fy + s * ry;
    hit.depth = 1e9;
    hit.u = 0;
    hit.wall = -1;
    for (size_t w = 0; w < g.walls.size(); ++w) {
      double t, u;
      if (IntersectWall(g.walls[w], pose.x_m, pose.y_m, hit.dx, hit.dy, &t, &u) && t < hit.depth) {
        hit.depth = t;
        hit.u = u;
        hit.wall = static_cast<int>(w);
      }
    }
    hit.depth = std::max(hit.depth, 0.02);
  }

  const double exposure = options_.exposure > 0.0 ? options_.exposure : lighting.Exposure();
  cv::Mat frame(height, width, CV_8UC3);
  auto cell_at = [&](double x, double y) -> const Cell* {
    const int i = g.CellIndexAt(x, y);
    if (i >= 0) return &g.cells[i];
    return camera_cell >= 0 ? &g.cells[camera_cell] : nullptr;
  };
  for (int r = 0; r < height; ++r) {
    const double vr = (r + 0.5 - cy) / f;  // > 0 below the horizon
    auto* out = frame.ptr<cv::Vec3b>(r);
    for (int c = 0; c < width; ++c) {
      const ColumnHit& hit = columns[c];
      const double ray_norm = std::hypot(hit.dx, hit.dy);
      const double z_at_wall = eye - hit.depth * vr;
      cv::Vec3f colour;
      if (hit.wall >= 0 && z_at_wall >= 0.0 && z_at_wall <= kWallHeightM) {
        const Wall& wall = g.walls[hit.wall];
        const int tc = std::clamp(static_cast<int>(hit.u * kTexelsPerM), 0, wall.texture.cols - 1);
        const int tr = std::clamp(wall.texture.rows - 1 - static_cast<int>(z_at_wall * kTexelsPerM),
                                  0, wall.texture.rows - 1);
        const double x = pose.x_m + hit.depth * hit.dx, y = pose.y_m + hit.depth * hit.dy;
        if (wall.window.at<uint8_t>(tr, tc)) {
          colour = lighting.Window();
        } else {
          // A wall point belongs to the cell just in front of it.
          const Cell* cell = cell_at(x - 0.01 * hit.dx / ray_norm, y - 0.01 * hit.dy / ray_norm);
          const cv::Vec3f light =
              lighting.At(x, y, z_at_wall, hit.depth * ray_norm, wall.facing_light, cell);
          colour = wall.texture.at<cv::Vec3f>(tr, tc).mul(light);
        }
      } else {
        const bool floor = vr > 0;
        const double depth = floor ? eye / vr : (kWallHeightM - eye) / -vr;
        const double x = pose.x_m + depth * hit.dx, y = pose.y_m + depth * hit.dy;
        const Cell* cell = cell_at(x, y);
        if (cell == nullptr) {
          colour = cv::Vec3f(0, 0, 0);
        } else if (floor) {
          colour =
              FloorAlbedo(*cell, x, y).mul(lighting.At(x, y, 0.0, depth * ray_norm, 0.95f, cell));
        } else {
          bool is_lamp = false;
          const cv::Vec3f albedo = CeilingAlbedo(*cell, x, y, &is_lamp);
          colour = is_lamp
                       ? cv::Vec3f(1.5f, 1.5f, 1.45f)
                       : albedo.mul(lighting.At(x, y, kWallHeightM, depth * ray_norm, 0.9f, cell));
        }
      }
      for (int ch = 0; ch < 3; ++ch) {
        out[c][ch] = cv::saturate_cast<uint8_t>(255.0 * exposure * colour[ch]);
      }
    }
  }

  if (options_.condition == LightingCondition::kNight) {
    // Sensor noise, seeded per frame so every frame is reproducible alone.
    Rng noise(MixSeed(options_.seed, 0x4E0000ull + static_cast<uint64_t>(index)));
    // 5 grey levels at the night's own exposure; a higher exposure (gain)
    // amplifies the noise with the signal.
    const double noise_sigma =
        options_.exposure > 0.0 ? 5.0 * options_.exposure / lighting.Exposure() : 5.0;
    for (int r = 0; r < height; ++r) {
      auto* row = frame.ptr<uint8_t>(r);
      for (int i = 0; i < width * 3; ++i) {
        row[i] = cv::saturate_cast<uint8_t>(row[i] + noise_sigma * noise.Normal());
      }
    }
  }
  return frame;
}

absl::Status WriteSiteSequence(const SyntheticSite& site, const std::string& out_dir) {
  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  if (ec) {
    return absl::InvalidArgumentError(
        absl::StrCat("cannot create --out directory: ", ec.message()));
  }
  const std::filesystem::path dir(out_dir);
  std::ofstream csv(dir / "labels.csv");
  if (!csv) return absl::InvalidArgumentError("cannot write labels.csv in --out directory");
  csv << "frame,index,place_label,x,y,heading\n";
  for (int i = 0; i < site.frame_count(); ++i) {
    absl::StatusOr<cv::Mat> frame = site.Render(i);
    if (!frame.ok()) return frame.status();
    const std::string name = absl::StrFormat("frame_%05d.png", i);
    bool written = false;
    try {
      written = cv::imwrite((dir / name).string(), *frame);
    } catch (const cv::Exception& e) {
      return absl::InternalError(absl::StrCat("cannot encode ", name, ": ", e.what()));
    }
    if (!written) return absl::InternalError(absl::StrCat("cannot write ", name));
    const FrameLabel& l = site.labels()[i];
    csv << absl::StrFormat("%s,%d,%s,%.3f,%.3f,%.4f\n", name, l.index, l.place_label, l.x_m, l.y_m,
                           l.heading_rad);
  }
  csv.flush();
  if (!csv) return absl::InternalError("failed while writing labels.csv");
  return absl::OkStatus();
}

}  // namespace topos::bench

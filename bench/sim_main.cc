// topos-sim: renders a synthetic indoor site under one lighting condition.
//
//   topos-sim --out DIR --condition cloudy|sunny|night [--frames N]
//             [--width W --height H --focal F] [--seed S] [--route-offset M]
//
// --route-offset starts the walk M metres further along the route: a
// revisit whose poses differ from a first traversal of the same seed.
// Writes DIR/frame_00000.png ... and DIR/labels.csv (frame,index,
// place_label,x,y,heading). See bench/lib/synthetic_site.h for the site.
#include <charconv>
#include <cstdio>
#include <string>
#include <string_view>

#include "absl/status/status.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "bench/lib/synthetic_site.h"

namespace {

constexpr char kUsage[] =
    "usage: topos-sim --out DIR --condition cloudy|sunny|night [--frames N]\n"
    "                 [--width W --height H --focal F] [--seed S] [--route-offset M]\n";

absl::Status ParseArgs(int argc, char** argv, topos::bench::SiteOptions* options,
                       std::string* out_dir) {
  bool have_condition = false;
  for (int i = 1; i < argc; ++i) {
    const std::string flag = argv[i];
    if (flag == "--help" || flag == "-h") return absl::CancelledError("help");
    if (i + 1 >= argc) return absl::InvalidArgumentError(absl::StrCat(flag, " needs a value"));
    const std::string value = argv[++i];
    auto bad = [&] {
      return absl::InvalidArgumentError(absl::StrCat("bad value for ", flag, ": '", value, "'"));
    };
    if (flag == "--out") {
      *out_dir = value;
    } else if (flag == "--condition") {
      absl::StatusOr<topos::bench::LightingCondition> c =
          topos::bench::ParseLightingCondition(value);
      if (!c.ok()) return c.status();
      options->condition = *c;
      have_condition = true;
    } else if (flag == "--frames") {
      if (!absl::SimpleAtoi(value, &options->frames)) return bad();
    } else if (flag == "--width") {
      if (!absl::SimpleAtoi(value, &options->width)) return bad();
    } else if (flag == "--height") {
      if (!absl::SimpleAtoi(value, &options->height)) return bad();
    } else if (flag == "--focal") {
      if (!absl::SimpleAtod(value, &options->focal_px)) return bad();
    } else if (flag == "--route-offset") {
      if (!absl::SimpleAtod(value, &options->route_offset_m)) return bad();
    } else if (flag == "--seed") {
      if (!absl::SimpleAtoi(value, &options->seed)) return bad();
    } else {
      return absl::InvalidArgumentError(absl::StrCat("unknown flag ", flag));
    }
  }
  if (out_dir->empty()) return absl::InvalidArgumentError("--out is required");
  if (!have_condition) return absl::InvalidArgumentError("--condition is required");
  return options->Validate();
}

}  // namespace

int main(int argc, char** argv) {
  topos::bench::SiteOptions options;
  std::string out_dir;
  if (absl::Status s = ParseArgs(argc, argv, &options, &out_dir); !s.ok()) {
    if (absl::IsCancelled(s)) {
      std::fputs(kUsage, stdout);
      return 0;
    }
    std::fprintf(stderr, "topos-sim: %s\n%s", std::string(s.message()).c_str(), kUsage);
    return 2;
  }
  absl::StatusOr<topos::bench::SyntheticSite> site = topos::bench::SyntheticSite::Create(options);
  if (!site.ok()) {
    std::fprintf(stderr, "topos-sim: %s\n", std::string(site.status().message()).c_str());
    return 2;
  }
  if (absl::Status s = topos::bench::WriteSiteSequence(*site, out_dir); !s.ok()) {
    std::fprintf(stderr, "topos-sim: %s\n", std::string(s.message()).c_str());
    return 1;
  }
  std::printf("wrote %d frames (%s) to %s\n", site->frame_count(),
              std::string(topos::bench::LightingConditionName(options.condition)).c_str(),
              out_dir.c_str());
  return 0;
}

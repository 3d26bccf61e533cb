// topos-sim: renders a synthetic indoor site under one lighting condition.
//
//   topos-sim --out DIR --condition cloudy|sunny|night [--frames N]
//             [--width W --height H --focal F] [--seed S] [--route-offset M]
//             [--lateral-offset M] [--exposure E]
//
// --route-offset starts the walk M metres further along the route: a
// revisit whose poses differ from a first traversal of the same seed.
// --lateral-offset walks M metres to the left (> 0) or right (< 0) of the
// route's centre line (|M| <= 0.7): another robot's line through the same
// corridors; frame i still shows the spot of frame i of any other walk.
// --exposure sets the camera's exposure gain instead of the condition's own
// (night 0.45, dark): a night camera with automatic exposure.
// Writes DIR/frame_00000.png ... and DIR/labels.csv (frame,index,
// place_label,x,y,heading). See bench/lib/synthetic_site.h for the site.
// Arguments are parsed with CLI11; --help lists them.
#include <cstdio>
#include <string>

#include "CLI/CLI.hpp"
#include "absl/status/status.h"
#include "bench/lib/synthetic_site.h"

int main(int argc, char** argv) {
  topos::bench::SiteOptions options;
  std::string out_dir, condition;
  CLI::App app{
      "topos-sim: renders a synthetic indoor site under one lighting condition "
      "(bench/lib/synthetic_site.h)."};
  app.add_option("--out", out_dir, "output folder (frames and labels.csv)")->required();
  app.add_option("--condition", condition, "lighting: cloudy | sunny | night")
      ->required()
      ->check(CLI::IsMember({"cloudy", "sunny", "night"}));
  app.add_option("--frames", options.frames, "frames over one loop (default 200)");
  app.add_option("--width", options.width, "frame width in pixels (default 640)");
  app.add_option("--height", options.height, "frame height in pixels (default 480)");
  app.add_option("--focal", options.focal_px, "focal length in pixels (0: width / 2)");
  app.add_option("--seed", options.seed, "site, route and noise seed (default 1)");
  app.add_option("--route-offset", options.route_offset_m, "start this many metres further on");
  app.add_option("--lateral-offset", options.lateral_offset_m,
                 "walk this many metres left (> 0) or right (< 0) of the centre line");
  app.add_option(
      "--exposure", options.exposure,
      "camera exposure gain, 0 = the condition's own (cloudy 1, sunny 1.15, night 0.45); "
      "a camera with automatic exposure raises it at night, and the night noise with it");
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    std::fputs(app.help().c_str(), stdout);
    return 0;
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "topos-sim: %s\n%s", e.what(), app.help().c_str());
    return 2;
  }
  options.condition = *topos::bench::ParseLightingCondition(condition);
  absl::StatusOr<topos::bench::SyntheticSite> site = topos::bench::SyntheticSite::Create(options);
  if (!site.ok()) {
    std::fprintf(stderr, "topos-sim: %s\n", std::string(site.status().message()).c_str());
    return 2;
  }
  if (absl::Status s = topos::bench::WriteSiteSequence(*site, out_dir); !s.ok()) {
    std::fprintf(stderr, "topos-sim: %s\n", std::string(s.message()).c_str());
    return 1;
  }
  std::printf("wrote %d frames (%s) to %s\n", site->frame_count(), condition.c_str(),
              out_dir.c_str());
  return 0;
}

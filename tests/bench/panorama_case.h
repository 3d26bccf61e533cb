// The hand-made evaluation case whose every figure tests/bench/evaluation_test.cc
// works out on paper, shared with the harness tests.
//
// Frames are 320 x 240 crops of three smooth random panoramas A, B, C (the
// camera pans 4 px per frame, 20 frames each), with runs of 5 black
// (uninformative) frames between them:
//   learn:   A 0-19 | black 20-24 | B 25-44 | black 45-49 | C 50-69
//   revisit: A 0-19 | black 20-24 | C 25-44 | black 45-49 | B 50-69
// The revisit frames are byte-identical to the learn frames of the same
// panorama and pan.
#ifndef TOPOS_TESTS_BENCH_PANORAMA_CASE_H_
#define TOPOS_TESTS_BENCH_PANORAMA_CASE_H_

#include <vector>

#include "bench/lib/traversal.h"

namespace topos::bench {

struct PanoramaCase {
  std::vector<Traversal> learn;    // one traversal, "learn"
  std::vector<Traversal> revisit;  // one traversal, "revisit"
};

// With `place_labels`, every frame is labelled with its panorama ("A", "B",
// "C"; "" for a black frame); without, place_labels stays empty.
PanoramaCase MakePanoramaCase(bool place_labels);

}  // namespace topos::bench

#endif  // TOPOS_TESTS_BENCH_PANORAMA_CASE_H_

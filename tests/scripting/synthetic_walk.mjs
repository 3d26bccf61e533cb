// The synthetic walk the scripting cancel tests send (grpcjs_cancel.mjs,
// http2_rst_no_error.mjs): precomputed descriptors as in
// bench/lib/synthetic_descriptors.cc — a place is a smooth pattern plus
// small noise, a transition frame is wild noise. walk(fingerprint) gives
// place 0 (frames 1-20), 6 transition frames, place 1 (27-46) and 6 more.

// The map defaults' descriptor length (core/frame_features.h).
const LENGTH = 1356;

function lcg(seed) {
  let s = seed >>> 0;
  return () => { s = (s * 1664525 + 1013904223) >>> 0; return s / 4294967296; };
}

function descriptor(place, frame, fingerprint) {
  const random = lcg(place * 7919 + frame * 104729 + 17);
  const values = [];
  for (let i = 0; i < LENGTH; ++i) {
    values.push(place < 0 ? 0.2 + 7.8 * random()
                          : 2 + 1.5 * (1 + Math.sin(0.37 * i * (place + 1) + place)) + (random() - 0.5) * 0.04);
  }
  return { values, config_fingerprint: fingerprint, value_mean: 0.5, value_variance: 0.05, has_hue: true };
}

export function walk(fingerprint) {
  const frames = [];
  let sequence = 1;
  let transition = 1000;
  for (const place of [0, 1]) {
    for (let i = 0; i < 20; ++i, ++sequence) {
      frames.push({ sequence_number: sequence, precomputed_descriptor: descriptor(place, sequence + 1, fingerprint) });
    }
    for (let i = 0; i < 6; ++i, ++sequence) {
      frames.push({ sequence_number: sequence, precomputed_descriptor: descriptor(-1, transition++, fingerprint) });
    }
  }
  return frames;
}

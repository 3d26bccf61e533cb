#!/usr/bin/env bash
# The main job on an embedded default: a Topos server with its RocksDB in
# ./var/topos, traversals of a route streamed through it by topos-client.
# With ../shared/data (TOPOS_DATA_DIR): GardensPoint day_right then
# night_right. Without it (a fresh clone): a synthetic indoor site rendered
# by topos-sim, walked three times: cloudy (learned), cloudy again 0.14 m
# further along (the evaluation's same-line revisit: recognised), and at
# night with a camera on automatic exposure (gain 1.6, the night walk about
# as bright as the cloudy one). Prints the place events and a summary of
# each traversal, scores every revisit against the ground truth, and writes
# the map as a page (build/demo-map.html). Under the map defaults the night
# walk's places are detected at the same spots but not recognised (their
# scores stay under τ_r; EVALUATION.md): it learns places of its own.
# TOPOS_DEMO_DATA_DIR, TOPOS_DEMO_OUT_DIR and TOPOS_DEMO_JSON=1 are for tests
# (tests/client/demo_test.cc).
set -euo pipefail
BUILD_DIR="${1:-build}"
BIN="$BUILD_DIR/bin"
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
DATA="${TOPOS_DATA_DIR:-$ROOT/../shared/data}/GardensPointWalking"
DATA_DIR="${TOPOS_DEMO_DATA_DIR:-$ROOT/var/topos}"
# The rendered site, the server's log and the map page.
OUT="${TOPOS_DEMO_OUT_DIR:-$BUILD_DIR}"

for tool in topos-server topos-client topos-sim; do
  [ -x "$BIN/$tool" ] || { echo "demo: $BIN/$tool is missing (build failed?)" >&2; exit 1; }
done

# Traversal i: FOLDERS[i] streamed as robot ROBOTS[i], scored against the
# ground truth with REFERENCES[i] (ROBOT=FOLDER of earlier traversals, ';'
# between them; empty: learn only, no scoring).
if [ -d "$DATA/day_right" ] && [ -d "$DATA/night_right" ]; then
  GROUND_TRUTH="$DATA/ground_truth_frame_correspondence.csv"
  FOLDERS=("$DATA/day_right" "$DATA/night_right")
  ROBOTS=(day night)
  REFERENCES=("" "day=$DATA/day_right")
  echo "demo: GardensPoint Walking, day_right then night_right (200 frames each)"
else
  SIM="$OUT/demo-sim"
  echo "demo: ../shared/data is absent; rendering a synthetic site into $SIM: a cloudy walk," \
    "the same route walked again 0.14 m further along (cloudy), and a night walk (a camera" \
    "with automatic exposure, gain 1.6)"
  "$BIN/topos-sim" --out "$SIM/cloudy" --condition cloudy >/dev/null
  "$BIN/topos-sim" --out "$SIM/cloudy-again" --condition cloudy --route-offset 0.14 >/dev/null
  "$BIN/topos-sim" --out "$SIM/night" --condition night --exposure 1.6 >/dev/null
  GROUND_TRUTH=index  # one route rendered three times: frame i is the same spot
  FOLDERS=("$SIM/cloudy" "$SIM/cloudy-again" "$SIM/night")
  ROBOTS=(day revisit night)
  REFERENCES=("" "day=$SIM/cloudy" "day=$SIM/cloudy;revisit=$SIM/cloudy-again")
fi

mkdir -p "$DATA_DIR"
mkdir -p "$OUT"
LOG="$OUT/demo-server.log"
"$BIN/topos-server" --listen 127.0.0.1:0 --data-dir "$DATA_DIR" >"$LOG" 2>&1 &
SERVER_PID=$!
trap 'kill -TERM $SERVER_PID 2>/dev/null || true; wait $SERVER_PID 2>/dev/null || true' EXIT

PORT=""
for _ in $(seq 1 100); do
  PORT="$(sed -n 's/.*listening on port \([0-9]*\).*/\1/p' "$LOG" | head -1)"
  [ -n "$PORT" ] && break
  kill -0 $SERVER_PID 2>/dev/null || { cat "$LOG" >&2; exit 1; }
  sleep 0.1
done
[ -n "$PORT" ] || { echo "demo: server did not start" >&2; cat "$LOG" >&2; exit 1; }
echo "demo: server on 127.0.0.1:$PORT, data in $DATA_DIR"

MAP="demo-$(date +%s)"
CLIENT=("$BIN/topos-client" --server "127.0.0.1:$PORT")
# TOPOS_DEMO_JSON=1: the client's --json output (one object per line, the
# summaries included) instead of the readable log, for tests/client/demo_test.
JSON=()
if [ "${TOPOS_DEMO_JSON:-0}" = 1 ]; then JSON=(--json); fi
for i in "${!FOLDERS[@]}"; do
  folder="${FOLDERS[$i]}" robot="${ROBOTS[$i]}"
  args=(stream --map "$MAP" --robot "$robot" --images "$folder")
  if [ -z "${REFERENCES[$i]}" ]; then
    echo "== traversal $((i + 1)) ($(basename "$folder")), robot $robot =="
  else
    echo "== traversal $((i + 1)) ($(basename "$folder")), robot $robot, scored against the ground truth =="
    args+=(--ground-truth "$GROUND_TRUTH")
    IFS=';' read -r -a refs <<<"${REFERENCES[$i]}"
    for ref in "${refs[@]}"; do args+=(--reference "$ref"); done
  fi
  "${CLIENT[@]}" ${JSON[@]+"${JSON[@]}"} "${args[@]}"
done
echo "== the map =="
"${CLIENT[@]}" places list "$MAP"
"${CLIENT[@]}" view "$MAP" --out "$OUT/demo-map.html"
echo "demo: done; map maps/$MAP is kept in $DATA_DIR; open $OUT/demo-map.html to see it"

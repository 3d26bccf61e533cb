#!/usr/bin/env bash
# Runs the libFuzzer targets of a TOPOS_FUZZ build (see fuzz/CMakeLists.txt).
#
#   scripts/fuzz.sh BUILD_DIR --seconds N [TARGET...]   each target for N s (make fuzz)
#   scripts/fuzz.sh BUILD_DIR --runs N [TARGET...]      each target for N inputs (make test)
#
# Each target starts from its committed seeds (fuzz/corpus/<target>/) and
# its crash regressions (fuzz/regressions/<target>/). --seconds keeps what it
# finds in BUILD_DIR/fuzz-corpus/<target>/ for the next run; --runs uses a
# scratch folder, so make test is the same every time. A crash's input is
# written to BUILD_DIR/fuzz-crashes/<target>/. One line per target: inputs
# run, coverage (cov: edges, ft: features), corpus size; exit 1 if any
# target crashed.
set -uo pipefail

here="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:?usage: fuzz.sh BUILD_DIR --seconds N|--runs N [TARGET...]}"
mode="${2:-}"
amount="${3:-}"
shift 3 || { echo "usage: fuzz.sh BUILD_DIR --seconds N|--runs N [TARGET...]" >&2; exit 2; }
case "$mode" in
  --seconds) limit="-max_total_time=$amount" ;;
  --runs) limit="-runs=$amount" ;;
  *) echo "fuzz.sh: --seconds N or --runs N" >&2; exit 2 ;;
esac

targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  for f in "$here"/fuzz/*_fuzzer.cc; do targets+=("$(basename "$f" .cc)"); done
fi

scratch="$(mktemp -d)"
trap 'rm -rf "$scratch"' EXIT
failed=0
printf '%-24s %10s %8s %8s %8s  %s\n' target inputs cov ft corpus result
for t in "${targets[@]}"; do
  bin="$build/bin/fuzz/$t"
  if [ ! -x "$bin" ]; then echo "fuzz.sh: $bin not built" >&2; failed=1; continue; fi
  if [ "$mode" = --seconds ]; then corpus="$build/fuzz-corpus/$t"; else corpus="$scratch/$t"; fi
  crashes="$build/fuzz-crashes/$t"
  mkdir -p "$corpus" "$crashes"
  seeds=("$here/fuzz/corpus/$t")
  [ -d "$here/fuzz/regressions/$t" ] && seeds+=("$here/fuzz/regressions/$t")
  log="$build/fuzz-$t.log"
  "$bin" "$limit" -rss_limit_mb=2048 -timeout=30 -print_final_stats=1 \
    -artifact_prefix="$crashes/" "$corpus" "${seeds[@]}" >"$log" 2>&1
  rc=$?
  runs="$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)"
  last="$(grep -E '^#[0-9]+' "$log" | tail -1)"
  cov="$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<<"$last")"
  ft="$(sed -n 's/.* ft: \([0-9]*\).*/\1/p' <<<"$last")"
  size="$(find "$corpus" -type f | wc -l)"
  if [ $rc -eq 0 ]; then result=ok; else result="CRASH (rc $rc, see $log)"; failed=1; fi
  printf '%-24s %10s %8s %8s %8s  %s\n' "$t" "${runs:-?}" "${cov:-?}" "${ft:-?}" "$size" "$result"
done
exit $failed

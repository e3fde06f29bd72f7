#!/usr/bin/env bash
# The `backstep fly` speed figures: fly alpha-steps (gam, 1 kHz physics /
# 400 Hz control; DESIGN.md §7's floor is ≥ 1000× real time) and paper
# (ideal, 10 kHz; the project's own target ≥ 200×, see docs/benchmarks.md)
# RUNS times each without writing run.csv or plots, and print the median,
# best and worst. The speed is that of the lockstep loop, as `backstep fly`
# prints it. A busy machine reads slower: the load average is printed with
# the figures.
#
# Given other builds (baselines), every run flies each build in turn, so that
# all of them see the same phase of the machine; a build at
# CHECKOUT/target/*/backstep flies CHECKOUT's own scripts.
#
#   bash scripts/speed.sh                          # this checkout, 7 runs each
#   RUNS=15 bash scripts/speed.sh
#   bash scripts/speed.sh ../old/target/release/backstep   # beside a baseline
set -euo pipefail
cd "$(dirname "$0")/.."

RUNS=${RUNS:-7}
BINS=("$PWD/target/release/backstep")
for b in "$@"; do
  [ -x "$b" ] || { echo "speed.sh: $b is not an executable" >&2; exit 2; }
  BINS+=("$(cd "$(dirname "$b")" && pwd)/$(basename "$b")")
done
cargo build --release --quiet --bin backstep
OUT=$(mktemp -d)
trap 'rm -rf "$OUT"' EXIT

# The maneuver folder a build flies: its checkout's, else this one's.
scripts_of() {
  local own
  own="$(dirname "$1")/../../tests/maneuvers"
  if [ -d "$own" ]; then (cd "$own" && pwd); else echo "$PWD/tests/maneuvers"; fi
}

echo "load average: $(cut -d' ' -f1-3 /proc/loadavg)"
for script in alpha-steps paper; do
  declare -A speeds=()
  for _ in $(seq "$RUNS"); do
    for bin in "${BINS[@]}"; do
      line=$("$bin" fly "$(scripts_of "$bin")/$script.toml" \
        --no-plots --no-csv --out "$OUT" | grep -m1 '× real time')
      speeds[$bin]+="$(sed -E 's/.*\(([0-9.]+)× real time\).*/\1/' <<<"$line") "
    done
  done
  for bin in "${BINS[@]}"; do
    tr ' ' '\n' <<<"${speeds[$bin]}" | grep . | sort -n | awk -v s="$script" -v n="$RUNS" -v b="$bin" '
      { v[NR] = $1 }
      END {
        m = (n % 2) ? v[(n + 1) / 2] : (v[n / 2] + v[n / 2 + 1]) / 2
        printf "%-12s runs %s: median %s× real time, best %s×, worst %s×  (%s)\n", s, n, m, v[n], v[1], b
      }'
  done
  unset speeds
done
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg)"

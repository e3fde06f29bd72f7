#!/usr/bin/env bash
# The `backstep fly` speed budgets (DESIGN.md §7): fly alpha-steps (gam,
# 1 kHz physics / 400 Hz control; budget ≥ 1000× real time) and paper (ideal,
# 10 kHz; budget ≥ 200×) RUNS times each without writing run.csv or plots, and
# print each run's speed and the median and best. The speed is that of the
# lockstep loop, as `backstep fly` prints it. A busy machine reads slower:
# the load average is printed with the figures.
#
#   bash scripts/speed.sh          # 7 runs each
#   RUNS=15 bash scripts/speed.sh
set -euo pipefail
cd "$(dirname "$0")/.."

RUNS=${RUNS:-7}
cargo build --release --quiet --bin backstep
OUT=$(mktemp -d)
trap 'rm -rf "$OUT"' EXIT

echo "load average: $(cut -d' ' -f1-3 /proc/loadavg)"
for script in alpha-steps paper; do
  speeds=()
  for _ in $(seq "$RUNS"); do
    line=$(./target/release/backstep fly "tests/maneuvers/$script.toml" \
      --no-plots --no-csv --out "$OUT" | grep -m1 '× real time')
    speeds+=("$(sed -E 's/.*\(([0-9.]+)× real time\).*/\1/' <<<"$line")")
  done
  printf '%s\n' "${speeds[@]}" | sort -n | awk -v s="$script" -v n="$RUNS" '
    { v[NR] = $1 }
    END {
      m = (n % 2) ? v[(n + 1) / 2] : (v[n / 2] + v[n / 2 + 1]) / 2
      printf "%-12s runs %s: median %s× real time, best %s×, worst %s×\n", s, n, m, v[n], v[1]
    }'
done
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg)"

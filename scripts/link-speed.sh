#!/usr/bin/env bash
# The lockstep plant link's speed (DESIGN.md §7; goal ≥ 100× real time):
# `backstep plant --lockstep` and `backstep autopilot --plant` over TCP on
# this machine, LOOP_HZ 400 (the parameter table's default), each flight
# DURATION simulated seconds, RUNS flights per binary. With several
# binaries (e.g. an older build copied aside) the flights take turns, so
# that the machine's drift spreads over all of them alike. Prints each
# flight's × real time (as the plant reports it), then per binary the
# median, best and worst, with the load average before and after: the
# figures mean something only on an otherwise idle machine.
#
#   bash scripts/link-speed.sh                      # this build, 5 flights of 20 s
#   RUNS=9 DURATION=10 bash scripts/link-speed.sh /tmp/old/backstep target/release/backstep
set -uo pipefail
cd "$(dirname "$0")/.."

RUNS=${RUNS:-5}
DURATION=${DURATION:-20}
if [ "$#" -eq 0 ]; then
  cargo build --release --quiet --bin backstep || exit 1
  set -- target/release/backstep
fi
OUT=$(mktemp -d)
PLANT_PID=
cleanup() {
  if [ -n "$PLANT_PID" ]; then kill "$PLANT_PID" 2>/dev/null || true; fi
  rm -rf "$OUT"
}
trap cleanup EXIT

# one flight of binary $1: its × real time into $OUT/x
flight() {
  local bin=$1 dir
  dir=$(mktemp -d -p "$OUT")
  # no .parm file: the parameter table's defaults (LOOP_HZ 400) on both ends
  "$bin" plant --lockstep --duration "$DURATION" --listen 127.0.0.1:0 \
    --params "$dir/none.parm" --accept-timeout 10 >"$dir/plant.out" 2>&1 &
  PLANT_PID=$!
  local port=
  for _ in $(seq 200); do
    port=$(sed -n 's/^LISTENING plant=127\.0\.0\.1:\([0-9]*\).*/\1/p' "$dir/plant.out" 2>/dev/null)
    [ -n "$port" ] && break
    sleep 0.05
  done
  [ -n "$port" ] || { echo "link-speed.sh: $bin plant did not listen" >&2; exit 1; }
  if ! timeout $((DURATION * 2 + 30)) "$bin" autopilot --plant "127.0.0.1:$port" \
    --params "$dir/none.parm" --tcp-port 0 --udp-out 127.0.0.1:9 >"$dir/autopilot.out" 2>&1; then
    echo "link-speed.sh: $bin autopilot failed: $(tail -n 2 "$dir/autopilot.out")" >&2
  fi
  wait "$PLANT_PID" || true
  PLANT_PID=
  sed -n 's/.*(\([0-9.]*\)x real time).*/\1/p' "$dir/plant.out" >"$OUT/x"
}

echo "load average: $(cut -d' ' -f1-3 /proc/loadavg)"
declare -A speeds
for run in $(seq "$RUNS"); do
  for bin in "$@"; do
    flight "$bin"
    x=$(cat "$OUT/x")
    echo "run $run  $bin  ${x}×"
    speeds[$bin]+="$x "
  done
done
for bin in "$@"; do
  tr ' ' '\n' <<<"${speeds[$bin]}" | sed '/^$/d' | sort -n | awk -v b="$bin" '
    { v[NR] = $1 }
    END {
      m = (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2
      printf "%s: %d flights, median %.1f× real time, best %.1f×, worst %.1f×\n", b, NR, m, v[NR], v[1]
    }'
done
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg)"

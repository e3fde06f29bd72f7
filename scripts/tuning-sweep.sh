#!/usr/bin/env bash
# Regenerate the table of "The sweep" in docs/tuning.md: one-at-a-time
# variations of the observer-backstepping gains around params/default.parm,
# each flown through the six realistic scripts with `backstep fly --set`,
# printed as a Markdown table on stdout.
#
#   bash scripts/tuning-sweep.sh          # from the repository root or anywhere
set -euo pipefail
cd "$(dirname "$0")/.."

SCRIPTS=(alpha-steps roll-doublet high-alpha noise-and-delay failsafe speed-bleed)

# The variants, one per row: "label|NAME=VALUE NAME=VALUE ...", the
# parameters applied after each script's own (an empty list: the scripts'
# params/default.parm as it is).
VARIANTS=(
  "**tuned**: κ 0.1, c_α 6, ε 0.05|"
  "κ 0.01|BS_KAPPA=0.01"
  "κ 0.05|BS_KAPPA=0.05"
  "κ 0.12|BS_KAPPA=0.12"
  "κ 0.15|BS_KAPPA=0.15"
  "κ 0.2|BS_KAPPA=0.2"
  "κ 0.3|BS_KAPPA=0.3"
  "κ 1.0|BS_KAPPA=1.0"
  "c_α 4|BS_C_ALPHA=4"
  "c_α 5|BS_C_ALPHA=5"
  "c_α 6.5|BS_C_ALPHA=6.5"
  "c_α 7|BS_C_ALPHA=7"
  "c_α 8|BS_C_ALPHA=8"
  "c_α 10|BS_C_ALPHA=10"
  "c_β 5|BS_C_BETA=5"
  "ε 0.02|OBS_EPS=0.02"
  "ε 0.03|OBS_EPS=0.03"
  "ε 0.04|OBS_EPS=0.04"
  "ε 0.045|OBS_EPS=0.045"
  "ε 0.06|OBS_EPS=0.06"
  "ε 0.08|OBS_EPS=0.08"
  "ε 0.1|OBS_EPS=0.1"
  "a3 0 (no σ̂)|OBS_A3=0"
  "REF_WN 4|REF_WN=4"
  "REF_WN 8|REF_WN=8"
  "old table defaults: κ 0.01, ε 0.03, c_β 5, a3 0|BS_KAPPA=0.01 OBS_EPS=0.03 BS_C_BETA=5 OBS_A3=0"
)

cargo build --release --quiet --bin backstep
OUT=$(mktemp -d)
trap 'rm -rf "$OUT"' EXIT

files=()
for s in "${SCRIPTS[@]}"; do
  files+=("tests/maneuvers/$s.toml")
done

# `fly` exits 1 when a criterion fails (several variants do: that is what the
# table reports), 2 on bad input; only the latter stops this script.
rows=()
i=0
for v in "${VARIANTS[@]}"; do
  label=${v%%|*}
  sets=()
  for kv in ${v#*|}; do
    sets+=(--set "$kv")
  done
  dir="$OUT/$i"
  set +e
  ./target/release/backstep fly "${files[@]}" --out "$dir" --no-plots --no-csv "${sets[@]}" >"$dir.log" 2>&1
  rc=$?
  set -e
  if [ "$rc" -ge 2 ]; then
    cat "$dir.log" >&2
    echo "tuning-sweep.sh: backstep fly failed for '$label' (exit $rc)" >&2
    exit "$rc"
  fi
  rows+=("$label" "$dir")
  i=$((i + 1))
done

python3 - "${SCRIPTS[*]}" "${rows[@]}" <<'PY'
import json, pathlib, sys

scripts = sys.argv[1].split()
pairs = sys.argv[2:]  # label, output folder, label, output folder, ...

# column: (script, criterion name in its summary.json)
COLUMNS = [
    ("rise 12° (s)", "alpha-steps", "rise time, step to 12°"),
    ("overshoot 12° (%)", "alpha-steps", "overshoot, step to 12°"),
    ("overshoot 25° (%)", "high-alpha", "overshoot, step to 25°"),
    ("noisy α error (°)", "noise-and-delay", "α tracking after settling (10°)"),
    ("noisy max u2 (rad/s²)", "noise-and-delay", "noise-driven |u2| while holding 10°"),
    ("β in rolls (°)", "roll-doublet", "sideslip during rolls (Level 1: 6°)"),
]

def fmt(x):
    return "—" if x is None else f"{x:.2f}"

print("| variant | " + " | ".join(c[0] for c in COLUMNS) + " | scripts pass | failed criteria |")
print("|---|" + "---:|" * (len(COLUMNS) + 2))
for label, d in zip(pairs[0::2], pairs[1::2]):
    summaries = {}
    for s in scripts:
        summaries[s] = json.loads((pathlib.Path(d) / s / "summary.json").read_text())
    cells = []
    for _, s, name in COLUMNS:
        found = [c for c in summaries[s]["criteria"] if c["name"] == name]
        if len(found) != 1:
            sys.exit(f"tuning-sweep.sh: no criterion '{name}' in {s}")
        cells.append(fmt(found[0]["measured"]))
    # a flight passes when every criterion passed and nothing diverged; a
    # diverged flight is counted apart from its failed criteria
    passed = sum(1 for s in scripts if summaries[s]["pass"])
    failed = sum(1 for s in scripts for c in summaries[s]["criteria"] if not c["pass"])
    diverged = sum(1 for s in scripts if summaries[s]["divergence"] is not None)
    count = f"{failed} + {diverged} diverged" if diverged else f"{failed}"
    print(f"| {label} | " + " | ".join(cells) + f" | {passed}/{len(scripts)} | {count} |")
PY

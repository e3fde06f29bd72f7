#!/usr/bin/env bash
# Regenerate docs/results.md and its figures (docs/img/): fly every shipped maneuver
# script (tests/maneuvers/*.toml) through `backstep fly`, check that each
# verdict is the one its script expects, and copy the paper-reproduction
# plots into docs/img/.
#
#   bash scripts/results.sh          # from the repository root or anywhere
set -euo pipefail
cd "$(dirname "$0")/.."

cargo build --release --quiet --bin backstep
OUT=target/fly-results
rm -rf "$OUT"
mkdir -p "$OUT" docs/img

# `fly` exits 1 when a criterion fails — paper-400hz.toml is expected to —
# and 2 on bad input; only the latter stops this script.
set +e
./target/release/backstep fly tests/maneuvers/*.toml --out "$OUT" --markdown "$OUT/table.md" | tee "$OUT/fly.txt"
rc=${PIPESTATUS[0]}
set -e
if [ "$rc" -ge 2 ]; then
  echo "results.sh: backstep fly failed (exit $rc)" >&2
  exit "$rc"
fi

# every verdict must be the one its script expects
python3 - "$OUT" <<'PY'
import json, pathlib, sys
bad = [p.parent.name for p in pathlib.Path(sys.argv[1]).glob("*/summary.json")
       if not json.loads(p.read_text())["as_expected"]]
if bad:
    sys.exit(f"results.sh: unexpected verdict for {', '.join(bad)}")
PY

cp "$OUT/paper/references.png" docs/img/paper-references.png
cp "$OUT/paper/estimates.png" docs/img/paper-estimates.png
cp "$OUT/paper/controls.png" docs/img/paper-controls.png
cp "$OUT/paper-400hz/controls.png" docs/img/paper-400hz-controls.png
cp "$OUT/alpha-steps/references.png" docs/img/alpha-steps-references.png

speed() { python3 -c "import json,sys; print(round(json.load(open(sys.argv[1]))['speed']['x_real_time']))" "$OUT/$1/summary.json"; }
{
  cat <<MD
Every shipped maneuver script flown by \`backstep fly\` (in-process lockstep,
the autopilot's own vehicle logic driving the SITL plant). Regenerate this
section, its table and its figures with \`bash scripts/results.sh\`.

**Tracking errors are measured against the prefiltered reference r** that the
law tracks (α, β; for p_s against the command itself); the error against the
raw command is in each script's \`summary.json\` (the \`note\` of every
tracking criterion) and in the console table.

## The paper, reproduced

\`tests/maneuvers/paper.toml\` flies the seed's scenario on the seed's own
reduced model (\`ideal\` airframe: u = ω̇_s applied directly, no actuator,
delay or sensor dynamics) with the seed's gains (\`params/paper.parm\`:
c_α 75, c_β 50, c_ps 25, κ 1, γ 1, ε 0.001) at 10 kHz, and the disturbance
estimate the seed does not have (OBS_A3 from the table, docs/control-law.md):
smooth α steps, a p_s doublet, β_ref = 0. Tracking and estimation errors stay
below 0.01° — the seed's "perfect tracking" holds on the model it was
designed for, with the estimate on.

![paper: references and responses](img/paper-references.png)
![paper: states and estimates](img/paper-estimates.png)
![paper: control signals](img/paper-controls.png)

## Why \`paper-400hz.toml\` fails

The same gains sampled at 400 Hz diverge, and the script says so
(\`expect = "fail"\`). With c_α = 75 and κ = 1 the z2 loop of the α channel
has a pole near −(1 + κ (c_α + f′)²) ≈ −(1 + 73²) ≈ −5400 rad/s. A control
law that holds its output over a sample period T keeps such a loop stable
only while λT stays below about 2; at 400 Hz λT ≈ 13.5 (at 10 kHz, 0.54).
Within the first 20 ms u2 starts to alternate between its limits
(±U_MAX_Q = 100 rad/s²) every step — the saturation is all that keeps α
within a tenth of a degree — and the runner stops the flight and reports the
divergence once u2 has been pinned at its limit for 0.5 s. The limit is the
sampling, not the observer: the exact (ZOH) observer discretisation is stable
at 400 Hz. Flying the realistic plant at 400 Hz needs the retuned gains of
\`params/default.parm\` ([tuning.md](tuning.md)).

![paper at 400 Hz: u2 chatters between its limits](img/paper-400hz-controls.png)

## The realistic plant

\`alpha-steps\`, \`roll-doublet\`, \`high-alpha\`, \`noise-and-delay\` and
\`failsafe\` fly the 6-DOF \`gam\` airframe (ADMIRE/GAM data at Mach 0.5,
1000 m: 50 ms actuators with rate limits, 20 ms computer delay, ADMIRE sensor
dynamics) at 400 Hz with \`params/default.parm\`. Their criteria are those of
MIL-F-8785C Class IV, Category A, Level 1 (roll-mode time constant ≤ 1.0 s,
sideslip during rolls ≤ 6°) plus α rise time ≤ 0.6 s and overshoot ≤ 10 %;
\`failsafe\` stops the setpoint stream mid-maneuver and checks that the
autopilot holds trim α with the wings level.

![alpha-steps](img/alpha-steps-references.png)

## All scripts

Speed on this machine: \`alpha-steps\` $(speed alpha-steps)× real time (1 kHz physics,
400 Hz control), \`paper\` $(speed paper)× (10 kHz): the lockstep loop alone, while it
keeps every step's record for run.csv; without run.csv and plots
(\`bash scripts/speed.sh\`) it is faster, see [benchmarks.md](benchmarks.md).

MD
  cat "$OUT/table.md"
} > "$OUT/results.md"

# splice it into docs/results.md between the results markers
python3 - "$OUT/results.md" <<'PY'
import pathlib, sys
section = pathlib.Path(sys.argv[1]).read_text()
readme = pathlib.Path("docs/results.md")
text = readme.read_text()
begin, end = "<!-- results:begin -->\n", "<!-- results:end -->"
a = text.index(begin) + len(begin)
b = text.index(end)
readme.write_text(text[:a] + section + text[b:])
PY
echo "results.sh: wrote docs/results.md and docs/img/"

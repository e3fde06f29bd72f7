#!/usr/bin/env bash
# Regenerate docs/mismatch.md: fly every model-mismatch script
# (tests/maneuvers/mismatch-*.toml) with the disturbance estimate off
# (OBS_A3 0) and on (the scripts' own parameters), and tabulate the steady α
# error and the rise time of each step.
#
#   bash scripts/mismatch.sh          # from the repository root or anywhere
set -euo pipefail
cd "$(dirname "$0")/.."

cargo build --release --quiet --bin backstep
OUT=target/fly-mismatch
rm -rf "$OUT"
mkdir -p "$OUT"

# `fly` exits 1 when a criterion fails (expected with the estimate off), 2 on
# bad input; only the latter stops this script.
fly() {
  set +e
  ./target/release/backstep fly tests/maneuvers/mismatch-*.toml --no-plots --no-csv "$@" >/dev/null
  rc=$?
  set -e
  if [ "$rc" -ge 2 ]; then
    echo "mismatch.sh: backstep fly failed (exit $rc)" >&2
    exit "$rc"
  fi
}
fly --out "$OUT/off" --set OBS_A3=0
fly --out "$OUT/on"

python3 - "$OUT" > docs/mismatch.md <<'PY'
import json, pathlib, sys
out = pathlib.Path(sys.argv[1])

def criteria(mode, name):
    j = json.loads((out / mode / name / "summary.json").read_text())
    return j, {c["name"]: c["measured"] for c in j["criteria"]}

def fmt(v, unit):
    if v is None:
        return "— (not reached)"
    return f"{v:.3f} {unit}"

print("# Tracking under model mismatch\n")
print("The controller's model of gam made wrong on purpose (the plant stays the true gam:")
print("6-DOF, ADMIRE's lags, 400 Hz, params/default.parm), α steps trim → 8° → 12° → 5°.")
print("**before**: the disturbance estimate off (`OBS_A3 0`, the seed's two-state observer, fed")
print("through the actuator model as every observer now is);")
print("**after**: on (the defaults). Steady error: max |α − r_α| from 2 s after the step to")
print("the next (criterion ≤ 0.1°); rise time 10 → 90 % (criterion ≤ 0.6 s). Regenerate with")
print("`bash scripts/mismatch.sh` (docs/control-law.md explains the law).\n")
print("| script | mismatch | step | steady error before | steady error after | rise before | rise after | verdict after |")
print("|---|---|---|---:|---:|---:|---:|---|")
for path in sorted((out / "on").glob("*/summary.json")):
    name = path.parent.name
    j_on, on = criteria("on", name)
    j_off, off = criteria("off", name)
    p = j_on["parameters"]
    what = ", ".join(f"{k} {p[k]:g}" for k in ("MDL_CL_SCL", "MDL_INER_SCL", "MDL_CTRL_SCL", "MDL_CM_OFS", "MDL_MASS_SCL", "MDL_CY_SCL")
                     if abs(p[k] - (0.0 if k == "MDL_CM_OFS" else 1.0)) > 1e-9)
    steps = [n[len("rise time, "):] for n in on if n.startswith("rise time, ")]
    verdict = "pass" if all(c["pass"] for c in j_on["criteria"]) else "FAIL"
    for s in steps:
        steady = next(n for n in on if n.startswith(f"steady α error, {s}"))
        print(f"| {name} | {what} | {s} | {fmt(off[steady], '°')} | {fmt(on[steady], '°')} "
              f"| {fmt(off['rise time, ' + s], 's')} | {fmt(on['rise time, ' + s], 's')} | {verdict} |")
PY
echo "docs/mismatch.md written"

#!/usr/bin/env bash
# Regenerate the tables and figures of docs/comparison.md: every registered
# law through `backstep compare` on the realistic scripts, spliced between
# the markers, and the overlay plots copied into docs/img/.
#
#   bash scripts/compare.sh          # from the repository root or anywhere
set -euo pipefail
cd "$(dirname "$0")/.."

cargo build --release --quiet --bin backstep
OUT=target/compare
rm -rf "$OUT"
mkdir -p "$OUT" docs/img

# `compare` exits 1 when a law fails a criterion — some baselines do on the
# noise and high-α scripts, which is what the page reports — and 2 on bad
# input; only the latter stops this script.
run() {
  local md=$1; shift
  set +e
  ./target/release/backstep compare "$@" --laws all --out "$OUT" --markdown "$md" | tee -a "$OUT/compare.txt"
  local rc=${PIPESTATUS[0]}
  set -e
  if [ "$rc" -ge 2 ]; then
    echo "compare.sh: backstep compare failed (exit $rc)" >&2
    exit "$rc"
  fi
}
run "$OUT/main.md" tests/maneuvers/alpha-steps.toml tests/maneuvers/roll-doublet.toml tests/maneuvers/noise-and-delay.toml
run "$OUT/more.md" tests/maneuvers/high-alpha.toml tests/maneuvers/failsafe.toml

python3 - "$OUT" <<'PY'
import pathlib, sys
out = pathlib.Path(sys.argv[1])
doc = pathlib.Path("docs/comparison.md")
text = doc.read_text()
for tag, name in (("compare:main", "main.md"), ("compare:more", "more.md")):
    begin, end = f"<!-- {tag}:begin -->\n", f"<!-- {tag}:end -->"
    i = text.index(begin) + len(begin)
    j = text.index(end, i)
    text = text[:i] + (out / name).read_text() + text[j:]
doc.write_text(text)
PY

for s in alpha-steps roll-doublet noise-and-delay high-alpha; do
  cp "$OUT/$s.png" "docs/img/compare-$s.png"
done
echo "compare.sh: docs/comparison.md and docs/img/compare-*.png regenerated"

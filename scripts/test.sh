#!/usr/bin/env bash
# Every test of the project: formatting, lints, the Rust suites (optimised,
# the profile release-tests: the lockstep simulations run far faster), then the pymavlink
# ground-station suite in its own virtual environment (created here from the
# pinned tests/gcs/requirements.txt, so a fresh machine needs nothing else).
set -euo pipefail
cd "$(dirname "$0")/.."

step() { printf '\n== %s\n' "$*"; }

step "cargo fmt --check"
cargo fmt --all -- --check

step "cargo clippy"
cargo clippy --workspace --all-targets -- -D warnings

step "cargo test (profile release-tests: the release optimisation, see Cargo.toml)"
cargo test --workspace --profile release-tests

step "python venv (tests/gcs/requirements*.txt)"
VENV=${BACKSTEP_VENV:-.venv}
if [ ! -x "$VENV/bin/python" ]; then
  python3 -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check -r tests/gcs/requirements.txt
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check --no-deps -r tests/gcs/requirements-nodeps.txt

step "pytest tests/gcs"
# `cargo test --profile release-tests` above built the binary the integration tests run;
# the suite uses that one (a separate `cargo build` would rebuild the
# dependency graph without the dev-dependencies' features).
BIN="$PWD/target/release-tests/backstep"
[ -x "$BIN" ] || { echo "test.sh: $BIN was not built by cargo test" >&2; exit 1; }
# pytest exits 5 when it collects nothing: that is a failure here, not a pass.
BACKSTEP_BIN="$BIN" "$VENV/bin/python" -m pytest tests/gcs -q

"""The realistic maneuver scripts flown over MAVLink by the pymavlink ground
station against `backstep sitl --speedup N`, judged from the logged
telemetry by tests/gcs/maneuver.py — and the same verdicts as
`backstep fly` gives for the same script."""

import json
import os
import pathlib
import subprocess

import pytest
from pymavlink import mavutil

import conftest
import maneuver

MANEUVERS = conftest.ROOT / "tests" / "maneuvers"
# Scripts on the realistic plant; the ideal-airframe paper scripts run at
# 10 kHz, which a sitl paced for a ground station does not aim at.
REALISTIC = ["alpha-steps", "roll-doublet", "high-alpha", "noise-and-delay", "failsafe", "speed-bleed"]
SPEEDUP = os.environ.get("BACKSTEP_GCS_SPEEDUP", "5")
# Where this ground station fell behind the vehicle (a machine too busy for
# a Python client to parse ~1,800 messages a wall-clock second), the script
# is flown again this much slower: the lapse was the harness's, not the
# vehicle's, and the verdicts are judged on the flight that kept up.
SLOWER_SPEEDUP = "1.5"


def fly_verdicts(script_path, out_dir):
    """`backstep fly` on the same script: its summary.json."""
    proc = subprocess.run(
        [conftest.backstep_bin(), "fly", str(script_path), "--out", str(out_dir), "--no-plots", "--no-csv"],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode in (0, 1), proc.stderr
    name = maneuver.Script(script_path).name
    return json.loads((out_dir / name / "summary.json").read_text())


def fly_over_mavlink(script, run_dir, speedup):
    """`script` flown by this ground station against a fresh `backstep sitl
    --speedup SPEEDUP`: (Record, trim α, Timeline)."""
    run_dir.mkdir(parents=True)
    port = conftest.free_udp_port()
    sitl = conftest.start_sitl(run_dir, port, ["--speedup", speedup, "--airframe", script.airframe])
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
    try:
        rec, trim_alpha, _, timeline = maneuver.fly(conn, script)
    finally:
        conn.close()
        sitl.proc.kill()
        sitl.proc.wait(timeout=10)
    return rec, trim_alpha, timeline


@pytest.mark.parametrize("name", REALISTIC)
def test_maneuver_over_mavlink_matches_backstep_fly(name, tmp_path, dialect):
    script = maneuver.Script(MANEUVERS / f"{name}.toml")
    assert script.airframe == "gam"
    summary = fly_verdicts(script.path, tmp_path / "fly")

    # the parameters the GCS derives from the TOML are the ones fly used
    for pname, value in script.parameters().items():
        used = summary["parameters"][pname]
        assert abs(used - value) <= 1e-6 * max(1.0, abs(value)), f"{pname}: GCS {value}, fly {used}"

    for speedup in (SPEEDUP, SLOWER_SPEEDUP):
        rec, trim_alpha, timeline = fly_over_mavlink(script, tmp_path / f"speedup-{speedup}", speedup)
        assert len(rec.ctrl) > script.duration_s * 100, f"only {len(rec.ctrl)} controller-state messages"
        # a script that keeps its setpoint stream going never sees FAILSAFE;
        # when it does, this ground station fell behind, and the verdicts
        # below would compare a failsafe recovery with fly's flight
        lapsed = [t for t, m in rec.ctrl if m.mode == maneuver.FAILSAFE_MODE] if script.stop_s is None else []
        if not lapsed:
            break
        print(f"FAILSAFE at {lapsed[0]:.2f} s: the ground station's setpoint stream lapsed "
              f"(it fell behind the vehicle at --speedup {speedup})")
    assert not lapsed, (f"FAILSAFE at {lapsed[0]:.2f} s at --speedup {SLOWER_SPEEDUP} too: "
                        "the setpoint stream lapsed")
    trace = maneuver.Trace(rec, timeline, trim_alpha, script.surface_limits())
    report = []
    mismatches = []
    for c, fly_c in zip(script.criteria, summary["criteria"]):
        measured, ok = maneuver.evaluate(c, trace)
        report.append(f"{fly_c['name']}: GCS {measured:.4g} {'PASS' if ok else 'FAIL'}, "
                      f"fly {fly_c['measured']} {'PASS' if fly_c['pass'] else 'FAIL'} (max {c['max']})")
        if ok != fly_c["pass"]:
            mismatches.append(fly_c["name"])
    print("\n".join(report))
    assert not mismatches, "verdicts differ from backstep fly:\n" + "\n".join(report)
    gcs_pass = all(maneuver.evaluate(c, trace)[1] for c in script.criteria)
    assert gcs_pass == (script.expect == "pass") == summary["pass"], "\n".join(report)

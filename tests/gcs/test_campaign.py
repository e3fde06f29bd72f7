"""`backstep campaign`'s results.parquet read by pyarrow, and the cluster
driver (scripts/campaign_cluster.py): shards flown on a local Dask cluster
of two workers, merged, equal the single-machine run row for row."""

import importlib.util
import pathlib
import subprocess

import pyarrow.parquet as pq
import pytest

from conftest import ROOT, backstep_bin

CASES = 6
#: seconds a campaign of CASES cases may take (each case is ~10 ms of CPU)
RUN_TIMEOUT_S = 120


def campaign_text():
    m = ROOT / "tests" / "maneuvers"
    return f"""
name = "pytest"
seed = 4242
cases = {CASES}
scripts = ["{m / 'alpha-steps.toml'}", "{m / 'roll-doublet.toml'}"]

[[dispersion]]
param = "MDL_CTRL_SCL"
dist = "normal"
mean = 1.0
sd = 0.1
clamp = true

[[dispersion]]
param = "SIM_DELAY"
dist = "uniform"
min = 0.01
max = 0.06

[[dispersion]]
param = "SIM_NOISE_GYRO"
dist = "choice"
values = [0.0, 0.1, 0.2]

[[dispersion]]
param = "SIM_SEED"
dist = "uniform"
min = 1
max = 100000
"""


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    p = tmp_path_factory.mktemp("campaign") / "c.toml"
    p.write_text(campaign_text())
    return p


@pytest.fixture(scope="module")
def single(campaign, tmp_path_factory):
    """The single-machine run's results.parquet."""
    out = tmp_path_factory.mktemp("single")
    p = subprocess.run(
        [backstep_bin(), "campaign", str(campaign), "--out", str(out), "--no-plots"],
        capture_output=True, text=True, timeout=RUN_TIMEOUT_S,
    )
    assert p.returncode in (0, 1), p.stderr
    return out / "results.parquet"


def test_pyarrow_reads_the_results(single):
    t = pq.read_table(single)
    assert t.num_rows == CASES
    assert t.column("case").to_pylist() == list(range(CASES))
    assert set(t.column("script").to_pylist()) == {"alpha-steps", "roll-doublet"}
    assert set(t.column("verdict").to_pylist()) <= {"pass", "fail", "error"}
    for name in ("MDL_CTRL_SCL", "SIM_DELAY", "SIM_NOISE_GYRO", "SIM_SEED"):
        assert name in t.column_names
    delays = t.column("SIM_DELAY").to_pylist()
    assert all(0.01 <= d <= 0.06 for d in delays), delays
    assert set(t.column("SIM_NOISE_GYRO").to_pylist()) <= {0.0, 0.1, 0.2}
    # a criterion column: its unit and bound in the field's metadata; values
    # only for the cases that flew its script
    field = t.schema.field("roll-doublet: sideslip during rolls (Level 1: 6°)")
    assert field.metadata[b"unit"] == "deg".encode()
    assert float(field.metadata[b"bound"]) == 6.0
    rows = t.to_pylist()
    for r in rows:
        flew = r["script"] == "roll-doublet"
        assert (r[field.name] is not None) == (flew and r["verdict"] != "error"), r


def load_driver():
    spec = importlib.util.spec_from_file_location(
        "campaign_cluster", ROOT / "scripts" / "campaign_cluster.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_shards_on_a_local_cluster_merge_into_the_single_machine_result(campaign, single,
                                                                        tmp_path):
    from dask.distributed import Client, LocalCluster

    driver = load_driver()
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                           dashboard_address=None, scheduler_port=0, host="127.0.0.1")
    try:
        with Client(cluster, timeout=RUN_TIMEOUT_S) as client:
            assert len(client.scheduler_info()["workers"]) == 2
            merged = driver.run(client, campaign, 3, tmp_path, backstep=backstep_bin(),
                                jobs=1, timeout_s=RUN_TIMEOUT_S)
    finally:
        cluster.close(timeout=30)
    expected = pq.read_table(single)
    written = pq.read_table(tmp_path / "results.parquet")
    assert merged.to_pylist() == expected.to_pylist()
    assert written.to_pylist() == expected.to_pylist()
    assert written.schema.equals(expected.schema, check_metadata=False)
    assert sorted(p.name for p in (tmp_path / "shards").iterdir()) == [
        "shard-1-of-3.md", "shard-2-of-3.md", "shard-3-of-3.md"]


def test_merge_refuses_shards_that_do_not_make_one_list(single):
    driver = load_driver()
    t = pq.read_table(single)
    with pytest.raises(ValueError, match="0..n"):
        driver.merge([t.slice(3), t.slice(0, 3)])
    with pytest.raises(ValueError, match="other columns"):
        driver.merge([t.slice(0, 3), t.slice(3).drop_columns(["SIM_SEED"])])

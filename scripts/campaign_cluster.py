#!/usr/bin/env python3
"""Fly a `backstep campaign` on a Dask cluster: one `backstep campaign
--shard I/N` per task, each on a worker's cores, and the shards' Parquet
files concatenated into one results.parquet, row for row the file a single
machine writes (the shards are contiguous slices of one case list, each
case's values drawn from the campaign seed and its index alone).

    # a local cluster of 2 workers (processes) on this machine
    python scripts/campaign_cluster.py tests/campaigns/example.toml \
        --shards 8 --local-workers 2 --out target/campaign-cluster

    # a real cluster: a scheduler started with `dask scheduler`, workers with
    # `dask worker tcp://HOST:8786 --nthreads 1` on each machine
    python scripts/campaign_cluster.py tests/campaigns/example.toml \
        --shards 64 --scheduler tcp://HOST:8786 \
        --backstep /opt/backstep/target/release/backstep --out results/

Every worker runs the binary given by --backstep (the same path on each
machine) and reads the campaign file and its maneuver scripts at the paths
given here: a shared file system or the same checkout at the same place on
every worker. The workers write nothing the driver needs: each task sends its
shard's Parquet bytes and summary back to the driver, which writes
OUT/results.parquet and OUT/shards/shard-I-of-N.md.

Requirements (pinned): tests/gcs/requirements.txt (dask, distributed, pyarrow).
"""

import argparse
import io
import os
import pathlib
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[1]
DEFAULT_BIN = ROOT / "target" / "release" / "backstep"


def run_shard(backstep, campaign, index, count, cases=None, jobs=None, timeout_s=3600.0):
    """On a worker: fly shard INDEX/COUNT of CAMPAIGN; (Parquet bytes, summary.md text).

    The campaign exits 0 when every case passes and 1 when any fails: both
    are results. Anything else (bad input, a crash) raises with its stderr.
    """
    with tempfile.TemporaryDirectory(prefix="backstep-shard-") as out:
        cmd = [
            str(backstep),
            "campaign",
            str(campaign),
            "--shard",
            f"{index}/{count}",
            "--out",
            out,
            "--no-plots",
        ]
        if cases is not None:
            cmd += ["--cases", str(cases)]
        if jobs is not None:
            cmd += ["--jobs", str(jobs)]
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s)
        if p.returncode not in (0, 1):
            raise RuntimeError(
                f"shard {index}/{count}: {' '.join(cmd)} exited {p.returncode}:\n{p.stderr}"
            )
        out = pathlib.Path(out)
        return (out / "results.parquet").read_bytes(), (out / "summary.md").read_text()


def merge(parts):
    """The shards' tables (in shard order) as one table, checked: the same
    columns in each, the case indices 0..n once each, in order."""
    import pyarrow as pa

    if not parts:
        raise ValueError("no shards")
    schema = parts[0].schema
    for k, t in enumerate(parts):
        if not t.schema.equals(schema, check_metadata=False):
            raise ValueError(f"shard {k + 1} has other columns than shard 1")
    merged = pa.concat_tables(parts)
    cases = merged.column("case").to_pylist()
    if cases != list(range(len(cases))):
        raise ValueError("the shards' cases are not 0..n in order, once each")
    return merged


def run(client, campaign, shards, out, backstep=DEFAULT_BIN, cases=None, jobs=None,
        timeout_s=3600.0):
    """Fly CAMPAIGN in SHARDS tasks on CLIENT's cluster; write OUT/results.parquet
    (and each shard's summary under OUT/shards/) and return the merged table."""
    import pyarrow.parquet as pq

    futures = [
        client.submit(
            run_shard,
            str(backstep),
            str(campaign),
            i,
            shards,
            cases,
            jobs,
            timeout_s,
            key=f"backstep-shard-{i}-of-{shards}-{os.getpid()}",
            pure=False,
        )
        for i in range(1, shards + 1)
    ]
    results = client.gather(futures)
    out = pathlib.Path(out)
    (out / "shards").mkdir(parents=True, exist_ok=True)
    tables = []
    for i, (data, summary) in enumerate(results, start=1):
        tables.append(pq.read_table(io.BytesIO(data)))
        (out / "shards" / f"shard-{i}-of-{shards}.md").write_text(summary)
    merged = merge(tables)
    pq.write_table(merged, out / "results.parquet")
    return merged


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("campaign", help="campaign file (TOML), at this path on every worker")
    ap.add_argument("--shards", type=int, required=True, help="number of shards (tasks)")
    ap.add_argument("--out", required=True, help="folder for the merged results.parquet")
    where = ap.add_mutually_exclusive_group(required=True)
    where.add_argument("--scheduler", help="a running scheduler's address, tcp://HOST:8786")
    where.add_argument("--local-workers", type=int, help="start a local cluster of this many workers")
    ap.add_argument("--backstep", default=str(DEFAULT_BIN),
                    help="the backstep binary, at this path on every worker")
    ap.add_argument("--cases", type=int, help="number of cases (default: the file's)")
    ap.add_argument("--jobs", type=int, help="flights in parallel per shard (default: every core)")
    ap.add_argument("--timeout", type=float, default=3600.0, help="seconds one shard may take")
    a = ap.parse_args(argv)
    if a.shards < 1:
        ap.error("--shards must be >= 1")

    from dask.distributed import Client, LocalCluster

    campaign = pathlib.Path(a.campaign).resolve()
    if a.scheduler:
        client, cluster = Client(a.scheduler, timeout="60s"), None
    else:
        cluster = LocalCluster(n_workers=a.local_workers, threads_per_worker=1,
                               dashboard_address=None)
        client = Client(cluster)
    try:
        merged = run(client, campaign, a.shards, a.out, a.backstep, a.cases, a.jobs, a.timeout)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    verdicts = merged.column("verdict").to_pylist()
    n = len(verdicts)
    passed = verdicts.count("pass")
    print(f"{n} cases in {a.shards} shards: {passed} pass, {verdicts.count('fail')} fail, "
          f"{verdicts.count('error')} not flown: pass rate {100.0 * passed / max(n, 1):.1f} %")
    print(f"results: {pathlib.Path(a.out) / 'results.parquet'}")
    return 0 if passed == n else 1


if __name__ == "__main__":
    sys.exit(main())

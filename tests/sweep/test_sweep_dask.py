"""Sweeps on a LocalCluster of two single-threaded worker processes: the same results as runs made one by one
(bitwise, CPU), a failing variant fails alone, a finished sweep is not run again, a killed worker's run is
retried and resumes from its checkpoint."""

from __future__ import annotations

import os
import signal
import threading
from pathlib import Path

import pytest

from sweep_cases import (
    ES, MUS, assert_same_results, base_text, grid_name, run_one, status, wait_for, write_grid_sweep,
)

distributed = pytest.importorskip("distributed")

from tracdem.sweep import load_sweep, read_summary, run_sweep  # noqa: E402


@pytest.fixture(scope="module")
def client():
    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


def test_grid_on_two_workers_matches_runs_one_by_one(tmp_path: Path, client, references):
    sweep = write_grid_sweep(tmp_path)
    out = tmp_path / "out"
    result = run_sweep(sweep, out, client=client)
    assert result.ok and len(result.rows) == 4 and not result.skipped
    assert sorted(result.ran) == sorted(grid_name(mu, e) for mu in MUS for e in ES)
    for (mu, e), ref in references.items():
        folder = out / grid_name(mu, e)
        assert_same_results(folder, ref)
        st = status(folder)
        assert st["status"] == "done" and len(st["attempts"]) == 1 and st["error"] is None

    # the summary: one row per variant with its parameters, status, wall time and metrics
    import h5py

    rows = {r["name"]: r for r in read_summary(out)}
    csv_lines = (out / "sweep.csv").read_text().splitlines()
    assert len(csv_lines) == 5 and csv_lines[0].startswith("name,status,error,wall_time")
    for (mu, e), ref in references.items():
        r = rows[grid_name(mu, e)]
        assert r["status"] == "done" and r["error"] == "" and r["wall_time"] > 0
        assert r["contact.particle_particle.friction_kinetic"] == mu
        assert r["contact.particle_particle.restitution"] == e
        with h5py.File(ref / "results.h5", "r") as f:
            assert r["kinetic_energy"] == float(f["frames/kinetic_energy"][-1])
            assert r["final_time"] == pytest.approx(0.2)
        for key in ("coordination", "mean_traction", "spearman_force_traction"):
            assert r[key] == r[key], key  # a number (not NaN): the frame has particle contacts

    # the same sweep again: nothing runs, nothing is rewritten
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("*/results.h5")}
    again = run_sweep(sweep, out, client=client)
    assert again.ran == [] and sorted(again.skipped) == sorted(rows) and again.ok
    assert stamps == {p: p.stat().st_mtime_ns for p in out.glob("*/results.h5")}


def test_invalid_variant_fails_alone(tmp_path: Path, client):
    (tmp_path / "base.toml").write_text(base_text(end=0.05))
    sweep = tmp_path / "mixed.sweep.toml"
    sweep.write_text("""\
base = "base.toml"

[[variants]]
name = "soft"
"contact.particle_particle.restitution" = 0.5

[[variants]]
name = "bad"
"contact.particle_particle.restitution" = 1.5

[[variants]]
name = "hard"
contact.particle_particle.restitution = 0.9
""")
    out = tmp_path / "out"
    result = run_sweep(sweep, out, client=client)
    assert result.done == ["soft", "hard"] and result.failed == ["bad"] and not result.ok
    rows = {r["name"]: r for r in read_summary(out)}
    assert rows["bad"]["status"] == "failed"
    assert rows["bad"]["error"].startswith("contact.particle_particle.restitution: must be <= 1")
    assert "must be <= 1" in (out / "sweep.csv").read_text()
    assert rows["soft"]["status"] == rows["hard"]["status"] == "done"
    assert (out / "bad" / "scenario.toml").is_file() and not (out / "bad" / "results.h5").exists()

    # run again: the failure is kept (not run again) unless asked
    again = run_sweep(sweep, out, client=client)
    assert again.ran == [] and again.failed == ["bad"]
    retried = run_sweep(sweep, out, client=client, retry_failed=True)
    assert retried.ran == ["bad"] and retried.failed == ["bad"]
    assert status(out / "bad")["previous_error"].startswith("contact.particle_particle.restitution")


# 40,000 steps, about 3 s of wall time: long enough to be killed in the middle (status.json's progress is
# written every 0.5 s of wall time, and 8000 steps of 1e-4 s once finished before the kill came)
LONG = base_text(mu=0.5, e=0.5, end=0.8, dt=2e-5)


@pytest.fixture(scope="module")
def long_reference(tmp_path_factory) -> Path:
    return run_one(LONG, tmp_path_factory.mktemp("long") / "reference")


@pytest.mark.parametrize("allowed_failures", [3, 0], ids=["scheduler-retries", "sweep-resubmits"])
def test_killed_worker_run_is_retried_and_resumes(tmp_path: Path, client, long_reference, allowed_failures):
    """The worker process running a variant is killed (SIGKILL). With the scheduler's default
    allowed-failures it reschedules the task itself; with 0 it gives up (KilledWorker) and the sweep submits
    the task again. Either way the run resumes from its checkpoint and ends as if never interrupted."""
    scheduler = client.cluster.scheduler
    saved = scheduler.allowed_failures
    scheduler.allowed_failures = allowed_failures
    (tmp_path / "base.toml").write_text(LONG)
    sweep = tmp_path / "one.sweep.toml"
    sweep.write_text('base = "base.toml"\nseeds = [0]\n')
    out = tmp_path / "out"
    folder = out / "seed=0"
    killed: dict = {}

    def killer():
        def mid_run():
            st = status(folder)
            prog = st.get("progress") or {}
            if st.get("status") == "running" and (prog.get("time") or 0.0) >= 0.1 \
                    and (folder / "checkpoint.h5").exists():
                return st
            return None

        try:
            st = wait_for(mid_run, 120, "the run to pass t = 0.1 s")
        except AssertionError as e:
            killed["error"] = str(e)
            return
        pid = st["attempts"][-1]["pid"]
        killed["pid"], killed["time"] = pid, st["progress"]["time"]
        os.kill(pid, signal.SIGKILL)  # the worker process running the variant (started by this test's cluster)

    t = threading.Thread(target=killer)
    t.start()
    try:
        result = run_sweep(load_sweep(sweep), out, client=client)
    finally:
        t.join()
        scheduler.allowed_failures = saved
    assert "error" not in killed, killed.get("error")
    assert result.ok, result.rows
    st = status(folder)
    assert st["status"] == "done"
    first, second = st["attempts"]
    assert first["pid"] == killed["pid"] and first["outcome"] == "lost"
    assert second["outcome"] == "done" and 0.0 < second["resumed_from_time"] < 0.8
    assert second["task"].endswith("-retry1") == (allowed_failures == 0)  # resubmitted by the sweep
    # resumed from its checkpoint, the run is bitwise the run made in one go
    assert_same_results(folder, long_reference)

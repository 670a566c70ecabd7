"""Results folders: the writer's lock, refusing a folder that holds an earlier run, ``--overwrite``; and readers
that fail fast, naming the file, on a truncated or corrupt ``results.h5`` instead of hanging.

Everything that could hang (a reader on a damaged file, a second writer) runs in a child process with a time
limit, so a regression fails the test instead of stalling the suite.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from cli_cases import SMALL  # tests/ is on sys.path (its conftest.py)
from test_results import make_frame  # tests/io is on sys.path (pytest's rootdir-less "prepend" import)
from tracdem.cli import app
from tracdem.io.checkpoint import read_checkpoint, write_checkpoint
from tracdem.io.results import (
    LOCK_FILENAME, DamagedResultsError, ResultsFolderBusy, ResultsFolderNotEmpty, ResultsWriter,
    acquire_folder_lock, check_results_folder, open_results, prepare_results_folder, writer_holder,
    writer_is_live,
)

SRC = str(Path(__file__).resolve().parents[2] / "src")
TESTS_IO = str(Path(__file__).resolve().parent)
LIMIT = 60  # s: every child process; far above what a fast failure takes
runner = CliRunner()
ENV = {"COLUMNS": "200"}

SCENARIO = (SMALL.replace("eight spheres in a box", "eight spheres, 31 frames")
            .replace("end_time = 0.01", "end_time = 0.03").replace("output_interval = 0.005", "output_interval = 0.001"))


def child_env() -> dict[str, str]:
    env = dict(os.environ, COLUMNS="200")
    env["PYTHONPATH"] = SRC + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def cli(*args: object, timeout: float = LIMIT) -> subprocess.CompletedProcess:
    """``tracdem ARGS`` in a child process; a hang fails the test (TimeoutExpired)."""
    return subprocess.run([sys.executable, "-m", "tracdem.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env=child_env())


def python(code: str, *args: object, timeout: float = LIMIT) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code), *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, env=child_env())


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    """A real run (31 frames of 8 spheres, VTK off), made once; tests copy it."""
    base = tmp_path_factory.mktemp("run")
    (base / "case.toml").write_text(SCENARIO)
    out = base / "out"
    result = runner.invoke(app, ["run", str(base / "case.toml"), "--out", str(out), "--device", "cpu", "--no-vtk"],
                           env=ENV)
    assert result.exit_code == 0, result.output
    with open_results(out) as res:
        assert len(res) == 31
    return out


def copy_run(run_dir: Path, dest: Path) -> Path:
    shutil.copytree(run_dir, dest)
    return dest


def truncate(path: Path, fraction: float) -> None:
    os.truncate(path, int(os.path.getsize(path) * fraction))


def scribble(path: Path, start: int, n: int, seed: int = 7) -> None:
    with open(path, "r+b") as f:
        f.seek(start)
        f.write(np.random.default_rng(seed).bytes(n))


def damage(folder: Path, how: str) -> Path:
    """Damage ``folder/results.h5``: 'truncated' (cut to 40 %), 'middle' (random bytes over 45-55 % of the file),
    'frame' (random bytes over the particle positions of the middle frame only)."""
    h5 = folder / "results.h5"
    size = os.path.getsize(h5)
    if how == "truncated":
        truncate(h5, 0.4)
    elif how == "middle":
        scribble(h5, int(0.45 * size), int(0.10 * size))
    elif how == "frame":
        with h5py.File(h5, "r") as f:
            ds = f["particles/position"]
            k = ds.shape[0] // 2
            info = next(ds.id.get_chunk_info(i) for i in range(ds.id.get_num_chunks())
                        if ds.id.get_chunk_info(i).chunk_offset[0] == k)
        scribble(h5, info.byte_offset, info.size)
    else:
        raise ValueError(how)
    return h5


READ_ALL = """
import sys, time
from tracdem.io.results import DamagedResultsError, open_results
t0 = time.perf_counter()
try:
    with open_results(sys.argv[1]) as res:
        print("opened", len(res), flush=True)
        for k in range(len(res)):
            res.frame(k)
        res.verify()
except DamagedResultsError as e:
    print(f"damaged after {time.perf_counter() - t0:.2f} s: {e}")
    sys.exit(3)
print("read everything")
"""


# ---- damaged files: fail fast, name the file ---------------------------------------------------------------------
@pytest.mark.parametrize("how", ["truncated", "middle"])
def test_open_results_fails_fast_on_a_damaged_file(run_dir: Path, tmp_path: Path, how: str) -> None:
    folder = copy_run(run_dir, tmp_path / how)
    h5 = damage(folder, how)
    t0 = time.perf_counter()
    proc = python(READ_ALL, folder)
    assert proc.returncode == 3, proc.stdout + proc.stderr
    assert "opened" not in proc.stdout  # refused by open_results itself
    assert f"{h5}: damaged file" in proc.stdout
    if how == "truncated":
        assert "truncated" in proc.stdout and "40 %" in proc.stdout
    assert time.perf_counter() - t0 < LIMIT / 2
    with pytest.raises(DamagedResultsError) as err:  # in this process too (no crash on these bytes)
        open_results(folder)
    assert err.value.path == h5
    with pytest.raises(OSError):  # code that handles unreadable files handles this one
        open_results(h5)


def test_corrupt_frame_data_raises_instead_of_reading_garbage(run_dir: Path, tmp_path: Path) -> None:
    """Random bytes over one frame's particle positions: the last frame is fine, so the file opens, but that
    frame raises (Fletcher-32 checksums) instead of returning the garbage as numbers."""
    folder = copy_run(run_dir, tmp_path / "frame")
    h5 = damage(folder, "frame")
    proc = python(READ_ALL, folder)
    assert proc.returncode == 3, proc.stdout + proc.stderr
    assert "opened 31" in proc.stdout and f"{h5}: damaged file" in proc.stdout and "checksum" in proc.stdout
    with open_results(folder) as res:
        res.frame(-1)
        with pytest.raises(DamagedResultsError, match="checksum"):
            res.frame(15)
        with pytest.raises(DamagedResultsError):
            res.verify()


@pytest.mark.parametrize("how", ["truncated", "middle", "frame"])
def test_info_fails_fast_on_a_damaged_file(run_dir: Path, tmp_path: Path, how: str) -> None:
    folder = copy_run(run_dir, tmp_path / how)
    h5 = damage(folder, how)
    proc = cli("info", folder)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert f"error: {h5}: damaged file" in proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout
    assert "frames" not in proc.stdout  # no summary of a damaged file


@pytest.mark.parametrize("how", ["truncated", "middle"])
def test_networks_fails_fast_on_a_damaged_file(run_dir: Path, tmp_path: Path, how: str) -> None:
    folder = copy_run(run_dir, tmp_path / how)
    h5 = damage(folder, how)
    proc = cli("networks", folder)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert f"error: {h5}: damaged file" in proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout
    assert not (folder / "networks").exists()


def test_networks_of_every_frame_fails_on_corrupt_frame_data(run_dir: Path, tmp_path: Path) -> None:
    folder = copy_run(run_dir, tmp_path / "frame")
    h5 = damage(folder, "frame")
    proc = cli("networks", folder, "--all", "--quantity", "force")
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert f"error: {h5}: damaged file" in proc.stderr and "Traceback" not in proc.stderr


def test_info_of_an_intact_run_says_it_was_verified(run_dir: Path) -> None:
    proc = cli("info", run_dir)
    assert proc.returncode == 0, proc.stderr
    assert "every frame read back, checksums verified" in proc.stdout


def test_a_file_that_is_not_hdf5(tmp_path: Path) -> None:
    (tmp_path / "results.h5").write_bytes(b"not an HDF5 file at all" * 100)
    with pytest.raises(DamagedResultsError, match="not an HDF5 file"):
        open_results(tmp_path)
    proc = cli("info", tmp_path)
    assert proc.returncode == 2 and "not an HDF5 file" in proc.stderr and "Traceback" not in proc.stderr


def test_a_truncated_checkpoint_names_the_file(tmp_path: Path) -> None:
    path = write_checkpoint(tmp_path / "checkpoint.h5", {"x": np.arange(100_000.0)}, {"step": 3})
    truncate(path, 0.4)
    with pytest.raises(DamagedResultsError) as err:
        read_checkpoint(path)
    assert err.value.path == path and "truncated" in str(err.value)


def test_resume_with_a_truncated_checkpoint_exits_2(run_dir: Path, tmp_path: Path) -> None:
    folder = copy_run(run_dir, tmp_path / "run")
    truncate(folder / "checkpoint.h5", 0.4)
    proc = cli("resume", folder, "--until", "0.05")
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert f"{folder / 'checkpoint.h5'}: damaged file" in proc.stderr and "Traceback" not in proc.stderr
    assert not (folder / LOCK_FILENAME).exists()


# ---- the writer's lock ------------------------------------------------------------------------------------------
HOLDER = """
import os, sys
sys.path.insert(0, {tests!r})
from test_results import make_frame
from tracdem.io.results import ResultsWriter, prepare_results_folder
lock = prepare_results_folder({folder!r})
w = ResultsWriter({folder!r}, capacity=8, static={{}}, attrs={{"dt": 0.5}})
for k in range(2):
    w.write_frame(make_frame(10 * k, range(4), 3))
print("ready", flush=True)
if sys.stdin.readline().strip() == "die":
    os._exit(1)
w.write_frame(make_frame(20, range(4), 3))
w.close()
lock.release()
print("done", flush=True)
"""


class Holder:
    """A child process that prepared ``folder``, wrote two frames and waits, holding the lock."""

    def __init__(self, folder: Path):
        code = HOLDER.format(tests=TESTS_IO, folder=str(folder))
        self.proc = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True, env=child_env())
        self.pid = self.proc.pid

    def __enter__(self) -> "Holder":
        line = self.proc.stdout.readline().strip()
        assert line == "ready", line + self.proc.stderr.read()
        return self

    def finish(self, word: str = "go") -> int:
        self.proc.stdin.write(word + "\n")
        self.proc.stdin.flush()
        return self.proc.wait(timeout=LIMIT)

    def __exit__(self, *exc: object) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


def test_second_writer_is_refused_and_the_first_run_untouched(tmp_path: Path) -> None:
    folder = tmp_path / "out"
    scenario = tmp_path / "case.toml"
    scenario.write_text(SCENARIO)
    with Holder(folder) as holder:
        h5 = folder / "results.h5"
        before = sha256(h5)
        names = sorted(p.name for p in folder.iterdir())
        assert writer_is_live(folder) and writer_holder(folder)["pid"] == holder.pid
        # the Python API: refused at once, whatever the options
        t0 = time.perf_counter()
        for call in (lambda: acquire_folder_lock(folder), lambda: ResultsWriter(folder, capacity=4),
                     lambda: prepare_results_folder(folder, overwrite=True),
                     lambda: prepare_results_folder(folder, resume=True),
                     lambda: check_results_folder(folder, overwrite=True)):
            with pytest.raises(ResultsFolderBusy) as err:
                call()
            assert err.value.pid == holder.pid and str(folder) in str(err.value)
        assert time.perf_counter() - t0 < 5.0
        # the command line: exit 2, the folder and the holder's pid named, no traceback
        for args in (["run", scenario, "--out", folder, "--no-vtk"],
                     ["run", scenario, "--out", folder, "--no-vtk", "--overwrite"]):
            proc = cli(*args)
            assert proc.returncode == 2, proc.stdout + proc.stderr
            assert f"error: {folder}: another tracdem run (pid {holder.pid}" in proc.stderr
            assert "Traceback" not in proc.stderr
        (folder / "scenario.toml").write_text(SCENARIO)  # as a run has it
        proc = cli("resume", folder, "--until", "0.05")
        assert proc.returncode == 2 and f"pid {holder.pid}" in proc.stderr and "Traceback" not in proc.stderr
        names.append("scenario.toml")
        # nothing of the first run was touched, and it is readable while it is written (SWMR)
        assert sha256(h5) == before
        assert sorted(p.name for p in folder.iterdir()) == sorted(names)
        with open_results(folder) as res:
            assert len(res) == 2 and res.writer["pid"] == holder.pid
            assert holder.finish() == 0
            res.refresh()
            assert len(res) == 3
    assert not writer_is_live(folder) and not (folder / LOCK_FILENAME).exists()
    with open_results(folder) as res:
        assert np.array_equal(res.steps, [0, 10, 20]) and res.writer is None


def test_the_lock_goes_with_a_killed_writer(tmp_path: Path) -> None:
    folder = tmp_path / "out"
    with Holder(folder) as holder:
        assert holder.finish("die") == 1
    assert (folder / LOCK_FILENAME).exists() and not writer_is_live(folder)  # a stale file, no live lock
    with open_results(folder) as res:  # the crashed writer's frames (SWMR: its flags are still set)
        assert len(res) == 2
    with prepare_results_folder(folder, resume=True):
        assert writer_holder(folder)["pid"] == os.getpid()
    assert not (folder / LOCK_FILENAME).exists()


def test_lock_is_reentrant_within_a_process(tmp_path: Path) -> None:
    folder = tmp_path / "out"
    outer = prepare_results_folder(folder)
    with ResultsWriter(folder, capacity=4) as w:  # the writer's own hold of the lock is nested
        w.write_frame(make_frame(0, range(3), 2))
        inner = acquire_folder_lock(folder)
        assert inner.nested and writer_is_live(folder)
        inner.release()
    assert writer_is_live(folder)  # the outer holder still has it
    proc = python("import sys; from tracdem.io.results import writer_holder; "
                  "print(writer_holder(sys.argv[1])['pid'])", folder)
    assert proc.stdout.strip() == str(os.getpid())
    outer.release()
    outer.release()  # idempotent
    assert not writer_is_live(folder) and not (folder / LOCK_FILENAME).exists()


# ---- folders holding an earlier run -----------------------------------------------------------------------------
def plant_earlier_run(folder: Path) -> None:
    (folder / "vtk").mkdir(parents=True)
    (folder / "vtk" / "particles_000099.vtu").write_text("old")
    (folder / "networks").mkdir()
    (folder / "networks" / "networks_00099_force.png").write_text("old")
    for name in ("results.h5", "checkpoint.h5", "particles.pvd", "stats.csv", "report.html", "scenario.toml",
                 "checkpoint.tmp"):
        (folder / name).write_text("old")
    (folder / "notes.txt").write_text("mine")


def test_prepare_results_folder(tmp_path: Path) -> None:
    # a new folder, and one holding only a scenario.toml (written by the caller before the run), are fresh
    with prepare_results_folder(tmp_path / "new") as lock:
        assert lock.held and (tmp_path / "new" / LOCK_FILENAME).exists()
    assert not lock.held and not (tmp_path / "new" / LOCK_FILENAME).exists()
    (tmp_path / "input").mkdir()
    (tmp_path / "input" / "scenario.toml").write_text(SCENARIO)
    prepare_results_folder(tmp_path / "input").release()
    assert (tmp_path / "input" / "scenario.toml").read_text() == SCENARIO

    old = tmp_path / "old"
    plant_earlier_run(old)
    listing = sorted(str(p.relative_to(old)) for p in old.rglob("*"))
    with pytest.raises(ResultsFolderNotEmpty) as err:
        prepare_results_folder(old)
    assert {"results.h5", "vtk/", "networks/", "particles.pvd"} <= set(err.value.found)
    assert "overwrite=True" in str(err.value) and "resume" in str(err.value) and str(old) in str(err.value)
    with pytest.raises(ResultsFolderNotEmpty):
        check_results_folder(old)
    assert sorted(str(p.relative_to(old)) for p in old.rglob("*")) == listing  # nothing touched
    assert not (old / LOCK_FILENAME).exists()  # the lock was given back
    prepare_results_folder(old, resume=True).release()
    assert sorted(str(p.relative_to(old)) for p in old.rglob("*")) == listing
    with pytest.raises(ValueError):
        prepare_results_folder(old, overwrite=True, resume=True)
    with prepare_results_folder(old, overwrite=True):
        assert sorted(p.name for p in old.iterdir()) == [LOCK_FILENAME, "notes.txt"]
    assert [p.name for p in old.iterdir()] == ["notes.txt"]


def _run_has_overwrite() -> bool:
    import inspect

    from tracdem.simulation import Simulation

    return "overwrite" in inspect.signature(Simulation.run).parameters


@pytest.mark.skipif(not _run_has_overwrite(), reason="Simulation.run does not call prepare_results_folder yet")
def test_simulation_run_refuses_an_earlier_run_unless_overwrite_or_resume(tmp_path: Path) -> None:
    from tracdem.io.scenario import parse_scenario
    from tracdem.simulation import Simulation

    sc = parse_scenario(SCENARIO)
    out = tmp_path / "out"
    kw = dict(out_dir=out, output_interval=0.005, scenario_text=sc.text)
    Simulation(sc.scene, dt=sc.run.dt, device="cpu").run(0.01, **kw)
    assert not (out / LOCK_FILENAME).exists()
    before = sha256(out / "results.h5")
    (out / "vtk" / "particles_000099.vtu").write_text("old")
    with pytest.raises(ResultsFolderNotEmpty, match="overwrite=True"):
        Simulation(sc.scene, dt=sc.run.dt, device="cpu").run(0.005, **kw)
    assert sha256(out / "results.h5") == before and not (out / LOCK_FILENAME).exists()
    Simulation(sc.scene, dt=sc.run.dt, device="cpu").run(0.005, overwrite=True, **kw)
    assert not (out / "vtk" / "particles_000099.vtu").exists()
    assert len(list((out / "vtk").glob("particles_*.vtu"))) == 2
    resumed = Simulation.from_checkpoint(out, device="cpu")
    resumed.run(0.01, resume=True, **kw)
    with open_results(out) as res:
        assert float(res.times[-1]) == pytest.approx(0.01, abs=1e-4) and np.all(np.diff(res.steps) > 0)
    with Holder(tmp_path / "busy") as holder:
        with pytest.raises(ResultsFolderBusy) as err:
            Simulation(sc.scene, dt=sc.run.dt, device="cpu").run(0.005, **dict(kw, out_dir=tmp_path / "busy"))
        assert err.value.pid == holder.pid
        assert holder.finish() == 0

"""Inputs that used to end in a traceback, a hang or an exhausted machine are refused with ``error: FIELD:
message`` and exit code 2: lattices and inlets too large for the memory, seeds beyond 64 bits, deep nesting,
millions of explicit positions, a full disk, and bad ``tracdem networks`` options.

Each runs the command line in a child process with a time limit, so that a regression fails instead of hanging
(or exhausting this machine's memory)."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]

BASE = """\
title = "hostile"

[simulation]
end_time = 0.01
output_interval = 0.002

[[materials]]
name = "grain"
density = 2000.0

[contact.particle_particle]
k_n = 5000.0
k_t = 2500.0
restitution = 0.5
friction_kinetic = 0.5

[contact.particle_wall]
k_n = 5000.0
k_t = 2500.0
restitution = 0.5
friction_kinetic = 0.5

[[walls]]
type = "box"
lo = [0.0, 0.0, 0.0]
hi = [0.03, 0.1, 0.03]
"""

EIGHT = """
[[particles]]
material = "grain"
radius = 0.007
lattice = { lo = [0.0, 0.0, 0.0], hi = [0.03, 0.03, 0.03], spacing = 0.015 }
"""

CUBE = """
[[shapes]]
name = "cube"
type = "cube"
side = 0.01
"""


def _env() -> dict[str, str]:
    src = str(ROOT / "src")
    env = dict(os.environ, COLUMNS="250")
    env["PYTHONPATH"] = src + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def tracdem(*args, timeout: float = 60, code: str | None = None) -> subprocess.CompletedProcess:
    """``tracdem ARGS`` in a child process; ``code`` runs first (to stand in for a full disk)."""
    prog = ["-m", "tracdem.cli"] if code is None else ["-c", code + "\nfrom tracdem.cli import main\nmain()\n"]
    return subprocess.run([sys.executable, *prog, *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env=_env())


def refused(proc: subprocess.CompletedProcess, field: str, *words: str) -> str:
    """Exit code 2, ``error: FIELD: ...`` naming ``words``, and no traceback; returns the error line."""
    out = proc.stdout + proc.stderr
    assert proc.returncode == 2, out
    assert "Traceback" not in out, out
    lines = [ln for ln in proc.stderr.splitlines() if ln.startswith(f"error: {field}: ")]
    assert lines, out
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


def scenario(tmp_path: Path, text: str, name: str = "case.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def run(tmp_path: Path, text: str, **kw) -> subprocess.CompletedProcess:
    return tracdem("run", scenario(tmp_path, text), "--out", tmp_path / "out", "--no-vtk", **kw)


# ---- particle counts that would not fit in memory ---------------------------------------------------------------
def test_a_lattice_beyond_the_memory_is_refused_with_the_numbers(tmp_path: Path):
    """3.75e14 spheres (the lattice alone would need 2.6 PiB of positions): refused before any allocation."""
    text = BASE + """
[[particles]]
material = "grain"
radius = 0.0005
lattice = { lo = [0.0, 0.0, 0.0], hi = [72.0, 72.0, 72.0], spacing = 0.001 }
"""
    line = refused(run(tmp_path, text), "particles[0].lattice", "373,248,000,000,000 spheres",
                   "72,000 x 72,000 x 72,000", "of memory", "bytes a particle", "this machine has", "spacing")
    assert "room for about" in line


def test_a_lattice_of_polyhedra_beyond_the_memory_is_refused(tmp_path: Path):
    text = BASE + CUBE + """
[[particles]]
material = "grain"
shape = "cube"
lattice = { lo = [0.0, 0.0, 0.0], hi = [1000.0, 1000.0, 1000.0], spacing = 0.02 }
"""
    refused(run(tmp_path, text), "particles[0].lattice", "particles of shape 'cube'", "of memory")


def test_a_lattice_whose_count_overflows_64_bits_is_refused(tmp_path: Path):
    """1e8 spacings a side: 1e24 spheres, more than int64 holds (the count used to wrap around)."""
    text = BASE + """
[[particles]]
material = "grain"
radius = 0.0005
lattice = { lo = [0.0, 0.0, 0.0], hi = [1e5, 1e5, 1e5], spacing = 0.001 }
"""
    refused(run(tmp_path, text), "particles[0].lattice", "of memory")


def test_an_inlet_beyond_the_memory_is_refused(tmp_path: Path):
    text = BASE + EIGHT + """
[[inlets]]
lo = [0.0, 0.05, 0.0]
hi = [0.03, 0.1, 0.03]
rate = 100.0
total = 9000000000000000000
radius = 0.002
material = "grain"
"""
    refused(run(tmp_path, text), "inlets[0].total", "9,000,000,000,000,000,000 particles inserted", "of memory",
            "insert fewer")


def test_the_memory_budget_counts_every_group_and_inlet(monkeypatch):
    """Each group alone fits, together they do not: the group that crosses the budget is named, with the total."""
    import tracdem.io.scenario as sc

    budget = 2000 * sc.BYTES_PER_PARTICLE
    monkeypatch.setattr(sc, "machine_memory", lambda: budget)
    group = """
[[particles]]
material = "grain"
radius = 0.0005
lattice = { lo = [0.0, 0.0, 0.0], hi = [0.011, 0.011, 0.011], spacing = 0.001 }
"""  # 11 x 11 x 11 = 1331 spheres
    no_walls = BASE.split("[[walls]]")[0]
    sc.parse_scenario(no_walls + group)
    with pytest.raises(sc.ScenarioError) as e:
        sc.parse_scenario(no_walls + group + group)
    assert e.value.field == "particles[1].lattice"
    assert "with this group the scenario holds 2,662 particles" in str(e.value)
    assert "room for about 2,000 particles" in str(e.value)
    with pytest.raises(sc.ScenarioError) as e:
        sc.parse_scenario(no_walls + group + """
[[inlets]]
lo = [0.0, 0.05, 0.0]
hi = [0.03, 0.1, 0.03]
rate = 100.0
total = 1000
radius = 0.002
material = "grain"
""")
    assert e.value.field == "inlets[0].total" and "2,331 particles" in str(e.value)


def test_the_machine_memory_is_known_here():
    from tracdem.io.scenario import machine_memory

    memory = machine_memory()
    assert memory is None or memory > 1 << 26


# ---- seeds ------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("where, field", [
    ("simulation", "simulation.seed"), ("lattice", "particles[0].lattice.seed"), ("inlet", "inlets[0].seed")])
def test_a_seed_beyond_64_bits_is_refused(tmp_path: Path, where: str, field: str):
    big = 2**64 + 5
    text = BASE + EIGHT
    if where == "simulation":
        text = text.replace("output_interval = 0.002", f"output_interval = 0.002\nseed = {big}")
    elif where == "lattice":
        text = text.replace("spacing = 0.015 }", f"spacing = 0.015, seed = {big} }}")
    else:
        text += f"""
[[inlets]]
lo = [0.0, 0.05, 0.0]
hi = [0.03, 0.1, 0.03]
rate = 100.0
total = 2
radius = 0.002
material = "grain"
seed = {big}
"""
    refused(run(tmp_path, text), field, "0 <= seed < 2**63", str(big))


def test_sort_every_beyond_64_bits_is_refused(tmp_path: Path):
    text = (BASE + EIGHT).replace("output_interval = 0.002", f"output_interval = 0.002\nsort_every = {2**64}")
    refused(run(tmp_path, text), "simulation.sort_every", "2**63", str(2**64))


def test_the_largest_seed_runs(tmp_path: Path):
    text = (BASE + EIGHT).replace("output_interval = 0.002", f"output_interval = 0.002\nseed = {2**63 - 1}")
    proc = tracdem("run", scenario(tmp_path, text), "--out", tmp_path / "out", "--no-vtk", "--until", "0.002")
    assert proc.returncode == 0, proc.stdout + proc.stderr


# ---- nesting ----------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("nest", ["array", "table", "dotted key", "table name"])
def test_deep_nesting_is_refused_before_parsing_naming_the_line(tmp_path: Path, nest: str):
    n = 100_000
    deep = {"array": "x = " + "[" * n + "]" * n, "table": "x = " + "{a = " * n + "1" + "}" * n,
            "dotted key": "x" + ".b" * n + " = 1", "table name": "[x" + ".b" * n + "]\ny = 1"}[nest]
    path = scenario(tmp_path, BASE + EIGHT + "\n" + deep + "\n")
    line = BASE.count("\n") + EIGHT.count("\n") + 2
    t0 = time.perf_counter()
    proc = tracdem("run", path, "--out", tmp_path / "out", timeout=30)
    refused(proc, str(path), f"line {line}:", "more than 64")
    assert time.perf_counter() - t0 < 20


def test_nesting_within_the_limit_reaches_the_schema(tmp_path: Path):
    deep = "x = " + "[" * 64 + "]" * 64
    proc = run(tmp_path, deep + "\n" + BASE + EIGHT)
    refused(proc, "x", "unknown key 'x'")


def test_brackets_in_strings_and_comments_do_not_count():
    from tracdem.io.scenario import _scan_text

    text = ('a = "[[[[[[[[" # ]]]]]]]]]]]]\n' + "b = '''\n" + "[" * 100 + "\n'''\n" + 'c = """\\""" ' + "[" * 100
            + '"""\n' + "d = [[1, 2], [3, 4]]\n")
    scan = _scan_text(text, max_listed=2)
    assert scan.deep is None
    assert scan.long == []
    assert _scan_text(text + "e = [1, 2, 3]\n", max_listed=2).long == [(7, "e", 3)]


# ---- explicit positions -----------------------------------------------------------------------------------------
def _listed(n: int) -> str:
    return "[" + ", ".join(["[0.015, 0.05, 0.015]"] * n) + "]"


@pytest.mark.parametrize("key, form", [("positions", "table"), ("velocities", "table"), ("positions", "inline")])
def test_more_positions_than_the_cap_are_refused_on_the_text(tmp_path: Path, key: str, form: str):
    """A million and one entries: refused from the text in about a second (tomllib alone takes minutes on the
    3 M positions that used to end in a MemoryError after two minutes)."""
    from tracdem.io.scenario import MAX_LISTED

    many = _listed(MAX_LISTED + 1)
    if form == "inline":
        text = f'particles = [{{ material = "grain", radius = 0.001, positions = {many} }}]\n' + BASE
        field = "particles[0].positions"
    elif key == "positions":
        text = BASE + EIGHT + f"""
[[particles]]
material = "grain"
radius = 0.001
positions = {many}
"""
        field = "particles[1].positions"
    else:
        text = BASE + f"""
[[particles]]
material = "grain"
radius = 0.001
positions = [[0.015, 0.05, 0.015]]
velocities = {many}
"""
        field = "particles[0].velocities"
    t0 = time.perf_counter()
    proc = run(tmp_path, text, timeout=60)
    elapsed = time.perf_counter() - t0
    refused(proc, field, f"{MAX_LISTED + 1:,} entries", f"at most {MAX_LISTED:,}", "lattice", "[[inlets]]")
    assert elapsed < 30, elapsed


# ---- a full disk ------------------------------------------------------------------------------------------------
FULL_CHECKPOINT = textwrap.dedent("""
    import errno, os
    import tracdem.io.checkpoint as ck
    real, calls = ck.write_checkpoint, []
    def write_checkpoint(path, arrays, attrs):
        calls.append(path)
        if len(calls) >= 2:  # the disk fills up after the first checkpoint
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        return real(path, arrays, attrs)
    ck.write_checkpoint = write_checkpoint
""")

FULL_RESULTS = textwrap.dedent("""
    import tracdem.io.results as rs
    real, calls = rs.ResultsWriter.write_frame, []
    def write_frame(self, frame):
        calls.append(frame)
        if len(calls) >= 3:  # as h5py reports it: the C errno in the text only
            raise OSError("Can't synchronously write data (file write failed: time = Thu Jan  1 00:00:00 2026, "
                          "filename = 'results.h5', file descriptor = 5, errno = 28, error message = 'No space "
                          "left on device', buf = 0x1, total write size = 4096, bytes this sub-write = 4096, "
                          "bytes actually written = 18446744073709551615, offset = 0)")
        return real(self, frame)
    rs.ResultsWriter.write_frame = write_frame
""")


@pytest.mark.parametrize("code, frames", [(FULL_CHECKPOINT, 2), (FULL_RESULTS, 2)], ids=["checkpoint", "results"])
def test_a_full_disk_names_the_folder_and_what_was_kept(tmp_path: Path, code: str, frames: int):
    from tracdem.io.results import open_results

    out = tmp_path / "out"
    proc = tracdem("run", scenario(tmp_path, BASE + EIGHT), "--out", out, "--no-vtk", code=code)
    line = refused(proc, str(out), "no space left", "Kept: results.h5", "checkpoint.h5")
    assert f"tracdem resume {out}" in line
    with open_results(out) as res:  # the data stayed safe: every frame written before is readable
        assert len(res) >= frames - 1
        res.frame(-1)
    assert not list(out.glob("*.tmp"))
    if code is FULL_CHECKPOINT:  # and the run goes on from the checkpoint it kept
        proc = tracdem("resume", out)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        with open_results(out) as res:
            assert res.times[-1] == pytest.approx(0.01)


def test_a_checkpoint_that_finds_the_disk_full_keeps_the_previous_one(tmp_path: Path, monkeypatch):
    """io/checkpoint.py: ENOSPC while writing becomes ``OutputSpaceError`` (an ``OSError``) naming the folder and
    what was kept; the previous checkpoint is intact and the partial file gone."""
    import errno

    from tracdem.io import checkpoint as ck

    path = tmp_path / "checkpoint.h5"
    ck.write_checkpoint(path, {"a": np.arange(3)}, {"step": 1})

    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(ck.os, "fsync", full)
    with pytest.raises(ck.OutputSpaceError) as e:
        ck.write_checkpoint(path, {"a": np.arange(4)}, {"step": 2})
    monkeypatch.undo()
    assert isinstance(e.value, OSError) and e.value.errno == errno.ENOSPC
    assert e.value.field == str(tmp_path) and str(e.value).startswith(f"{tmp_path}: no space left")
    assert "the previous checkpoint.h5 is kept" in e.value.message
    assert ck.read_checkpoint(path)[1]["step"] == 1
    assert not list(tmp_path.glob("*.tmp"))


def test_no_space_for_the_scenario_copy_exits_2(tmp_path: Path):
    code = textwrap.dedent("""
        import errno, os, pathlib
        real = pathlib.Path.write_text
        def write_text(self, *a, **k):
            if self.name == "scenario.toml":
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self))
            return real(self, *a, **k)
        pathlib.Path.write_text = write_text
    """)
    out = tmp_path / "out"
    refused(tracdem("run", scenario(tmp_path, BASE + EIGHT), "--out", out, code=code), str(out), "no space left",
            "nothing was run")


# ---- tracdem networks options -----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def results_folder(tmp_path_factory) -> Path:
    """A hand-made results folder of three frames (t = 0, 0.005, 0.01 s), two contacts each."""
    from tracdem.core.frame import ContactTable, Frame, ParticleFrame
    from tracdem.io.results import ResultsWriter

    folder = tmp_path_factory.mktemp("results")
    n = 3
    particles = ParticleFrame(
        id=np.arange(n), position=np.array([[0.0, 0.007, 0.0], [0.014, 0.007, 0.0], [0.05, 0.007, 0.0]]),
        velocity=np.zeros((n, 3)), angular_velocity=np.zeros((n, 3)), orientation=np.tile([0.0, 0, 0, 1], (n, 1)),
        radius=np.full(n, 0.007), mass=np.full(n, 2e-3), material=np.zeros(n, dtype=np.int32))
    contacts = ContactTable.from_force(
        i=[0, 2], j=[1, -1], kind=[0, 1], point=[[0.007, 0.007, 0], [0.05, 0, 0]], normal=[[1.0, 0, 0], [0, -1.0, 0]],
        depth=[1e-4, 1e-4], volume=[1e-12, 1e-12], area=[1e-5, 2e-5], force=[[3.0, 0, 0], [0, -4.0, 0]])
    with ResultsWriter(folder, capacity=n, static={}, attrs={"walls": '["plane:floor"]'}) as w:
        for k, t in enumerate((0.0, 0.005, 0.01)):
            w.write_frame(Frame(step=100 * k, time=t, particles=particles, contacts=contacts, kinetic_energy=0.0))
    return folder


@pytest.mark.parametrize("args, field, words", [
    (("--threshold", "foo"), "--threshold", ("'foo'", "mean", "median")),
    (("--threshold", "p150"), "--threshold", ("'p150'",)),
    (("--threshold", "nan"), "--threshold", ("'nan'",)),
    (("--plane", "ab"), "--plane", ("'ab'", "xy")),
    (("--plane", "xx"), "--plane", ("'xx'",)),
    (("--frame", "99"), "--frame", ("t = 99 s", "3 frames", "t = 0 s to t = 0.01 s")),
    (("--frame", "-1"), "--frame", ("3 frames",)),
])
def test_networks_options_it_cannot_use_exit_2(results_folder: Path, tmp_path: Path, args, field, words):
    proc = tracdem("networks", results_folder, *args, "--out", tmp_path / "nets")
    refused(proc, field, *words)
    assert not (tmp_path / "nets").exists() or not any((tmp_path / "nets").iterdir())

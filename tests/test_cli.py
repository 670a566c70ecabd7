"""The ``tracdem`` command line: exit codes, error messages that name the field, and the three commands."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from tracdem.cli import app
from tracdem.core.frame import ContactTable, Frame, ParticleFrame
from cli_cases import SMALL

runner = CliRunner()
ENV = {"COLUMNS": "200"}  # wide enough that rich wraps nothing


def invoke(*args: str):
    return runner.invoke(app, [str(a) for a in args], env=ENV)


def write(tmp_path: Path, text: str, name: str = "case.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_help_lists_the_commands():
    result = invoke("--help")
    assert result.exit_code == 0
    for command in ("run", "resume", "info"):
        assert command in result.output


def test_version():
    result = invoke("--version")
    assert result.exit_code == 0 and "tracdem" in result.output


def test_run_bad_scenario_exits_2_and_names_the_field(tmp_path: Path):
    path = write(tmp_path, SMALL.replace("restitution = 0.5\nfriction_kinetic = 0.5\n\n[[particles]]",
                                         "restitutoin = 0.5\nfriction_kinetic = 0.5\n\n[[particles]]"))
    result = invoke("run", path, "--out", tmp_path / "out")
    assert result.exit_code == 2
    assert "error: contact.particle_wall.restitutoin: unknown key 'restitutoin'; did you mean 'restitution'?" \
        in result.output
    assert "Traceback" not in result.output
    assert not (tmp_path / "out").exists(), "nothing is created before the scenario is valid"


@pytest.mark.parametrize("old, new, field", [
    ("radius = 0.007", "radius = -0.007", "particles[0].radius"),
    ("end_time = 0.01\n", "", "simulation.end_time"),
    ('type = "box"', 'type = "bx"', "walls[0].type"),
    ("output_interval = 0.005", "output_interval = ", "case.toml"),  # TOML syntax: the file, line, column
])
def test_run_reports_each_kind_of_error(tmp_path: Path, old: str, new: str, field: str):
    result = invoke("run", write(tmp_path, SMALL.replace(old, new)), "--out", tmp_path / "out")
    assert result.exit_code == 2
    assert f"{field}" in result.output and "error:" in result.output


def test_run_missing_file_exits_2(tmp_path: Path):
    result = invoke("run", tmp_path / "nope.toml")
    assert result.exit_code == 2 and "cannot read" in result.output


def test_run_bad_options_exit_2(tmp_path: Path):
    path = write(tmp_path, SMALL)
    result = invoke("run", path, "--until", "-1", "--out", tmp_path / "out")
    assert result.exit_code == 2 and "--until" in result.output
    result = invoke("run", path, "--device", "gpu", "--out", tmp_path / "out")
    assert result.exit_code == 2 and "--device" in result.output


def test_run_time_step_above_the_limit_exits_2(tmp_path: Path):
    path = write(tmp_path, SMALL.replace("output_interval = 0.005", "output_interval = 0.005\ndt = 0.001"))
    result = invoke("run", path, "--out", tmp_path / "out")
    assert result.exit_code == 2 and "simulation.dt" in result.output and "stability" in result.output
    assert not (tmp_path / "out").exists()


def test_run_info_resume(tmp_path: Path, monkeypatch):
    """End to end on the CPU: run to 0.01 s, summarise, resume to 0.02 s."""
    monkeypatch.chdir(tmp_path)
    path = write(tmp_path, SMALL)
    result = invoke("run", path, "--no-vtk", "--device", "cpu")
    assert result.exit_code == 0, result.output
    out = tmp_path / "out" / "case"  # default: out/<scenario stem>
    assert (out / "results.h5").is_file() and (out / "checkpoint.h5").is_file()
    assert (out / "scenario.toml").read_text() == SMALL
    assert not (out / "vtk").exists() and not list(out.glob("*.pvd"))

    from tracdem.io.results import open_results

    with open_results(out) as res:
        n1, t1 = len(res), float(res.times[-1])
    assert n1 >= 3 and t1 == pytest.approx(0.01, abs=1e-4)  # 0, 0.005, 0.01 (+ the final step if it is apart)

    result = invoke("info", out)
    assert result.exit_code == 0, result.output
    assert "eight spheres in a box" in result.output and "frames" in result.output

    result = invoke("resume", out, "--until", "0.02")
    assert result.exit_code == 0, result.output
    with open_results(out) as res:
        assert float(res.times[-1]) == pytest.approx(0.02, abs=1e-4)
        assert np.all(np.diff(res.steps) > 0)
        assert len(res) >= n1 + 2


def test_resume_without_checkpoint_exits_2(tmp_path: Path):
    (tmp_path / "scenario.toml").write_text(SMALL)
    result = invoke("resume", tmp_path)
    assert result.exit_code == 2 and "checkpoint" in result.output
    result = invoke("resume", tmp_path / "elsewhere")
    assert result.exit_code == 2 and "scenario.toml" in result.output


def test_blow_up_exits_1(tmp_path: Path):
    text = """\
[simulation]
end_time = 0.01
dt = 1e-3
force_dt = true
output_interval = 0.005
[[materials]]
name = "g"
density = 2000.0
[contact.particle_particle]
k_n = 1e9
[[particles]]
material = "g"
radius = 0.007
positions = [[0.0, 0.0, 0.0], [0.001, 0.0, 0.0]]
"""
    result = invoke("run", write(tmp_path, text), "--out", tmp_path / "out", "--no-vtk")
    assert result.exit_code == 1
    assert "blow-up" in result.output and "particle" in result.output and "last good frame" in result.output
    assert "Traceback" not in result.output


def test_ctrl_c_exits_130(tmp_path: Path, monkeypatch):
    from tracdem.simulation import Simulation

    def interrupted(self, until, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(Simulation, "run", interrupted)
    result = invoke("run", write(tmp_path, SMALL), "--out", tmp_path / "out", "--no-vtk")
    assert result.exit_code == 130
    assert "interrupted" in result.output and "tracdem resume" in result.output


def test_progress_callback_receives_the_contract(tmp_path: Path, monkeypatch):
    """The CLI's progress callback reads time, end_time, step, steps_per_second, n_particles, n_contacts."""
    from types import SimpleNamespace

    from tracdem.simulation import Simulation

    def fake_run(self, until, *, progress=None, **kwargs):
        for k in range(3):
            progress(SimpleNamespace(time=until * k / 2, end_time=until, step=k, steps_per_second=1e4,
                                     n_particles=8, n_contacts=12))

    monkeypatch.setattr(Simulation, "run", fake_run)
    result = invoke("run", write(tmp_path, SMALL), "--out", tmp_path / "out", "--no-vtk")
    assert result.exit_code == 0, result.output
    assert "done" in result.output


# ---- info on a hand-made results file ---------------------------------------------------------------------------
def _frame(step: int, time: float, n_contacts: int) -> Frame:
    n = 3
    particles = ParticleFrame(
        id=np.arange(n), position=np.array([[0.0, 0.007, 0.0], [0.014, 0.007, 0.0], [0.05, 0.007, 0.0]]),
        velocity=np.array([[1.0, 0, 0], [0, 0, 0], [0, 0, 0]]), angular_velocity=np.zeros((n, 3)),
        orientation=np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)), radius=np.full(n, 0.007), mass=np.full(n, 2e-3),
        material=np.zeros(n, dtype=np.int32))
    if n_contacts == 0:
        contacts = ContactTable.empty()
    else:
        # one sphere-sphere contact (0-1) of 3 N and one sphere-wall contact (2 - wall 0) of 4 N
        contacts = ContactTable.from_force(
            i=[0, 2], j=[1, -1], kind=[0, 1], point=[[0.007, 0.007, 0], [0.05, 0, 0]],
            normal=[[1.0, 0, 0], [0, -1.0, 0]], depth=[1e-4, 1e-4], volume=[1e-12, 1e-12], area=[1e-5, 2e-5],
            force=[[3.0, 0, 0], [0, -4.0, 0]])
    return Frame(step=step, time=time, particles=particles, contacts=contacts, kinetic_energy=1e-3 * (1 + step))


def test_info_summarises_a_results_file(tmp_path: Path):
    from tracdem.io.results import ResultsWriter

    attrs = {"dt": 1e-5, "device": "cpu", "materials": json.dumps(["grain"]),
             "walls": json.dumps(["plane:floor"]), "scenario_toml": 'title = "hand-made"\n'}
    w = ResultsWriter(tmp_path, capacity=3, static={}, attrs=attrs)
    w.write_frame(_frame(0, 0.0, 0))
    w.write_frame(_frame(100, 0.001, 2))
    w.close()

    result = invoke("info", tmp_path)
    assert result.exit_code == 0, result.output
    out = result.output
    rows = {line.split("│")[1].strip(): line.split("│")[2].strip() for line in out.splitlines()
            if line.count("│") >= 3}
    assert rows["scenario"] == "hand-made"
    assert rows["frames"] == "2"
    assert rows["time range"].startswith("0 .. 0.001 s")
    assert rows["particles"] == "3 first, 3 last, 3 max"
    assert rows["contacts per frame"] == "min 0, mean 1.0, max 2"
    assert rows["mean coordination number (last frame)"].startswith("0.667 particle-particle")
    assert "1.000 with walls" in rows["mean coordination number (last frame)"]
    assert rows["max contact force |F| (all frames)"] == "4 N"
    assert rows["traction |F|/A range (all frames)"] == "200000 .. 300000 Pa"
    assert rows["kinetic energy (last frame)"] == "0.101 J"
    assert rows["time step dt"] == "1e-05 s" and rows["device"] == "cpu"
    assert rows["materials"] == "grain" and rows["walls"] == "1: plane:floor"


def test_info_without_results_exits_2(tmp_path: Path):
    result = invoke("info", tmp_path)
    assert result.exit_code == 2 and "error:" in result.output


def test_scenario_device_without_cuda_exits_2(tmp_path: Path):
    import warp as wp

    if wp.is_cuda_available():
        pytest.skip("this machine has CUDA")
    path = write(tmp_path, SMALL.replace("output_interval = 0.005", 'output_interval = 0.005\ndevice = "cuda"'))
    result = invoke("run", path, "--out", tmp_path / "out")
    assert result.exit_code == 2 and "simulation.device" in result.output
    assert invoke("run", path, "--out", tmp_path / "out", "--device", "cpu", "--until", "0.001",
                  "--no-vtk").exit_code == 0


# ---- results folders: one writer at a time, no silent mixing with an earlier run ------------------------------
def _child_env() -> dict[str, str]:
    import os

    src = str(Path(__file__).resolve().parents[1] / "src")
    env = dict(os.environ, COLUMNS="200")
    env["PYTHONPATH"] = src + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def _tracdem(*args, **popen):
    """``tracdem ARGS`` in a child process (Popen with ``popen``, else run with a 60 s limit)."""
    import subprocess
    import sys

    cmd = [sys.executable, "-m", "tracdem.cli", *map(str, args)]
    if popen:
        return subprocess.Popen(cmd, text=True, env=_child_env(), **popen)
    return subprocess.run(cmd, capture_output=True, text=True, timeout=60, env=_child_env())


def test_second_run_into_a_running_folder_is_refused(tmp_path: Path):
    """Two `tracdem run` into one --out: the second is refused at once (exit 2, the folder and the first run's
    pid named), and the first carries on undisturbed: its results are complete and readable."""
    import signal
    import subprocess
    import time

    from tracdem.io.results import LOCK_FILENAME, open_results, writer_holder

    first_text = SMALL.replace("end_time = 0.01", "end_time = 1.0")  # minutes: it is interrupted below
    second_text = SMALL.replace("eight spheres in a box", "the second run")
    out = tmp_path / "out"
    first = _tracdem("run", write(tmp_path, first_text, "first.toml"), "--out", out, "--no-vtk", "--device", "cpu",
                     stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        while not (writer_holder(out) and (out / "results.h5").exists()):
            assert first.poll() is None, first.communicate()
            assert time.monotonic() < deadline, "the first run did not start within 60 s"
            time.sleep(0.1)
        assert writer_holder(out)["pid"] == first.pid
        second = _tracdem("run", write(tmp_path, second_text, "second.toml"), "--out", out, "--no-vtk")
        assert second.returncode == 2, second.stdout + second.stderr
        assert f"error: {out}: another tracdem run (pid {first.pid}" in second.stderr
        assert "Traceback" not in second.stderr and "done" not in second.stdout
        assert first.poll() is None, "the first run is still running"
        assert (out / "scenario.toml").read_text() == first_text
        # Ctrl-C: the first run closes its files (exit 130). Python drops a KeyboardInterrupt that lands in a
        # weakref callback ("Exception ignored in ..."), so, like a user, press it again until the run stops
        for _ in range(30):
            first.send_signal(signal.SIGINT)
            try:
                _, err = first.communicate(timeout=2)
                break
            except subprocess.TimeoutExpired:
                continue
        assert first.returncode == 130, err
    finally:
        if first.poll() is None:
            first.kill()
            first.wait()
    assert not (out / LOCK_FILENAME).exists()
    with open_results(out) as res:
        assert len(res) >= 1 and np.all(np.diff(res.steps) > 0) and res.writer is None
        res.verify()
        assert "eight spheres in a box" in res.scenario_toml
    result = invoke("info", out)
    assert result.exit_code == 0 and "eight spheres in a box" in result.output


def test_run_into_an_earlier_run_needs_overwrite(tmp_path: Path):
    """A run into a folder holding an earlier run is refused (nothing touched); --overwrite clears the earlier
    run's outputs (its VTK frames included) and leaves other files alone."""
    import hashlib

    path = write(tmp_path, SMALL)
    out = tmp_path / "out"
    result = invoke("run", path, "--out", out, "--device", "cpu")
    assert result.exit_code == 0, result.output
    n_vtk = len(list((out / "vtk").glob("particles_*.vtu")))
    assert n_vtk >= 3
    stale = out / "vtk" / "particles_000099.vtu"  # a frame of a longer earlier run
    stale.write_text("old")
    (out / "networks").mkdir()
    (out / "networks" / "networks_00099_force.png").write_text("old")
    (out / "stats.csv").write_text("old")
    (out / "notes.txt").write_text("mine")
    digest = hashlib.sha256((out / "results.h5").read_bytes()).hexdigest()
    listing = sorted(str(p.relative_to(out)) for p in out.rglob("*"))

    result = invoke("run", write(tmp_path, SMALL.replace("end_time = 0.01", "end_time = 0.005"), "short.toml"),
                    "--out", out, "--device", "cpu")
    assert result.exit_code == 2
    assert f"error: {out}: holds the results of an earlier run" in result.output
    assert "--overwrite" in result.output and f"tracdem resume {out}" in result.output
    assert "Traceback" not in result.output
    assert sorted(str(p.relative_to(out)) for p in out.rglob("*")) == listing
    assert hashlib.sha256((out / "results.h5").read_bytes()).hexdigest() == digest

    result = invoke("run", tmp_path / "short.toml", "--out", out, "--device", "cpu", "--overwrite")
    assert result.exit_code == 0, result.output
    assert not stale.exists() and not (out / "networks").exists() and not (out / "stats.csv").exists()
    assert (out / "notes.txt").read_text() == "mine"
    assert len(list((out / "vtk").glob("particles_*.vtu"))) == 2  # t = 0, 0.005: only the new run's frames
    from tracdem.io.vtk import read_pvd

    assert len(read_pvd(out / "particles.pvd")) == 2
    from tracdem.io.results import open_results

    with open_results(out) as res:
        assert len(res) == 2 and float(res.times[-1]) == pytest.approx(0.005, abs=1e-4)

    result = invoke("resume", out, "--until", "0.01")  # resuming into the folder needs no option
    assert result.exit_code == 0, result.output
    with open_results(out) as res:
        assert float(res.times[-1]) == pytest.approx(0.01, abs=1e-4)

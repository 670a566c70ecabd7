"""Smaller defects of the command line and the readers: SVG figures as the documentation says, frames by index
and by time, the contact count at the end of the progress bar, Warp's CUDA warning on CPU machines, flag
metavars, the help text, ``py.typed``, control characters in titles, newer results formats, bow-tie polygons and
byte-order marks."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from tracdem.cli import app
from tracdem.core.frame import ContactTable, Frame, ParticleFrame
from cli_cases import SMALL

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args], env={"COLUMNS": "200"})


def _env() -> dict[str, str]:
    src = str(ROOT / "src")
    env = dict(os.environ, COLUMNS="200")
    env["PYTHONPATH"] = src + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def tracdem(*args, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "tracdem.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env=_env())


def _frame(step: int, time: float) -> Frame:
    n = 3
    particles = ParticleFrame(
        id=np.arange(n), position=np.array([[0.0, 0.007, 0.0], [0.014, 0.007, 0.0], [0.05, 0.007, 0.0]]),
        velocity=np.zeros((n, 3)), angular_velocity=np.zeros((n, 3)), orientation=np.tile([0.0, 0, 0, 1], (n, 1)),
        radius=np.full(n, 0.007), mass=np.full(n, 2e-3), material=np.zeros(n, dtype=np.int32))
    contacts = ContactTable.from_force(
        i=[0, 2], j=[1, -1], kind=[0, 1], point=[[0.007, 0.007, 0], [0.05, 0, 0]], normal=[[1.0, 0, 0], [0, -1.0, 0]],
        depth=[1e-4, 1e-4], volume=[1e-12, 1e-12], area=[1e-5, 2e-5], force=[[3.0, 0, 0], [0, -4.0, 0]])
    return Frame(step=step, time=time, particles=particles, contacts=contacts, kinetic_energy=0.0)


def hand_made(folder: Path, title: str = "hand-made", times=(0.0, 0.005, 0.01)) -> Path:
    from tracdem.io.results import ResultsWriter

    attrs = {"walls": '["plane:floor"]', "materials": '["grain"]', "scenario_toml": f'title = "{title}"\n'}
    with ResultsWriter(folder, capacity=3, static={}, attrs=attrs) as w:
        for k, t in enumerate(times):
            w.write_frame(_frame(100 * k, t))
    return folder


# ---- docs/networks.md promises .svg ----------------------------------------------------------------------------
def test_networks_writes_svg_with_the_flag_the_docs_name(tmp_path: Path):
    folder = hand_made(tmp_path / "res")
    assert "--svg" in (ROOT / "docs" / "networks.md").read_text()
    result = invoke("networks", folder, "--out", tmp_path / "png")
    assert result.exit_code == 0, result.output
    assert {p.suffix for p in (tmp_path / "png").iterdir()} == {".png", ".csv", ".graphml"}
    result = invoke("networks", folder, "--svg", "--frame", "0.005", "--out", tmp_path / "svg")
    assert result.exit_code == 0, result.output
    assert (tmp_path / "svg" / "networks_00001_force-area-traction.svg").read_text().lstrip().startswith("<?xml")
    assert (tmp_path / "svg" / "networks_00001_force-area-traction.png").is_file()


# ---- frames by index, frames by time ----------------------------------------------------------------------------
def test_frame_takes_an_index_and_at_a_time(tmp_path: Path):
    from tracdem.io.results import open_results

    with open_results(hand_made(tmp_path)) as res:
        with pytest.raises(TypeError, match=r"Results\.at\(0\.5\)"):
            res.frame(0.5)
        with pytest.raises(TypeError, match="integer"):
            res[np.float64(1.0)]
        assert res.frame(np.int64(1)).time == 0.005 and res.frame(-1).time == 0.01
        with pytest.raises(IndexError, match="3 frames"):
            res.frame(3)
        assert res.at(0.0051).time == 0.005 and res.at(0.01).time == 0.01 and res.at(0).step == 0
        assert res.index_at(0.0075) == 1  # a tie: the earlier frame
        for outside in (99.0, -0.001, float("nan")):
            with pytest.raises(ValueError, match=r"3 frames from t = 0 s to t = 0\.01 s"):
                res.at(outside)


def test_networks_frame_outside_the_run_exits_2(tmp_path: Path):
    folder = hand_made(tmp_path / "res")
    result = invoke("networks", folder, "--frame", "99", "--out", tmp_path / "nets")
    assert result.exit_code == 2
    assert "error: --frame: no frame at t = 99 s: the run has 3 frames" in result.output
    assert not (tmp_path / "nets").exists()


# ---- the progress bar's contact count at the end -----------------------------------------------------------------
def test_the_progress_bar_ends_with_the_last_frames_contacts(tmp_path: Path, monkeypatch):
    """The last report came before the final frame was computed: the bar showed the previous frame's count."""
    from types import SimpleNamespace

    from tracdem.simulation import Simulation

    def fake_run(self, until, *, progress=None, **kwargs):
        progress(SimpleNamespace(time=until, end_time=until, step=10, steps_per_second=1e4, n_particles=8,
                                 n_contacts=3))
        self.n_contacts = 11  # what computing the final frame leaves

    monkeypatch.setattr(Simulation, "run", fake_run)
    path = tmp_path / "case.toml"
    path.write_text(SMALL)
    result = invoke("run", path, "--out", tmp_path / "out", "--no-vtk")
    assert result.exit_code == 0, result.output
    assert "11 contacts" in result.output and "3 contacts" not in result.output


def test_the_last_progress_report_counts_the_last_frames_contacts(tmp_path: Path):
    """From Python: the last report to a progress callback comes after the final frame (simulation.py)."""
    from tracdem.io.results import open_results
    from tracdem.io.scenario import parse_scenario
    from tracdem.simulation import Simulation

    falling = SMALL.replace("end_time = 0.01", "end_time = 0.002").replace("output_interval = 0.005",
                                                                            "output_interval = 0.002")
    falling = falling.split("[[particles]]")[0] + textwrap.dedent("""
        [[particles]]
        material = "grain"
        radius = 0.007
        positions = [[0.015, 0.0075, 0.015]]
        velocities = [[0.0, -1.0, 0.0]]

        [[walls]]
        type = "plane"
        point = [0.0, 0.0, 0.0]
        normal = [0.0, 1.0, 0.0]
    """)  # it meets the floor within the run: frame 0 has no contact, the last frame one
    sc = parse_scenario(falling)
    sim = Simulation(sc.scene, dt=sc.run.dt, output_interval=sc.run.output_interval)
    reports = []
    sim.run(sc.run.end_time, out_dir=tmp_path / "out", output_interval=sc.run.output_interval, vtk=False,
            progress=reports.append)
    with open_results(tmp_path / "out") as res:
        counts = res.n_contacts
    assert counts[0] == 0 and counts[-1] == 1, counts
    assert reports[-1].n_contacts == counts[-1]


# ---- Warp's "no CUDA driver" warning -----------------------------------------------------------------------------
def test_run_on_a_cpu_machine_prints_no_cuda_driver_warning(tmp_path: Path):
    path = tmp_path / "case.toml"
    path.write_text(SMALL)
    proc = tracdem("run", path, "--out", tmp_path / "out", "--no-vtk", "--until", "0.005")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "NVIDIA CUDA driver" not in proc.stdout + proc.stderr


def test_warp_start_up_keeps_its_other_messages():
    """Only the driver line is dropped: whatever else the native library prints while starting comes through."""
    code = textwrap.dedent("""
        import os
        import warp as wp
        from tracdem.core.console import init_warp_quietly
        def init():
            os.write(2, b"Warp CUDA warning: Could not find or load the NVIDIA CUDA driver. GPU execution will "
                        b"not be available.\\nWarp CUDA error: something real\\n")
        wp.init = init
        init_warp_quietly()
        os.write(2, b"after\\n")
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=_env())
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.splitlines() == ["Warp CUDA error: something real", "after"]


# ---- help ------------------------------------------------------------------------------------------------------
def test_flags_show_no_bool_metavar_and_options_keep_theirs():
    for command in ("run", "info", "networks", "reproduce"):
        result = invoke(command, "--help")
        assert result.exit_code == 0, result.output
        assert "<bool>" not in result.output, result.output
    result = invoke("run", "--help")
    assert "<float>" in result.output and "--overwrite" in result.output


def test_the_top_level_help_names_spheres_and_polyhedra():
    result = invoke("--help")
    assert result.exit_code == 0
    assert "spheres and convex polyhedra" in " ".join(result.output.split())


def test_the_package_is_typed():
    import tracdem

    assert (Path(tracdem.__file__).parent / "py.typed").is_file()
    assert "py.typed" in (ROOT / "pyproject.toml").read_text()


# ---- control characters in titles -------------------------------------------------------------------------------
HOSTILE_TITLE = "A\\u001b[2J\\u001b]0;pwned\\u0007B [bold]x[/] \\u202eC"


def test_run_prints_the_title_without_its_control_characters(tmp_path: Path, monkeypatch):
    from tracdem.simulation import Simulation

    monkeypatch.setattr(Simulation, "run", lambda self, until, **kwargs: None)
    path = tmp_path / "case.toml"
    path.write_text(SMALL.replace('title = "eight spheres in a box"', f'title = "{HOSTILE_TITLE}"'))
    result = invoke("run", path, "--out", tmp_path / "out", "--no-vtk")
    assert result.exit_code == 0, result.output
    assert "\x1b" not in result.output and "\x07" not in result.output and "\u202e" not in result.output
    assert "A[2J]0;pwnedB [bold]x[/] C: 8 particles (max)" in result.output  # no markup read either


def test_info_prints_the_title_without_its_control_characters(tmp_path: Path):
    result = invoke("info", hand_made(tmp_path, title=HOSTILE_TITLE))
    assert result.exit_code == 0, result.output
    assert "\x1b" not in result.output and "A[2J]0;pwnedB [bold]x[/] C" in result.output


# ---- a results file of a newer format ---------------------------------------------------------------------------
def test_a_newer_format_version_warns_naming_both(tmp_path: Path):
    from tracdem.io.results import FORMAT_VERSION, ResultsFormatWarning, open_results

    folder = hand_made(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        open_results(folder).close()  # this version: no warning
    with h5py.File(folder / "results.h5", "r+") as f:
        f.attrs["format_version"] = FORMAT_VERSION + 1
    with pytest.warns(ResultsFormatWarning, match=f"format_version {FORMAT_VERSION + 1} .* {FORMAT_VERSION}"):
        with open_results(folder) as res:
            assert len(res) == 3
    proc = tracdem("info", folder)
    assert proc.returncode == 0, proc.stderr
    assert (f"warning: ResultsFormatWarning: {folder / 'results.h5'}: format_version {FORMAT_VERSION + 1} is newer "
            f"than the version {FORMAT_VERSION}") in proc.stderr
    assert "Traceback" not in proc.stderr


# ---- bow-tie polygons (scene/model.py) --------------------------------------------------------------------------
@pytest.mark.parametrize("vertices, words", [
    ("[[0.0, 0.0, 0.0], [0.1, 0.0, 0.1], [0.1, 0.0, 0.0], [0.0, 0.0, 0.1]]", "crosses itself"),
    ("[[0.0, 0.0, 0.0], [0.3, 0.0, 0.1], [0.3, 0.0, 0.0], [0.0, 0.0, 0.2]]", "crosses itself"),
    ("[[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.2, 0.0, 0.0]]", "collinear"),
])
def test_a_bow_tie_polygon_is_not_called_collinear(tmp_path: Path, vertices: str, words: str):
    path = tmp_path / "case.toml"
    path.write_text(SMALL + f'\n[[walls]]\ntype = "polygon"\nvertices = {vertices}\n')
    result = invoke("run", path, "--out", tmp_path / "out")
    assert result.exit_code == 2, result.output
    assert "error: walls[1].vertices:" in result.output and words in result.output


# ---- a byte-order mark ------------------------------------------------------------------------------------------
def test_a_scenario_with_a_byte_order_mark_loads(tmp_path: Path, monkeypatch):
    from tracdem.io.scenario import load_scenario, parse_scenario
    from tracdem.simulation import Simulation

    path = tmp_path / "case.toml"
    path.write_bytes(b"\xef\xbb\xbf" + SMALL.encode())
    sc = load_scenario(path)
    assert sc.title == "eight spheres in a box" and not sc.text.startswith("\ufeff")
    assert parse_scenario("\ufeff" + SMALL).title == "eight spheres in a box"
    monkeypatch.setattr(Simulation, "run", lambda self, until, **kwargs: None)
    result = invoke("run", path, "--out", tmp_path / "out", "--no-vtk")
    assert result.exit_code == 0, result.output
    assert not (tmp_path / "out" / "scenario.toml").read_bytes().startswith(b"\xef\xbb\xbf")

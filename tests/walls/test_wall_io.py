"""Mesh and moving walls through the scenario file and the command line: bad meshes exit 2 naming the file and
the fault before anything runs; a run writes the walls' force and torque series, the moving walls' ParaView
series and `tracdem info` prints the loads; a resumed run with a moving wall matches the straight run bitwise."""

from __future__ import annotations

import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from tracdem.cli import app

runner = CliRunner()
MESHES = Path(__file__).resolve().parents[2] / "scenarios" / "meshes"

CASE = """\
title = "spheres in a 10-triangle box with a sliding lid"

[simulation]
end_time = {end}
output_interval = 0.005
checkpoint_interval = 0.005
dt = 2e-5

gravity = [0.0, 0.0, -9.81]

[[materials]]
name = "grain"
density = 2000.0

[contact.particle_particle]
k_n = 5000.0
restitution = 0.5
friction_static = 0.5

[contact.particle_wall]
k_n = 5000.0
restitution = 0.5
friction_static = 0.5

[[particles]]
material = "grain"
radius = 0.003
lattice = {{ lo = [0.004, 0.004, 0.004], hi = [0.016, 0.016, 0.03], spacing = 0.0065 }}

[[walls]]
type = "mesh"
file = "{mesh}"
name = "box"

[[walls]]
type = "polygon"
name = "paddle"
vertices = [[0.002, 0.002, 0.001], [0.018, 0.002, 0.001], [0.018, 0.018, 0.001], [0.002, 0.018, 0.001]]
[walls.motion]
type = "sinusoid"
amplitude = [0.0, 0.0, 0.0005]
frequency = 50.0
"""


def _case(tmp_path: Path, end: float = 0.01, mesh: str | None = None) -> Path:
    if mesh is None:
        shutil.copy(MESHES / "box-10.stl", tmp_path / "box-10.stl")
        mesh = "box-10.stl"
    p = tmp_path / "case.toml"
    p.write_text(CASE.format(end=end, mesh=mesh))
    return p


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args], env={"COLUMNS": "200"})


@pytest.mark.parametrize("fault", ["missing", "empty", "not-stl", "nan", "zero-area", "suffix"])
def test_bad_mesh_exits_2_naming_the_file_and_the_fault(tmp_path, fault):
    name = {"suffix": "box.ply", "nan": "box.obj"}.get(fault, "box.stl")
    f = tmp_path / name
    expect = {"missing": "no such file", "empty": "empty", "not-stl": "not", "nan": "NaN", "zero-area": "zero",
              "suffix": "ply"}[fault]
    if fault == "empty":
        f.write_bytes(b"")
    elif fault == "not-stl":
        f.write_text("hello, this is no mesh\n")
    elif fault == "nan":
        f.write_text("v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n")
    elif fault == "zero-area":
        f.write_text("solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 2 0 0\n"
                     "endloop\nendfacet\nendsolid x\n")
    elif fault == "suffix":
        f.write_text("ply\n")
    path = _case(tmp_path, mesh=name)
    out = tmp_path / "out"
    result = invoke("run", path, "--out", out, "--no-vtk")
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    assert name in result.output and expect.lower() in result.output.lower(), result.output
    assert "walls[0]" in result.output
    assert not (out / "results.h5").exists()  # nothing ran


def test_run_writes_wall_loads_and_moving_wall_series(tmp_path):
    path = _case(tmp_path)
    out = tmp_path / "out"
    result = invoke("run", path, "--out", out)
    assert result.exit_code == 0, result.output
    assert "box-10.stl: 10 triangles, 8 vertices" in result.output  # the loader's report of each mesh
    with h5py.File(out / "results.h5") as h5:
        fz = h5["frames/extra/wall0_force_z"][:]
        fz1 = h5["frames/extra/wall1_force_z"][:]
        n = h5["frames/time"].shape[0]
        assert fz.shape == (n,) and np.all(np.isfinite(fz)) and np.all(np.isfinite(fz1))
    # the loads are the sums of the frame's wall contacts
    from tracdem.io.results import open_results

    with open_results(out) as res:
        c = res.contacts(len(res) - 1)
        on = c.j == -2
        assert np.isclose(c.force[on, 2].sum(), fz1[-1], rtol=1e-12, atol=1e-15)
        mesh_contacts = c.j == -1
        assert np.all(c.triangle[mesh_contacts] >= 0) and np.all(c.triangle[mesh_contacts] < 10)
        assert np.all(c.triangle[~mesh_contacts] == -1)
    walls = sorted((out / "vtk").glob("walls_*.vtu"))
    assert len(walls) == n and (out / "walls.pvd").is_file()
    result = invoke("info", out)
    assert result.exit_code == 0 and "wall" in result.output and "force, torque" in result.output


def test_resume_with_a_moving_wall_matches_the_straight_run(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    pa = _case(a, end=0.02)
    assert invoke("run", pa, "--out", a / "out", "--no-vtk").exit_code == 0
    pb = _case(b, end=0.01)
    assert invoke("run", pb, "--out", b / "out", "--no-vtk").exit_code == 0
    result = invoke("resume", b / "out", "--until", "0.02")
    assert result.exit_code == 0, result.output
    from tracdem.io.results import open_results

    with open_results(a / "out") as ra, open_results(b / "out") as rb:
        assert float(ra.times[-1]) == pytest.approx(0.02) and float(rb.times[-1]) == pytest.approx(0.02)
        pa_, pb_ = ra.particles(len(ra) - 1), rb.particles(len(rb) - 1)
        np.testing.assert_array_equal(pa_.position, pb_.position)
        np.testing.assert_array_equal(pa_.velocity, pb_.velocity)


def test_a_python_run_with_a_mesh_wall_resumes_as_the_straight_run(tmp_path):
    """A scene built in Python with a mesh from arrays: its results folder gets the scenario and the mesh (exact
    coordinates, OBJ), and a resume continues bit for bit."""
    from tracdem import ContactModel, Scene, Simulation

    def scene():
        sc = Scene()
        sc.add_material("g", density=2500.0)
        sc.particle_particle = sc.particle_wall = ContactModel(k_n=1e4, restitution=0.5, friction_static=0.4)
        v = np.array([[0, 0, 0], [0.1, 0.0, 0], [0.1, 0.013, 0.1], [0, 0.0, 0.1]], float)
        sc.add_mesh(v, triangles=[[0, 2, 1], [0, 3, 2]], curvature=1.0)
        sc.add_spheres([[0.05, 0.02, 0.05], [0.03, 0.03, 0.06]], 0.005, material="g")
        return sc

    a = Simulation(scene(), dt=1e-5)
    a.run(0.02, out_dir=tmp_path / "a", output_interval=0.01)
    b = Simulation(scene(), dt=1e-5)
    b.run(0.01, out_dir=tmp_path / "b", output_interval=0.01)
    assert (tmp_path / "b" / "walls-0.obj").is_file()
    c = Simulation.from_checkpoint(tmp_path / "b")
    c.run(0.02, out_dir=tmp_path / "b", output_interval=0.01, resume=True)
    np.testing.assert_array_equal(c.by_id("pos"), a.by_id("pos"))
    np.testing.assert_array_equal(c.by_id("vel"), a.by_id("vel"))

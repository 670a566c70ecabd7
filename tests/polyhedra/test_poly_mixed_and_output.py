"""Several shapes and sizes in one scene; polyhedra in the ParaView files and in ``tracdem info``."""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

from tracdem import ContactModel, Scene
from tracdem.io.vtk import read_vtu
from tracdem.shapes import ConvexPolyhedron
from tracdem.simulation import Simulation

RHO = 1500.0
G = 9.81


def _scene() -> tuple[Scene, list[ConvexPolyhedron]]:
    shapes = [ConvexPolyhedron.cube(0.01), ConvexPolyhedron.cuboid(0.02, 0.006, 0.012),
              ConvexPolyhedron.prism(6, 0.006, 0.008)]
    sc = Scene()
    sc.add_material("m", density=RHO)
    law = ContactModel(model="volume", k_n=5e7, k_t=2.5e7, restitution=0.2, friction_static=0.5)
    sc.set_contact("particle-particle", law)
    sc.set_contact("particle-wall", law)
    sc.add_plane((0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    # each body resting flat on the floor (their principal frames keep the axes given: the short side along y)
    sc.add_polyhedra(shapes[0], [[0.0, 0.005, 0.0]], material="m")
    sc.add_polyhedra(shapes[1], [[0.03, 0.003, 0.0]], material="m")
    # the prism's axis is its body z: turn it about x so it stands on a hexagonal face
    q = [np.sin(np.pi / 4), 0.0, 0.0, np.cos(np.pi / 4)]
    sc.add_polyhedra(shapes[2], [[-0.03, 0.004, 0.0]], material="m", orientations=[q])
    return sc, shapes


def test_several_shapes_rest_on_the_floor_with_their_weights(device):
    sc, shapes = _scene()
    sim = Simulation(sc, dt="auto", device=device)
    sim.step(int(0.3 / sim.dt))
    fr = sim.frame()
    c = fr.contacts
    assert np.all(c.j < 0) and len(c) == 3  # three floor contacts, no particle pairs
    weight = {int(i): RHO * shapes[k].volume * G for k, i in enumerate(fr.particles.id)}
    for i, f, a, kind in zip(c.i, c.force, c.area, c.kind):
        # force on the wall from the particle = its weight, downwards (static equilibrium, 0.1 %)
        assert f[1] == pytest.approx(-weight[int(i)], rel=1e-3)
        assert kind == 6  # face-wall
    # contact areas are the faces they stand on: 1 cm^2, 2 cm x 1.2 cm, a regular hexagon of circumradius 6 mm
    areas = dict(zip(c.i.tolist(), c.area.tolist()))
    assert areas[0] == pytest.approx(1e-4, rel=1e-6)
    assert areas[1] == pytest.approx(0.02 * 0.012, rel=1e-6)
    assert areas[2] == pytest.approx(1.5 * np.sqrt(3.0) * 0.006**2, rel=1e-6)


def test_polyhedra_in_paraview_files_and_info(tmp_path, device):
    from tracdem.cli import app

    sc, shapes = _scene()
    sim = Simulation(sc, dt="auto", device=device)
    sim.run(0.01, out_dir=tmp_path, output_interval=0.005)
    grid = read_vtu(tmp_path / "vtk" / "particles_000002.vtu")
    n_verts = sum(s.n_vertices for s in shapes)
    assert grid["n_cells"] == len(shapes) and grid["n_points"] == n_verts  # one closed polyhedron cell each
    # the cube's vertices are where the state says the cube is (current pose)
    fr = sim.frame()
    pts = np.asarray(grid["points"]).reshape(-1, 3)[:8]
    assert np.allclose(pts.mean(axis=0), fr.particles.position[0], atol=1e-12)
    res = CliRunner().invoke(app, ["info", str(tmp_path)], env={"COLUMNS": "200"})
    assert res.exit_code == 0, res.output
    assert "shapes" in res.output and "8 vertices" in res.output and "face-wall 3" in res.output

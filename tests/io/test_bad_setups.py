"""Set-ups that pass the schema but are wrong from the first step: refused (``ScenarioError`` naming the field) or
warned about (``InitialOverlapWarning``), the same through the Python API, a scenario file and the command line.

- a particle centre, or part of an inlet's insertion box, behind a plane wall (on its solid side): refused,
  ``particles[...].positions`` / ``inlets[k]``; polygons bound no region and are not checked;
- two initial particles at one point: refused, naming both;
- a shape larger than the contact routines take: refused, ``particles[...].shape`` / ``inlets[k].shape``;
- initial overlaps beyond 5 % of a radius (pairs, polyhedra by a separating-axis bound; plane walls): a warning
  with the count and the largest overlap.

The scene numbers particles by id over all groups; a scenario file's fields name the group and the entry
(``particles[1].positions[0]``).
"""

from __future__ import annotations

import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import tracdem
from tracdem.cli import app
from tracdem.core.errors import ScenarioError
from tracdem.io.scenario import parse_scenario
from tracdem.scene.model import InitialOverlapWarning
from tracdem.shapes import ConvexPolyhedron

R = 0.005  # sphere radius, m

HEAD = """\
[simulation]
end_time = 0.002
output_interval = 0.001

[[materials]]
name = "glass"
density = 2000.0

[contact.particle_particle]
k_n = 5000.0
restitution = 0.5

[contact.particle_wall]
k_n = 5000.0
restitution = 0.5

[[walls]]
type = "box"
lo = [0.0, 0.0, 0.0]
hi = [0.1, 0.2, 0.1]
"""

POLYHEDRON_LAWS = """
[[contact.pairs]]
shapes = ["polyhedron", "polyhedron"]
model = "volume"
k_n = 5e7

[[contact.pairs]]
shapes = ["polyhedron", "wall"]
model = "volume"
k_n = 5e7
"""


def group(positions, radius: float = R) -> str:
    rows = ", ".join(f"[{x!r}, {y!r}, {z!r}]" for x, y, z in positions)
    return f'\n[[particles]]\nmaterial = "glass"\nradius = {radius!r}\npositions = [{rows}]\n'


GOOD = [(0.02, 0.02, 0.02), (0.05, 0.02, 0.02), (0.08, 0.02, 0.02)]


def scene(*groups_of_positions, box: bool = True) -> tracdem.Scene:
    sc = tracdem.Scene()
    sc.add_material("glass", density=2000.0)
    sc.set_contact("particle-particle", tracdem.ContactModel(k_n=5000.0, restitution=0.5))
    sc.set_contact("particle-wall", tracdem.ContactModel(k_n=5000.0, restitution=0.5))
    for kinds in (("polyhedron", "polyhedron"), ("polyhedron", "wall")):
        sc.set_contact_pair(tracdem.ContactModel(model="volume", k_n=5e7, restitution=0.5), shapes=kinds)
    if box:
        sc.add_box([0, 0, 0], [0.1, 0.2, 0.1])
    for p in groups_of_positions:
        sc.add_spheres(p, R, material="glass")
    return sc


def api_error(sc: tracdem.Scene) -> ScenarioError:
    with pytest.raises(ScenarioError) as info:
        sc.validate()
    return info.value


def file_error(text: str) -> ScenarioError:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text)
    return info.value


def quiet_validate(sc: tracdem.Scene) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error", InitialOverlapWarning)
        sc.validate()


runner = CliRunner()


def cli_run(tmp_path: Path, text: str):
    path = tmp_path / "case.toml"
    path.write_text(text)
    return runner.invoke(app, ["run", str(path), "--out", str(tmp_path / "out")], env={"COLUMNS": "200"})


def assert_cli_refuses(tmp_path: Path, text: str, field: str, words: str = "") -> None:
    result = cli_run(tmp_path, text)
    assert result.exit_code == 2, result.output
    assert f"error: {field}: " in result.stderr, result.stderr
    assert words in result.stderr
    assert "Traceback" not in result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)
    assert not (tmp_path / "out").exists()  # refused before anything is written


# ---- behind a plane wall ----------------------------------------------------------------------------------------
def test_sphere_behind_a_plane_is_refused_api():
    e = api_error(scene(GOOD + [(0.05, -0.003, 0.05)]))
    assert e.field == "particles[3].positions"
    assert "particle 3 at [0.05, -0.003, 0.05] starts behind the plane wall box.y-" in str(e)
    assert "0.003 m on the solid side" in str(e)


def test_sphere_behind_a_plane_is_refused_file():
    e = file_error(HEAD + group(GOOD) + group([(0.05, 0.05, 0.05), (0.12, 0.05, 0.05)]))
    assert e.field == "particles[1].positions[1]"
    assert "particles[1].positions[1] at [0.12, 0.05, 0.05] starts behind the plane wall box.x+" in str(e)


def test_lattice_group_behind_a_plane_names_the_lattice():
    text = HEAD + group(GOOD) + ('\n[[particles]]\nmaterial = "glass"\nradius = 0.005\nlattice = '
                                 '{ lo = [0.05, 0.05, -0.05], hi = [0.08, 0.08, 0.08], spacing = 0.012 }\n')
    e = file_error(text)
    assert e.field == "particles[1].lattice"
    assert "behind the plane wall box.z-" in str(e) and "lattice site" in str(e)


def test_a_centre_behind_a_plane_counts_the_others_too():
    e = api_error(scene([(0.05, -0.01, 0.05), (0.05, 0.05, 0.05), (0.05, 0.05, 0.2)]))
    assert e.field == "particles[0].positions" and "; 1 more initial particle starts behind" in str(e)


def test_touching_and_slightly_sunk_spheres_are_not_behind():
    # a centre on the plane, or in front of it closer than the radius, is an overlap (a warning), not behind
    sc = scene([(0.05, 0.0, 0.05), (0.02, R, 0.02)])
    with pytest.warns(InitialOverlapWarning, match="1 initial particle overlaps a plane wall"):
        sc.validate()


def test_polyhedron_centroid_behind_a_plane_is_refused():
    sc = scene(GOOD)
    sc.add_polyhedra(ConvexPolyhedron.cube(0.01), [(0.05, 0.1, 0.05), (0.05, 0.1, -0.001)], material="glass")
    e = api_error(sc)
    assert e.field == "particles[4].positions" and "its centroid lies 0.001 m on the solid side" in str(e)


def test_polygon_walls_bound_nothing_and_are_not_checked():
    sc = scene([(0.05, -1.0, 0.05), (0.05, 1.0, 0.05)], box=False)
    sc.add_polygon([(0, 0, 0), (0.1, 0, 0), (0.1, 0, 0.1), (0, 0, 0.1)])
    quiet_validate(sc)


def test_inlet_behind_a_plane_is_refused_api():
    sc = scene(GOOD)
    sc.add_inlet(tracdem.Inlet(lo=(0.05, 0.15, 0.02), hi=(0.15, 0.19, 0.08), rate=100.0, total=10, radius=R,
                               material="glass"))
    e = api_error(sc)
    assert e.field == "inlets[0]"
    assert "part of the insertion box lies behind the plane wall box.x+" in str(e) and "0.045 m" in str(e)


INLET = """
[[inlets]]
lo = {lo}
hi = [0.09, 0.19, 0.09]
rate = 100.0
total = 10
radius = 0.005
material = "glass"
"""


def test_inlet_behind_a_plane_is_refused_file():
    e = file_error(HEAD + group(GOOD) + INLET.format(lo="[0.01, 0.15, 0.01]")
                   + INLET.format(lo="[-0.02, 0.15, 0.01]"))
    assert e.field == "inlets[1]" and "behind the plane wall box.x-" in str(e)


def test_inlet_inside_and_an_empty_inlet_pass():
    quiet_validate(parse_scenario(HEAD + group(GOOD) + INLET.format(lo="[0.0, 0.15, 0.0]")).scene)
    text = HEAD + group(GOOD) + INLET.format(lo="[-0.5, 0.15, 0.01]").replace("total = 10", "total = 0")
    quiet_validate(parse_scenario(text).scene)


# ---- coincident particles ---------------------------------------------------------------------------------------
def test_coincident_spheres_are_refused_naming_both_api():
    e = api_error(scene(GOOD, [(0.05, 0.1, 0.05), (0.05, 0.02, 0.02)]))
    assert e.field == "particles[4].positions"
    assert "particle 4 at [0.05, 0.02, 0.02] coincides with particle 1" in str(e)


def test_coincident_spheres_are_refused_naming_both_file():
    e = file_error(HEAD + group(GOOD) + group([(0.05, 0.1, 0.05), (0.08, 0.02, 0.02 + 1e-15)]))
    assert e.field == "particles[1].positions[1]"
    assert "particles[1].positions[1] at [0.08, 0.02, 0.02] coincides with particles[0].positions[2]" in str(e)


def test_close_but_distinct_centres_are_not_coincident():
    sc = scene([(0.05, 0.05, 0.05), (0.05, 0.05, 0.05 + 1e-6)])
    with pytest.warns(InitialOverlapWarning):  # they overlap by almost a diameter: a warning, not an error
        sc.validate()


def test_coincidence_in_a_large_scene_is_found_quickly():
    g = 2 * R * np.arange(50)  # 125,000 spheres in touching contact (no overlap), no walls
    big = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    sc = scene(big, [big[1234]], box=False)
    t = time.perf_counter()
    e = api_error(sc)
    assert time.perf_counter() - t < 5.0
    assert e.field == f"particles[{len(big)}].positions" and "coincides with particle 1234" in str(e)


# ---- shapes the contact routines cannot take --------------------------------------------------------------------
def test_shape_larger_than_the_contact_routines_is_refused():
    rng = np.random.default_rng(0)
    p = rng.normal(size=(200, 3))
    ball = ConvexPolyhedron.from_vertices(0.005 * p / np.linalg.norm(p, axis=1, keepdims=True))
    sc = scene(GOOD)
    sc.add_polyhedra(ball, [(0.05, 0.1, 0.05)], material="glass")
    e = api_error(sc)
    assert e.field == "particles[3].shape"
    assert "200 vertices" in str(e) and "at most 64 vertices and 64 faces" in str(e)


def test_shape_larger_than_the_contact_routines_is_refused_file_and_cli(tmp_path: Path):
    rng = np.random.default_rng(0)
    p = rng.normal(size=(100, 3))
    p = 0.005 * p / np.linalg.norm(p, axis=1, keepdims=True)
    (tmp_path / "ball.obj").write_text("".join(f"v {x:.17g} {y:.17g} {z:.17g}\n" for x, y, z in p))
    text = (HEAD + POLYHEDRON_LAWS + '\n[[shapes]]\nname = "ball"\ntype = "file"\npath = "ball.obj"\n'
            + INLET.format(lo="[0.01, 0.15, 0.01]").replace("radius = 0.005", 'shape = "ball"'))
    (tmp_path / "case.toml").write_text(text)
    with pytest.raises(ScenarioError) as info:
        tracdem.load_scenario(tmp_path / "case.toml")
    assert info.value.field == "inlets[0].shape" and "100 vertices" in str(info.value)
    assert_cli_refuses(tmp_path, text, "inlets[0].shape", "100 vertices")


# ---- initial overlaps: a warning --------------------------------------------------------------------------------
def test_overlapping_spheres_warn_with_the_count_and_the_largest():
    sc = scene(GOOD + [(0.05, 0.02, 0.029), (0.08, 0.02, 0.0295), (0.02, 0.1, 0.02), (0.02, 0.1097, 0.02)])
    with pytest.warns(InitialOverlapWarning) as rec:
        sc.validate()
    text = str(rec[0].message)
    assert "3 pairs of initial particles overlap by more than 5% of the smaller radius" in text
    assert "the largest by 20%: particles 1 and 3" in text
    assert "place them apart" in text and "olyhedra" not in text


def test_overlaps_up_to_five_percent_and_touching_lattices_are_quiet():
    sc = scene(GOOD + [(0.05, 0.02, 0.02 + 2 * R - 0.04 * R)])
    quiet_validate(sc)
    g = np.arange(0.005, 0.096, 2 * R)
    quiet_validate(scene(np.stack(np.meshgrid(g, g, g), -1).reshape(-1, 3)))


def test_polyhedra_resting_face_on_face_are_quiet_and_overlapping_ones_warn():
    cube = ConvexPolyhedron.cube(0.01)
    sc = scene()
    sc.add_polyhedra(cube, [(0.05, 0.005, 0.05), (0.0525, 0.015, 0.05)], material="glass")  # a stack on the floor
    quiet_validate(sc)  # bounding spheres overlap by 80 % of r_b: the face normals see the faces just touch
    sc.add_polyhedra(cube, [(0.059, 0.005, 0.05)], material="glass")
    sc.add_spheres([(0.05, 0.0155, 0.0595)], R, material="glass")  # 1 mm into the upper cube's side
    with pytest.warns(InitialOverlapWarning) as rec:
        sc.validate()
    text = str(rec[0].message)
    assert "2 pairs of initial particles overlap" in text
    assert "separating-axis bound over their face normals" in text and "bounding radius" in text


def test_polyhedron_sunk_into_the_floor_warns_by_its_deepest_vertex():
    sc = scene()
    cube = ConvexPolyhedron.cube(0.01)
    sc.add_polyhedra(cube, [(0.05, 0.005, 0.05)], material="glass")  # resting: quiet
    quiet_validate(sc)
    sc.add_polyhedra(cube, [(0.02, 0.004, 0.02)], material="glass")  # 1 mm deep: 1 / 8.66 = 12 % of r_b
    with pytest.warns(InitialOverlapWarning, match=r"overlaps a plane wall by more than 5% of its radius "
                                                   r"\(the largest by 12%: particle 1"):
        sc.validate()


def test_a_dense_heap_is_estimated_not_listed():
    pts = np.random.default_rng(0).uniform(0.04, 0.06, (20_000, 3))  # 20,000 spheres of 1 cm in a 2 cm cube
    sc = scene(pts + [0.0, 0.05, 0.0])
    t = time.perf_counter()
    with pytest.warns(InitialOverlapWarning, match=r"about [\d,]+ pairs of initial particles lie closer than 1.95 "
                                                   r"times the largest radius"):
        sc.validate()
    assert time.perf_counter() - t < 10.0


def test_a_checked_scene_is_not_checked_again_until_it_changes():
    sc = scene(GOOD + [(0.05, 0.02, 0.028)])
    with pytest.warns(InitialOverlapWarning):
        sc.validate()
    quiet_validate(sc)  # unchanged: Simulation's validate after the loader's says nothing new
    sc.positions[3] = (0.05, 0.02, 0.02)  # now on top of particle 1
    e = api_error(sc)
    assert e.field == "particles[3].positions" and "coincides with particle 1" in str(e)


def test_simulation_refuses_a_bad_setup():
    from tracdem.simulation import Simulation

    with pytest.raises(ScenarioError) as info:
        Simulation(scene(GOOD + [(0.05, 0.25, 0.15)]), dt=1e-5)
    assert info.value.field == "particles[3].positions" and "behind the plane wall box.z+" in str(info.value)


def test_overlap_warning_from_a_scenario_file():
    text = HEAD + group(GOOD + [(0.05, 0.02, 0.028)])
    with pytest.warns(InitialOverlapWarning, match="1 pair of initial particles overlaps by more than 5%"):
        parse_scenario(text)


def test_the_command_line_shows_the_overlap_warning(tmp_path: Path):
    import os

    path = tmp_path / "case.toml"
    path.write_text(HEAD.replace("end_time = 0.002", "end_time = 0.0002").replace(
        "output_interval = 0.001", "output_interval = 0.0001") + group(GOOD + [(0.05, 0.02, 0.028)]))
    env = dict(os.environ, COLUMNS="200")
    src = str(Path(__file__).resolve().parents[2] / "src")
    env["PYTHONPATH"] = src + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    done = subprocess.run([sys.executable, "-m", "tracdem.cli", "run", str(path), "--out", str(tmp_path / "out"),
                           "--no-vtk"], capture_output=True, text=True, timeout=300, env=env)
    assert done.returncode == 0, done.stderr
    assert done.stderr.count("InitialOverlapWarning: initial overlaps: 1 pair of initial particles") == 1, \
        done.stderr
    assert "Traceback" not in done.stderr


# ---- through the command line: exit 2, the field, no traceback --------------------------------------------------
@pytest.mark.parametrize("extra, field, words", [
    (group(GOOD) + group([(0.05, 0.05, 0.05), (0.05, -0.01, 0.05)]), "particles[1].positions[1]",
     "starts behind the plane wall box.y-"),
    (group(GOOD) + group([(0.02, 0.02, 0.02)]), "particles[1].positions[0]",
     "coincides with particles[0].positions[0]"),
    (group(GOOD) + INLET.format(lo="[0.01, -0.05, 0.01]"), "inlets[0]", "behind the plane wall box.y-"),
], ids=["behind", "coincident", "inlet"])
def test_cli_refuses_bad_setups(tmp_path: Path, extra: str, field: str, words: str):
    assert_cli_refuses(tmp_path, HEAD + extra, field, words)


def test_shipped_scenarios_pass_quietly():
    root = Path(__file__).resolve().parents[2] / "scenarios"
    for path in sorted(root.glob("*.toml")):
        if path.name.endswith(".sweep.toml"):
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("error", InitialOverlapWarning)
            tracdem.load_scenario(path)


def test_a_polygon_wall_too_large_for_the_polyhedra_prism_is_refused():
    """Polyhedra meet a polygon wall through the prism over it: a polygon of more than 32 vertices would not fit
    the contact routines (a traceback in pack_shapes before); spheres take any polygon."""
    import math

    from tracdem import ContactModel, Scene
    from tracdem.core.errors import ScenarioError
    from tracdem.shapes.polyhedron import ConvexPolyhedron

    ring = [(0.1 * math.cos(2 * math.pi * a / 40), 0.0, 0.1 * math.sin(2 * math.pi * a / 40)) for a in range(40)]
    sc = Scene()
    sc.add_material("stone", density=2000.0)
    law = ContactModel(model="volume", k_n=5e7, restitution=0.5)
    sc.set_contact("particle-particle", law)
    sc.set_contact("particle-wall", law)
    sc.add_polygon(ring[::-1])
    sc.add_polyhedra(ConvexPolyhedron.cube(0.01), [[0.0, 0.02, 0.0]], material="stone")
    with pytest.raises(ScenarioError) as e:
        sc.validate()
    assert e.value.field == "walls[0].vertices" and "at most 32 vertices" in str(e.value)

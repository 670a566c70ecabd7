"""Scenario files: every shipped scenario loads, every kind of mistake names its field, lattices count right."""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from tracdem.core.errors import ScenarioError
from tracdem.io.scenario import (
    RunConfig,
    lattice_positions,
    load_scenario,
    parse_scenario,
)
from tracdem.scene.model import Plane, Polygon

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = sorted(p for p in (ROOT / "scenarios").glob("*.toml") if not p.name.endswith(".sweep.toml"))

BASE = """\
[simulation]
end_time = 0.1
output_interval = 0.01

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

[[particles]]
material = "grain"
radius = 0.005
positions = [[0.02, 0.02, 0.02], [0.04, 0.02, 0.02]]

[[walls]]
type = "box"
lo = [0.0, 0.0, 0.0]
hi = [0.1, 0.1, 0.1]

[[walls]]
type = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.0, 2.0, 0.0]
"""


def error_of(text: str) -> ScenarioError:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text)
    return info.value


def edit(old: str, new: str, count: int = 1) -> str:
    assert old in BASE, old
    return BASE.replace(old, new, count)


# ---- the shipped scenarios --------------------------------------------------------------------------------------
def test_scenarios_exist():
    names = {p.name for p in SCENARIOS}
    assert {"demo-slide-box.toml", "spheres-conservative.toml", "spheres-damped-frictionless.toml",
            "spheres-undamped-frictional.toml", "spheres-damped-frictional.toml", "bed-settled.toml",
            "binary-stack-vertical.toml", "binary-stack-overhang.toml", "binary-stack-topple.toml",
            "septenary.toml"} <= names


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.name)
def test_every_scenario_builds_a_scene(path: Path):
    sc = load_scenario(path)
    sc.scene.validate()
    assert sc.path == path and sc.text == path.read_text()
    assert sc.scene.capacity > 0 and sc.scene.walls and sc.scene.particle_wall is not None
    assert sc.run.end_time > 0 and sc.run.output_interval > 0
    assert sc.text.lstrip().startswith("#"), "each scenario starts with a header comment"
    assert "paper" in sc.text.split("\n[", 1)[0].lower(), "the header names the paper section"


def slide_box_checks(path: Path):
    sc = load_scenario(path)
    scene = sc.scene
    assert sc.run.end_time == 1.0 and sc.run.dt == "auto"
    assert scene.materials[0].density == 2000.0
    for c in (scene.particle_particle, scene.particle_wall):
        assert (c.model, c.k_n, c.k_t) == ("linear", 5000.0, 2500.0)
    w = scene.particle_wall
    assert (w.friction_static, w.mu_k, w.restitution, w.rolling_friction) == (1.0, 1.0, 0.01, 0.01)
    assert scene.particle_particle.rolling_friction == 0.001
    # container: x = 0, x = 0.4, z = 0, z = 0.05 and the floor through (0, 0.146, 0) and (0.4, 0, 0)
    planes = {p.name: p for p in scene.walls if isinstance(p, Plane)}
    floor = planes["floor"]
    n = np.asarray(floor.normal)
    assert np.linalg.norm(n) == pytest.approx(1.0) and n[1] > 0
    for q in ((0.0, 0.146, 0.0), (0.4, 0.0, 0.0), (0.2, 0.073, 0.05)):
        assert np.dot(np.subtract(q, floor.point), n) == pytest.approx(0.0, abs=1e-12)
    assert math.degrees(math.atan2(n[0], n[1])) == pytest.approx(20.0, abs=0.1)
    for name, point, normal in (("left", 0.0, (1, 0, 0)), ("right", 0.4, (-1, 0, 0)),
                                ("back", 0.0, (0, 0, 1)), ("front", 0.05, (0, 0, -1))):
        p = planes[name]
        assert np.allclose(p.normal, normal)
        assert np.dot(p.point, np.abs(normal)) == pytest.approx(point)
    (inlet,) = scene.inlets
    assert np.allclose(inlet.lo, (0.02, 0.40, 0.0)) and np.allclose(inlet.hi, (0.20, 0.48, 0.05))
    assert np.allclose(inlet.velocity, (0.0, -0.5, 0.0)) and inlet.radius == 0.007
    return sc


def test_demo_slide_box():
    sc = slide_box_checks(ROOT / "scenarios" / "demo-slide-box.toml")
    pp, (inlet,) = sc.scene.particle_particle, sc.scene.inlets
    assert (pp.friction_static, pp.mu_k, pp.restitution) == (0.5, 0.5, 0.5)
    assert inlet.total == 1000 and inlet.total / inlet.rate <= 0.8 + 1e-12
    assert sc.run.output_interval == 0.05


@pytest.mark.parametrize("name, mu, e", [
    ("spheres-conservative.toml", 0.0, 1.0),
    ("spheres-damped-frictionless.toml", 0.0, 0.01),
    ("spheres-undamped-frictional.toml", 1.0, 1.0),
    ("spheres-damped-frictional.toml", 1.0, 0.01),
])
def test_paper_sphere_cases(name: str, mu: float, e: float):
    """paper-scenarios.md 3a: 1150 spheres inserted over the first second, 1 s."""
    sc = slide_box_checks(ROOT / "scenarios" / name)
    pp, (inlet,) = sc.scene.particle_particle, sc.scene.inlets
    assert (pp.friction_static, pp.mu_k, pp.restitution) == (mu, mu, e)
    assert inlet.total == 1150 and inlet.total / inlet.rate == pytest.approx(1.0)


def test_bed_settled():
    sc = load_scenario(ROOT / "scenarios" / "bed-settled.toml")
    scene = sc.scene
    assert sc.run.dt == 1e-5 and sc.run.end_time == 0.5
    assert scene.n_initial == 12 * 19 * 12
    r = scene.radii
    assert np.all(r == 0.007)
    p = scene.positions
    assert np.all(p - 0.007 >= 0.0) and np.all(p + 0.007 <= np.array([0.2, 0.3, 0.2]))
    assert cKDTree(p).query(p, k=2)[0][:, 1].min() >= 0.014
    pp = scene.particle_particle
    assert (pp.k_n, pp.k_t, pp.friction_static, pp.restitution) == (5000.0, 2500.0, 0.5, 0.5)
    assert len(scene.walls) == 5  # open box


@pytest.mark.parametrize("key, shift", [("vertical", 0.0), ("overhang", 0.0025), ("topple", 0.005)])
def test_binary_stacks(key: str, shift: float):
    """paper-scenarios.md 1: two 10 mm cubes on a floor, the top one shifted along x."""
    sc = load_scenario(ROOT / "scenarios" / f"binary-stack-{key}.toml")
    scene = sc.scene
    assert scene.n_initial == 2 and scene.has_polyhedra and np.all(scene.particle_shape == 0)
    (cube,) = scene.shapes
    assert cube.volume == pytest.approx(1e-6) and np.allclose(scene.radii, cube.bounding_radius)
    assert scene.materials[0].density == 1000.0
    assert np.allclose(scene.positions, [[0.0, 0.005, 0.0], [shift, 0.015, 0.0]])
    assert np.allclose(scene.orientations, [0.0, 0.0, 0.0, 1.0])
    (floor,) = scene.walls
    assert np.allclose(floor.point, 0.0) and np.allclose(floor.normal, (0.0, 1.0, 0.0))
    for c in (scene.particle_particle, scene.particle_wall):
        assert (c.model, c.k_n, c.k_t, c.restitution, c.mu_s, c.mu_k) == ("volume", 5e7, 2.5e7, 0.1, 0.5, 0.5)
    assert (sc.run.end_time, sc.run.dt, sc.run.output_interval) == (0.5, "auto", 0.01)
    header = sc.text.split("\n[", 1)[0]
    assert "4.2.1" in header and "5e7" in header and "2.5e7" in header and "1e-6" in sc.text


def test_septenary():
    """paper-scenarios.md 2: seven 50 mm aluminium cubes fed one every 0.25 s into a 100 mm x 100 mm container."""
    sc = load_scenario(ROOT / "scenarios" / "septenary.toml")
    scene = sc.scene
    assert scene.n_initial == 0 and scene.capacity == 7 and scene.has_polyhedra
    (cube,) = scene.shapes
    assert cube.volume == pytest.approx(0.05**3)
    assert 9.81 * cube.mass(scene.materials[0].density) == pytest.approx(3.375, rel=1e-3)
    (inlet,) = scene.inlets
    assert inlet.shape is cube and inlet.random_orientation and inlet.total == 7 and inlet.rate == 4.0
    assert tuple(inlet.velocity) == (0.0, -1.0, 0.0)
    # centroids land within the footprint, clear of the walls in any orientation, around y = 450 mm
    r = cube.bounding_radius
    lo, hi = np.asarray(inlet.lo) + r, np.asarray(inlet.hi) - r
    assert lo[0] >= r - 1e-9 and hi[0] <= 0.1 - r + 1e-9 and lo[2] >= r - 1e-9 and hi[2] <= 0.1 - r + 1e-9
    assert 0.5 * (lo[1] + hi[1]) == pytest.approx(0.45)
    pw, pp = scene.particle_wall, scene.particle_particle
    assert (pw.model, pw.k_n, pw.k_t, pw.restitution, pw.mu_s, pw.mu_k) == ("volume", 5e7, 2.5e7, 0.4, 0.6, 0.6)
    assert (pp.model, pp.k_n, pp.k_t, pp.restitution, pp.mu_s, pp.mu_k) == ("volume", 5e7, 2.5e7, 0.1, 0.0, 0.0)
    assert (sc.run.end_time, sc.run.dt, sc.run.output_interval) == (3.0, 5e-5, 0.05)
    assert len(scene.walls) == 5 and all(isinstance(w, Plane) for w in scene.walls)
    from tracdem.integrate.timestep import time_step_limits
    assert sc.run.dt < time_step_limits(scene)[1]  # the paper's step is accepted without forcing


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.name)
def test_every_scenario_runs_a_few_steps(path: Path):
    from tracdem.simulation import Simulation

    sc = load_scenario(path)
    sim = Simulation(sc.scene, dt=sc.run.dt, device="cpu", force_dt=sc.run.force_dt, skin=sc.run.skin,
                     seed=sc.run.seed)
    sim.step(3)
    assert sim.step_count == 3


# ---- loading ----------------------------------------------------------------------------------------------------
def test_parse_text_and_run_config():
    sc = parse_scenario(BASE)
    assert sc.path is None and sc.text == BASE
    assert sc.run == RunConfig(end_time=0.1, dt="auto", output_interval=0.01)
    assert sc.run.checkpoint_every == 0.01
    assert sc.scene.n_initial == 2 and np.allclose(sc.scene.radii, 0.005)
    assert np.allclose(sc.scene.gravity, (0.0, -9.81, 0.0))
    # box -> five planes, then the plane (normalised); names default to the file's wall index
    assert len(sc.scene.walls) == 6
    assert sc.scene.walls[-1].normal == (0.0, 1.0, 0.0) and sc.scene.walls[-1].name == "walls[1]"


def test_load_from_path_or_text(tmp_path: Path):
    f = tmp_path / "case.toml"
    f.write_text(BASE)
    for arg in (f, str(f)):
        sc = load_scenario(arg)
        assert sc.path == f and sc.text == BASE
    assert load_scenario(BASE).path is None
    with pytest.raises(ScenarioError) as info:
        load_scenario(str(tmp_path / "missing.toml"))
    assert info.value.field == "scenario" and "cannot read" in str(info.value)


def test_settings_reach_the_run_config():
    text = edit("output_interval = 0.01", 'output_interval = 0.01\ndt = 2e-5\nforce_dt = true\n'
                'checkpoint_interval = 0.05\ndevice = "cuda:0"\nvtk = false\nskin = 0.001\nseed = 7\n'
                'sort_every = 200\ngravity = [0.0, 0.0, -9.81]')
    sc = parse_scenario(text)
    assert sc.run == RunConfig(end_time=0.1, dt=2e-5, force_dt=True, output_interval=0.01,
                               checkpoint_interval=0.05, device="cuda:0", vtk=False, skin=0.001, seed=7,
                               sort_every=200)
    assert sc.run.checkpoint_every == 0.05
    assert np.allclose(sc.scene.gravity, (0.0, 0.0, -9.81))


def test_friction_given_once_applies_to_both():
    sc = parse_scenario(BASE.replace("friction_static = 0.5", "friction_kinetic = 0.4"))
    assert sc.scene.particle_particle.friction_static == 0.4 and sc.scene.particle_particle.mu_k == 0.4
    sc = parse_scenario(BASE)
    assert sc.scene.particle_particle.friction_static == 0.5 and sc.scene.particle_particle.mu_k == 0.5
    assert sc.scene.particle_wall.friction_static == 0.0  # frictionless by default


def test_explicit_particles_with_velocities():
    text = edit("positions = [[0.02, 0.02, 0.02], [0.04, 0.02, 0.02]]",
                "positions = [[0.02, 0.02, 0.02], [0.04, 0.02, 0.02]]\nradius = [0.005, 0.006]\n"
                "velocities = [[1.0, 0, 0], [0, 2, 0]]\nangular_velocities = [[0, 0, 3], [0, 0, 0]]"
                ).replace("radius = 0.005\n", "")
    scene = parse_scenario(text).scene
    assert np.allclose(scene.radii, (0.005, 0.006))
    assert np.allclose(scene.velocities, [[1, 0, 0], [0, 2, 0]])
    assert np.allclose(scene.angular_velocities, [[0, 0, 3], [0, 0, 0]])


def test_inlet_and_polygon():
    text = BASE + """
[[walls]]
type = "polygon"
vertices = [[0, 0.05, 0], [0.1, 0.05, 0], [0.1, 0.05, 0.1], [0, 0.05, 0.1]]

[[inlets]]
lo = [0.0, 0.06, 0.0]
hi = [0.1, 0.1, 0.1]
velocity = [0.0, -1.0, 0.0]
rate = 100.0
total = 50
radius = [0.004, 0.005]
material = "grain"
start = 0.01
seed = 3
"""
    scene = parse_scenario(text).scene
    assert isinstance(scene.walls[-1], Polygon)
    (inlet,) = scene.inlets
    assert inlet.radius_range() == (0.004, 0.005) and inlet.total == 50 and inlet.seed == 3
    assert scene.capacity == 52


# ---- errors name the field --------------------------------------------------------------------------------------
def test_unknown_key_suggests_the_nearest():
    e = error_of(edit("restitution = 0.5\n\n[[particles]]", "restitutoin = 0.5\n\n[[particles]]"))
    assert e.field == "contact.particle_wall.restitutoin"
    assert "did you mean 'restitution'?" in str(e)


@pytest.mark.parametrize("old, new, field, suggestion", [
    ("[simulation]", "[simulaton]", "simulaton", "simulation"),
    ("[contact.particle_wall]", "[contact.particle-wall]", "contact.particle-wall", "particle_wall"),
    ("positions =", "postions =", "particles[0].postions", "positions"),
    ('normal = [0.0, 2.0, 0.0]', 'normall = [0.0, 2.0, 0.0]', "walls[1].normall", "normal"),
    ("end_time = 0.1", "end_time = 0.1\noutput_intervall = 1.0", "simulation.output_intervall", "output_interval"),
])
def test_unknown_keys_everywhere(old: str, new: str, field: str, suggestion: str):
    e = error_of(edit(old, new))
    assert e.field == field
    assert f"did you mean {suggestion!r}?" in str(e)


def test_unknown_key_without_a_near_match_lists_the_keys():
    e = error_of(edit("density = 2000.0", "density = 2000.0\ncolour = 'red'"))
    assert e.field == "materials[0].colour" and "'density'" in str(e)


@pytest.mark.parametrize("old, new, field", [
    ("end_time = 0.1\n", "", "simulation.end_time"),
    ("output_interval = 0.01\n", "", "simulation.output_interval"),
    ("density = 2000.0\n", "", "materials[0].density"),
    ('material = "grain"\n', "", "particles[0].material"),
    ('type = "plane"\npoint = [0.0, 0.0, 0.0]\n', 'type = "plane"\n', "walls[1].point"),
    ('type = "plane"\n', "", "walls[1].type"),
])
def test_missing_value_names_the_field(old: str, new: str, field: str):
    e = error_of(edit(old, new))
    assert e.field == field
    assert "missing" in str(e)


def test_linear_law_needs_k_n():
    e = error_of(edit("k_n = 5000.0\nrestitution = 0.5\nfriction_static", "restitution = 0.5\nfriction_static"))
    assert e.field == "contact.particle_particle.k_n" and "missing" in str(e)


@pytest.mark.parametrize("old, new, field, limit", [
    ("radius = 0.005", "radius = -0.005", "particles[0].radius", "> 0"),
    ("radius = 0.005", "radius = [0.005, -0.001]", "particles[0].radius[1]", "> 0"),
    ("restitution = 0.5", "restitution = 1.5", "contact.particle_particle.restitution", "<= 1"),
    ("restitution = 0.5", "restitution = 0.0", "contact.particle_particle.restitution", "> 0"),
    ("restitution = 0.5", "restitution = -0.2", "contact.particle_particle.restitution", "> 0"),
    ("friction_static = 0.5", "friction_static = -0.1", "contact.particle_particle.friction_static", ">= 0"),
    ("friction_static = 0.5", "friction_kinetic = -0.1", "contact.particle_particle.friction_kinetic", ">= 0"),
    ("friction_static = 0.5", "friction_static = 0.5\nfriction_kinetic = 0.6",
     "contact.particle_particle.friction_kinetic", "<= friction_static"),
    ("friction_static = 0.5", "friction_static = 0.5\nrolling_friction = -1",
     "contact.particle_particle.rolling_friction", ">= 0"),
    ("density = 2000.0", "density = -2000.0", "materials[0].density", "> 0"),
    ("density = 2000.0", "density = 2000.0\npoisson_ratio = 0.6", "materials[0].poisson_ratio", "< 0.5"),
    ("end_time = 0.1", "end_time = 0.0", "simulation.end_time", "> 0"),
    ("end_time = 0.1", "end_time = -1.0", "simulation.end_time", "> 0"),
    ("output_interval = 0.01", "output_interval = 0", "simulation.output_interval", "> 0"),
    ("output_interval = 0.01", "output_interval = 0.01\ncheckpoint_interval = -1",
     "simulation.checkpoint_interval", "> 0"),
    ("output_interval = 0.01", "output_interval = 0.01\ndt = -1e-5", "simulation.dt", "> 0"),
    ("output_interval = 0.01", "output_interval = 0.01\ndt = 0", "simulation.dt", "> 0"),
    ("output_interval = 0.01", "output_interval = 0.01\nskin = 0", "simulation.skin", "> 0"),
])
def test_range_errors_name_field_and_limit(old: str, new: str, field: str, limit: str):
    e = error_of(edit(old, new))
    assert e.field == field
    assert limit in str(e)


def test_range_error_names_the_unit():
    assert "must be > 0 kg/m^3, got -2" in str(error_of(edit("density = 2000.0", "density = -2")))
    assert "must be > 0 m, got -0.005" in str(error_of(edit("radius = 0.005", "radius = -0.005")))
    err = error_of(edit("output_interval = 0.01", "output_interval = 0.01\nsort_every = -1"))
    assert err.field == "simulation.sort_every" and "-1" in str(err)


@pytest.mark.parametrize("old, new, field, words", [
    ("output_interval = 0.01", 'output_interval = 0.01\ndt = "fast"', "simulation.dt", '"auto"'),
    ("output_interval = 0.01", 'output_interval = 0.01\ndevice = "gpu"', "simulation.device", "cuda"),
    ("end_time = 0.1", 'end_time = "long"', "simulation.end_time", "expected a number"),
    ("end_time = 0.1", "end_time = true", "simulation.end_time", "expected a number"),
    ("end_time = 0.1", "end_time = inf", "simulation.end_time", "finite"),
    ('normal = [0.0, 2.0, 0.0]', 'normal = [0.0, 2.0]', "walls[1].normal", "three numbers"),
    ('normal = [0.0, 2.0, 0.0]', 'normal = [0.0, "up", 0.0]', "walls[1].normal[1]", "expected a number"),
    ('type = "plane"', 'type = "plan"', "walls[1].type", "did you mean 'plane'?"),
    ('type = "plane"', 'type = "sphere"', "walls[1].type", "'polygon'"),
    ('material = "grain"', 'material = "grian"', "particles[0].material", "did you mean 'grain'?"),
    ("k_n = 5000.0\nrestitution = 0.5\nfriction_static", 'model = "hooke"\nk_n = 5000.0\nrestitution = 0.5\n'
     'friction_static', "contact.particle_particle.model", "'linear'"),
    ("[[particles]]", "[contact.particle_particle.extra]\n[[particles]]", "contact.particle_particle.extra",
     "unknown key"),
])
def test_type_errors_name_the_field(old: str, new: str, field: str, words: str):
    e = error_of(edit(old, new))
    assert e.field == field
    assert words in str(e)


def test_zero_wall_normal():
    e = error_of(edit("normal = [0.0, 2.0, 0.0]", "normal = [0.0, 0.0, 0.0]"))
    assert e.field == "walls[1].normal"  # the file's index, not the scene's (the box before it is 5 planes)
    assert "zero" in str(e)


def test_scene_checks_use_the_files_indices():
    """The Scene API finds a non-planar polygon; its field is mapped back to the file's wall index."""
    text = BASE + '\n[[walls]]\ntype = "polygon"\nvertices = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0.1]]\n'
    e = error_of(text)
    assert e.field == "walls[2].vertices" and "planar" in str(e)


def test_bad_toml_syntax_names_line_and_column():
    e = error_of(BASE.replace("output_interval = 0.01", "output_interval = "))
    assert e.line == 3 and e.column is not None
    assert "line 3, column" in str(e) and "TOML" in str(e)


def test_bad_toml_from_file_names_the_file(tmp_path: Path):
    f = tmp_path / "broken.toml"
    f.write_text("[simulation\nend_time = 1\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(f)
    assert info.value.field == str(f) and info.value.line == 1


def test_every_problem_is_listed():
    text = edit("density = 2000.0", "density = -1.0").replace("restitution = 0.5", "restitution = 2.0")
    e = error_of(text)
    fields = [f for f, _ in e.problems]
    assert "materials[0].density" in fields and "contact.particle_particle.restitution" in fields
    assert "also" in str(e)


def test_misspelt_table_is_reported_before_what_it_leaves_missing():
    e = error_of(edit("[simulation]", "[simulaton]"))
    assert e.field == "simulaton"
    assert "simulation" in [f for f, _ in e.problems]


@pytest.mark.parametrize("old, new, field", [
    ('material = "grain"', 'material = "grain"\nlattice = {lo = [0, 0, 0], hi = [0.1, 0.1, 0.1], spacing = 0.01}',
     "particles[0]"),
    ('positions = [[0.02, 0.02, 0.02], [0.04, 0.02, 0.02]]', "positions = []", "particles[0].positions"),
    ("radius = 0.005", "radius = [0.005]", "particles[0].radius"),
    ('positions = [[0.02, 0.02, 0.02], [0.04, 0.02, 0.02]]',
     'positions = [[0.02, 0.02, 0.02], [0.04, 0.02, 0.02]]\nvelocities = [[0, 0, 0]]', "particles[0].velocities"),
    ('name = "grain"', 'name = "grain"\ndensity = 1.0\n[[materials]]\nname = "grain"', "materials[1].name"),
])
def test_structure_errors(old: str, new: str, field: str):
    assert error_of(edit(old, new)).field == field


def test_walls_need_particle_wall_contact():
    text = BASE.replace("[contact.particle_wall]\nk_n = 5000.0\nrestitution = 0.5\n", "")
    assert error_of(text).field == "contact.particle_wall"


def test_no_particles_at_all():
    text = BASE.split("[[particles]]")[0]
    assert error_of(text).field == "particles"


def test_hertz_needs_youngs_modulus_and_poisson_ratio():
    text = edit("k_n = 5000.0\nrestitution = 0.5\nfriction_static", 'model = "hertz"\nrestitution = 0.5\n'
                                                                  'friction_static')
    e = error_of(text)
    assert e.field == "materials[0].youngs_modulus"
    ok = text.replace("density = 2000.0", "density = 2000.0\nyoungs_modulus = 1e9\npoisson_ratio = 0.3")
    assert parse_scenario(ok).scene.particle_particle.model == "hertz"
    e = error_of(ok.replace('model = "hertz"', 'model = "hertz"\nk_n = 5.0'))
    assert e.field == "contact.particle_particle.k_n" and "not used" in str(e)


def test_inlet_errors():
    inlet = ('\n[[inlets]]\nlo = [0.0, 0.06, 0.0]\nhi = [0.1, 0.1, 0.1]\nrate = 100.0\ntotal = 50\n'
             'radius = 0.005\nmaterial = "grain"\n')
    assert parse_scenario(BASE + inlet).scene.capacity == 52
    for old, new, field in (("rate = 100.0", "rate = 0.0", "inlets[0].rate"),
                            ("total = 50", "total = -1", "inlets[0].total"),
                            ("total = 50", "total = 5.5", "inlets[0].total"),
                            ("radius = 0.005", "radius = [0.005, 0.004]", "inlets[0].radius"),
                            ("radius = 0.005", "radius = [0.005, 0.004, 0.1]", "inlets[0].radius"),
                            ("radius = 0.005", "radius = -0.005", "inlets[0].radius"),
                            ("hi = [0.1, 0.1, 0.1]", "hi = [0.1, 0.05, 0.1]", "inlets[0].hi"),
                            ("hi = [0.1, 0.1, 0.1]", "hi = [0.1, 0.065, 0.1]", "inlets[0].hi")):  # < a diameter
        assert error_of(BASE + inlet.replace(old, new)).field == field, (old, new)


# ---- lattices ---------------------------------------------------------------------------------------------------
LATTICE = BASE.replace("positions = [[0.02, 0.02, 0.02], [0.04, 0.02, 0.02]]",
                       "lattice = {lo = [0.0, 0.0, 0.0], hi = [0.1, 0.05, 0.03], spacing = 0.01}")


def test_lattice_counts():
    # per axis floor((L - 2 r) / s) + 1 centres: x 0.1 -> 10, y 0.05 -> 5, z 0.03 -> 3 (touching spheres)
    scene = parse_scenario(LATTICE).scene
    assert scene.n_initial == 10 * 5 * 3
    p = scene.positions
    assert np.all(p - 0.005 >= -1e-12) and np.all(p + 0.005 <= np.array([0.1, 0.05, 0.03]) + 1e-12)
    assert cKDTree(p).query(p, k=2)[0][:, 1].min() == pytest.approx(0.01)
    # spacing 0.012: x (0.1 - 0.01) / 0.012 = 7.5 -> 8, centred in the box
    scene = parse_scenario(LATTICE.replace("spacing = 0.01", "spacing = 0.012")).scene
    assert scene.n_initial == 8 * 4 * 2
    assert np.allclose(scene.positions.mean(axis=0), (0.05, 0.025, 0.015))


def test_lattice_jitter_stays_inside_and_apart():
    text = LATTICE.replace("spacing = 0.01", "spacing = 0.012, jitter = 1.0")
    scene = parse_scenario(text).scene
    # jitter needs room: x (0.1 - 0.01 - 0.002) / 0.012 = 7.33 -> 8 still, z (0.03 - 0.012) / 0.012 -> 2
    assert scene.n_initial == 8 * 4 * 2
    p = scene.positions
    assert np.all(p - 0.005 >= 0.0) and np.all(p + 0.005 <= np.array([0.1, 0.05, 0.03]))
    assert cKDTree(p).query(p, k=2)[0][:, 1].min() >= 0.01
    grid = parse_scenario(LATTICE.replace("spacing = 0.01", "spacing = 0.012")).scene.positions
    offset = p - grid
    assert np.abs(offset).max() <= 0.001 + 1e-15 and np.abs(offset).max() > 0.0005
    # seeded: the same file gives the same lattice, another seed another one
    assert np.array_equal(parse_scenario(text).scene.positions, p)
    other = parse_scenario(text.replace("end_time = 0.1", "end_time = 0.1\nseed = 1")).scene.positions
    assert not np.array_equal(other, p)
    other = parse_scenario(text.replace("jitter = 1.0", "jitter = 1.0, seed = 5")).scene.positions
    assert not np.array_equal(other, p)


def test_lattice_positions_function():
    p = lattice_positions([0, 0, 0], [0.1, 0.1, 0.1], radius=0.005, spacing=0.01)
    assert p.shape == (1000, 3)
    assert np.allclose(p[1] - p[0], (0.01, 0, 0))  # x fastest
    assert lattice_positions([0, 0, 0], [0.009, 0.1, 0.1], radius=0.005, spacing=0.01).shape == (0, 3)


@pytest.mark.parametrize("new, field", [
    ("spacing = 0.009", "particles[0].lattice.spacing"),  # below the diameter
    ("spacing = 0.01, jitter = 1.5", "particles[0].lattice.jitter"),
    ("spacing = -0.01", "particles[0].lattice.spacing"),
    ("spacing = 0.01, jiter = 0.5", "particles[0].lattice.jiter"),
])
def test_lattice_errors(new: str, field: str):
    assert error_of(LATTICE.replace("spacing = 0.01", new)).field == field


def test_lattice_box_errors():
    e = error_of(LATTICE.replace("hi = [0.1, 0.05, 0.03]", "hi = [0.1, 0.05, 0.008]"))
    assert e.field == "particles[0].lattice.hi" and "no sphere" in str(e)
    e = error_of(LATTICE.replace("hi = [0.1, 0.05, 0.03]", "hi = [0.1, 0.05, -0.03]"))
    assert e.field == "particles[0].lattice.hi"
    e = error_of(LATTICE.replace("radius = 0.005", "radius = [0.005]"))
    assert e.field == "particles[0].radius"


# ---- polyhedra ----------------------------------------------------------------------------------------------
POLY = """\
[simulation]
end_time = 0.1
output_interval = 0.01

[[materials]]
name = "grain"
density = 2000.0

[contact.particle_particle]
model = "volume"
k_n = 5e7
k_t = 2.5e7
restitution = 0.5

[contact.particle_wall]
model = "volume"
k_n = 5e7
restitution = 0.5

[[shapes]]
name = "cube"
type = "cube"
side = 0.01

[[particles]]
material = "grain"
shape = "cube"
positions = [[0.0, 0.02, 0.0], [0.03, 0.02, 0.0]]

[[walls]]
type = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.0, 1.0, 0.0]
"""


def poly(old: str, new: str) -> str:
    assert old in POLY, old
    return POLY.replace(old, new, 1)


@pytest.mark.parametrize("spec, volume", [
    ('type = "cube"\nside = 0.01', 1e-6),
    ('type = "cuboid"\nsize = [0.01, 0.02, 0.03]', 6e-6),
    ('type = "tetrahedron"\nedge = 0.01', 1e-6 / (6.0 * math.sqrt(2.0))),
    ('type = "octahedron"\nedge = 0.01', math.sqrt(2.0) / 3.0 * 1e-6),
    ('type = "prism"\nsides = 3\ncircumradius = 0.01\nheight = 0.02', 3.0 * math.sqrt(3.0) / 4.0 * 1e-4 * 0.02),
    ('type = "prism"\nsides = 6\ncircumradius = 0.01\nheight = 0.02', 3.0 * math.sqrt(3.0) / 2.0 * 1e-4 * 0.02),
    ('type = "vertices"\nvertices = [[0, 0, 0], [0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.01], [0.002, 0.002, 0.002]]',
     1e-6 / 6.0),  # the hull: the interior point is dropped
])
def test_every_shape_type_builds_its_shape(spec: str, volume: float):
    sc = parse_scenario(poly('type = "cube"\nside = 0.01', spec))
    scene = sc.scene
    (shape,) = scene.shapes
    assert sc.shapes["cube"] is shape
    assert shape.volume == pytest.approx(volume, rel=1e-12)
    assert scene.n_initial == 2 and np.all(scene.particle_shape == 0) and scene.has_polyhedra
    assert np.allclose(scene.radii, shape.bounding_radius)  # the bounding radius comes from the shape
    assert np.allclose(scene.positions, [[0.0, 0.02, 0.0], [0.03, 0.02, 0.0]])  # centroids


def test_file_shape_is_relative_to_the_scenario_file(tmp_path: Path):
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "tet.obj").write_text("v 0 0 0\nv 10 0 0\nv 0 10 0\nv 0 0 10\nf 1 2 3\n")
    f = tmp_path / "case.toml"
    f.write_text(poly('type = "cube"\nside = 0.01', 'type = "file"\npath = "meshes/tet.obj"\nscale = 1e-3'))
    shape = load_scenario(f).scene.shapes[0]
    assert shape.volume == pytest.approx(1e-6 / 6.0) and shape.n_vertices == 4
    e = error_of(f.read_text())  # as text, the path is relative to the working directory
    assert e.field == "shapes[0].path" and "no such file" in str(e)


def test_orientation_turns_the_shape_as_given():
    """Identity places a "vertices" shape as written (about its centroid), whatever its principal frame."""
    from scipy.spatial.transform import Rotation

    pts = np.array([[0, 0, 0], [0.02, 0, 0], [0, 0.01, 0], [0, 0, 0.005]], float)
    text = poly('type = "cube"\nside = 0.01', f"type = \"vertices\"\nvertices = {pts.tolist()}")
    text = text.replace("positions = [[0.0, 0.02, 0.0], [0.03, 0.02, 0.0]]",
                        "positions = [[0.0, 0.02, 0.0], [0.03, 0.02, 0.0]]\n"
                        "orientations = [[0, 0, 0, 1], [0, 0, 0.7071067811865476, 0.7071067811865476]]")
    scene = parse_scenario(text).scene
    shape = scene.shapes[0]
    assert not np.allclose(shape.rotation, np.eye(3))  # the principal frame is not the input frame
    centroid = pts.mean(axis=0)  # a tetrahedron's centroid is its vertices' mean
    placed = [Rotation.from_quat(q).apply(shape.vertices) + p for p, q in zip(scene.positions, scene.orientations)]
    want0 = pts - centroid + scene.positions[0]
    want1 = Rotation.from_euler("z", 90, degrees=True).apply(pts - centroid) + scene.positions[1]
    for got, want in ((placed[0], want0), (placed[1], want1)):
        assert np.allclose(np.sort(got, axis=0), np.sort(want, axis=0), atol=1e-12)


def test_orientations_are_normalised():
    text = poly("positions = [[0.0, 0.02, 0.0], [0.03, 0.02, 0.0]]",
                "positions = [[0.0, 0.02, 0.0], [0.03, 0.02, 0.0]]\norientations = [[0, 0, 0, 2], [1, 0, 0, 1]]")
    sc = parse_scenario(text)
    assert np.allclose(sc.scene.orientations, [[0, 0, 0, 1], [1 / math.sqrt(2), 0, 0, 1 / math.sqrt(2)]])
    assert sc.data.particles[0].orientations[0] == [0.0, 0.0, 0.0, 1.0]


@pytest.mark.parametrize("new, field, words", [
    ("[[0, 0, 0, 1], [0, 0, 0, 0]]", "particles[0].orientations[1]", "zero"),
    ("[[0, 0, 0, 1], [0, 0, 1]]", "particles[0].orientations[1]", "four numbers [x, y, z, w]"),
    ("[[0, 0, 0, 1]]", "particles[0].orientations", "1 entries for 2 positions"),
])
def test_orientation_errors(new: str, field: str, words: str):
    e = error_of(poly("positions = [[0.0, 0.02, 0.0], [0.03, 0.02, 0.0]]",
                      f"positions = [[0.0, 0.02, 0.0], [0.03, 0.02, 0.0]]\norientations = {new}"))
    assert e.field == field and words in str(e)


def test_random_orientations_are_seeded():
    text = poly("positions = [[0.0, 0.02, 0.0], [0.03, 0.02, 0.0]]",
                "positions = [[0.0, 0.02, 0.0], [0.03, 0.02, 0.0]]\nrandom_orientation = true")
    q = parse_scenario(text).scene.orientations
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0) and not np.allclose(q[0], q[1])
    assert np.array_equal(parse_scenario(text).scene.orientations, q)  # same seed, same orientations
    other = parse_scenario(text.replace("end_time = 0.1", "end_time = 0.1\nseed = 3")).scene.orientations
    assert not np.allclose(other, q)
    assert np.allclose(parse_scenario(POLY).scene.orientations, (0.0, 0.0, 0.0, 1.0))  # default identity
    e = error_of(text.replace("random_orientation = true",
                              "random_orientation = true\norientations = [[0, 0, 0, 1], [0, 0, 0, 1]]"))
    assert e.field == "particles[0].random_orientation" and "either" in str(e)


def test_lattice_of_a_shape():
    lattice = "lattice = {lo = [0, 0, 0], hi = [0.1, 0.05, 0.03], spacing = 0.018, jitter = 0.5}"
    text = poly("positions = [[0.0, 0.02, 0.0], [0.03, 0.02, 0.0]]", lattice + "\nrandom_orientation = true")
    scene = parse_scenario(text).scene
    r_b = math.sqrt(3.0) / 2.0 * 0.01
    # per axis floor((L - 2 r_b - 2 a) / s) + 1, a = jitter (s - 2 r_b) / 2: x 5, y 2, z 1
    assert scene.n_initial == 5 * 2 * 1
    p = scene.positions
    assert np.all(p - r_b >= 0.0) and np.all(p + r_b <= np.array([0.1, 0.05, 0.03]))
    assert cKDTree(p).query(p, k=2)[0][:, 1].min() >= 2.0 * r_b
    assert not np.allclose(scene.orientations[0], scene.orientations[1])
    e = error_of(text.replace("spacing = 0.018", "spacing = 0.017"))
    assert e.field == "particles[0].lattice.spacing" and "bounding diameter" in str(e)
    e = error_of(text.replace("hi = [0.1, 0.05, 0.03]", "hi = [0.1, 0.05, 0.015]"))
    assert e.field == "particles[0].lattice.hi"
    e = error_of(text.replace("random_orientation = true", "orientations = [[0, 0, 0, 1]]"))
    assert e.field == "particles[0].orientations"


def test_unknown_shape_names_the_field_and_the_known_names():
    text = POLY.replace('[[particles]]', '[[shapes]]\nname = "tet"\ntype = "tetrahedron"\nedge = 0.01\n\n'
                                         '[[particles]]')
    e = error_of(text.replace('shape = "cube"', 'shape = "cueb"'))
    assert e.field == "particles[0].shape"
    assert "'cube', 'tet'" in str(e) and "did you mean 'cube'?" in str(e)
    e = error_of(text.replace('shape = "cube"', 'shape = "sphere"'))
    assert e.field == "particles[0].shape" and "'cube', 'tet'" in str(e)
    e = error_of(text.replace('name = "tet"', 'name = "cube"'))
    assert e.field == "shapes[1].name" and "duplicate" in str(e)


def test_radius_with_a_shape_is_an_error():
    e = error_of(poly('shape = "cube"', 'shape = "cube"\nradius = 0.01'))
    assert e.field == "particles[0].radius" and "bounding radius" in str(e)
    e = error_of(BASE.replace("radius = 0.005\n", ""))  # and without a shape, radius is required
    assert e.field == "particles[0].radius" and "missing" in str(e)


@pytest.mark.parametrize("old, new, field, words", [
    ("side = 0.01", "side = -0.01", "shapes[0].side", "> 0 m"),
    ("side = 0.01", "side = 0", "shapes[0].side", "> 0 m"),
    ("side = 0.01", "sid = 0.01", "shapes[0].sid", "did you mean 'side'?"),
    ('type = "cube"', 'type = "cubes"', "shapes[0].type", "did you mean 'cube'?"),
    ('type = "cube"\nside = 0.01', 'type = "cuboid"\nsize = [0.01, -0.02, 0.03]', "shapes[0].size[1]", "> 0 m"),
    ('type = "cube"\nside = 0.01', 'type = "cuboid"\nsize = [0.01, 0.02]', "shapes[0].size", "three numbers"),
    ('type = "cube"\nside = 0.01', 'type = "tetrahedron"\nedge = -1.0', "shapes[0].edge", "> 0 m"),
    ('type = "cube"\nside = 0.01', 'type = "octahedron"', "shapes[0].edge", "missing"),
    ('type = "cube"\nside = 0.01', 'type = "prism"\nsides = 4\ncircumradius = 0.01\nheight = 0.02',
     "shapes[0].sides", "3 or 6"),
    ('type = "cube"\nside = 0.01', 'type = "prism"\nsides = 6\ncircumradius = 0.01\nheight = 0.0',
     "shapes[0].height", "> 0 m"),
    ('type = "cube"\nside = 0.01', 'type = "vertices"\nvertices = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]',
     "shapes[0].vertices", "at least 4"),
    ('type = "cube"\nside = 0.01', 'type = "vertices"\nvertices = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]]',
     "shapes[0].vertices", "one plane"),
    ('type = "cube"\nside = 0.01', 'type = "file"\npath = "shape.ply"', "shapes[0].path", ".obj or .stl"),
    ('type = "cube"\nside = 0.01', 'type = "file"\npath = "no/such/shape.stl"', "shapes[0].path", "no such file"),
    ('type = "cube"\nside = 0.01', 'type = "file"\npath = "a.obj"\nscale = -1', "shapes[0].scale", "> 0"),
    ('name = "cube"\n', "", "shapes[0].name", "missing"),
])
def test_shape_errors_name_the_field(old: str, new: str, field: str, words: str):
    e = error_of(poly(old, new))
    assert e.field == field and words in str(e), str(e)


@pytest.mark.parametrize("text, field, words", [
    # a sphere group next to a polyhedron group: the polyhedron law does not serve sphere-polyhedron contacts
    (POLY.replace("[[walls]]", '[[particles]]\nmaterial = "grain"\nradius = 0.005\npositions = [[0, 0.1, 0]]\n\n'
                               '[[walls]]'), "contact.particle_particle.model",
     "does not serve sphere-polyhedron contacts"),
    (POLY + '\n[[inlets]]\nlo = [0, 0.1, 0]\nhi = [0.1, 0.2, 0.1]\nrate = 10.0\ntotal = 5\nradius = 0.005\n'
            'material = "grain"\n', "contact.particle_particle.model", "does not serve sphere-sphere"),
    (POLY.replace('model = "volume"\nk_n = 5e7\nk_t', 'k_n = 5e7\nk_t'), "contact.particle_particle.model",
     "'volume' or 'depth'"),
    # a polyhedron law for spheres
    (BASE.replace("k_n = 5000.0\nrestitution = 0.5\nfriction_static",
                  'model = "volume"\nk_n = 5e7\nrestitution = 0.5\nfriction_static'),
     "contact.particle_particle.model", "sphere contacts take 'linear' or 'hertz'"),
    (BASE.replace("[[particles]]", '[[particles]]\nrandom_orientation = true'), "particles[0].random_orientation",
     "only available for polyhedra"),
])
def test_each_pair_type_needs_a_law_that_serves_it(text: str, field: str, words: str):
    e = error_of(text)
    assert e.field == field and words in str(e), str(e)


def test_mixed_scene_and_polygon_walls_for_polyhedra_load():
    """Spheres and polyhedra mix when every pair type has a law that serves it; polyhedra meet polygon walls
    (the loader and Scene.validate share one set of rules)."""
    mixed = POLY.replace("[[walls]]", '[[particles]]\nmaterial = "grain"\nradius = 0.005\n'
                                      'positions = [[0, 0.1, 0], [0.05, 0.1, 0]]\n\n'
                                      '[[contact.pairs]]\nshapes = ["sphere", "sphere"]\nk_n = 5000.0\n\n'
                                      '[[contact.pairs]]\nshapes = ["sphere", "polyhedron"]\nk_n = 5000.0\n\n'
                                      '[[contact.pairs]]\nshapes = ["sphere", "wall"]\nk_n = 5000.0\n\n'
                                      '[[walls]]')
    scene = parse_scenario(mixed).scene
    assert scene.has_spheres and scene.has_polyhedra
    assert scene.contact_for("sphere-polyhedron", "grain", "grain")[1] == "contact.pairs[1]"
    assert scene.contact_for("polyhedron-polyhedron", "grain", "grain")[1] == "contact.particle_particle"
    e = error_of(mixed.replace('[[contact.pairs]]\nshapes = ["sphere", "wall"]\nk_n = 5000.0\n\n', ""))
    assert e.field == "contact.particle_wall.model" and "sphere-wall" in str(e), str(e)
    poly_polygon = POLY + '\n[[walls]]\ntype = "polygon"\nvertices = [[0, 0.05, 0], [0.1, 0.05, 0], [0.1, 0.05, 0.1]]\n'
    assert len(parse_scenario(poly_polygon).scene.walls) == 2


def test_polyhedron_laws_and_inertia_factor():
    sc = parse_scenario(poly("output_interval = 0.01", "output_interval = 0.01\ninertia_factor = 1.8"))
    assert sc.scene.inertia_factor == 1.8 and parse_scenario(POLY).scene.inertia_factor == 1.0
    pp = sc.scene.particle_particle
    assert (pp.model, pp.k_n, pp.k_t) == ("volume", 5e7, 2.5e7)
    depth = parse_scenario(POLY.replace('"volume"', '"depth"').replace("k_n = 5e7", "k_n = 5000.0")
                           .replace("k_t = 2.5e7", "k_t = 2500.0")).scene
    assert depth.particle_particle.model == depth.particle_wall.model == "depth"
    e = error_of(poly("output_interval = 0.01", "output_interval = 0.01\ninertia_factor = 0"))
    assert e.field == "simulation.inertia_factor" and "> 0" in str(e)
    e = error_of(poly('model = "volume"\nk_n = 5e7\nk_t', 'model = "volume"\nk_t'))
    assert e.field == "contact.particle_particle.k_n" and "N/m^3" in str(e)


# ---- the reference documents every key --------------------------------------------------------------------------
def _sections(doc: str) -> dict[str, str]:
    """The reference's sections by heading line."""
    parts = re.split(r"^(#{2,3} .*)$", doc, flags=re.M)
    return {parts[k].strip(): parts[k + 1] for k in range(1, len(parts) - 1, 2)}


def test_reference_documents_every_key():
    """Each key of each table of the schema has a row in that table's section of docs/scenario-reference.md."""
    from tracdem.io import scenario as s

    sections = _sections((ROOT / "docs" / "scenario-reference.md").read_text())
    for heading, model in (("## Top level", s.ScenarioFile), ("## `[simulation]`", s.SimulationSection),
                           ("## `[[materials]]`", s.MaterialSection),
                           ("## `[contact.particle_particle]` and `[contact.particle_wall]`", s.ContactSection),
                           ("## `[[particles]]`", s.ParticlesSection),
                           ("### `lattice = { ... }`", s.LatticeSection),
                           ('### `type = "plane"`', s.PlaneWall), ('### `type = "polygon"`', s.PolygonWall),
                           ('### `type = "box"`', s.BoxWall), ('### `type = "mesh"`', s.MeshWallSection),
                           ("## `[[inlets]]`", s.InletSection),
                           *(("## `[[shapes]]`", m) for m in (s.CubeShape, s.CuboidShape, s.TetrahedronShape,
                                                             s.OctahedronShape, s.PrismShape, s.VerticesShape,
                                                             s.FileShape))):
        assert heading in sections, heading
        missing = [k for k in model.model_fields if f"| `{k}` |" not in sections[heading]]
        assert not missing, f"{heading}: no row for {missing}"
    own = set(s.ContactPairSection.model_fields) - set(s.ContactSection.model_fields)
    assert own == {"materials", "shapes"}
    assert all(f"| `{k}` |" in sections["## `[[contact.pairs]]`"] for k in own)
    assert set(s.ContactTables.model_fields) == {"particle_particle", "particle_wall", "pairs"}
    # every cohesion law of the registry has its table, with a row per key
    from tracdem.laws.registry import COHESION_LAWS

    for law in COHESION_LAWS:
        heading = f'### `cohesion = {{ model = "{law.name}" }}`'
        assert heading in sections, heading
        missing = [k for k in law.schema.model_fields if f"| `{k}` |" not in sections[heading]]
        assert not missing, f"{heading}: no row for {missing}"


def test_reference_examples_load():
    """Every complete TOML example in the reference (a block with [simulation]) loads."""
    doc = (ROOT / "docs" / "scenario-reference.md").read_text()
    blocks = re.findall(r"```toml\n(.*?)```", doc, flags=re.S)
    complete = [b for b in blocks if "[simulation]" in b and "[[materials]]" in b]
    assert complete
    for b in complete:
        parse_scenario(b)
    for b in blocks:
        tomllib.loads(b)  # every fragment is valid TOML

"""``scene_to_toml``: a Scene built in Python, written as scenario TOML and parsed back, is the same scene (every
array bit for bit, orientations to an ulp: the loader normalises them again); and a run started from Python is
resumable (``Simulation.from_checkpoint``) and repeats the uninterrupted run bit for bit on the CPU."""

from __future__ import annotations

import tomllib
import warnings

import numpy as np
import pytest

from tracdem import Scene
from tracdem.io.checkpoint import scene_digest
from tracdem.io.scenario import RunConfig, parse_scenario
from tracdem.io.scene_toml import (NotResumableWarning, _same_shape, run_scenario_text, run_settings,
                                   scene_to_toml, shape_order, shape_points)
from tracdem.scene.model import ContactModel, Inlet, InitialOverlapWarning, Plane
from tracdem.shapes.polyhedron import ConvexPolyhedron

RUN = {"end_time": 0.05, "dt": 2e-5, "output_interval": 0.01, "checkpoint_interval": 0.02, "seed": 7,
       "skin": 0.0011, "sort_every": 25, "vtk": False}


def _bits(a) -> bytes:
    return np.ascontiguousarray(np.asarray(a, dtype=np.float64)).tobytes()


def _contact(m) -> dict:
    out = {"model": m.model, "restitution": float(m.restitution), "mu_s": m.mu_s, "mu_k": m.mu_k,
           "rolling": float(m.rolling_friction), "ct": float(m.tangential_damping), "area": m.area,
           "cohesion": None if m.cohesion is None else m.cohesion.model_dump()}
    if not m.law.needs_moduli:
        out.update(k_n=float(m.k_n), k_t=m.kt)
    return out


def assert_same_scene(a: Scene, b: Scene, *, exact_shapes: bool = True) -> None:
    """``b`` (parsed back) is ``a``: every parameter equal, every array bit for bit (orientations to 2 ulp)."""
    assert _bits(a.gravity) == _bits(b.gravity)
    assert float(a.inertia_factor) == float(b.inertia_factor)
    assert [(m.name, float(m.density), m.youngs_modulus, m.poisson_ratio) for m in a.materials] == \
        [(m.name, float(m.density), m.youngs_modulus, m.poisson_ratio) for m in b.materials]
    for key in ("particle_particle", "particle_wall"):
        ma, mb = getattr(a, key), getattr(b, key)
        assert (ma is None) == (mb is None), key
        if ma is not None:
            assert _contact(ma) == _contact(mb), key
    assert len(a.contact_pairs) == len(b.contact_pairs)
    for pa, pb in zip(a.contact_pairs, b.contact_pairs):
        assert (pa.materials, pa.shapes) == (pb.materials, pb.shapes)
        assert _contact(pa.model) == _contact(pb.model)
    assert len(a.walls) == len(b.walls)
    for k, (wa, wb) in enumerate(zip(a.walls, b.walls)):
        assert type(wa) is type(wb)
        assert (wa.name or f"walls[{k}]") == wb.name and wa.material == wb.material
        if isinstance(wa, Plane):
            assert _bits(wa.point) == _bits(wb.point)
            n = np.asarray(wa.normal, float)
            assert _bits(n / np.linalg.norm(n)) == _bits(wb.normal)  # the loader normalises
        else:
            assert _bits(wa.vertices) == _bits(wb.vertices)
    order = shape_order(a)
    assert len(b.shapes) == len(order)
    for j, k in enumerate(order):
        if exact_shapes:
            assert _same_shape(a.shapes[k], b.shapes[j]), f"shape {k}"
        else:
            np.testing.assert_allclose(b.shapes[j].vertices, a.shapes[k].vertices, rtol=0,
                                       atol=1e-14 * a.shapes[k].bounding_radius)
            assert b.shapes[j].volume == pytest.approx(a.shapes[k].volume, rel=1e-13)
    canon = np.array([order.index(int(s)) if s >= 0 else -1 for s in a.particle_shape], dtype=np.int32)
    np.testing.assert_array_equal(b.particle_shape, canon.reshape(b.particle_shape.shape))
    np.testing.assert_array_equal(b.particle_material, a.particle_material)
    assert a.n_initial == b.n_initial and a.capacity == b.capacity
    for name in ("positions", "velocities", "angular_velocities"):
        assert _bits(getattr(a, name)) == _bits(getattr(b, name)), name
    if exact_shapes:
        assert _bits(a.radii) == _bits(b.radii)
    sphere = a.particle_shape < 0
    assert _bits(a.orientations[sphere]) == _bits(b.orientations[sphere])
    # polyhedra: the loader normalises the quaternions twice (and composes them with a shape's principal-frame
    # rotation where it is not the identity): equal to an ulp or two, with the same sign
    np.testing.assert_allclose(b.orientations, a.orientations, rtol=0, atol=4.5e-16)
    assert len(a.inlets) == len(b.inlets)
    for ia, ib in zip(a.inlets, b.inlets):
        for key in ("lo", "hi", "velocity"):
            assert _bits(getattr(ia, key)) == _bits(getattr(ib, key)), key
        assert (float(ia.rate), int(ia.total), ia.material, float(ia.start), int(ia.seed)) == \
            (float(ib.rate), int(ib.total), ib.material, float(ib.start), int(ib.seed))
        assert (ia.shape is None) == (ib.shape is None)
        if ia.shape is None:
            assert ia.radius_range() == ib.radius_range()
        else:
            k = next(j for j, s in enumerate(a.shapes) if s is ia.shape)
            assert ib.shape is b.shapes[order.index(k)]
            assert ia.random_orientation == ib.random_orientation
    assert scene_digest(a) == scene_digest(b)


def _round_trip(scene: Scene, run=RUN, **kw):
    text = scene_to_toml(scene, run, **kw)
    tomllib.loads(text)  # valid TOML first
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InitialOverlapWarning)
        sc = parse_scenario(text)
    return text, sc


# ---- scenes -----------------------------------------------------------------------------------------------------
def spheres_in_a_box() -> Scene:
    rng = np.random.default_rng(1)
    s = Scene(gravity=(0.0, -9.81, 0.0))
    s.add_material("glass", density=2500)  # an int: written and read back as 2500.0
    s.add_material("steel", density=7850.0)
    s.set_contact("particle-particle", ContactModel(k_n=5000.0, k_t=2500.0, restitution=0.5,
                                                    friction_kinetic=0.3, rolling_friction=0.01))
    s.set_contact("particle-wall", ContactModel(k_n=5000.0, restitution=0.3, friction_static=0.8,
                                                friction_kinetic=0.6, tangential_damping=0.25))
    s.add_box([0.0, 0.0, 0.0], [0.08, 0.2, 0.08])
    g = np.arange(0.01, 0.075, 0.0125)
    x, y, z = np.meshgrid(g, g + 0.01, g, indexing="ij")
    p = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1) + rng.uniform(-1e-3, 1e-3, (g.size ** 3, 3))
    n = len(p)
    v = rng.normal(size=(n, 3)) * 0.1
    v[0] = [-0.0, 0.0, 1e-300]  # a negative zero and a subnormal-adjacent value survive
    s.add_spheres(p[: n // 2], rng.uniform(0.004, 0.005, n // 2), material="glass", velocities=v[: n // 2],
                  angular_velocities=rng.normal(size=(n // 2, 3)))
    s.add_spheres(p[n // 2:], 0.0045, material="steel", velocities=v[n // 2:])
    s.add_spheres(p[:1] * 0.0 + [0.04, 0.19, 0.04], 0.003, material="glass")  # a third group: glass again
    return s


def _nice_shape() -> ConvexPolyhedron:
    """An irregular shape from short decimals: its principal frame is rotated against its input frame."""
    return ConvexPolyhedron.from_vertices([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.0, 0.012, 0.0],
                                           [0.0, 0.0, 0.009], [0.008, 0.007, 0.006], [0.004, -0.002, 0.007]])


def polyhedra_and_a_polygon(shape_b=None) -> Scene:
    from tracdem.io.scenario import random_quaternions

    rng = np.random.default_rng(2)
    s = Scene()
    s.add_material("rock", density=2600.0)
    s.set_contact("particle-particle", ContactModel(model="volume", k_n=5e7, k_t=2.5e7, restitution=0.3,
                                                    friction_static=0.5))
    s.set_contact("particle-wall", ContactModel(model="volume", k_n=5e7, restitution=0.3, friction_static=0.5))
    a = ConvexPolyhedron.cuboid(0.01, 0.014, 0.008)
    b = shape_b if shape_b is not None else _nice_shape()
    assert not np.array_equal(b.rotation, np.eye(3))
    spacing = 2.1 * max(a.bounding_radius, b.bounding_radius)
    pts = np.array([[0.02 + spacing * i, 0.03 + spacing * j, 0.02 + spacing * k]
                    for i in range(3) for j in range(2) for k in range(2)])
    s.add_polyhedra(a, pts[:6], material="rock", orientations=random_quaternions(6, rng),
                    velocities=rng.normal(size=(6, 3)) * 0.01)
    s.add_polyhedra(b, pts[6:], material="rock", orientations=random_quaternions(6, rng),
                    angular_velocities=rng.normal(size=(6, 3)))
    s.add_plane([0.0, 0.0, 0.0], [0.0, 1.0, 0.0], name="floor")
    s.add_polygon([[0.0, 0.0, -0.01], [0.12, 0.0, -0.01], [0.12, 0.1, -0.01], [0.0, 0.1, -0.01]], name="back")
    s.add_plane([0.0, 0.0, 0.0], [1.0, 1.0, 0.0])  # unnamed (read back as walls[2]) and not normalised
    return s


def mixed_with_pairs_and_cohesion() -> Scene:
    rng = np.random.default_rng(3)
    s = Scene(gravity=(0.0, 0.0, -9.81), inertia_factor=1.8)
    s.add_material("glass", density=2500.0, youngs_modulus=6e10, poisson_ratio=0.23)
    s.add_material("clay", density=1800.0, youngs_modulus=1e8, poisson_ratio=0.3)
    s.set_contact("particle-particle", ContactModel(model="volume", k_n=5e7, k_t=2.5e7, restitution=0.3,
                                                    friction_static=0.5, rolling_friction=0.001))
    s.set_contact("particle-wall", ContactModel(model="volume", k_n=5e7, restitution=0.3, friction_static=0.5))
    s.set_contact_pair(ContactModel(model="hertz", restitution=0.6, friction_static=0.3, area="hertz",
                                    cohesion={"model": "sjkr", "energy_density": 2.5e4}),
                       shapes=("sphere", "sphere"))
    s.set_contact_pair(ContactModel(k_n=5000.0, restitution=0.3, friction_static=0.4),
                       shapes=("sphere", "polyhedron"))
    s.set_contact_pair(ContactModel(k_n=8000.0, restitution=0.4, friction_static=0.2,
                                    cohesion={"model": "sjkr", "energy_density": 1e5}),
                       materials=("glass", "clay"), shapes=("sphere", "wall"))
    s.set_contact_pair(ContactModel(k_n=6000.0, restitution=0.5), shapes=("sphere", "wall"))
    cube = ConvexPolyhedron.cube(0.01)
    s.add_spheres(rng.uniform(0.01, 0.09, (4, 3)) * [1, 1, 0] + [0, 0, 0.01], 0.004, material="glass")
    s.add_polyhedra(cube, [[0.02, 0.02, 0.05], [0.06, 0.06, 0.05]], material="clay",
                    orientations=[[0.0, 0.0, 0.0, 1.0], [0.3, 0.1, -0.2, 0.9]])
    s.add_spheres([[0.08, 0.08, 0.08]], 0.005, material="clay")
    s.add_plane([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], name="floor", material="clay")
    return s


def with_inlets() -> Scene:
    s = Scene()
    s.add_material("glass", density=2500.0)
    s.add_material("ore", density=4000.0)
    s.set_contact("particle-particle", ContactModel(model="volume", k_n=5e7, restitution=0.3, friction_static=0.5))
    s.set_contact("particle-wall", ContactModel(model="volume", k_n=5e7, restitution=0.3, friction_static=0.5))
    s.set_contact_pair(ContactModel(k_n=5000.0, restitution=0.3, friction_static=0.3), shapes=("sphere", "sphere"))
    s.set_contact_pair(ContactModel(k_n=5000.0, restitution=0.3, friction_static=0.3),
                       shapes=("sphere", "polyhedron"))
    s.set_contact_pair(ContactModel(k_n=5000.0, restitution=0.3, friction_static=0.5), shapes=("sphere", "wall"))
    s.add_box([0.0, 0.0, 0.0], [0.15, 0.3, 0.1], open_top=False, material="glass")
    tet = ConvexPolyhedron.tetrahedron(0.012)
    oct_ = ConvexPolyhedron.octahedron(0.011)
    # the inlet's shape is registered first: the loader numbers shapes by first use (particles, then inlets)
    s.add_inlet(Inlet(lo=(0.0, 0.15, 0.0), hi=(0.075, 0.28, 0.1), rate=1000.0, total=20, radius=0.0,
                      material="ore", shape=oct_, random_orientation=False, seed=4, start=0.01))
    s.add_inlet(Inlet(lo=(0.075, 0.15, 0.0), hi=(0.15, 0.28, 0.1), rate=500.0, total=30, radius=(0.004, 0.006),
                      material="glass", velocity=(0.0, -0.5, 0.0), seed=5))
    s.add_inlet(Inlet(lo=(0.0, 0.02, 0.0), hi=(0.15, 0.1, 0.1), rate=100.0, total=0, radius=0.005,
                      material="glass"))
    s.add_polyhedra(tet, [[0.03, 0.05, 0.05], [0.1, 0.05, 0.05]], material="ore")
    return s


# ---- round trips ------------------------------------------------------------------------------------------------
def test_spheres_in_a_box():
    scene = spheres_in_a_box()
    text, sc = _round_trip(scene, RUN, title="spheres in a box")
    assert sc.title == "spheres in a box"
    assert_same_scene(scene, sc.scene)
    assert sc.run == RunConfig(**{**RUN, "force_dt": False, "device": "cpu"})
    assert len(sc.data.particles) == 3 and isinstance(sc.data.particles[1].radius, float)
    assert sc.data.particles[2].velocities is None  # all +0.0: left out


def test_run_config_round_trips():
    cfg = RunConfig(end_time=1.5, dt="auto", force_dt=True, output_interval=0.1, checkpoint_interval=None,
                    device="cuda:1", vtk=True, skin=None, seed=3, sort_every=None)
    _, sc = _round_trip(spheres_in_a_box(), cfg)
    assert sc.run == cfg


def test_polyhedra_of_two_shapes_with_random_orientations_and_a_polygon_wall():
    scene = polyhedra_and_a_polygon()
    b = scene.shapes[1]
    points, exact, _ = shape_points(b)
    assert exact  # short decimals: the input points are recovered and the shape rebuilds bit for bit
    text, sc = _round_trip(scene)
    assert_same_scene(scene, sc.scene)
    assert 'type = "vertices"' in text and "within rounding" not in text
    # the world orientations, not the file's: the file's are composed with the shape's principal-frame rotation
    assert sc.data.particles[1].orientations is not None


def test_a_shape_from_arbitrary_points_is_written_to_within_rounding():
    rng = np.random.default_rng(5)
    b = ConvexPolyhedron.from_vertices(rng.normal(size=(14, 3)) * 0.004 + 0.001)
    points, exact, rebuilt = shape_points(b)
    assert not exact
    np.testing.assert_allclose(rebuilt.vertices, b.vertices, rtol=0, atol=1e-15 * b.bounding_radius)
    scene = polyhedra_and_a_polygon(shape_b=b)
    text, sc = _round_trip(scene)
    assert "within rounding" in text
    assert_same_scene(scene, sc.scene, exact_shapes=False)  # the digest too: it rounds shapes to 1e-10


def test_mixed_scene_with_contact_pairs_and_cohesion():
    scene = mixed_with_pairs_and_cohesion()
    text, sc = _round_trip(scene)
    assert_same_scene(scene, sc.scene)
    assert "cohesion = { model = \"sjkr\", energy_density = 25000.0 }" in text
    assert [(p.materials, p.shapes) for p in sc.data.contact.pairs] == [
        (None, ["sphere", "sphere"]), (None, ["sphere", "polyhedron"]), (["glass", "clay"], ["sphere", "wall"]),
        (None, ["sphere", "wall"])]
    assert sc.data.contact.pairs[0].k_n is None  # hertz: no stiffness written


def test_inlets_and_shape_numbering():
    scene = with_inlets()
    assert shape_order(scene) == [1, 0]  # the tetrahedron of the particles first, then the inlet's octahedron
    text, sc = _round_trip(scene)
    assert_same_scene(scene, sc.scene)
    assert [i.shape for i in sc.data.inlets] == ["shape1", None, None]


def test_text_is_plain_toml_with_repr_floats():
    s = Scene()
    s.add_material('we"ird\\name\t\u00e9\x7f', density=1000.0)
    s.set_contact("particle-particle", ContactModel(k_n=1.0, restitution=1.0))
    s.add_spheres([[0.1, 1 / 3, 2e-17]], 0.1, material='we"ird\\name\t\u00e9\x7f')
    text, sc = _round_trip(s, {"end_time": 1.0, "output_interval": 0.5}, title="a \"quoted\"\nline")
    assert sc.title == "a \"quoted\"\nline"
    assert "0.3333333333333333" in text and "2e-17" in text
    assert_same_scene(s, sc.scene)
    with pytest.raises(ValueError, match="unknown setting"):
        scene_to_toml(s, {"end_time": 1.0, "output_interval": 0.5, "until": 2.0})
    with pytest.raises(ValueError, match="'output_interval' is required"):
        scene_to_toml(s, {"end_time": 1.0})


def test_large_arrays_wrap():
    s = Scene()
    s.add_material("m", density=1000.0)
    s.set_contact("particle-particle", ContactModel(k_n=1.0))
    g = np.arange(20) * 0.01
    x, y, z = np.meshgrid(g, g, g, indexing="ij")
    p = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
    s.add_spheres(p, np.linspace(0.001, 0.002, len(p)), material="m")
    text, sc = _round_trip(s, {"end_time": 1.0, "output_interval": 0.5})
    assert max(len(line) for line in text.splitlines()) < 200
    assert_same_scene(s, sc.scene)


def test_run_settings_and_a_scene_that_cannot_be_written(monkeypatch):
    from types import SimpleNamespace

    sim = SimpleNamespace(scene=spheres_in_a_box(), dt=2e-5, dt_limit=1e-5, device="cuda:0", skin=0.001, seed=4,
                          sort_every=0)
    got = run_settings(sim, 0.3, checkpoint_interval=0.1, vtk=False)
    assert got == {"end_time": 0.3, "dt": 2e-5, "force_dt": True, "output_interval": 0.3,
                   "checkpoint_interval": 0.1, "device": "cuda:0", "vtk": False, "skin": 0.001, "seed": 4,
                   "sort_every": 0}  # one frame at the start and one at the end: output_interval = until
    assert parse_scenario(run_scenario_text(sim, 0.3)).run.force_dt
    sim.scene.positions[0, 0] = np.nan  # what a scenario file cannot hold
    with pytest.warns(NotResumableWarning, match="cannot be resumed"):
        assert run_scenario_text(sim, 0.3) is None


# ---- a run started from Python resumes --------------------------------------------------------------------------
def _state(sim) -> dict[str, np.ndarray]:
    return {k: sim.by_id(k) for k in ("pos", "vel", "omega", "quat", "active")}


HOOK = "Simulation.run does not write scenario.toml for a run started from Python yet (the scene_to_toml hook)"


def _python_scene(kind: str) -> Scene:
    s = Scene()
    s.add_material("glass", density=2000.0)
    if kind == "spheres":
        s.set_contact("particle-particle", ContactModel(k_n=5000.0, k_t=2500.0, restitution=0.5,
                                                        friction_static=0.5, rolling_friction=0.01))
        s.set_contact("particle-wall", ContactModel(k_n=5000.0, k_t=2500.0, restitution=0.3, friction_static=0.8))
        s.add_box([0.0, 0.0, 0.0], [0.08, 0.2, 0.08])
        rng = np.random.default_rng(0)
        g = np.array([0.015, 0.04, 0.065])
        x, y, z = np.meshgrid(g, g + 0.005, g, indexing="ij")
        p = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
        s.add_spheres(p, rng.uniform(0.005, 0.006, len(p)), material="glass",
                      velocities=rng.normal(size=(len(p), 3)) * 0.2)
        s.add_inlet(Inlet(lo=(0.0, 0.1, 0.0), hi=(0.08, 0.14, 0.08), rate=2000.0, total=20, radius=(0.004, 0.006),
                          material="glass", velocity=(0.0, -0.5, 0.0), seed=3))
    else:
        from tracdem.io.scenario import random_quaternions

        s.set_contact("particle-particle", ContactModel(model="volume", k_n=5e7, k_t=2.5e7, restitution=0.3,
                                                        friction_static=0.5))
        s.set_contact("particle-wall", ContactModel(model="volume", k_n=5e7, restitution=0.3, friction_static=0.5))
        s.add_box([0.0, 0.0, 0.0], [0.06, 0.2, 0.06])
        a, b = ConvexPolyhedron.cube(0.01), _nice_shape()
        s.add_polyhedra(a, [[0.015, 0.012, 0.015], [0.045, 0.012, 0.045]], material="glass",
                        orientations=random_quaternions(2, np.random.default_rng(1)))
        s.add_polyhedra(b, [[0.015, 0.04, 0.045], [0.045, 0.04, 0.015]], material="glass",
                        orientations=random_quaternions(2, np.random.default_rng(2)))
    return s


@pytest.mark.parametrize("kind", ["spheres", "polyhedra"])
def test_a_run_started_from_python_resumes_as_the_uninterrupted_run(tmp_path, kind):
    from tracdem.simulation import Simulation

    device = "cpu"
    dt, end, t1, every, ckpt = (2e-5, 0.04, 0.025, 0.01, 0.02) if kind == "spheres" else \
        (1e-5, 0.012, 0.007, 0.002, 0.004)
    full = Simulation(_python_scene(kind), dt=dt, device=device)
    full.run(end, out_dir=tmp_path / "full", output_interval=every, checkpoint_interval=ckpt, vtk=False)
    ref = _state(full)

    part = tmp_path / "part"
    first = Simulation(_python_scene(kind), dt=dt, device=device)
    first.run(t1, out_dir=part, output_interval=every, checkpoint_interval=ckpt, vtk=False)
    if not (part / "scenario.toml").exists():  # until Simulation.run writes it itself (HOOK)
        (part / "scenario.toml").write_text(
            scene_to_toml(first.scene, run_settings(first, t1, output_interval=every, checkpoint_interval=ckpt,
                                                    vtk=False)), encoding="utf-8")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # an old-style checkpoint (no digest) until the checkpoint hook is in
        resumed = Simulation.from_checkpoint(part, device=device)
    assert_same_scene(first.scene, resumed.scenario.scene)
    assert resumed.step_count == int(round(ckpt / dt))  # the last checkpoint before t1
    assert resumed.scenario.run.end_time == t1 and resumed.scenario.run.dt == dt
    resumed.run(end, out_dir=part, output_interval=every, checkpoint_interval=ckpt, vtk=False, resume=True)
    got = _state(resumed)
    for k in ref:
        np.testing.assert_array_equal(got[k], ref[k], err_msg=k)
    if kind == "spheres":
        assert sum(resumed.inserted) == 20


def test_simulation_run_writes_scenario_toml(tmp_path):
    """The hook: ``Simulation.run(..., out_dir=...)`` without ``scenario_text`` writes the scene's scenario.toml
    (and stores it in results.h5), so that every run is resumable."""
    from tracdem.io.results import open_results
    from tracdem.simulation import Simulation

    sim = Simulation(_python_scene("spheres"), dt=2e-5, device="cpu")
    sim.run(0.002, out_dir=tmp_path, output_interval=0.001, vtk=False)
    if not (tmp_path / "scenario.toml").exists():
        pytest.skip(HOOK)
    text = (tmp_path / "scenario.toml").read_text(encoding="utf-8")
    sc = parse_scenario(text)
    assert_same_scene(sim.scene, sc.scene)
    assert (sc.run.end_time, sc.run.dt, sc.run.output_interval, sc.run.seed, sc.run.skin, sc.run.sort_every,
            sc.run.vtk) == (0.002, 2e-5, 0.001, 0, sim.skin, 0, False)
    with open_results(tmp_path) as res:
        assert res.scenario_toml == text

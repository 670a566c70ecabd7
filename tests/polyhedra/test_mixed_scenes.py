"""Spheres and polyhedra in one scene: a pair with a sphere takes the sphere law on the polyhedron's closest
feature (docs/physics.md, "Sphere-polyhedron contact"), dispatched per pair.

References:
- On a cube's face, a sphere is a sphere on a plane wall of the same parameters: the same depth ``R - s`` (s the
  centre's distance to the face), normal, contact point (the centre's projection on the face), area
  ``pi (R^2 - s^2)``, cap volume and force, to rounding, when the cube is at rest and no damping enters (the
  damping of a pair uses the reduced mass ``m_s m_c / (m_s + m_c)``, of a wall the sphere's mass: checked
  against ``c_n = 2 zeta sqrt(k_n m*)``). Beyond an edge or a corner the normal runs from the closest point of
  the edge or corner to the centre.
- At rest on a cube that rests on a floor, the sphere's contact carries its weight m_s g and the floor carries
  (m_s + m_c) g (settled: the damped contacts ring down as exp(-zeta omega t), far below 1e-6 after 0.4 s).
- An elastic (e = 1, mu = 0) off-centre impact on a free cube keeps the kinetic energy (translational plus
  rotational) to the integrator's O((omega dt)^2) as a sphere-wall impact does (leapfrog is symplectic: the
  energy error of a linear spring contact is bounded by (omega dt)^2 / 4 ~ 2.5e-4 at dt = T_c / 100 and returns
  to round-off after separation for the wall; the cube's contact point and normal move, so we allow the same bound).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tracdem import ContactModel, Scene
from tracdem.shapes.polyhedron import ConvexPolyhedron
from tracdem.simulation import Simulation

L = 0.02  # m, cube side
R = 0.005  # m, sphere radius
K_N = 3000.0  # N/m
K_V = 5.0e7  # N/m^3
G = 9.81


def _scene(e: float, mu: float, gravity=(0.0, 0.0, 0.0), cube_density=2000.0) -> Scene:
    sc = Scene(gravity=gravity)
    sc.add_material("glass", density=2500.0)
    sc.add_material("stone", density=cube_density)
    sphere_law = ContactModel(model="linear", k_n=K_N, restitution=e, friction_static=mu)
    sc.set_contact("particle-particle", ContactModel(model="volume", k_n=K_V, restitution=e, friction_static=mu))
    sc.set_contact("particle-wall", ContactModel(model="volume", k_n=K_V, restitution=e, friction_static=mu))
    sc.set_contact_pair(sphere_law, shapes=("sphere", "polyhedron"))
    sc.set_contact_pair(sphere_law, shapes=("sphere", "wall"))
    sc.set_contact_pair(sphere_law, shapes=("sphere", "sphere"))
    return sc


def _contact(sim):
    ct = sim.frame().contacts
    assert len(ct) == 1
    return ct


@pytest.mark.parametrize("where", ["face", "edge", "vertex"])
def test_sphere_on_a_cube_is_a_sphere_on_a_plane(device, where):
    d = 2e-4  # m overlap
    v, w = np.array([0.1, -0.2, 0.05]), np.array([3.0, -1.0, 2.0])
    if where == "face":
        centre = np.array([0.003, 0.5 * L + R - d, -0.002])
        normal = np.array([0.0, 1.0, 0.0])
        foot = centre - (R - d) * normal
    elif where == "edge":
        normal = np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0)
        foot = np.array([0.5 * L, 0.5 * L, 0.003])
        centre = foot + (R - d) * normal
    else:
        normal = np.ones(3) / math.sqrt(3.0)
        foot = np.full(3, 0.5 * L)
        centre = foot + (R - d) * normal
    # the cube (id 0) at rest, the sphere (id 1) moving: contact kind 9, force on the sphere (j) from the cube (i)
    sc = _scene(e=1.0, mu=0.3)
    sc.add_polyhedra(ConvexPolyhedron.cube(L), [[0.0, 0.0, 0.0]], material="stone")
    sc.add_spheres([centre], R, material="glass", velocities=[v], angular_velocities=[w])
    sim = Simulation(sc, dt=1e-6, device=device)
    ct = _contact(sim)
    assert int(ct.kind[0]) == 9 and (int(ct.i[0]), int(ct.j[0])) == (0, 1)
    np.testing.assert_allclose(ct.normal[0], normal, atol=1e-12)
    np.testing.assert_allclose(ct.point[0], foot, atol=1e-12 * L)
    assert float(ct.depth[0]) == pytest.approx(d, rel=1e-9)
    s = R - d
    assert float(ct.area[0]) == pytest.approx(math.pi * (R * R - s * s), rel=1e-9)
    assert float(ct.volume[0]) == pytest.approx(math.pi * d * d * (3 * R - d) / 3.0, rel=1e-9)
    # the same sphere on a plane through the foot point with that normal
    pl = _scene(e=1.0, mu=0.3)
    pl.add_plane(tuple(foot), tuple(normal))
    pl.add_spheres([centre], R, material="glass", velocities=[v], angular_velocities=[w])
    wall = _contact(Simulation(pl, dt=1e-6, device=device))
    np.testing.assert_allclose(ct.force[0], -np.asarray(wall.force[0]), rtol=1e-12, atol=1e-15)
    assert float(ct.area[0]) == pytest.approx(float(wall.area[0]), rel=1e-12)
    assert float(ct.depth[0]) == pytest.approx(float(wall.depth[0]), rel=1e-12)


def test_sphere_cube_damping_uses_the_reduced_mass(device):
    d, e = 2e-4, 0.5
    sc = _scene(e=e, mu=0.0)
    cube = sc.add_polyhedra(ConvexPolyhedron.cube(L), [[0.0, 0.0, 0.0]], material="stone")
    sc.add_spheres([[0.0, 0.5 * L + R - d, 0.0]], R, material="glass", velocities=[[0.0, -0.3, 0.0]])
    sim = Simulation(sc, dt=1e-6, device=device)
    ct = _contact(sim)
    m_s = 4.0 / 3.0 * math.pi * R**3 * 2500.0
    m_c = L**3 * 2000.0
    m_star = m_s * m_c / (m_s + m_c)
    le = math.log(e)
    zeta = -le / math.sqrt(math.pi**2 + le * le)
    v_n = -0.3  # sphere (j) towards the cube: v_rel . n with n = +y
    assert cube.tolist() == [0]
    expected = K_N * d - 2.0 * zeta * math.sqrt(K_N * m_star) * v_n
    assert float(ct.force[0][1]) == pytest.approx(expected, rel=1e-12)


def test_sphere_at_rest_on_a_cube_carries_its_weight(device):
    sc = _scene(e=0.3, mu=0.5, gravity=(0.0, -G, 0.0))
    sc.add_plane((0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    sc.add_polyhedra(ConvexPolyhedron.cube(L), [[0.0, 0.5 * L, 0.0]], material="stone")
    sc.add_spheres([[0.0, L + R, 0.0]], R, material="glass")  # centred: no tilt of the cube, no rolling
    sim = Simulation(sc, device=device)
    sim.step(int(round(0.4 / sim.dt)))
    ct = sim.frame().contacts
    m_s = 4.0 / 3.0 * math.pi * R**3 * 2500.0
    m_c = L**3 * 2000.0
    kinds = np.asarray(ct.kind)
    sphere = np.flatnonzero(kinds == 9)
    floor = np.flatnonzero(np.asarray(ct.j) < 0)
    assert sphere.size == 1 and floor.size >= 1
    np.testing.assert_allclose(np.asarray(ct.force)[sphere[0]], [0.0, m_s * G, 0.0], rtol=1e-6, atol=1e-9 * m_s * G)
    total = np.asarray(ct.force)[floor].sum(axis=0)  # the force on the floor (j) from the cube
    np.testing.assert_allclose(total, [0.0, -(m_s + m_c) * G, 0.0], rtol=1e-6, atol=1e-9 * m_c * G)


def _impact_energy(device, cube: bool) -> float:
    sc = _scene(e=1.0, mu=0.0)
    v0 = 1.0
    if cube:
        sc.add_polyhedra(ConvexPolyhedron.cube(L), [[0.0, 0.0, 0.0]], material="stone")
        sc.add_spheres([[0.006, 0.5 * L + R + 1e-4, -0.004]], R, material="glass", velocities=[[0.0, -v0, 0.0]])
    else:
        sc.add_plane((0.0, 0.5 * L, 0.0), (0.0, 1.0, 0.0))
        sc.add_spheres([[0.006, 0.5 * L + R + 1e-4, -0.004]], R, material="glass", velocities=[[0.0, -v0, 0.0]])
    sim = Simulation(sc, device=device)
    e0 = sim.kinetic_energy()
    touched = False
    for _ in range(20000):
        sim.step(1)
        n = len(sim.frame().contacts)
        touched |= n > 0
        if touched and n == 0:
            break
    assert touched and len(sim.frame().contacts) == 0
    if cube:  # the cube took momentum and spin from an off-centre hit
        assert abs(float(sim.by_id("vel")[0, 1])) > 0.1 * v0 and np.linalg.norm(sim.by_id("omega")[0]) > 1.0
    return sim.kinetic_energy() / e0 - 1.0


def test_elastic_sphere_cube_impact_keeps_its_energy_as_a_wall_impact_does(device):
    bound = (math.pi / 100.0) ** 2 / 4.0  # (omega dt)^2 / 4 at dt = T_c / 100
    wall = _impact_energy(device, cube=False)
    cube = _impact_energy(device, cube=True)
    assert abs(wall) < bound
    assert abs(cube) < bound, (cube, wall)


def test_a_mixed_pouring_forms_every_pair_type(device):
    sc = _scene(e=0.3, mu=0.5, gravity=(0.0, -G, 0.0))
    sc.add_box((0.0, 0.0, 0.0), (0.03, 0.3, 0.03))
    rng = np.random.default_rng(3)
    # a column of cubes and spheres, alternating, slightly off-axis: they land on each other
    xs = [(0.015 + 0.002 * rng.uniform(-1, 1), 0.012 + 0.02 * k, 0.015 + 0.002 * rng.uniform(-1, 1))
          for k in range(10)]
    cubes = xs[0::2]
    spheres = xs[1::2]
    quats = rng.normal(size=(len(cubes), 4))
    sc.add_polyhedra(ConvexPolyhedron.cube(0.01), cubes, material="stone", orientations=quats)
    sc.add_spheres(spheres, R, material="glass")
    sim = Simulation(sc, device=device)
    sim.step(int(round(0.3 / sim.dt)))
    kinds = set(np.asarray(sim.frame().contacts.kind).tolist())
    assert 9 in kinds and 1 in kinds and kinds & {6, 7, 8} and kinds & {2, 3, 4, 5}, kinds


def test_a_mixed_run_writes_results_that_info_reads(tmp_path, device):
    """A mixed run's results: `tracdem info` counts the cubes by shape and the spheres (particle_shape -1)."""
    from typer.testing import CliRunner

    from tracdem.cli import app

    sc = _scene(e=0.3, mu=0.5, gravity=(0.0, -G, 0.0))
    sc.add_plane((0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    sc.add_polyhedra(ConvexPolyhedron.cube(L), [[0.0, 0.5 * L, 0.0]], material="stone")
    sc.add_spheres([[0.0, L + R, 0.0], [0.03, R, 0.0]], R, material="glass")
    Simulation(sc, device=device).run(0.01, out_dir=tmp_path / "mixed", output_interval=0.005, vtk=False)
    result = CliRunner().invoke(app, ["info", str(tmp_path / "mixed")], env={"COLUMNS": "200"})
    assert result.exit_code == 0, result.output
    assert "1 particles; spheres: 2 particles" in result.output and "sphere-polyhedron 1" in result.output

"""Polyhedra against finite convex polygon walls: the solid right prism over the polygon (issue 3, item 2).

References:
- A polygon larger than the particle's footprint is, for a particle over its interior, the same solid as the
  infinite plane through it: a cube settling face down gives the same contact (depth W / (k_v A) = 3.924 um,
  force = weight, area 1 cm^2, face-wall) and the same trajectory as on the plane, to rounding (the two paths
  differ only in the order of floating-point operations: the plane by the half-space routine, the polygon by the
  pair routine against its prism).
- Over the polygon's edge the contact is the particle's overlap with the (semi-infinite) prism: V, centroid and
  S against scipy's HalfspaceIntersection of the cube's face planes with the prism's planes (the polygon's plane
  and one side plane per edge, no bottom: the prism's finite depth of 4 R_max must not show), at random
  orientations and positions, within 1e-9 of the cube's own volume, length and face area as in
  tests/shapes/test_overlap.py. Aligned and half over the edge by d: V = L^2 d / 2 and S = (-L d, -L^2 / 2, 0)
  (half the bottom face and the strip of the inner side face in the slab: the normal leans away from the table,
  so the force on the cube pushes it off the edge, as V falls when the cube moves that way).
- Two-sided: a cube pressed against the polygon from below gets the normal (0, +1, 0) (from the particle into
  the wall) and the force on the wall along +y.
- A cube resting with its centre of mass beyond the edge tips over the edge and falls; one with its centre over
  the polygon stays (static check of the edge support).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tracdem import ContactModel, Scene
from tracdem.core.frame import CONTACT_KINDS
from tracdem.shapes.polyhedron import ConvexPolyhedron
from tracdem.simulation import Simulation

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "shapes"))
from test_overlap import planes_in, reference_overlap  # noqa: E402

L = 0.01  # m
RHO = 2000.0  # kg/m^3
K_V = 5.0e7  # N/m^3
G = 9.81
WEIGHT = RHO * L**3 * G
# a square "table" top in the plane y = 0: x in [-0.05, 0], z in [-0.05, 0.05], normal +y (counter-clockwise seen
# from +y)
TABLE = [(-0.05, 0.0, -0.05), (-0.05, 0.0, 0.05), (0.0, 0.0, 0.05), (0.0, 0.0, -0.05)]


def _scene(wall: str, gravity=(0.0, -G, 0.0), mu: float = 0.5) -> Scene:
    sc = Scene(gravity=gravity)
    sc.add_material("stone", density=RHO)
    model = ContactModel(model="volume", k_n=K_V, k_t=0.5 * K_V, restitution=0.1, friction_static=mu)
    sc.set_contact("particle-particle", model)
    sc.set_contact("particle-wall", model)
    if wall == "plane":
        sc.add_plane((0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    elif wall == "big":
        sc.add_polygon([(-0.05, 0.0, -0.05), (-0.05, 0.0, 0.05), (0.05, 0.0, 0.05), (0.05, 0.0, -0.05)])
    elif wall == "octagon":  # its prisms have 16 vertices: the kernel variant with the full-size scratch
        t = -2.0 * np.pi * np.arange(8) / 8  # counter-clockwise about +y (the normal)
        sc.add_polygon(np.column_stack([0.05 * np.cos(t), np.zeros(8), 0.05 * np.sin(t)]))
    else:
        sc.add_polygon(TABLE)
    return sc


@pytest.mark.parametrize("polygon, small_scratch", [("big", True), ("octagon", False)])
def test_polygon_interior_equals_plane(device, polygon, small_scratch):
    runs = {}
    for wall in ("plane", polygon):
        sc = _scene(wall)
        sc.add_polyhedra(ConvexPolyhedron.cube(L), [[0.001, 0.5 * L, 0.002]], material="stone",
                         orientations=[Rotation.from_euler("y", 20, degrees=True).as_quat()])
        sim = Simulation(sc, dt="auto", device=device)
        sim.step(int(round(0.05 / sim.dt)))
        runs[wall] = sim.frame()
        if wall == polygon:
            assert sim.model.small_shapes == small_scratch
    a, b = runs["plane"], runs[polygon]
    ca, cb = a.contacts, b.contacts
    assert len(ca) == len(cb) == 1 and cb.j[0] == -1
    depth_ref = WEIGHT / (K_V * L * L)
    assert cb.depth[0] == pytest.approx(depth_ref, rel=0.01)
    assert cb.area[0] == pytest.approx(L * L, rel=1e-9)
    np.testing.assert_allclose(cb.force[0], [0.0, -WEIGHT, 0.0], atol=1e-3 * WEIGHT)
    assert CONTACT_KINDS[int(cb.kind[0])] == "face-wall"
    for name in ("depth", "volume", "area"):
        np.testing.assert_allclose(getattr(cb, name), getattr(ca, name), rtol=1e-9)
    np.testing.assert_allclose(cb.force, ca.force, rtol=0, atol=1e-9 * WEIGHT)
    np.testing.assert_allclose(cb.point, ca.point, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.particles.position, a.particles.position, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.particles.orientation, a.particles.orientation, rtol=0, atol=1e-9)


def _prism_planes():
    """The semi-infinite solid under TABLE: y <= 0 and inside the four side planes."""
    n = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 0.0, 1.0]])
    d = np.array([0.0, 0.05, 0.0, 0.05, 0.05])
    return n, d


def _frame_at(device, positions, quats):
    sc = _scene("table", gravity=(0.0, 0.0, 0.0))
    sc.add_polyhedra(ConvexPolyhedron.cube(L), positions, material="stone", orientations=quats)
    sim = Simulation(sc, dt="auto", device=device)
    return sim.frame()


def test_half_over_the_edge_analytic(device):
    d = 2.0e-5
    fr = _frame_at(device, [[0.0, 0.5 * L - d, 0.0]], [[0.0, 0.0, 0.0, 1.0]])
    c = fr.contacts
    assert len(c) == 1
    # the overlap is the box [-L/2, 0] x [-d, 0] x [-L/2, L/2]; on the cube's surface lie half its bottom face
    # (-y, L^2 / 2) and the strip of its -x face in the slab (-x, L d); the z strips cancel
    s_ref = np.array([-L * d, -0.5 * L * L, 0.0])
    assert c.volume[0] == pytest.approx(0.5 * L * L * d, rel=1e-9)
    assert c.area[0] == pytest.approx(np.linalg.norm(s_ref), rel=1e-9)
    np.testing.assert_allclose(c.point[0], [-0.25 * L, -0.5 * d, 0.0], atol=1e-12)
    np.testing.assert_allclose(c.normal[0], s_ref / np.linalg.norm(s_ref), atol=1e-12)


def test_random_poses_over_the_edge_match_scipy(device):
    rng = np.random.default_rng(7)
    cube = ConvexPolyhedron.cube(L)
    n = 60
    rots = Rotation.random(n, random_state=rng)
    # centres near the edge x = 0 (and some near the corner x = 0, z = 0.05), just deep enough to touch
    pos = np.zeros((n, 3))
    pos[:, 0] = rng.uniform(-0.6 * L, 0.6 * L, n)
    pos[:, 2] = np.where(rng.random(n) < 0.3, 0.05 + rng.uniform(-0.6 * L, 0.6 * L, n), rng.uniform(-0.02, 0.02, n))
    low = np.min(np.einsum("nab,vb->nva", rots.as_matrix(), cube.vertices)[:, :, 1], axis=1)  # lowest vertex
    pos[:, 1] = -low - rng.uniform(1e-5, 1e-3, n)
    vs = cube.volume
    checked = 0
    for k in range(n):  # one particle per simulation: each pose on its own
        fr = _frame_at(device, pos[k:k + 1], rots[k].as_quat()[None])
        na, da = planes_in(cube, rots[k].as_matrix(), pos[k])
        nb, db = _prism_planes()
        v_ref, c_ref, s_ref, _ = reference_overlap(na, da, nb, db)
        c = fr.contacts
        if v_ref <= 1e-9 * vs:
            assert len(c) == 0 or c.volume[0] <= 1e-9 * vs
            continue
        assert len(c) == 1
        checked += 1
        assert abs(c.volume[0] - v_ref) <= 1e-9 * vs
        assert np.max(np.abs(c.point[0] - c_ref)) <= 1e-9 * L * max(1.0, 1e-6 * vs / v_ref)
        s = c.area[0] * c.normal[0]
        assert np.max(np.abs(s - s_ref)) <= 1e-9 * L * L
    assert checked >= 30


def test_two_sided_from_below(device):
    sc = _scene("big", gravity=(0.0, G, 0.0))  # "gravity" upwards: the cube presses on the underside
    sc.add_polyhedra(ConvexPolyhedron.cube(L), [[0.0, -0.5 * L, 0.0]], material="stone")
    sim = Simulation(sc, dt="auto", device=device)
    sim.step(int(round(0.05 / sim.dt)))
    c = sim.frame().contacts
    assert len(c) == 1
    np.testing.assert_allclose(c.normal[0], [0.0, 1.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(c.force[0], [0.0, WEIGHT, 0.0], atol=1e-3 * WEIGHT)
    assert c.depth[0] == pytest.approx(WEIGHT / (K_V * L * L), rel=0.01)


@pytest.mark.parametrize("x_centre, falls", [(0.3 * L, True), (-0.2 * L, False)])
def test_tipping_over_the_edge(device, x_centre, falls):
    sc = _scene("table")
    sc.add_polyhedra(ConvexPolyhedron.cube(L), [[x_centre, 0.5 * L, 0.0]], material="stone")
    sim = Simulation(sc, dt="auto", device=device)
    sim.step(int(round(0.25 / sim.dt)))
    fr = sim.frame()
    y = fr.particles.position[0, 1]
    if falls:
        assert y < -0.5 * L  # past the table top: it tipped over the edge and dropped
        assert len(fr.contacts) == 0
    else:
        assert y == pytest.approx(0.5 * L, abs=1e-5)
        assert np.linalg.norm(fr.particles.velocity[0]) < 1e-4

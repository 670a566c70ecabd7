"""Finite convex polygon walls (Scene.add_polygon) against infinite planes and closest-point geometry.

References (scene/model.py, collide/geometry.py): a sphere touches a two-sided convex polygon when the polygon's
closest point q to the centre x is nearer than R; then ``d = R - |x - q|``, the contact point is q and the normal
(from the particle into the wall) is ``(q - x) / |q - x|``.
- Over the polygon's interior q is the foot of the perpendicular, exactly as for the infinite plane through it:
  the same contact, and the same motion, to rounding (the two compute s with different operations: rel 1e-12).
- Beyond an edge (or a corner) q lies on that edge (corner), and the normal is tilted accordingly.
- Outside the footprint by more than R there is nothing: a dropped sphere falls past the polygon's plane.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tracdem import ContactModel, Scene
from tracdem.simulation import Simulation

R = 0.005  # m
RHO = 2500.0
K_N = 1.0e4
HALF = 0.05  # the square polygon spans [-HALF, HALF]^2 in the plane y = 0
SQUARE_CCW = [[-HALF, 0.0, -HALF], [-HALF, 0.0, HALF], [HALF, 0.0, HALF], [HALF, 0.0, -HALF]]  # normal +y


def _scene(wall: str, positions, velocities=None, omegas=None, gravity=(0.0, 0.0, 0.0)) -> Scene:
    sc = Scene(gravity=gravity)
    sc.add_material("glass", density=RHO)
    model = ContactModel(k_n=K_N, restitution=0.5, friction_static=0.4, rolling_friction=0.01)
    sc.set_contact("particle-particle", model)
    sc.set_contact("particle-wall", model)
    if wall == "plane":
        sc.add_plane((0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    elif wall == "polygon":
        sc.add_polygon(SQUARE_CCW)
    elif wall == "polygon-reversed":
        sc.add_polygon(SQUARE_CCW[::-1])  # normal -y: two-sided, must not matter
    sc.add_spheres(positions, R, material="glass", velocities=velocities, angular_velocities=omegas)
    return sc


def _contacts_equal(a, b, rel=1e-12):
    assert len(a) == len(b) == 1
    assert a.j[0] == b.j[0] == -1
    assert a.depth[0] == pytest.approx(b.depth[0], rel=rel)
    assert a.area[0] == pytest.approx(b.area[0], rel=1e-9)  # R^2 - s^2 cancels digits (test_traction.py)
    np.testing.assert_allclose(a.normal[0], b.normal[0], atol=1e-15)
    np.testing.assert_allclose(a.point[0], b.point[0], atol=1e-15)
    np.testing.assert_allclose(a.force[0], b.force[0], rtol=rel, atol=rel * np.linalg.norm(b.force[0]))


@pytest.mark.parametrize("polygon", ["polygon", "polygon-reversed"])
def test_polygon_interior_contact_equals_plane(device, polygon):
    x = [[0.012, R - 2.0e-5, -0.031]]
    v = [[0.3, -0.2, 0.1]]
    w = [[5.0, -3.0, 7.0]]
    sims = {k: Simulation(_scene(k, x, v, w, gravity=(0.0, -9.81, 0.0)), dt=2e-5, device=device)
            for k in ("plane", polygon)}
    _contacts_equal(sims[polygon].frame().contacts, sims["plane"].frame().contacts)
    ct = sims["plane"].frame().contacts
    np.testing.assert_allclose(ct.normal[0], [0.0, -1.0, 0.0], atol=0)
    # and the same motion: bouncing, sliding and rolling over the interior for 2000 steps
    for _ in range(20):
        for s in sims.values():
            s.step(100)
        a, b = (sims[k] for k in (polygon, "plane"))
        for name in ("pos", "vel", "omega"):
            pa, pb = getattr(a.state, name).numpy(), getattr(b.state, name).numpy()
            np.testing.assert_allclose(pa, pb, rtol=1e-10, atol=1e-10 * np.max(np.abs(pb)))
    x_end = sims[polygon].state.pos.numpy()[0]
    assert abs(x_end[0]) < HALF and abs(x_end[2]) < HALF  # it stayed over the interior
    assert abs(x_end[1] - R) < 0.1 * R  # resting on it


@pytest.mark.parametrize("where", ["edge", "corner", "below-interior"])
def test_polygon_edge_and_corner_normal(device, where):
    if where == "edge":  # beyond the edge x = HALF, above the plane
        x = np.array([HALF + 0.6 * R, 0.5 * R, 0.01])
        q = np.array([HALF, 0.0, 0.01])
    elif where == "corner":  # beyond the corner (HALF, 0, HALF)
        x = np.array([HALF + 0.4 * R, 0.3 * R, HALF + 0.5 * R])
        q = np.array([HALF, 0.0, HALF])
    else:  # under the interior: two-sided, pushed down
        x = np.array([0.01, -0.9 * R, 0.02])
        q = np.array([0.01, 0.0, 0.02])
    sim = Simulation(_scene("polygon", [x]), dt=2e-5, device=device)
    ct = sim.frame().contacts
    assert len(ct) == 1 and (ct.i[0], ct.j[0], ct.kind[0]) == (0, -1, 1)
    s = np.linalg.norm(q - x)
    n = (q - x) / s
    assert ct.depth[0] == pytest.approx(R - s, rel=1e-12)
    np.testing.assert_allclose(ct.point[0], q, atol=1e-15)
    np.testing.assert_allclose(ct.normal[0], n, atol=1e-14)
    f = K_N * (R - s) * n  # on the wall, along n (at rest: no damping, no friction)
    np.testing.assert_allclose(ct.force[0], f, rtol=1e-12, atol=1e-14 * np.linalg.norm(f))
    assert ct.area[0] == pytest.approx(math.pi * (R**2 - s**2), rel=1e-10)
    # the particle is pushed away from the closest point
    sim.step()
    assert np.dot(sim.state.vel.numpy()[0], -n) > 0.0


def test_sphere_outside_footprint_falls_past(device):
    x0 = [[HALF + 1.05 * R, 2.0 * R, 0.0]]  # 1.05 R beyond the edge: never touches
    sim = Simulation(_scene("polygon", x0, gravity=(0.0, -9.81, 0.0)), dt=2e-5, device=device)
    touched = 0
    while sim.state.pos.numpy()[0, 1] > -3.0 * R:
        touched += len(sim.frame().contacts)
        sim.step(20)
    assert touched == 0
    # free fall: y(t) = y0 - g t^2 / 2 (leapfrog, kick first: y_n = y0 - g dt^2 n (n + 1) / 2)
    n = sim.step_count
    assert sim.state.pos.numpy()[0, 1] == pytest.approx(2.0 * R - 9.81 * sim.dt**2 * n * (n + 1) / 2.0, rel=1e-12)
    # 0.95 R beyond the edge it hits the edge, is pushed outwards (tilted normal) and falls past too
    x1 = [[HALF + 0.95 * R, 2.0 * R, 0.0]]
    sim = Simulation(_scene("polygon", x1, gravity=(0.0, -9.81, 0.0)), dt=2e-5, device=device)
    touched = 0
    while sim.state.pos.numpy()[0, 1] > -3.0 * R:
        touched += len(sim.frame().contacts)
        sim.step(5)
    assert touched > 0 and sim.state.vel.numpy()[0, 0] > 0.0
    # with its centre over the footprint (0.5 R inside the edge) it lands and stays
    x2 = [[HALF - 0.5 * R, 2.0 * R, 0.0]]
    sim = Simulation(_scene("polygon", x2, gravity=(0.0, -9.81, 0.0)), dt=2e-5, device=device)
    sim.step(int(round(0.2 / sim.dt)))
    ct = sim.frame().contacts
    assert len(ct) == 1
    np.testing.assert_allclose(ct.normal[0], [0.0, -1.0, 0.0], atol=1e-12)
    assert sim.state.pos.numpy()[0, 1] == pytest.approx(R, rel=0.01)

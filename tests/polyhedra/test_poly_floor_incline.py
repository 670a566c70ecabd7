"""A cube on a floor and on an incline with the overlap-volume law (physics.md, "Polyhedra").

References (10 mm cube, density 2000 kg/m^3: m = 2e-3 kg, W = m g = 0.01962 N; k_v = 5e7 N/m^3):

- At rest on a floor, face down: the elastic force ``k_v V`` carries the weight, so ``V = W / k_v`` and the
  equivalent depth is ``d = V / A = W / (k_v A) = 3.924 um`` with ``A = L^2 = 1 cm^2`` (physics.md: "a 10 mm cube
  resting on a face sinks 3.9 um"); the contact force on the wall is ``(0, -W, 0)``, the traction
  ``W / A = 196.2 Pa`` and the kind face-wall. The damping term vanishes at rest and the face-face overlap is a
  linear spring ``k_v A d`` (omega_0 = sqrt(k_v A / m) = 1581 rad/s, zeta = 0.59 for e = 0.1), so the release
  rings down as ``exp(-zeta omega_0 t)``: after 0.05 s by e^-46. What is left is rounding, far inside the brief's
  1 % (depth) and 0.1 % (force).
- On an incline of angle theta with Coulomb friction mu (mu_s = mu_k): at rest when ``tan(theta) < mu``; otherwise
  it slides with ``a = g (sin(theta) - mu cos(theta))`` (the normal force is ``m g cos(theta)`` exactly once the
  normal motion has rung down, and the kinetic friction ``mu_k |F_n|``). The fit of s(t) = s0 + v0 t + a t^2 / 2
  over t in [0.02, 0.2] s leaves out the release transient; leapfrog positions are exact for constant
  acceleration, so the 2 % of the brief is a wide margin.
- Static case, the quasi-static displacement of the centre along the slope: the tangential spring carries
  ``m g sin(theta)`` with stiffness ``k_t,v A`` (deflection ``m g sin(theta) / (k_t,v A)``), and the friction force
  at the base has a moment ``F_t L / 2`` about the centre that the normal force balances by moving its line of
  action downhill by ``e = tan(theta) L / 2``: the overlap becomes a wedge ``d(x) = d0 + alpha x`` whose centroid
  lies at ``alpha L^2 / (12 d0)``, so ``alpha = 6 d0 tan(theta) / L`` and the centre (L/2 above the base) moves by
  ``alpha L / 2 = 3 d0 tan(theta)``, d0 = m g cos(theta) / (k_v A). Both terms are linear in small quantities
  (alpha ~ 1e-3); 5 % covers the neglected second-order terms and the ring-down left after 0.25 s.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tracdem import ContactModel, Scene
from tracdem.core.frame import CONTACT_KINDS
from tracdem.shapes.polyhedron import ConvexPolyhedron
from tracdem.simulation import Simulation

L = 0.01  # m
RHO = 2000.0  # kg/m^3
K_V = 5.0e7  # N/m^3
K_TV = 2.5e7  # N/m^3
G = 9.81
MASS = RHO * L**3
WEIGHT = MASS * G


def _scene(normal, mu: float, e: float = 0.1) -> Scene:
    sc = Scene(gravity=(0.0, -G, 0.0))
    sc.add_material("stone", density=RHO)
    model = ContactModel(model="volume", k_n=K_V, k_t=K_TV, restitution=e, friction_static=mu)
    sc.set_contact("particle-particle", model)
    sc.set_contact("particle-wall", model)
    sc.add_plane((0.0, 0.0, 0.0), tuple(normal))
    return sc


def test_cube_settles_on_floor(device):
    sc = _scene((0.0, 1.0, 0.0), mu=0.5)
    # released at rest, face down, just touching: it sinks to its resting overlap and rings down
    sc.add_polyhedra(ConvexPolyhedron.cube(L), [[0.0, 0.5 * L, 0.0]], material="stone")
    sim = Simulation(sc, dt="auto", device=device)
    sim.step(int(round(0.05 / sim.dt)))
    fr = sim.frame()
    c = fr.contacts
    assert len(c) == 1 and c.j[0] == -1 and c.i[0] == 0

    depth_ref = WEIGHT / (K_V * L * L)  # 3.924 um
    print(f"\nfloor: depth {c.depth[0] * 1e6:.6f} um (ref {depth_ref * 1e6:.6f}), force {c.force[0]} N "
          f"(W = {WEIGHT:.6g}), area {c.area[0] * 1e4:.6f} cm^2, traction {c.traction_magnitude[0]:.6f} Pa, "
          f"kind {CONTACT_KINDS[int(c.kind[0])]}")
    assert depth_ref == pytest.approx(3.924e-6, rel=1e-3)
    assert c.depth[0] == pytest.approx(depth_ref, rel=0.01)
    assert c.volume[0] == pytest.approx(WEIGHT / K_V, rel=0.01)
    assert c.area[0] == pytest.approx(L * L, rel=1e-9)
    # force on the wall from the cube: (0, -W, 0); normal from the particle into the wall
    np.testing.assert_allclose(c.force[0], [0.0, -WEIGHT, 0.0], rtol=0, atol=1e-3 * WEIGHT)
    np.testing.assert_allclose(c.normal[0], [0.0, -1.0, 0.0], atol=1e-9)
    assert c.traction_magnitude[0] == pytest.approx(WEIGHT / (L * L), rel=1e-3)  # 196.2 Pa
    assert CONTACT_KINDS[int(c.kind[0])] == "face-wall"
    # overlap centroid: the middle of the slab below the plane
    np.testing.assert_allclose(c.point[0], [0.0, -0.5 * depth_ref, 0.0], atol=1e-3 * depth_ref)
    assert fr.kinetic_energy < 1e-12 * WEIGHT * L


def _incline_run(device, theta_deg: float, mu: float, t_end: float, every: int = 10):
    th = math.radians(theta_deg)
    normal = np.array([-math.sin(th), math.cos(th), 0.0])  # plane through the origin, tilted about z
    downhill = -np.array([math.cos(th), math.sin(th), 0.0])
    sc = _scene(normal, mu)
    d0 = MASS * G * math.cos(th) / (K_V * L * L)
    # body y onto the plane normal: rotation by theta about z
    q = [0.0, 0.0, math.sin(0.5 * th), math.cos(0.5 * th)]
    sc.add_polyhedra(ConvexPolyhedron.cube(L), [(0.5 * L - d0) * normal], material="stone", orientations=[q])
    sim = Simulation(sc, dt="auto", device=device)
    rows = []
    for _ in range(int(round(t_end / sim.dt / every))):
        sim.step(every)
        x, v = sim.state.pos.numpy()[0], sim.state.vel.numpy()[0]
        rows.append((sim.time, float(x @ downhill), float(v @ downhill), float(x @ normal)))
    return sim, np.array(rows), d0


def test_cube_static_on_incline(device):
    theta, mu = 10.0, 0.3  # tan(theta) = 0.176 < mu
    th = math.radians(theta)
    sim, r, d0 = _incline_run(device, theta, mu, 0.25)
    s_ref = MASS * G * math.sin(th) / (K_TV * L * L) + 3.0 * d0 * math.tan(th)
    s_end = r[-1, 1]
    print(f"\nstatic incline: displacement {s_end * 1e6:.4f} um (quasi-static ref {s_ref * 1e6:.4f} um), "
          f"speed {r[-1, 2]:.3e} m/s, max |s| {np.max(np.abs(r[:, 1])) * 1e6:.4f} um")
    assert s_end == pytest.approx(s_ref, rel=0.05)
    # it never slides off: at most twice the static deflection (release overshoot of the springs)
    assert np.max(np.abs(r[:, 1])) < 2.0 * s_ref
    assert abs(r[-1, 2]) < 1e-4  # m/s (a sliding cube would not stop; 0.25 s of g sin(theta) is 0.43 m/s)
    # still face down on the plane
    fr = sim.frame()
    assert len(fr.contacts) == 1 and CONTACT_KINDS[int(fr.contacts.kind[0])] == "face-wall"


def test_cube_slides_down_incline(device):
    theta, mu = 25.0, 0.3  # tan(theta) = 0.466 > mu
    th = math.radians(theta)
    a_ref = G * (math.sin(th) - mu * math.cos(th))
    sim, r, d0 = _incline_run(device, theta, mu, 0.2)
    sel = r[:, 0] >= 0.02
    a_fit = 2.0 * np.polyfit(r[sel, 0], r[sel, 1], 2)[0]
    print(f"\nsliding incline: a = {a_fit:.6f} m/s^2 (ref {a_ref:.6f}, rel {a_fit / a_ref - 1:+.2e})")
    assert a_fit == pytest.approx(a_ref, rel=0.02)
    # it slides on its face: the centre keeps its height above the plane (no tumbling)
    assert np.max(np.abs(r[:, 3] - (0.5 * L - d0))) < 0.01 * L
    fr = sim.frame()
    assert len(fr.contacts) == 1 and CONTACT_KINDS[int(fr.contacts.kind[0])] == "face-wall"

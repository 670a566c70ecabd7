"""Head-on face-to-face impact of two aligned cubes (gravity 0): restitution and contact duration.

Reference. Two aligned cubes of side L approaching along x overlap in a box ``d x L x L``: the contact area
(physics.md: ``A = |S|``, the vector area of the overlap's faces on i; the four side faces cancel) stays
``A = L^2`` during the whole contact, so the volume law ``F_n = k_v V + c_n v_n = k_v A d + c_n v_n`` is the linear
spring-dashpot with ``k = k_v A`` and ``c_n = 2 zeta sqrt(k m*)`` (``m* = m / 2``). The LSD analysis
(tests/verification/test_impact.py) applies unchanged:

    T_c = pi / (omega_0 sqrt(1 - zeta^2)),  omega_0 = sqrt(k_v A / m*),   v_out = -e v_in

Integrator error (leapfrog, the contact kernel reading the predicted v_{n+1}): the damping force jumps on at first
touch and off at separation, and a step misplaces each jump by up to one step; with the (omega_0 dt)^2 of the
scheme

    |e_measured / e - 1| <= 2 zeta omega_0 dt + (omega_0 dt)^2,    |T / T_c - 1| <= 2 (omega_0 dt)^2

(the duration from the linearly interpolated zero crossings of d(t) sees only the O(dt^2) position errors). dt is
chosen so that the restitution bound is at most 0.5 % (well below the 2 % of the brief) and so that T_c / dt is
not an integer; the initial gap puts the first touch between two steps.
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
RHO = 2000.0
K_V = 5.0e7  # N/m^3
V = 0.2  # m/s, approach speed
MASS = RHO * L**3
M_STAR = 0.5 * MASS
OMEGA_0 = math.sqrt(K_V * L * L / M_STAR)  # 2236 rad/s


@pytest.mark.parametrize("e", [1.0, 0.5, 0.1])
def test_face_face_restitution(device, e):
    model = ContactModel(model="volume", k_n=K_V, restitution=e)
    zeta = model.zeta
    # omega_0 dt <= 0.01 and 2 zeta omega_0 dt <= 0.005; the factor 0.987 keeps T_c / dt off an integer
    w_dt = 0.987 * min(0.01, 0.0025 / zeta if zeta > 0 else 1.0)
    dt = w_dt / OMEGA_0
    bound_e = 2.0 * zeta * w_dt + w_dt**2
    bound_t = 2.0 * w_dt**2
    t_c = math.pi / (OMEGA_0 * math.sqrt(1.0 - zeta**2))

    sc = Scene(gravity=(0.0, 0.0, 0.0))
    sc.add_material("stone", density=RHO)
    sc.set_contact("particle-particle", model)
    gap = 0.37 * V * dt  # first touch 0.37 steps in
    sc.add_polyhedra(ConvexPolyhedron.cube(L), [[-0.5 * (L + gap), 0.0, 0.0], [0.5 * (L + gap), 0.0, 0.0]],
                     material="stone", velocities=[[0.5 * V, 0.0, 0.0], [-0.5 * V, 0.0, 0.0]])
    sim = Simulation(sc, dt=dt, device=device)
    n = int(1.3 * t_c / dt)
    t, d = np.empty(n + 1), np.empty(n + 1)
    t[0], d[0] = 0.0, -gap
    kinds = set()
    for k in range(1, n + 1):
        sim.step(1)
        x = sim.state.pos.numpy()
        t[k], d[k] = sim.time, L - (x[1, 0] - x[0, 0])
        if k == n // 2:
            fr = sim.frame()
            kinds |= {CONTACT_KINDS[int(v)] for v in fr.contacts.kind}
            # during the contact: the area is the full face and the depth the overlap thickness
            assert fr.contacts.area[0] == pytest.approx(L * L, rel=1e-9)
            assert fr.contacts.depth[0] == pytest.approx(d[k], rel=1e-6)
    vel = sim.state.vel.numpy()
    e_meas = (vel[1, 0] - vel[0, 0]) / V
    zeros = np.flatnonzero(np.sign(d[:-1]) != np.sign(d[1:]))
    cross = [t[i] + (t[i + 1] - t[i]) * (-d[i]) / (d[i + 1] - d[i]) for i in zeros]
    assert len(cross) == 2, f"expected one contact (two zero crossings of the overlap), got {cross}"
    duration = cross[1] - cross[0]
    print(f"\ne = {e}: omega_0 dt = {w_dt:.4g}, e_measured = {e_meas:.6f} (rel {e_meas / e - 1:+.2e}, bound "
          f"{bound_e:.2e}), T = {duration * 1e3:.5f} ms (T_c {t_c * 1e3:.5f}, rel {duration / t_c - 1:+.2e}, "
          f"bound "
          f"{bound_t:.2e})")
    assert kinds == {"face-face"}
    assert abs(e_meas / e - 1.0) <= bound_e
    assert abs(e_meas / e - 1.0) <= 0.02
    assert abs(duration / t_c - 1.0) <= bound_t
    # aligned, central: no spin, no sideways motion
    assert np.max(np.abs(sim.state.omega.numpy())) < 1e-9
    assert np.max(np.abs(vel[:, 1:])) < 1e-12
    np.testing.assert_allclose(vel[0, 0] + vel[1, 0], 0.0, atol=1e-14)

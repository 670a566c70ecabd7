"""A sphere launched sliding without spin on a frictional plane ends rolling at 5/7 of its speed.

Reference (rigid sphere, Coulomb friction mu, I = 2/5 m R^2): while it slips, the friction ``mu m g`` decelerates
the centre and spins the sphere up,

    v(t) = v0 - mu g t,   omega(t) R = 5/2 mu g t,

until ``v = omega R`` at ``t_s = 2 v0 / (7 mu g)``; from then on it rolls at ``v = 5/7 v0`` (angular momentum about
the contact line is conserved: m v0 R = m v R + I omega).

Model differences, all bounded well inside the 1 % asked:
- the contact point lies at the depth ``delta = m g / k_n`` below the centre, so the lever arm is ``R - delta``:
  ``v_end = v0 / (1 + 0.4 R^2 / (R - delta)^2)``, relative shift ``0.8/1.4 delta/R`` (delta/R = 1e-3 here, 6e-4);
  rolling then means ``omega (R - delta) = v``, so ``omega R / v - 1 = delta/(R - delta)`` (1e-3);
- after slip ends, the tangential spring, loaded to ``mu m g``, rings at ``omega_t = sqrt(3.5 k_t / m)`` with a
  velocity amplitude up to ``3.5 mu g / omega_t`` (0.5 % of v_end here) that the tangential damping
  (``c_t = 0.5 c_n``, e = 0.5) removes within a few periods (period 3 ms); the velocity is read at
  ``t = 1.5 t_s`` (about 50 ms after slip ended) and averaged over one period;
- the leapfrog integration error is O((omega_t dt)^2), at most (pi/50)^2 = 4e-3 at dt = "auto" (T_c/50 or finer).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tracdem import ContactModel, Scene
from tracdem.simulation import Simulation

R = 0.01  # m
RHO = 2500.0
K_N = 1.0e4  # N/m
MU = 0.3
G = 9.81
V0 = 1.0  # m/s


def test_sliding_sphere_ends_rolling_at_five_sevenths(device):
    mass = 4.0 / 3.0 * math.pi * R**3 * RHO
    delta = mass * G / K_N  # resting overlap
    model = ContactModel(k_n=K_N, restitution=0.5, friction_static=MU)
    sc = Scene(gravity=(0.0, -G, 0.0))
    sc.add_material("glass", density=RHO)
    sc.set_contact("particle-particle", model)
    sc.set_contact("particle-wall", model)
    sc.add_plane((0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    sc.add_spheres([[0.0, R - delta, 0.0]], R, material="glass", velocities=[[V0, 0.0, 0.0]])
    sim = Simulation(sc, dt="auto", device=device)
    dt = sim.dt

    t_s = 2.0 * V0 / (7.0 * MU * G)
    # during slip: v = v0 - mu g t, omega R = 5/2 mu g t (sign: rolling in +x turns about -z)
    sim.step(int(round(0.5 * t_s / dt)))
    t = sim.time - 0.5 * dt  # the stored velocity is the half-step one
    v, w = sim.state.vel.numpy()[0, 0], -sim.state.omega.numpy()[0, 2]
    print(f"mid-slip: v {v:.6f} vs {V0 - MU * G * t:.6f}, omega R {w * R:.6f} vs {2.5 * MU * G * t:.6f}")
    assert v == pytest.approx(V0 - MU * G * t, rel=0.01)
    assert w * R == pytest.approx(2.5 * MU * G * t, rel=0.01)

    sim.step(int(round(1.5 * t_s / dt)) - sim.step_count)
    period = 2.0 * math.pi / math.sqrt(3.5 * K_N / mass)
    vs, ws, ys = [], [], []
    for _ in range(int(round(period / dt))):
        sim.step()
        vs.append(sim.state.vel.numpy()[0, 0])
        ws.append(-sim.state.omega.numpy()[0, 2])
        ys.append(sim.state.pos.numpy()[0, 1])
    v_end, w_end = float(np.mean(vs)), float(np.mean(ws))
    print(f"end: v {v_end:.6f} = {v_end / V0:.6f} v0 (5/7 = {5 / 7:.6f}, rel {v_end / (5 / 7 * V0) - 1:+.2e}),"
          f" omega R / v - 1 = {w_end * R / v_end - 1:+.2e}, spread of v {np.ptp(vs) / v_end:.1e}")
    assert v_end == pytest.approx(5.0 / 7.0 * V0, rel=0.01)
    assert w_end * R == pytest.approx(v_end, rel=0.01)
    assert np.mean(ys) == pytest.approx(R - delta, abs=0.05 * delta)  # it stayed on the plane

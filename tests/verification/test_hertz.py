"""Hertz normal impact (ContactModel(model="hertz"), e = 1) against Hertz theory, and the Hertzian area option.

Reference (Hertz; Johnson, Contact Mechanics, sec. 11.4): for ``m* d'' = -4/3 E* sqrt(R*) d^(3/2)`` entered at
speed v, energy conservation gives the maximum overlap and the duration

    d_max = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5),
    t_c   = 2 (d_max / v) int_0^1 dx / sqrt(1 - x^(5/2)) = 2.9432 d_max / v.

Effective quantities (laws/params.py, Di Renzo & Di Maio 2004): pair of one material
``1/E* = 2 (1 - nu^2) / E``, ``1/R* = 2/R``, ``m* = m/2``; rigid wall ``E* = E / (1 - nu^2)``, ``R* = R``,
``m* = m``.

Tolerance: the Hertz force is continuous at the start and end of contact (it grows as d^1.5) and undamped, so the
leapfrog positions carry the second-order error of the scheme, of relative size ``(omega dt)^2`` with the
contact's frequency ``omega = pi / t_c``; overlap samples are interpolated (zero crossings linearly, the maximum by
a parabola through the three largest samples, both exact to O(dt^2)). dt = t_c / 200.37 gives
``(omega dt)^2 = 2.5e-4``; the test allows ``4 (omega dt)^2`` (1e-3), inside the brief's 2 %.

The Hertzian area option ``area="hertz"`` reports ``A = pi a^2`` with ``a^2 = R* d`` (physics.md), for both laws.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tracdem import ContactModel, Scene
from tracdem.simulation import Simulation

R = 0.01  # m
RHO = 2500.0  # kg/m^3
E_MOD = 1.0e7  # Pa (soft: Rayleigh time about 0.9 ms)
NU = 0.3
V = 1.0  # m/s approach speed
MASS = 4.0 / 3.0 * math.pi * R**3 * RHO
HERTZ_TIME_CONSTANT = 2.9432


def _hertz_theory(wall: bool) -> tuple[float, float]:
    e_star = E_MOD / (1.0 - NU**2) if wall else E_MOD / (2.0 * (1.0 - NU**2))
    r_star = R if wall else 0.5 * R
    m_star = MASS if wall else 0.5 * MASS
    d_max = (15.0 * m_star * V**2 / (16.0 * e_star * math.sqrt(r_star))) ** 0.4
    return d_max, HERTZ_TIME_CONSTANT * d_max / V


def test_hertz_time_constant():
    # 2 int_0^1 dx / sqrt(1 - x^2.5), substituting x = 1 - u^2 to remove the end singularity
    u = np.linspace(0.0, 1.0, 200001)
    x = 1.0 - u * u
    f = np.where(u > 0, 2.0 * u / np.sqrt(np.maximum(1.0 - x**2.5, 1e-300)), 2.0 / math.sqrt(2.5))
    assert 2.0 * np.trapezoid(f, u) == pytest.approx(HERTZ_TIME_CONSTANT, abs=1e-4)


def _scene(wall: bool, gap: float, area: str = "geometric") -> Scene:
    model = ContactModel(model="hertz", restitution=1.0, area=area)
    sc = Scene(gravity=(0.0, 0.0, 0.0))
    sc.add_material("soft", density=RHO, youngs_modulus=E_MOD, poisson_ratio=NU)
    sc.set_contact("particle-particle", model)
    if wall:
        sc.set_contact("particle-wall", model)
        sc.add_plane((0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
        sc.add_spheres([[0.0, R + gap, 0.0]], R, material="soft", velocities=[[0.0, -V, 0.0]])
    else:
        sc.add_spheres([[0.0, 0.0, 0.0], [2.0 * R + gap, 0.0, 0.0]], R, material="soft",
                       velocities=[[0.5 * V, 0.0, 0.0], [-0.5 * V, 0.0, 0.0]])
    return sc


@pytest.mark.parametrize("wall", [False, True], ids=["sphere-sphere", "sphere-wall"])
def test_hertz_impact_duration_and_max_overlap(device, wall):
    d_max, t_c = _hertz_theory(wall)
    n_per_contact = 200.37
    dt = t_c / n_per_contact
    omega = math.pi / t_c
    tol = 4.0 * (omega * dt) ** 2
    gap = 10.3 * V * dt
    sim = Simulation(_scene(wall, gap), dt=dt, device=device)
    assert dt <= sim.dt_limit  # no force_dt needed with the soft material
    n_steps = int(gap / V / dt + 1.3 * n_per_contact) + 20
    t = np.zeros(n_steps)
    d = np.zeros(n_steps)
    for k in range(n_steps):
        p = sim.state.pos.numpy()
        d[k] = R - p[0, 1] if wall else 2.0 * R - float(np.linalg.norm(p[1] - p[0]))
        t[k] = sim.time
        sim.step()
    cross = [t[k] + dt * (-d[k]) / (d[k + 1] - d[k]) for k in np.flatnonzero(np.sign(d[:-1]) != np.sign(d[1:]))]
    assert len(cross) == 2
    duration = cross[1] - cross[0]
    k = int(np.argmax(d))
    a, b, c = d[k - 1], d[k], d[k + 1]  # parabola through three samples: vertex value
    d_peak = b + (a - c) ** 2 / (8.0 * (2.0 * b - a - c))
    vel = sim.state.vel.numpy()
    e_meas = vel[0, 1] / V if wall else (vel[1, 0] - vel[0, 0]) / V
    print(f"hertz {'wall' if wall else 'pair'}: d_max {d_peak:.6e} vs {d_max:.6e} ({d_peak / d_max - 1:+.2e}),"
          f" t_c {duration:.6e} vs {t_c:.6e} ({duration / t_c - 1:+.2e}), e {e_meas:.7f}, tol {tol:.1e}")
    assert d_peak == pytest.approx(d_max, rel=tol)
    assert duration == pytest.approx(t_c, rel=tol)
    assert e_meas == pytest.approx(1.0, rel=tol)


@pytest.mark.parametrize("model", ["hertz", "linear"])
def test_hertzian_area_option(device, model):
    """area = pi R* d, i.e. contact radius a = sqrt(R* d), for an unequal pair and for a wall (R* = R)."""
    r1, r2 = 0.01, 0.02
    d_pair, d_wall = 2.0e-4, 3.0e-4
    kw = {"k_n": 1.0e4} if model == "linear" else {}
    sc = Scene(gravity=(0.0, 0.0, 0.0))
    sc.add_material("soft", density=RHO, youngs_modulus=E_MOD, poisson_ratio=NU)
    sc.set_contact("particle-particle", ContactModel(model=model, area="hertz", **kw))
    sc.set_contact("particle-wall", ContactModel(model=model, area="hertz", **kw))
    sc.add_plane((0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    sc.add_spheres([[0.0, 0.1, 0.0], [r1 + r2 - d_pair, 0.1, 0.0]], [r1, r2], material="soft")
    sc.add_spheres([[0.2, r1 - d_wall, 0.0]], r1, material="soft")
    ct = Simulation(sc, dt=1e-6, device=device).frame().contacts
    assert len(ct) == 2
    pair = np.flatnonzero(ct.j >= 0)[0]
    wall = np.flatnonzero(ct.j < 0)[0]
    r_star = r1 * r2 / (r1 + r2)
    assert ct.depth[pair] == pytest.approx(d_pair, rel=1e-9)
    assert ct.depth[wall] == pytest.approx(d_wall, rel=1e-9)
    assert ct.area[pair] == pytest.approx(math.pi * r_star * ct.depth[pair], rel=1e-12)
    assert ct.area[wall] == pytest.approx(math.pi * r1 * ct.depth[wall], rel=1e-12)
    # Hertz: the normal force is the one of the same a: F = 4/3 E* a^3 / R*
    if model == "hertz":
        e_pair = E_MOD / (2.0 * (1.0 - NU**2))
        e_wall = E_MOD / (1.0 - NU**2)
        a_pair = math.sqrt(ct.area[pair] / math.pi)
        a_wall = math.sqrt(ct.area[wall] / math.pi)
        assert np.linalg.norm(ct.force[pair]) == pytest.approx(4.0 / 3.0 * e_pair * a_pair**3 / r_star, rel=1e-12)
        assert np.linalg.norm(ct.force[wall]) == pytest.approx(4.0 / 3.0 * e_wall * a_wall**3 / r1, rel=1e-12)

"""A sphere on a frictional incline (linear law): rolling without slip, and rolling resistance.

References (rigid sphere, I = 2/5 m R^2, incline angle theta, static friction enough to prevent slip,
mu_s >= 2/7 tan theta):
- no rolling resistance: it rolls without slipping with ``a = g sin(theta) / (1 + I/(m R^2)) = 5/7 g sin(theta)``;
- constant rolling torque ``mu_r R |F_n|`` (physics.md) with ``mu_r < tan(theta)``: torque balance about the
  contact gives ``a = 5/7 g (sin(theta) - mu_r cos(theta))``;
- with ``mu_r >= tan(theta)`` the rolling torque can balance the friction torque ``m g sin(theta) R``: the sphere
  stays at rest (static equilibrium: friction m g sin(theta) <= mu_s N, torque m g sin(theta) R <= mu_r R N).

Tolerances. The model's contact point lies ``delta = m g cos(theta) / k_n`` below the surface (lever arm R -
delta), which changes a by ``0.8/1.4 delta/R`` (6e-4 here); leapfrog errors are O((omega dt)^2), at most 4e-3 at dt
= "auto" (T_c/50 or finer); the fit of x(t) = x0 + v0 t + a t^2/2 over 0.25 s averages the tangential spring's
ringing. 2 % (the brief) is well clear of all of them. "At rest" means that, once the release has rung down, the
centre moves no more than twice the elastic deflection of the springs that carry the load: the tangential spring,
``m g sin(theta) / k_t``, and the rolling spring (laws/spheres.py, ``k_r = 2.25 k_n mu_r^2 R^2``), whose torque
``m g sin(theta) R`` turns the sphere by ``M / k_r`` and moves its centre by ``m g sin(theta) / (2.25 k_n mu_r^2)``;
and that it ends with no speed left.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tracdem import ContactModel, Scene
from tracdem.simulation import Simulation

R = 0.01  # m
RHO = 2500.0
K_N = 1.0e4  # N/m (k_t = k_n)
G = 9.81
THETA = math.radians(10.0)  # tan = 0.176
MU_S = 0.5
NORMAL = np.array([-math.sin(THETA), math.cos(THETA), 0.0])  # plane through the origin, tilted about z
DOWNHILL = -np.array([math.cos(THETA), math.sin(THETA), 0.0])
MASS = 4.0 / 3.0 * math.pi * R**3 * RHO


def _run(device, mu_r: float, t_end: float, sample_every: int = 10):
    """Release the sphere at rest at its resting overlap; return (t, s, v, omega R) along the slope."""
    delta = MASS * G * math.cos(THETA) / K_N
    sc = Scene(gravity=(0.0, -G, 0.0))
    sc.add_material("glass", density=RHO)
    model = ContactModel(k_n=K_N, restitution=0.5, friction_static=MU_S, rolling_friction=mu_r)
    sc.set_contact("particle-particle", model)
    sc.set_contact("particle-wall", model)
    sc.add_plane((0.0, 0.0, 0.0), tuple(NORMAL))
    sc.add_spheres([(R - delta) * NORMAL], R, material="glass")
    sim = Simulation(sc, dt="auto", device=device)
    rows = []
    for _ in range(int(round(t_end / sim.dt / sample_every))):
        sim.step(sample_every)
        x, v, w = sim.state.pos.numpy()[0], sim.state.vel.numpy()[0], sim.state.omega.numpy()[0]
        # rolling downhill (-x, -y) turns the sphere about +z: omega_z R = downhill speed
        rows.append((sim.time, float(np.dot(x, DOWNHILL)), float(np.dot(v, DOWNHILL)), w[2] * R))
    return sim, np.array(rows)


def _fit_acceleration(rows: np.ndarray, t_from: float) -> float:
    sel = rows[:, 0] >= t_from
    return 2.0 * np.polyfit(rows[sel, 0], rows[sel, 1], 2)[0]


def test_rolls_without_slip_at_five_sevenths_g_sin_theta(device):
    _, rows = _run(device, mu_r=0.0, t_end=0.3)
    a = _fit_acceleration(rows, 0.05)
    a_ref = 5.0 / 7.0 * G * math.sin(THETA)
    print(f"rolling: a = {a:.6f} m/s^2 vs 5/7 g sin = {a_ref:.6f} ({a / a_ref - 1:+.2e})")
    assert a == pytest.approx(a_ref, rel=0.02)
    t, v, w_r = rows[-1, 0], rows[-1, 2], rows[-1, 3]
    assert w_r == pytest.approx(v, rel=0.01)  # no slip (omega (R - delta) = v)
    assert v == pytest.approx(a_ref * t, rel=0.02)


def test_rolling_resistance_below_tan_theta_reduces_acceleration(device):
    mu_r = 0.05
    _, rows = _run(device, mu_r=mu_r, t_end=0.3)
    a = _fit_acceleration(rows, 0.05)
    a_ref = 5.0 / 7.0 * G * (math.sin(THETA) - mu_r * math.cos(THETA))
    print(f"rolling with mu_r={mu_r}: a = {a:.6f} m/s^2 vs 5/7 g (sin - mu_r cos) = {a_ref:.6f}"
          f" ({a / a_ref - 1:+.2e})")
    assert a == pytest.approx(a_ref, rel=0.02)


def test_rolling_resistance_holds_sphere_at_rest(device):
    """mu_r = 0.3 > tan(theta) = 0.176: static. (A first regularisation that capped the torque at
    ``I_eff |w_roll| / dt`` let the sphere creep at ``omega R = 2.5 g sin(theta) dt``: each step removed only the
    rolling rate present at its start, and the friction torque built it up again.)"""
    sim, rows = _run(device, mu_r=0.3, t_end=0.5)
    settle = rows[:, 0] >= 0.1
    drift = rows[settle, 1][-1] - rows[settle, 1][0]
    load = MASS * G * math.sin(THETA)
    allowed = 2.0 * (load / K_N + load / (2.25 * K_N * 0.3**2))
    creep = 2.5 * G * math.sin(THETA) * sim.dt
    print(f"rolling resistance mu_r=0.3: moved {drift:.3e} m in {rows[-1, 0] - 0.1:.2f} s"
          f" (allowed {allowed:.1e} m),"
          f" speed {rows[-1, 2]:.3e} m/s (2.5 g sin(theta) dt = {creep:.3e} m/s)")
    assert abs(drift) <= allowed, (
        f"the sphere creeps downhill at {rows[-1, 2]:.3e} m/s (2.5 g sin(theta) dt = {creep:.3e} m/s) instead of "
        f"resting: moved {drift:.2e} m in 0.4 s")
    assert abs(rows[-1, 2]) < 1e-3 * creep, "the sphere has not come to rest"

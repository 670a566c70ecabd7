"""Normal impact with the linear spring-dashpot law: restitution and contact duration against the analytic LSD.

Reference (physics.md, laws/spheres.py): for ``m* x'' = -k_n d - c_n d'`` with ``c_n = 2 zeta sqrt(k_n m*)``,
``zeta = -ln e / sqrt(pi^2 + ln^2 e)`` and no force clamp, the contact lasts half a damped period

    T_c = pi / sqrt(k_n / m* (1 - zeta^2))          (m* = m/2 for two equal spheres, m* = m against a wall)

and the normal relative velocity leaves with ``-e`` times the approach velocity.

Error of the integrator (leapfrog, integrate/rigid.py; positions x_n are second order): without a clamp the
damping force switches on at first touch with a jump ``c_n v_in`` and off at separation with a jump ``c_n v_out``
(the force is attractive just before separation), and a step misplaces each jump by up to one step. A velocity
error made at first touch is carried through the contact and leaves scaled by e, so both jumps cost at most
``c_n v_out dt / m* = 2 zeta omega_0 dt`` relative to the outgoing velocity (omega_0 = sqrt(k_n/m*)), with
opposite signs; measured, the error is piecewise constant in the entry phase (where the first touch falls between
two steps) with two jumps of exactly this size. With the second-order ``(omega_0 dt)^2`` of the scheme:

    |e_measured / e - 1| <= 2 zeta omega_0 dt + (omega_0 dt)^2.

The tests pick dt (about T_c/200, smaller for strong damping) so that this bound is below the 1 % that physics.md
asks for, and never an integer fraction of T_c (an integer number of steps per contact puts the exit at the same
phase as the entry and hides the first-order terms). The duration from the linearly interpolated zero crossings of
the overlap ``d(t)`` is affected only by the O(dt^2) position errors: ``|T/T_c - 1| <= 2 (omega_0 dt)^2`` (entry
and exit), well inside the 2 % of the brief.

A second test pins the accuracy documented for ``dt = "auto"`` in integrate/timestep.py over entry phases: the
bound above at the auto step, which is below 1 % for e >= 0.5 and about 2 % for e = 0.1 (1 % there needs
``omega_0 dt <= 0.0085``, about 200 steps per timestep.py's T_c).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tracdem import ContactModel, Scene
from tracdem.integrate.timestep import time_step_limits
from tracdem.simulation import Simulation

R = 0.01  # m
RHO = 2500.0  # kg/m^3
K_N = 1.0e4  # N/m
V = 1.0  # m/s, normal approach speed (relative speed for the pair)
MASS = 4.0 / 3.0 * math.pi * R**3 * RHO


def _scene(e: float, wall: bool, gap: float) -> Scene:
    model = ContactModel(k_n=K_N, restitution=e)
    sc = Scene(gravity=(0.0, 0.0, 0.0))
    sc.add_material("glass", density=RHO)
    sc.set_contact("particle-particle", model)
    if wall:
        sc.set_contact("particle-wall", model)
        sc.add_plane((0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
        sc.add_spheres([[0.0, R + gap, 0.0]], R, material="glass", velocities=[[0.0, -V, 0.0]])
    else:
        sc.add_spheres([[0.0, 0.0, 0.0], [2.0 * R + gap, 0.0, 0.0]], R, material="glass",
                       velocities=[[0.5 * V, 0.0, 0.0], [-0.5 * V, 0.0, 0.0]])
    return sc


def _overlap(pos: np.ndarray, wall: bool) -> float:
    return R - pos[0, 1] if wall else 2.0 * R - float(np.linalg.norm(pos[1] - pos[0]))


def _normal_velocity(vel: np.ndarray, wall: bool) -> float:
    """Normal relative velocity, positive when separating."""
    return vel[0, 1] if wall else vel[1, 0] - vel[0, 0]


def _crossings(t: np.ndarray, d: np.ndarray) -> list[float]:
    """Times where d changes sign, by linear interpolation between steps."""
    out = []
    for k in np.flatnonzero(np.sign(d[:-1]) != np.sign(d[1:])):
        out.append(t[k] + (t[k + 1] - t[k]) * (-d[k]) / (d[k + 1] - d[k]))
    return out


@pytest.mark.parametrize("wall", [False, True], ids=["sphere-sphere", "sphere-wall"])
@pytest.mark.parametrize("e", [1.0, 0.5, 0.1])
def test_linear_impact_restitution_and_duration(device, e, wall):
    m_star = MASS if wall else 0.5 * MASS
    zeta = ContactModel(k_n=K_N, restitution=e).zeta
    omega0 = math.sqrt(K_N / m_star)
    t_c = math.pi / (omega0 * math.sqrt(1.0 - zeta * zeta))
    # steps per contact: >= 200, and enough that the first-order exit error 2 zeta omega0 dt is <= 0.5 %
    n_per_contact = max(200, math.ceil(2.0 * zeta * omega0 * t_c / 0.005)) + 0.37
    dt = t_c / n_per_contact
    tol_e = 2.0 * zeta * omega0 * dt + (omega0 * dt) ** 2
    tol_t = 2.0 * (omega0 * dt) ** 2
    assert tol_e <= 0.01 and tol_t <= 0.02  # the test resolves what physics.md and the brief ask for

    gap = 10.3 * V * dt  # contact starts between steps 10 and 11
    sim = Simulation(_scene(e, wall, gap), dt=dt, device=device)
    times, depth = [], []
    n_steps = int(gap / V / dt + 1.3 * n_per_contact) + 20
    for _ in range(n_steps):
        fr = sim.frame()
        d = _overlap(fr.particles.position, wall)
        # the force (contact table) is non-zero exactly while the spheres overlap
        assert (len(fr.contacts) == 1) == (d > 0.0), (sim.step_count, d, len(fr.contacts))
        times.append(fr.time)
        depth.append(d)
        sim.step()
    t_in, t_out = _crossings(np.array(times), np.array(depth))  # exactly one entry and one exit
    assert depth[-1] < 0.0
    e_meas = _normal_velocity(sim.state.vel.numpy(), wall) / V  # long after separation: no force, v is exact
    duration = t_out - t_in
    print(f"e={e} {'wall' if wall else 'pair'}: e_meas={e_meas:.8f}"
          f" (rel err {e_meas / e - 1:+.2e}, tol {tol_e:.2e}),"
          f" T={duration:.6e} s vs T_c={t_c:.6e} s (rel err {duration / t_c - 1:+.2e}, tol {tol_t:.2e})")
    assert e_meas == pytest.approx(e, rel=tol_e)
    assert duration == pytest.approx(t_c, rel=tol_t)


@pytest.mark.parametrize("wall", [False, True], ids=["sphere-sphere", "sphere-wall"])
@pytest.mark.parametrize("e", [0.5, 0.1])
def test_restitution_at_auto_dt_over_entry_phases(device, e, wall):
    """At ``dt = "auto"`` the restitution of an isolated impact stays within the first-order bound
    ``2 zeta omega_0 dt + (omega_0 dt)^2`` documented in integrate/timestep.py, and within 1 % for e >= 0.5.
    Checked over 32 entry phases (where the first touch falls between
    two steps, away from touching exactly at a step); the worst case is 2 zeta omega_0 dt (module docstring),
    reached in a window of phases a few % wide."""
    errs = []
    for phase in (np.arange(32) + 0.5) / 32:
        sc = _scene(e, wall, gap=0.0)
        dt = time_step_limits(sc)[0]
        sc = _scene(e, wall, gap=(5.0 + phase) * V * dt)
        sim = Simulation(sc, dt="auto", device=device)
        assert sim.dt == dt
        m_star = MASS if wall else 0.5 * MASS
        zeta = ContactModel(k_n=K_N, restitution=e).zeta
        t_c = math.pi / math.sqrt(K_N / m_star * (1.0 - zeta * zeta))
        sim.step(int((5.0 * dt + 1.5 * t_c) / dt) + 20)
        assert not len(sim.frame().contacts)
        errs.append(_normal_velocity(sim.state.vel.numpy(), wall) / V / e - 1.0)
    errs = np.array(errs)
    print(f"auto dt, e={e} {'wall' if wall else 'pair'}: relative restitution errors from {errs.min():+.2e} to"
          f" {errs.max():+.2e}, {np.mean(np.abs(errs) > 0.01):.0%} of phases beyond 1 %")
    omega_dt = math.sqrt(K_N / m_star) * dt
    bound = 2.0 * zeta * omega_dt + omega_dt**2
    assert np.max(np.abs(errs)) <= bound, f"restitution off by up to {np.max(np.abs(errs)):.2%} (bound {bound:.2%})"
    if e >= 0.5:
        assert np.max(np.abs(errs)) <= 0.01

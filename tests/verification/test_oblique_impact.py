"""Oblique impact of a spinning sphere on a frictional plane: Coulomb friction step by step, rigid impacts.

A sphere (R = 5 mm, glass: 2500 kg/m^3, E = 70 GPa, nu = 0.25) meets the plane y = 0 at normal speed v_n = 1 m/s
with a slip velocity of speed s = 0.5, 1.5 or 3 m/s, 30 degrees off the x axis, half of it from the centre's
velocity and half from the spin (so both enter the contact point's velocity); mu_s = mu_k = 0.3; linear law
(k_n = k_t = 1e5 N/m) or Hertz-Mindlin; e = 1, 0.5, 0.2. dt = T_c / 100.37 (T_c: the linear law's damped
duration, or the undamped Hertz duration 2.9432 d_max / v_n; the damped Hertz contact lasts 110-130 steps). No
gravity: the contact is then the only force, the net normal impulse is the measured rebound m (v_n + v_n'), and
nothing changes after separation (gravity would add m g T_c to the normal impulse, 2e-3 of it for the linear law,
to be subtracted from the sums).

The test steps one step at a time while in contact and reads the contact force and the particle state each step.
The contact law sees the second-order prediction ``v_pred = v_{n-1/2} + dt/2 a_{n-1}`` (integrate/rigid.py)
while the frame reports ``v_{n-1/2}``; ``a_{n-1}`` is the previous frame's contact force over m (the same for omega
with the previous torque ``(q - x) x (-F)``), so the slip velocity the law saw is rebuilt from public data to
rounding: ``u = v_pred + omega_pred x (q - x)`` (q the contact point on the plane), its tangential part the slip.

Checks of the two friction rules of ``tracdem.laws.friction`` (Coulomb limit ``mu F_n+``, ``F_n+ = max(F_n, 0)``;
while sliding, the stored displacement is the spring part alone):

1. Friction on the sphere never has a component along the slip, beyond rounding (1e-10 of |F_t|; measured, it is
   antiparallel to the slip to 3e-16 where it slides, and zero while F_n <= 0). Where the rigid theory below says
   the sphere slides throughout: in every contact step. Elsewhere the contact point stops before the end, and the
   tangential spring then legitimately drives it (the spring's elastic rebound: friction along the contact point's
   velocity, and at a reversal along the new slip), so the check covers the steps before the slip speed first
   falls to half of s. Measured with the rules above: no step along the slip in any case before that point, none
   at all in the cases that slide throughout. (Storing the damping force in the spring turned friction along the
   slip in 7-10 % of the contact steps of Hertz-Mindlin, in the first steps of the contact, where k_t ~ d^(1/2)
   and c_t ~ d^(1/4) grow at different rates.)
2. Gross sliding (sliding throughout): ``sum |F_t| dt = mu sum max(F_n, 0) dt`` to 1e-9 relative: every contact
   step is at the Coulomb limit of the compressive normal force, for every law, e and s.
3. Rigid-impact theory (sliding throughout): the tangential impulse is mu times the normal impulse J_n, so the
   centre's velocity along the slip changes by ``-mu J_n / m`` and the slip by ``(1 + m R^2 / I) = 3.5`` times
   that. A rigid impact's normal impulse is compressive; the DEM normal laws here, with their unclamped damping,
   end with an attractive phase (physics.md), so their compressive impulse exceeds the net ``m (1 + e) v_n`` by a
   fraction ``a``: 3.35 % (e = 0.5) and 10.4 % (e = 0.2), 0 for e = 1. Friction acts on the compressive part
   alone (rule F_n+), so the prediction is ``J_n = (1 + a) m (v_n + v_n')``, with ``a`` from the normal law's own
   ODE (solved here by scipy, no friction; it gives restitution e exactly and the same ``a`` to six digits for both
   laws) and ``v_n'`` the measured rebound: the DEM's restitution is e only to O(dt) (0.5024 linear, 0.49987
   Hertz-Mindlin for e = 0.5). For e = 1 this is the textbook ``v_t' = v_t - mu (1 + e) v_n``; for e < 1 the
   textbook value is off by ``a``, which is no defect of the friction.
   Checked within 1 % (the brief). Tolerance: friction and momentum are exact per step, so what can differ from
   the ODE is the sampled split of the normal impulse into its compressive and attractive parts. For the linear
   law the damping force switches off at separation with a jump ``c_n v_n'``, misplaced by up to a step, an error
   of ``2 zeta omega_0 dt e / (1 + e)`` of the net impulse, plus the scheme's ``(omega_0 dt)^2``: at most 0.7 %
   here; the Hertz-Mindlin force is continuous at both ends (its damping vanishes with the overlap), which leaves
   ``(pi dt / T_c)^2 = 1e-3``. The slip's change adds the spin, whose lever arm in the DEM is R - d (friction acts
   on the plane), not R: it may differ by up to ``(1 - I / (m R^2 + I)) d_max / R`` more (1.6 % for the linear law,
   0.13 % for Hertz-Mindlin).
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tracdem import ContactModel, Scene
from tracdem.simulation import Simulation

R = 0.005  # m
RHO = 2500.0  # kg/m^3
E_MOD = 7.0e10  # Pa
NU = 0.25
K_N = 1.0e5  # N/m, linear law (k_t = k_n)
MU = 0.3
V_N = 1.0  # m/s, normal approach speed
MASS = 4.0 / 3.0 * math.pi * R**3 * RHO
INERTIA = 0.4 * MASS * R * R
SLIP_FACTOR = 1.0 + MASS * R * R / INERTIA  # 3.5: slip change per unit of centre velocity change
E_STAR = E_MOD / (1.0 - NU**2)  # rigid wall
SLIP_DIR = np.array([math.cos(math.radians(30.0)), 0.0, math.sin(math.radians(30.0))])
NORMAL = np.array([0.0, -1.0, 0.0])  # the contact normal, from the sphere into the wall
STEPS_PER_CONTACT = 100.37
ROUNDING = 1e-10  # of |F_t|: the along-slip component allowed by rounding

LAWS = ["linear", "hertz"]
RESTITUTIONS = [1.0, 0.5, 0.2]
SLIPS = [0.5, 1.5, 3.0]  # m/s


def _zeta(e: float) -> float:
    return ContactModel(k_n=K_N, restitution=e).zeta


def _beta(e: float) -> float:
    return math.log(e) / math.sqrt(math.log(e) ** 2 + math.pi**2)


def _contact_time(law: str, e: float) -> float:
    """The linear law's damped duration, or the undamped Hertz duration (tests/verification/test_hertz.py)."""
    if law == "linear":
        return math.pi / math.sqrt(K_N / MASS * (1.0 - _zeta(e) ** 2))
    d_max = (15.0 * MASS * V_N**2 / (16.0 * E_STAR * math.sqrt(R))) ** 0.4
    return 2.9432 * d_max / V_N


def _normal_force(law: str, e: float, d: float, d_dot: float) -> float:
    """The normal law of tracdem.laws.spheres against a rigid wall (m* = m, R* = R), repulsive > 0; d_dot > 0
    approaching."""
    d = max(d, 0.0)
    if law == "linear":
        return K_N * d + 2.0 * _zeta(e) * math.sqrt(K_N * MASS) * d_dot
    s_n = 2.0 * E_STAR * math.sqrt(R * d)
    return 2.0 / 3.0 * s_n * d - 2.0 * math.sqrt(5.0 / 6.0) * _beta(e) * math.sqrt(s_n * MASS) * d_dot


@functools.lru_cache(maxsize=None)
def _attractive_fraction(law: str, e: float) -> float:
    """a = (compressive normal impulse) / (net normal impulse) - 1 of a frictionless normal impact, from the ODE
    m d'' = -F_n(d, d') (d = 0, d' = v_n at first touch, until d = 0 again)."""
    if e == 1.0:
        return 0.0  # no damping: the force is never attractive

    def rhs(_t, y):
        return [y[1], -_normal_force(law, e, y[0], y[1]) / MASS]

    def separated(_t, y):
        return y[0]

    def force_zero(_t, y):
        return _normal_force(law, e, y[0], y[1])

    separated.terminal, separated.direction = True, -1.0
    force_zero.direction = -1.0
    t_c = _contact_time(law, e)
    sol = solve_ivp(rhs, (0.0, 3.0 * t_c), [0.0, V_N], method="DOP853", rtol=1e-12, atol=[1e-18, 1e-14],
                    events=(separated, force_zero), max_step=t_c / 200.0)
    assert sol.status == 1 and len(sol.t_events[1]) == 1  # separated; one change from repulsive to attractive
    v_out = -sol.y_events[0][0][1]
    v_turn = -sol.y_events[1][0][1]  # separation speed where the force turns attractive
    compressive = V_N + v_turn  # impulse per unit mass while F_n > 0
    return compressive / (V_N + v_out) - 1.0


def _slides_throughout(law: str, e: float, slip: float) -> bool:
    """Rigid theory, friction on the compressive impulse: the slip does not reach zero (5 % margin)."""
    change = SLIP_FACTOR * MU * (1.0 + _attractive_fraction(law, e)) * (1.0 + e) * V_N
    return slip > 1.05 * change


def _scene(law: str, e: float, slip: float, gap: float) -> Scene:
    kw = {"k_n": K_N} if law == "linear" else {}
    model = ContactModel(model=law, restitution=e, friction_static=MU, friction_kinetic=MU, **kw)
    sc = Scene(gravity=(0.0, 0.0, 0.0))
    sc.add_material("glass", density=RHO, youngs_modulus=E_MOD, poisson_ratio=NU)
    sc.set_contact("particle-particle", model)
    sc.set_contact("particle-wall", model)
    sc.add_plane((0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    u0 = slip * SLIP_DIR
    v0 = np.array([0.5 * u0[0], -V_N, 0.5 * u0[2]])
    # omega x (q - x) with q - x = -R y: (R omega_z, 0, -R omega_x), half of the slip
    w0 = np.array([-0.5 * u0[2] / R, 0.0, 0.5 * u0[0] / R])
    sc.add_spheres([[0.0, R + gap, 0.0]], R, material="glass", velocities=[v0], angular_velocities=[w0])
    return sc


@functools.lru_cache(maxsize=None)
def _impact(device: str, law: str, e: float, slip: float) -> dict:
    """Per contact step: the tangential force on the sphere (N), the normal force F_n (N, > 0 repulsive), the
    slip velocity (m/s), the largest overlap (m); the sphere's velocity and angular velocity after the impact.
    Cached: the three tests share a run."""
    dt = _contact_time(law, e) / STEPS_PER_CONTACT
    sim = Simulation(_scene(law, e, slip, gap=3.3 * V_N * dt), dt=dt, device=device)
    f_prev, t_prev = np.zeros(3), np.zeros(3)  # contact force and torque on the sphere at the previous step
    ft, fn, ut, depth = [], [], [], []
    started = False
    for _ in range(1000):
        fr = sim.frame()
        x = fr.particles.position[0]
        v = fr.particles.velocity[0] + 0.5 * dt * f_prev / MASS
        w = fr.particles.angular_velocity[0] + 0.5 * dt * t_prev / INERTIA
        ct = fr.contacts
        if len(ct) == 0:
            if started:
                break
            f_prev, t_prev = np.zeros(3), np.zeros(3)
            sim.step(1)
            continue
        started = True
        assert len(ct) == 1 and ct.j[0] == -1
        n, q, f_wall = ct.normal[0], ct.point[0], ct.force[0]
        assert np.allclose(n, NORMAL, rtol=0.0, atol=1e-15)
        u = v + np.cross(w, q - x)
        ut.append(u - np.dot(u, n) * n)
        depth.append(float(ct.depth[0]))
        fn.append(float(np.dot(f_wall, n)))  # the force on the wall, along n: > 0 pushes the two apart
        ft.append(-ct.force_tangential[0])  # on the sphere
        f_prev, t_prev = -f_wall, np.cross(q - x, -f_wall)
        sim.step(1)
    else:
        raise AssertionError("the contact did not end")
    assert sim.frame().contacts.i.size == 0
    return dict(dt=dt, ft=np.array(ft), fn=np.array(fn), ut=np.array(ut), d_max=max(depth),
                v_end=sim.state.vel.numpy()[0].copy(), w_end=sim.state.omega.numpy()[0].copy())


def _along_slip(run: dict) -> np.ndarray:
    """Component of the friction on the sphere along the slip direction over |F_t| (0 where F_t = 0)."""
    ft, ut = run["ft"], run["ut"]
    ft_abs = np.linalg.norm(ft, axis=1)
    u_abs = np.linalg.norm(ut, axis=1)
    dot = np.sum(ft * ut, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where((ft_abs > 0.0) & (u_abs > 0.0), dot / (ft_abs * u_abs), 0.0)


ALL = [(law, e, s) for law in LAWS for e in RESTITUTIONS for s in SLIPS]
SLIDING = [c for c in ALL if _slides_throughout(*c)]
assert len(SLIDING) == 8  # s = 3 for every law and e; s = 1.5 for e = 0.2


def _ids(c) -> str:
    return f"{c[0]}-e{c[1]}-s{c[2]}"


@pytest.mark.parametrize("case", ALL, ids=_ids)
def test_friction_never_along_slip(device, case):
    law, e, slip = case
    run = _impact(device, law, e, slip)
    cos = _along_slip(run)
    u_abs = np.linalg.norm(run["ut"], axis=1)
    if _slides_throughout(law, e, slip):
        window = len(cos)
    else:  # before the contact point first slows to half its slip (later, the tangential spring may drive it)
        window = int(np.argmax(u_abs < 0.5 * slip)) if np.any(u_abs < 0.5 * slip) else len(cos)
    bad = np.flatnonzero(cos[:window] > ROUNDING)
    print(f"{law} e={e} s={slip}: {len(cos)} contact steps, {window} checked, friction along the slip in"
          f" {bad.size} ({bad.size / window:.1%}), largest cos(F_t, u_t) {cos[:window].max():+.2e};"
          f" over the whole contact {np.mean(cos > ROUNDING):.1%}")
    assert bad.size == 0, (
        f"friction along the slip in {bad.size} of {window} steps ({bad.size / window:.1%}), steps {bad[:10]},"
        f" cos up to {cos[:window].max():+.3f}")


@pytest.mark.parametrize("case", SLIDING, ids=_ids)
def test_gross_sliding_impulse_is_coulomb(device, case):
    law, e, slip = case
    run = _impact(device, law, e, slip)
    dt = run["dt"]
    j_t = float(np.sum(np.linalg.norm(run["ft"], axis=1)) * dt)
    j_pos = float(np.sum(np.maximum(run["fn"], 0.0)) * dt)
    j_abs = float(np.sum(np.abs(run["fn"])) * dt)
    print(f"{law} e={e} s={slip}: sum |F_t| dt / (mu sum F_n+ dt) - 1 = {j_t / (MU * j_pos) - 1:+.3e}"
          f" (vs mu sum |F_n| dt: {j_t / (MU * j_abs) - 1:+.3e}); {np.sum(run['fn'] < 0)} attractive steps")
    assert j_t == pytest.approx(MU * j_pos, rel=1e-9)


@pytest.mark.parametrize("case", SLIDING, ids=_ids)
def test_rigid_impact_theory_when_sliding_throughout(device, case):
    law, e, slip = case
    run = _impact(device, law, e, slip)
    v_end, w_end = run["v_end"], run["w_end"]
    v_out = float(v_end[1])  # rebound normal speed, measured
    a = _attractive_fraction(law, e)
    dv_theory = -MU * (1.0 + a) * (V_N + v_out)  # centre velocity change along the slip
    dv = float(np.dot(v_end, SLIP_DIR)) - 0.5 * slip
    u_end = v_end + np.cross(w_end, -R * np.array([0.0, 1.0, 0.0]))
    du = float(np.dot(u_end, SLIP_DIR)) - slip
    # the tolerance of the module docstring, which must stay inside the 1 % asked for
    omega_dt = math.pi / STEPS_PER_CONTACT
    if law == "linear":
        omega0_dt = math.sqrt(K_N / MASS) * run["dt"]
        bound = 2.0 * _zeta(e) * omega0_dt * e / (1.0 + e) + omega0_dt**2
    else:
        bound = omega_dt**2
    assert bound <= 0.01
    textbook = -MU * (1.0 + e) * V_N
    print(f"{law} e={e} s={slip}: e_DEM {v_out / V_N:.5f}, a {a:.4f}; dv_t {dv:+.6f} vs {dv_theory:+.6f}"
          f" ({dv / dv_theory - 1:+.2e}, bound {bound:.1e}); slip change {du:+.6f} vs"
          f" {SLIP_FACTOR * dv_theory:+.6f} ({du / (SLIP_FACTOR * dv_theory) - 1:+.2e},"
          f" d_max/R {run['d_max'] / R:.1e}); vs -mu (1 + e) v_n {dv / textbook - 1:+.2e}")
    assert dv == pytest.approx(dv_theory, rel=0.01)
    # the spin: the DEM applies friction on the plane, R - d from the centre (d <= d_max), not at R
    arm_tol = (1.0 - 1.0 / SLIP_FACTOR) * run["d_max"] / R
    assert du == pytest.approx(SLIP_FACTOR * dv_theory, rel=0.01 + arm_tol)
    # the slip stays along its initial direction (no sideways friction)
    side = u_end - np.dot(u_end, SLIP_DIR) * SLIP_DIR - np.dot(u_end, NORMAL) * NORMAL
    assert np.linalg.norm(side) <= 1e-12 * slip
    if e == 1.0:
        assert dv == pytest.approx(textbook, rel=0.01)

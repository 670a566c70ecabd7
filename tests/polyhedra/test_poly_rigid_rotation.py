"""Torque-free rotation of a cuboid (a != b != c): the tennis-racket (Dzhanibekov) flip about the intermediate
axis, stability about the major axis, and the conservation of kinetic energy and angular momentum.

Reference (Euler's equations, body frame, principal moments I_1 > I_2 > I_3 on x, y, z for a = 1, b = 2, c = 3 cm:
I ~ (13, 10, 5) m / 12 cm^2): ``I w' = -w x (I w)`` conserves E = 1/2 w.Iw and L = I w (so |L|). A spin Omega
about the intermediate axis is unstable: small perturbations grow as exp(lambda t) with
``lambda = Omega sqrt((I_1 - I_2)(I_2 - I_3) / (I_1 I_3))`` and the body flips (w_2 reverses); about the major
(and minor) axis they stay small.

Integrator (integrate/rigid.py): the gyroscopic term is explicit Euler, ``w_b <- w_b + dt I^-1 (-w_b x I w_b)``,
and the orientation turns about the new w (which leaves w itself unchanged in the body frame), so the body-frame
w follows explicit Euler exactly. Per step, with alpha = I^-1 (-w x Iw):

    E_{n+1} - E_n = dt w.(-w x Iw) + dt^2/2 alpha.I alpha = dt^2/2 alpha.I alpha          (>= 0)
    |L_{n+1}|^2 - |L_n|^2 = 2 dt L.(L x w) + dt^2 |L x w|^2 = dt^2 |L x w|^2              (>= 0)

so both drift upwards, second order per step, first order over a run. The test measures the drift and checks it
against the sum of these per-step increments along the computed trajectory (sampled every 10 steps, where alpha
varies by under 1 %): within 5 %. With Omega = 20 rad/s and dt = 5e-5 s the energy grows by about 1e-3 over the
flip (4e-8 per step on average, 1e-7 per step at its peak). The early growth rate of the perturbation is that of
explicit Euler, ``ln(1 + lambda dt) / dt = lambda (1 - lambda dt / 2)``, 2.4e-4 below lambda; the fit over the
linear phase (perturbation below 5 % of Omega) is held to 2 %, which covers the nonlinear terms of that phase.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tracdem import ContactModel, Scene
from tracdem.shapes.polyhedron import ConvexPolyhedron
from tracdem.simulation import Simulation

A, B, C = 0.01, 0.02, 0.03  # m, along x, y, z
RHO = 1000.0
OMEGA = 20.0  # rad/s
EPS = 1.0e-3  # relative perturbation
DT = 5.0e-5  # s
EVERY = 10


def _run(device, axis: int, t_end: float):
    box = ConvexPolyhedron.cuboid(A, B, C)
    inertia = box.principal_inertia(RHO)
    assert np.allclose(box.rotation, np.eye(3)) and inertia[0] > inertia[1] > inertia[2]
    w0 = np.full(3, EPS * OMEGA)
    w0[axis] = OMEGA
    sc = Scene(gravity=(0.0, 0.0, 0.0))
    sc.add_material("m", density=RHO)
    sc.set_contact("particle-particle", ContactModel(model="volume", k_n=5.0e7))
    # a non-trivial initial orientation: w0 is given in the world frame, so rotate it with the body
    q0 = Rotation.from_euler("xyz", [0.3, -0.7, 1.1])
    sc.add_polyhedra(box, [[0.0, 0.0, 0.0]], material="m", orientations=[q0.as_quat()],
                     angular_velocities=[q0.apply(w0)])
    # a single body never touches anything: the contact time-step limit does not apply
    sim = Simulation(sc, dt=DT, device=device, force_dt=True)

    def state():
        rot = Rotation.from_quat(sim.state.quat.numpy()[0])
        wb = rot.inv().apply(sim.state.omega.numpy()[0])
        return wb, 0.5 * float(np.sum(inertia * wb * wb)), rot.apply(inertia * wb)

    wb, e0, l0 = state()
    rows, de_pred, dl2_pred = [], 0.0, 0.0
    for _ in range(int(round(t_end / DT / EVERY))):
        sim.step(EVERY)
        wb, e, lw = state()
        lb = inertia * wb
        alpha = -np.cross(wb, lb) / inertia
        de_pred += EVERY * 0.5 * DT**2 * float(np.sum(inertia * alpha * alpha))
        dl2_pred += EVERY * DT**2 * float(np.sum(np.cross(lb, wb) ** 2))
        rows.append((sim.time, *wb, e, *lw))
    r = np.array(rows)
    return inertia, e0, l0, r, de_pred, dl2_pred


def test_intermediate_axis_flips(device):
    inertia, e0, l0, r, de_pred, dl2_pred = _run(device, axis=1, t_end=1.2)
    t, w = r[:, 0], r[:, 1:4]
    e, lw = r[:, 4], r[:, 5:8]
    n_steps = int(round(t[-1] / DT))
    l0n = float(np.linalg.norm(l0))
    de = e[-1] / e0 - 1.0
    dl = float(np.linalg.norm(lw[-1])) / l0n - 1.0
    dl_pred = math.sqrt(1.0 + dl2_pred / l0n**2) - 1.0
    flips = t[np.flatnonzero(np.sign(w[:-1, 1]) != np.sign(w[1:, 1]))]
    i1, i2, i3 = inertia
    lam = OMEGA * math.sqrt((i1 - i2) * (i2 - i3) / (i1 * i3))
    perp = np.linalg.norm(w[:, [0, 2]], axis=1)
    t_big = t[np.argmax(perp >= 0.05 * OMEGA)]  # end of the linear phase (before the flip)
    lin = (t > 3.0 / lam) & (t < t_big)  # the decaying mode gone, perturbation still small
    lam_fit = np.polyfit(t[lin], np.log(perp[lin]), 1)[0]
    print(f"\nintermediate axis: flips at t = {flips} s; w_y from {w[0, 1]:.4f} to min {w[:, 1].min():.4f} rad/s; "
          f"growth rate {lam_fit:.4f} 1/s (lambda {lam:.4f}, rel {lam_fit / lam - 1:+.2e})\n"
          f"  energy drift {de:+.3e} over {n_steps} steps ({de / n_steps:+.2e} per step; explicit-Euler "
          f"prediction "
          f"{de_pred / e0:+.3e}); |L| drift {dl:+.3e} (prediction {dl_pred:+.3e}); L vector moved "
          f"{np.linalg.norm(lw[-1] - l0) / l0n:.3e} of |L|")
    # the flip: w_y reverses and comes close to -Omega (energy and |L| conservation fix |w_y| at the far pole)
    assert flips.size >= 1
    assert w[:, 1].min() < -0.95 * OMEGA
    assert lam_fit == pytest.approx(lam, rel=0.02)
    # conservation: the drift is the explicit-Euler one, upward, small
    assert de > 0.0 and de == pytest.approx(de_pred / e0, rel=0.05)
    assert dl > 0.0 and dl == pytest.approx(dl_pred, rel=0.05)
    assert de < 2.0e-3 and dl < 2.0e-3
    # the angular momentum vector (world frame) stays put to the same order
    assert np.linalg.norm(lw - l0, axis=1).max() < 4.0e-3 * l0n


def test_major_axis_stable(device):
    inertia, e0, l0, r, de_pred, dl2_pred = _run(device, axis=0, t_end=1.2)
    w = r[:, 1:4]
    e = r[:, 4]
    perp = np.linalg.norm(w[:, 1:], axis=1)
    print(f"\nmajor axis: w_x in [{w[:, 0].min():.6f}, {w[:, 0].max():.6f}] rad/s, perturbation max "
          f"{perp.max() / OMEGA:.2e} Omega (start {math.sqrt(2) * EPS:.2e}); energy drift {e[-1] / e0 - 1:+.3e} "
          f"(prediction {de_pred / e0:+.3e})")
    # the perturbation stays bounded: at most a few times its initial size (it precesses on an ellipse whose axes
    # ratio is set by the moments)
    assert perp.max() < 5.0 * math.sqrt(2.0) * EPS * OMEGA
    assert np.all(np.abs(w[:, 0] / OMEGA - 1.0) < 1e-5)
    assert abs(e[-1] / e0 - 1.0) < 1e-6
